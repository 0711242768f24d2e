"""Fly plans: trajectories (or trajectory files) in, metrics, ink images and figures out.

``fly_trajectories`` samples each plan at the simulation rate (with a hover before and after),
pads the references to one length, and flies all of them in one ``vmap``-ed ``lax.scan``
(:func:`jaxcalli.sim.simulate.simulate_batch`), then computes per-UAV metrics and, given an output
folder, writes ``<name>.flight.json``, ``<name>.ink.png``, ``<name>.fig12.png`` (position),
``<name>.fig13.png`` (velocity), ``<name>.fig14.png`` (input | plan and flight | ink) and, for more
than one UAV, ``flight_panel.png`` (the first four UAVs' ink). Every file is written atomically.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._checks import check_like, check_path, check_sized, check_type
from ..errors import InputError, PrecisionError
from ..limits import MAX_FLIGHT_DURATION_S
from .checks import FlightEnvelope, check_batch, check_duration, check_envelope, flight_envelope, ink_grid, planned_ink_grid
from .metrics import ink_metrics, nominal_width, tracking_metrics
from .outputs import write_outputs
from .params import SimParams, default_sim_params
from .simulate import LATENCY_BUFFER, Flight, Reference, simulate_batch
from .widths import intended_stroke_widths, width_report

__all__ = [
    "PAPER_LOOP",
    "FlightOptions",
    "FlightResult",
    "PreparedFlight",
    "sim_params",
    "reference_from_trajectory",
    "prepare_flight",
    "fly_references",
    "fly_trajectories",
    "fly_files",
]

FLIGHT_FORMAT = "jaxcalli.flight"


class FlightOptions(NamedTuple):
    """Options of a simulated flight (the nominal model by default).

    rate_hz: simulation and control rate, Hz (at least 200).
    mocap_rate_hz: motion-capture rate, Hz (a divisor of ``rate_hz``).
    mocap_noise_mm: standard deviation of the mocap position noise per axis, mm.
    mocap_latency_ms: mocap latency, ms (rounded to steps, less than 16 steps).
    ground_effect, brush_friction: switch those disturbances on or off.
    gust_std: gust acceleration standard deviation per axis, m/s^2 (0: no wind).
    seed: seed of the noise and gusts (UAV i uses ``fold_in(key(seed), i)``).
    hover_before_s, hover_after_s: hover at the first and last point around the plan, s.
    px_per_mm: board raster resolution (1 or finer).
    figures: write the figures (the JSON and the ink image are always written).
    contact_feedforward: add the board's normal force the plan implies (brush model at the planned
        descent: the brush weight the board takes plus the bearing spring) to the reference
        acceleration ``a_r,z`` of eq. 8. On by default (see below).
    friction_feedforward: add the bristles' friction the plan implies (``mu N`` against the planned
        tip velocity) to ``a_r,x`` and ``a_r,y``. On by default.
    predict_latency: bring the motion-capture estimate forward by the known mocap latency
        (``p_est + v_est * latency``) before the outer loop uses it. On by default.
    estimator_plan_acceleration: the estimator predicts with the planned acceleration (a known
        input; without it its velocity lags 35 ms of a sustained one, see ``simulate``). On by default.
    ground_effect_feedforward: divide the reference's thrust share (``g + a_r,z``) by the ground
        effect's thrust gain at the *planned* height (the model of :mod:`jaxcalli.sim.vehicle`),
        so the 0.6 % more thrust at the writing height than at the lift height does not hold the
        brush 3 mm too high. On by default (issue 22).
    tilt_compensation: place the UAV reference along the planned thrust axis above the tip, so
        the tip (not the UAV) follows the plan when the UAV tilts; off (it does not pay: see
        docs/notes/issue-6.md).

    The five defaults that are on are not in the paper, and none of them changes its outer loop:
    eq. 8's gains, its poles (eq. 9) and eq. 1-2 stay the paper's. The three feedforwards enter
    only through ``a_r``, the reference acceleration the ground station already streams: the known
    force of the brush on the board during *planned* contact, and the ground effect's thrust gain
    at the planned height (the simulation's own model: a real vehicle's would be identified). The paper's bearing exists so that
    "contact forces barely reach the airframe"; the one force a bearing cannot keep off is the
    brush's own weight, which the board takes at touchdown (a 0.1 N step that the paper's soft z
    loop answers with an 8 mm offset). The latency prediction and the planned acceleration are in the
    estimator, which the paper does not describe. ``PAPER_LOOP`` (all five off) is the paper's
    loop with nothing added.
    """

    rate_hz: float = 200.0
    mocap_rate_hz: float = 100.0
    mocap_noise_mm: float = 0.2
    mocap_latency_ms: float = 10.0
    ground_effect: bool = True
    brush_friction: bool = True
    gust_std: float = 0.0
    seed: int = 0
    hover_before_s: float = 1.0
    hover_after_s: float = 2.0
    px_per_mm: float = 1.0
    figures: bool = True
    contact_feedforward: bool = True
    friction_feedforward: bool = True
    predict_latency: bool = True
    tilt_compensation: bool = False
    ground_effect_feedforward: bool = True
    estimator_plan_acceleration: bool = True


class FlightResult(NamedTuple):
    """One UAV's flight: metrics (JSON-ready), arrays (numpy, valid samples only) and ink."""

    name: str
    metrics: dict
    t: np.ndarray
    flight: Flight
    tip_ref: np.ndarray
    ink: np.ndarray
    ink_reference: np.ndarray
    grid: Any
    strokes: list


