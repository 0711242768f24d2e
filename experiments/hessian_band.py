"""How banded is the re-timing Hessian in the waypoint times? (issue 21: a Newton step for any size)

The measurement behind :mod:`jaxcalli.timing.newton_band`, the default Newton step. A dense
Newton step factorises the ``S x S`` Hessian in the durations: 7 ms on 光 (333 durations), about
100 ms at 770, out of reach above ``NEWTON_MAX_SEGMENTS``. In the waypoint times the same Hessian
is nearly banded: with fixed
total time, on the tangent of the plane ``sum T = total`` and with the durations at the floor held
(their two waypoint times move together, one *group*), a step is ``d_T = B y`` for one time change
``y_j`` per free group (``B`` ``(S, G)``: +1 on the duration before a group, -1 on the one after it),
and the reduced Hessian is ``A_r = B^T H B`` ``(G, G)``. This script measures, at the point where
the default Newton method starts its Newton steps (projected L-BFGS to KKT ``newton_start``), how
fast the diagonals of ``A_r`` decay, and how far the Newton step of ``A_r`` cut to half-bandwidth
``b`` is from the dense step in the durations. If the decay is fast, a banded factorisation of
``A_r``'s band (``O(G b^2)``, its entries found by probing with ``2 b + 1`` Hessian-vector
products, each one banded solve of the QP matrix) gives the exact step at any size: the library
uses ``b = 32``.

    python experiments/hessian_band.py            # 光, 成, 永, tablet.json, 麩 (KanjiVG), fixed time
    python experiments/hessian_band.py --quick    # 一 only
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import _common as c
import jax
import jax.numpy as jnp
import numpy as np

import jaxcalli as jc
from jaxcalli import planner, timing
from jaxcalli.pipeline import prepare
from jaxcalli.timing.cost import segment_cost_for
from jaxcalli.timing.tracking import pen_down_segments

SOURCES = ("光", "成", "永", str(c.RESULTS.parents[1] / "tests" / "data" / "tablet.json"), "麩")
DIAGONALS = (1, 2, 4, 8, 16, 32, 64)
BANDS = (8, 16, 32)


def _problem(source):
    prep = prepare(source, c.OPTIONS)
    wp = prep.waypoints
    problem = planner.make_problem(wp.points, wp.times, wp.weights, w_g=c.OPTIONS.w_g, spans=prep.spans)[0]
    return problem, prep.spans, np.asarray(wp.pen_down)


def group_basis(held: np.ndarray) -> np.ndarray:
    """``(S, G)`` ``B``: one column per free group of waypoint times (consecutive times joined by a
    ``held`` duration ``(S,)``; the groups of the first and the last time do not move), +1 on the
    duration before the group, -1 on the one after it."""
    group = np.concatenate([[0], np.cumsum(~held)])  # (S + 1,) group of each waypoint time
    moving = [g for g in np.unique(group) if g not in (group[0], group[-1])]
    E = (group[:, None] == np.asarray(moving)[None, :]).astype(float)  # (S + 1, G)
    return E[1:] - E[:-1]  # d_T = diff(d_t)


def banded_solve(A: np.ndarray, b: np.ndarray, half: int) -> np.ndarray:
    """``A`` cut to half-bandwidth ``half``, solved for ``b`` (dense solver: a measurement)."""
    i, j = np.indices(A.shape)
    return np.linalg.solve(np.where(np.abs(i - j) <= half, A, 0.0), b)


def row(source) -> list:
    problem, spans, pen = _problem(source)
    start = jc.TimingOptions().newton_start
    r = timing.resegment(problem, spans, jc.TimingOptions(method="lbfgs", tol=start), pen_down=pen)
    T, g = np.asarray(r.durations), np.asarray(r.grad)
    weight = jc.TimingOptions().tracking_weight
    be = dataclasses.replace(segment_cost_for(problem, spans), segments=pen_down_segments(pen), tracking_weight=weight)
    H = np.asarray(jax.jit(lambda T_: timing.structured_hessian(be, T_, jnp.ones_like(T_)))(jnp.asarray(T)))
    held = T <= jc.TimingOptions().min_segment_time * (1 + 1e-10)
    B = group_basis(held)
    A = B.T @ H @ B
    rhs = -(B.T @ g)
    exact = B @ np.linalg.solve(A, rhs)  # the dense Newton step in the durations, on the tangent
    peak = np.max(np.abs(np.diag(A)))
    decay = [np.max(np.abs(np.diag(A, k))) / peak if k < A.shape[0] else 0.0 for k in DIAGONALS]
    errors = [np.linalg.norm(B @ banded_solve(A, rhs, b) - exact) / np.linalg.norm(exact) for b in BANDS]
    label = source.rsplit("/", 1)[-1]
    return [label, len(T), int(held.sum()), A.shape[0], f"{r.history_grad_norm[int(r.iterations)]:.1e}"] + [
        f"{x:.1e}" for x in decay + errors
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    c.bench.add_output_args(ap, c.RESULTS, f"{c.QUICK_CHARACTER} only")
    args = ap.parse_args(argv)
    sources = (c.QUICK_CHARACTER,) if args.quick else SOURCES
    rows = [row(s) for s in sources]
    header = ["source", "durations", "at the floor", "free groups G", "KKT"]
    header += [f"diag {k}" for k in DIAGONALS] + [f"step error, b = {b}" for b in BANDS]
    text = "\n".join(
        [
            "# The re-timing Hessian in the waypoint times: how banded (issue 21)",
            "",
            f"`python experiments/hessian_band.py{' --quick' * args.quick}` ({c.MACHINE}). Fixed total time, default "
            "options, at the durations where the default Newton method starts its Newton steps (projected L-BFGS "
            f"to KKT {jc.TimingOptions().newton_start:g}), the tracking term on. `A_r = B^T H B`: the structured "
            "Hessian in the durations on the free groups of waypoint times (see the script's doc). `diag k`: the "
            "largest entry of `A_r`'s k-th diagonal over the largest on its main diagonal. `step error, b`: the "
            "Newton step of `A_r` cut to half-bandwidth b, relative to the dense step.",
            "",
            c.bench.table(header, rows),
        ]
    )
    out = c.bench.output_path(args, c.RESULTS)
    c.write(out, "hessian_band.md", text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