#: The paper's outer loop with nothing added (no feedforward of the brush, no latency prediction).
_ADDED = ("contact_feedforward", "friction_feedforward", "predict_latency", "ground_effect_feedforward")
PAPER_LOOP = FlightOptions(**dict.fromkeys(_ADDED + ("estimator_plan_acceleration",), False))


def _require_x64():
    if jnp.asarray(1.0).dtype != jnp.float64:
        raise PrecisionError('the flight simulation runs in float64: call jax.config.update("jax_enable_x64", True) first')


def sim_params(options: FlightOptions = FlightOptions()) -> SimParams:
    """Simulation parameters for ``options`` (board at z = 0: references are shifted to it)."""
    o = options
    if not (math.isfinite(o.rate_hz) and o.rate_hz >= 200.0):
        raise InputError(f"rate_hz must be at least 200 (Hz), got {o.rate_hz!r}")
    every = o.rate_hz / o.mocap_rate_hz if o.mocap_rate_hz > 0 else float("nan")
    if not (math.isfinite(every) and abs(every - round(every)) < 1e-9 and round(every) >= 1):
        raise InputError(f"mocap_rate_hz must divide rate_hz ({o.rate_hz:g}), got {o.mocap_rate_hz!r}")
    latency = o.mocap_latency_ms * 1e-3 * o.rate_hz
    if not (0 <= latency < LATENCY_BUFFER):
        raise InputError(
            f"mocap_latency_ms must be in [0, {1e3 * (LATENCY_BUFFER - 1) / o.rate_hz:g}) at {o.rate_hz:g} Hz, got {o.mocap_latency_ms!r}"
        )
    if not (o.mocap_noise_mm >= 0 and o.gust_std >= 0):
        raise InputError("mocap_noise_mm and gust_std must be >= 0")
    if not (0 <= o.hover_before_s <= MAX_FLIGHT_DURATION_S and 0 <= o.hover_after_s <= MAX_FLIGHT_DURATION_S):
        raise InputError(f"hover_before_s and hover_after_s must be in [0, {MAX_FLIGHT_DURATION_S:g}] s")
    if not (math.isfinite(o.mocap_noise_mm) and math.isfinite(o.gust_std)):
        raise InputError("mocap_noise_mm and gust_std must be finite")
    if not (math.isfinite(o.px_per_mm) and 1.0 <= o.px_per_mm <= 100.0):
        raise InputError(f"px_per_mm must be in [1, 100] (the board is rendered at 1 px/mm or finer), got {o.px_per_mm!r}")
    if not (isinstance(o.seed, (int, np.integer)) and -(2**63) <= int(o.seed) < 2**63):
        raise InputError(f"seed must be an integer in [-2^63, 2^63), got {o.seed!r}")
    p = default_sim_params(rate_hz=o.rate_hz)
    return p._replace(
        contact_feedforward=1.0 if o.contact_feedforward else 0.0,
        friction_feedforward=1.0 if o.friction_feedforward else 0.0,
        tilt_compensation=1.0 if o.tilt_compensation else 0.0,
        ground_effect_feedforward=1.0 if o.ground_effect_feedforward else 0.0,
        sensing=p.sensing._replace(
            mocap_every=int(round(every)),
            latency_steps=int(round(latency)),
            noise=1e-3 * float(o.mocap_noise_mm),
            predict_latency=1.0 if o.predict_latency else 0.0,
            plan_acceleration=1.0 if o.estimator_plan_acceleration else 0.0,
        ),
        disturbance=p.disturbance._replace(
            ground_effect=1.0 if o.ground_effect else 0.0,
            brush_friction=1.0 if o.brush_friction else 0.0,
            gust_std=float(o.gust_std),
        ),
    )


def reference_from_trajectory(traj, options: FlightOptions = FlightOptions()):
    """Sample a plan at ``options.rate_hz`` with hovers around it: (t (K,), p, v, a (K, 3)), tip, board frame."""
    duration = float(traj.duration)
    dt = 1.0 / options.rate_hz
    n_before = int(round(options.hover_before_s / dt))
    n_plan = int(math.floor(duration / dt + 1e-9)) + 1
    n_after = int(round(options.hover_after_s / dt))
    t = (np.arange(n_before + n_plan + n_after) - n_before) * dt
    tc = np.clip(t, 0.0, duration)
    inside = ((t >= 0) & (t <= duration)).astype(float)[:, None]
    p = np.asarray(traj.position(tc), dtype=float)
    v = np.asarray(traj.velocity(tc), dtype=float) * inside
    a = np.asarray(traj.acceleration(tc), dtype=float) * inside
    return t, p, v, a


def _pad(x: np.ndarray, n: int, zero: bool) -> np.ndarray:
    if x.shape[0] == n:
        return x
    tail = np.zeros((n - x.shape[0],) + x.shape[1:]) if zero else np.repeat(x[-1:], n - x.shape[0], axis=0)
    return np.concatenate([x, tail])


def fly_references(refs: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], params: SimParams, seed: int = 0) -> list[Flight]:
    """Fly several tip references ``(p, v, a)`` (each (K_i, 3), board at ``params.board_z``) at once.

    Shorter references are padded by hovering at their last point; each returned flight is cut to
    its own length. UAV i uses the key ``fold_in(key(seed), i)``.
    """
    _require_x64()
    if not refs:
        raise InputError("fly_references needs at least one reference")
    lengths = [np.asarray(r[0]).shape[0] for r in refs]
    n = max(lengths)
    for i, r in enumerate(refs):
        for what, x in zip("pva", r):
            x = np.asarray(x)
            if x.shape != (lengths[i], 3) or not np.all(np.isfinite(x)):
                raise InputError(f"reference {i}: {what} must be a finite (K, 3) array like p, got shape {x.shape}")
    p = np.stack([_pad(np.asarray(r[0], float), n, False) for r in refs])
    v = np.stack([_pad(np.asarray(r[1], float), n, True) for r in refs])
    a = np.stack([_pad(np.asarray(r[2], float), n, True) for r in refs])
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(seed), i))(jnp.arange(len(refs)))
    out = simulate_batch(Reference(jnp.asarray(p), jnp.asarray(v), jnp.asarray(a)), params, keys)
    out = jax.tree.map(np.asarray, out)
    return [jax.tree.map(lambda x, i=i, k=k: x[i, :k], out) for i, k in enumerate(lengths)]


def _safe_name(name: str, fallback: str) -> str:
    s = re.sub(r"[^\w.-]+", "_", str(name), flags=re.UNICODE).strip("._")
    return s or fallback


def _shift_z(x: ArrayLike, dz: float) -> np.ndarray:
    y = np.array(x, dtype=float, copy=True)
    y[..., 2] += dz
    return y


def fly_trajectories(
    trajectories: Sequence[Any],
    out_dir: str | os.PathLike | None = None,
    options: FlightOptions = FlightOptions(),
    names: Sequence[str] | None = None,
    sources: Sequence[str] | None = None,
) -> list[dict]:
    """Fly plans (objects with ``duration``, ``position/velocity/acceleration(t)``, ``board_z``,
    ``name`` and optionally ``strokes``) all at once; return one metrics dict per UAV.

    With ``out_dir``, also write each UAV's JSON, ink PNG and figures there (see the module doc).
    """
    return [r.metrics for r in fly_trajectories_full(trajectories, out_dir, options, names, sources)]


def fly_trajectories_full(
    trajectories: Sequence[Any],
    out_dir: str | os.PathLike | None = None,
    options: FlightOptions = FlightOptions(),
    names: Sequence[str] | None = None,
    sources: Sequence[str] | None = None,
    params: SimParams | None = None,
) -> list[FlightResult]:
    """As :func:`fly_trajectories`, returning :class:`FlightResult` (arrays and ink included).

    ``params`` replaces ``sim_params(options)`` (a model off its nominal values, e.g. a stiffer
    brush or the board ``params.board_z`` metres above where the plan has it)."""
    trajectories, _ = list(trajectories), check_type(options, FlightOptions, "options")
    if not trajectories:
        raise InputError("fly_trajectories needs at least one trajectory")
    for i, tr in enumerate(trajectories):
        check_like(tr, ("duration", "position", "velocity", "acceleration", "board_z"), f"trajectories[{i}]", "Trajectory")
    check_sized(names, len(trajectories), "names", "trajectory"), check_sized(sources, len(trajectories), "sources", "trajectory")
    model = sim_params(options)  # what the plan assumes: the reference ink and the intended widths
    params = model if params is None else params
    names = [names[i] if names is not None else (getattr(tr, "name", "") or f"uav{i + 1}") for i, tr in enumerate(trajectories)]
    labels = [str(sources[i]) if sources is not None else str(names[i]) for i in range(len(trajectories))]
    prepared = [prepare_flight(tr, options, model, label) for tr, label in zip(trajectories, labels)]
    check_batch([q.t.shape[0] for q in prepared])
    flights = fly_references([q.ref for q in prepared], params, seed=int(options.seed))

    results, used = [], set()
    for i, (traj, flight, q) in enumerate(zip(trajectories, flights, prepared)):
        stem = _safe_name(names[i], f"uav{i + 1}")
        while stem in used:
            stem = f"{stem}_{i + 1}"
        used.add(stem)
        p, t, bz, strokes = q.ref[0], q.t, q.board_z, q.strokes
        valid = np.ones(t.shape[0], dtype=bool)
        planned = p[:, 2] <= 0.0
        d_nom, w_nom = nominal_width(p[:, 2], planned, model)
        grid, off_board = ink_grid(
            strokes + [p[planned, :2]], flight.tip[flight.width > 0, :2], options.px_per_mm, labels[i], p[0, :2]
        )
        m = {"format": FLIGHT_FORMAT, "version": 1, "name": str(names[i])}
        if sources is not None:
            m["trajectory"] = str(sources[i])
        m.update(tracking_metrics(flight, p, valid, params))
        ink_m, ink, ink_ref = ink_metrics(flight, valid, strokes, w_nom, grid, planned, q.stroke_widths)
        m.update(ink_m)
        m["ink_reference_width"] = "nominal" if q.stroke_widths is None else "intended (the plan's press, per stroke point)"
        m["width"] = width_report(p[:, 2], planned, np.asarray(flight.width), model.brush)
        m["nominal_descent_mm"] = 1e3 * d_nom
        m["ink_reference"] = q.stroke_source
        m["board"] = {
            "x0": grid.x0,
            "y0": grid.y0 + 0.0,
            "pixel_m": grid.pixel,
            "rows": grid.rows,
            "cols": grid.cols,
            "board_z": bz,
        }
        m["contact_samples_off_board"] = off_board
        m["envelope"] = q.envelope.as_dict()
        m["warnings"] = list(q.warnings)
        m["duration_s"] = float(traj.duration)
        m["options"] = {k: (v if not isinstance(v, (np.generic,)) else v.item()) for k, v in options._asdict().items()}
        # a host copy: numpy arrays in Flight's jax.Array fields (fly_references)
        shifted: Any = {k: _shift_z(getattr(flight, k), bz) for k in ("p", "p_ref", "tip", "p_est")}
        flight_w = flight._replace(**shifted)
        results.append(FlightResult(stem, m, t, flight_w, _shift_z(p, bz), ink, ink_ref, grid, strokes))

    if out_dir is not None:
        write_outputs(Path(out_dir), results, options.figures)
    return results


class PreparedFlight(NamedTuple):
    """One plan ready to fly: reference (p, v, a) with the board at z = 0, times, ink reference, checks."""

    ref: tuple[np.ndarray, np.ndarray, np.ndarray]
    t: np.ndarray
    board_z: float
    strokes: list[np.ndarray]
    stroke_source: str
    envelope: FlightEnvelope
    warnings: tuple[str, ...]
    stroke_widths: list[np.ndarray] | None = None


def prepare_flight(traj, options: FlightOptions, params: SimParams, label: str) -> PreparedFlight:
    """Check and sample one plan before anything is flown (see :mod:`jaxcalli.sim.checks`).

    Raises :class:`InputError` naming ``label`` for a plan that is too long, absurd for the
    vehicle or too large to render; the warnings (vehicle limits exceeded) are returned.
    """
    duration = float(traj.duration)
    check_duration(duration, label)
    steps = (
        round(options.hover_before_s * options.rate_hz)
        + math.floor(duration * options.rate_hz + 1e-9)
        + 1
        + round(options.hover_after_s * options.rate_hz)
    )
    check_batch([steps])
    with np.errstate(all="ignore"):  # checked just below
        t, p, v, a = reference_from_trajectory(traj, options)
    if not (np.isfinite(p).all() and np.isfinite(v).all() and np.isfinite(a).all()):
        raise InputError(
            f"{label}: the trajectory's position, velocity or acceleration is not finite when sampled "
            "(control points too large, or knots too close together)"
        )
    envelope = flight_envelope(p, v, a, params.vehicle)
    warnings = check_envelope(envelope, params.vehicle, label)
    bz = float(getattr(traj, "board_z", 0.0))
    p = _shift_z(p, -bz)  # simulate with the board at z = 0
    planned = p[:, 2] <= 0.0
    strokes = getattr(traj, "strokes", None)
    stroke_source = "input strokes"
    if strokes is None or len(strokes) == 0:
        strokes = _pen_down_polylines(p, planned)
        stroke_source = "planned pen-down path (the plan has no input strokes)"
    strokes = [np.asarray(s, dtype=float).reshape(-1, 2) for s in strokes]
    planned_ink_grid(strokes + [p[planned, :2]], options.px_per_mm, label, p[0, :2])
    widths = intended_stroke_widths(getattr(traj, "problem", None), bz, strokes, params.brush)
    return PreparedFlight((p, v, a), t, bz, strokes, stroke_source, envelope, tuple(warnings), widths)


def _pen_down_polylines(p: np.ndarray, planned: np.ndarray) -> list[np.ndarray]:
    idx = np.flatnonzero(planned)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    return [p[run, :2] for run in np.split(idx, breaks + 1)]


def fly_files(
    paths: Sequence[str | os.PathLike], out_dir: str | os.PathLike, options: FlightOptions = FlightOptions()
) -> list[dict]:
    """Read trajectory files (``jaxcalli.trajectory`` JSON), fly them all at once, write the outputs.

    Returns one metrics dict per file (the content of its ``<name>.flight.json``).
    """
    from ..trajectory import read_trajectory

    files = [Path(check_path(p, "paths[]")) for p in ([paths] if isinstance(paths, (str, os.PathLike)) else paths)]
    if not files:
        raise InputError("fly_files needs at least one trajectory file")
    trajs = [read_trajectory(p) for p in files]
    names = [t.name or p.name.removesuffix(".json").removesuffix(".trajectory") for t, p in zip(trajs, files)]
    return fly_trajectories(trajs, out_dir, options, names=names, sources=[str(p) for p in files])
