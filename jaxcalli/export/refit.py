"""``--max-pieces``: a trajectory re-approximated by a few degree-7 pieces that a Crazyflie holds.

The result is a degree-7 spline with break points ``b_0 = 0 < b_1 < ... < b_N = T`` and knots of
multiplicity 3 at the interior breaks, so it is C4 (continuous up to snap) at every join; its
first and last three B-spline coefficients equal the trajectory's end points, so it starts and
ends at rest (velocity and acceleration 0) where the trajectory does. It is the least-squares
fit to the trajectory sampled densely (16 samples per cubic span), subject to one more set of
equality constraints that keep the brush's contact with the board:

* every contact transition (an exact root of ``z = board_z`` of the cubic pieces) is a break
  point, where the fit's position and velocity equal the trajectory's, so the brush goes down
  and comes up at the same times, at the same places, crossing the surface the same way;
* after the fit, the contact intervals of the result (exact roots of its degree-7 pieces) must
  equal the trajectory's to 1e-6 s, count included; a fit that changes them is rejected.

Break points: the transitions and the two ends, then greedily the piece with the largest
deviation (or with a changed contact) is halved, one break at a time, refitting each time, until
a piece holds too few samples for a fit (the sequence ends there). The sequence is deterministic,
so "the smallest N that meets the tolerance" is the first N of it whose deviation is within the
tolerance: ``--max-pieces N`` with that N meets it and ``N - 1``
does not. If the trajectory has no more spans than ``N``, its exact cubic pieces are used.

The deviation is the largest distance between the fit and the trajectory on 32 samples per
span, refined around the largest ones, so a denser evaluation finds no more than it reports.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from .crazyflie import PIECES_PER_UPLOAD
from .pieces import Pieces, contact_intervals, evaluate_pieces, from_bspline

__all__ = ["PIECE_LIMIT", "Refit", "ToleranceError", "fit_within", "refit"]

DEGREE = 7
#: Interior knot multiplicity: C^(DEGREE - MULTIPLICITY) = C4 at the joins.
MULTIPLICITY = 3
#: A trajectory on the Crazyflie has at most 255 pieces (the firmware's piece count is a uint8).
PIECE_LIMIT = 255
FIT_SAMPLES = 16  # per reference piece
EVAL_SAMPLES = 32
CONTACT_TIME_TOLERANCE = 1e-6  # s


class Refit(NamedTuple):
    """A re-approximation.

    Attributes:
        pieces: the result in the board frame (degree 7, or the exact cubic pieces when ``exact``).
        exact: whether the reference's own pieces were used (no approximation).
        max_deviation: largest distance to the reference, m.
        contact: its contact intervals ``(t_down, t_up)``, s (equal to the reference's).
    """

    pieces: Pieces
    exact: bool
    max_deviation: float
    contact: tuple[tuple[float, float], ...]


class ToleranceError(InputError):
    """``--max-pieces N`` cannot meet ``--tolerance-mm``; ``smallest`` is the N that does (None: none <= 255)."""

    def __init__(self, message: str, deviation: float, smallest: int | None):
        super().__init__(message)
        self.deviation = deviation
        self.smallest = smallest


class _Problem(NamedTuple):
    reference: Pieces
    board_z: float
    t_fit: np.ndarray
    y_fit: np.ndarray
    t_eval: np.ndarray
    y_eval: np.ndarray
    transitions: np.ndarray  # (C,) interior contact transitions
    contact: tuple
    min_length: float  # shortest piece that may still be halved, s


def _samples(reference: Pieces, per_piece: int) -> np.ndarray:
    starts = reference.starts
    u = np.arange(per_piece) / per_piece
    t = (starts[:-1, None] + u[None, :] * reference.durations[:, None]).ravel()
    return np.concatenate([t, starts[-1:]])


def _problem(reference: Pieces, board_z: float) -> _Problem:
    t_fit, t_eval = _samples(reference, FIT_SAMPLES), _samples(reference, EVAL_SAMPLES)
    contact = contact_intervals(reference, board_z)
    duration = reference.duration
    edges = np.array([t for interval in contact for t in interval])
    inner = edges[(edges > 1e-9 * duration) & (edges < duration * (1 - 1e-9))]
    return _Problem(
        reference,
        board_z,
        t_fit,
        evaluate_pieces(reference, t_fit),
        t_eval,
        evaluate_pieces(reference, t_eval),
        np.unique(inner),
        contact,
        2.0 * float(np.min(reference.durations)),
    )


def _knots(breaks: np.ndarray) -> np.ndarray:
    return np.concatenate(
        [np.full(DEGREE + 1, breaks[0]), np.repeat(breaks[1:-1], MULTIPLICITY), np.full(DEGREE + 1, breaks[-1])]
    )


def _fit(problem: _Problem, breaks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots and ``(n, 3)`` coefficients of the constrained least-squares fit on ``breaks``; the
    coefficients are not finite where its system is singular (a piece holds too few samples)."""
    import warnings

    import scipy.sparse as sparse
    from scipy.interpolate import BSpline
    from scipy.sparse.linalg import MatrixRankWarning
    from scipy.sparse.linalg import spsolve as _spsolve

    def spsolve(a, b):
        with warnings.catch_warnings():  # a singular system is reported by its non-finite solution
            warnings.simplefilter("ignore", MatrixRankWarning)
            return _spsolve(a, b)

    knots = _knots(breaks)
    n = knots.shape[0] - DEGREE - 1
    fixed = np.array([0, 1, 2, n - 3, n - 2, n - 1])
    free = np.arange(3, n - 3)
    ends = evaluate_pieces(problem.reference, [breaks[0], breaks[-1]])
    c_fixed = np.repeat(ends, 3, axis=0)  # rest: three equal coefficients at each end
    a = BSpline.design_matrix(problem.t_fit, knots, DEGREE).tocsc()
    a_free = a[:, free]
    rhs = problem.y_fit - a[:, fixed] @ c_fixed
    gram = (a_free.T @ a_free).tocsc()
    grad = a_free.T @ rhs
    tc = problem.transitions
    if tc.size:
        basis = BSpline(knots, np.eye(n), DEGREE)
        rows = np.concatenate([basis(tc), basis(tc, nu=1)])  # (2C, n)
        targets = np.concatenate([evaluate_pieces(problem.reference, tc), evaluate_pieces(problem.reference, tc, 1)])
        c_rows = sparse.csc_matrix(rows[:, free])
        kkt = sparse.bmat([[gram, c_rows.T], [c_rows, None]], format="csc")
        solution = spsolve(kkt, np.concatenate([grad, targets - rows[:, fixed] @ c_fixed]))
    else:
        solution = spsolve(gram, grad)
    solution = np.asarray(solution).reshape(-1, 3)
    coefficients = np.empty((n, 3))
    coefficients[fixed] = c_fixed
    coefficients[free] = solution[: free.shape[0]]
    return knots, coefficients


def _errors(problem: _Problem, knots: np.ndarray, coefficients: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the reference and whether the contact sign differs, at the evaluation samples."""
    from scipy.interpolate import BSpline

    fit = BSpline.design_matrix(problem.t_eval, knots, DEGREE) @ coefficients
    distance = np.linalg.norm(fit - problem.y_eval, axis=1)
    below_fit = fit[:, 2] <= problem.board_z
    below_ref = problem.y_eval[:, 2] <= problem.board_z
    near = np.zeros_like(below_fit)
    if problem.transitions.size:
        gap = np.abs(problem.t_eval[:, None] - problem.transitions[None, :]).min(axis=1)
        near = gap < CONTACT_TIME_TOLERANCE
    return distance, (below_fit != below_ref) & ~near


def _refined_max(problem: _Problem, pieces: Pieces, distance: np.ndarray) -> float:
    """The largest distance, refined on a fine grid around the five largest samples."""
    best = float(distance.max())
    spacing = float(np.max(problem.reference.durations)) / EVAL_SAMPLES
    duration = problem.reference.duration
    for k in np.argsort(distance)[-5:]:
        t = np.clip(problem.t_eval[k] + np.linspace(-spacing, spacing, 201), 0.0, duration)
        local = np.linalg.norm(evaluate_pieces(pieces, t) - evaluate_pieces(problem.reference, t), axis=1)
        best = max(best, float(local.max()))
    return best


def _same_contact(a, b) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= CONTACT_TIME_TOLERANCE for p, q in zip(a, b) for x, y in zip(p, q))


def _sequence(problem: _Problem, limit: int):
    """Yield ``Refit`` for N = (transitions + 1), +1, ... up to ``limit`` pieces (the greedy halving)."""
    duration = problem.reference.duration
    breaks = np.unique(np.concatenate([[0.0, duration], problem.transitions]))
    while breaks.shape[0] - 1 <= limit:
        knots, coefficients = _fit(problem, breaks)
        if not np.all(np.isfinite(coefficients)):
            # halved until a piece holds too few samples to fit (each halving went to a contact
            # the fit kept changing, 当 at the path's own times): halving more cannot help
            return
        distance, wrong_side = _errors(problem, knots, coefficients)
        pieces = from_bspline(knots, coefficients, DEGREE)
        contact = contact_intervals(pieces, problem.board_z)
        deviation = _refined_max(problem, pieces, distance)
        if not _same_contact(contact, problem.contact):
            deviation = math.inf
        yield Refit(pieces, False, deviation, contact)
        piece = np.clip(np.searchsorted(breaks, problem.t_eval, side="right") - 1, 0, breaks.shape[0] - 2)
        score = np.zeros(breaks.shape[0] - 1)
        np.maximum.at(score, piece, np.where(wrong_side, np.inf, distance))
        score[np.diff(breaks) < problem.min_length] = -1.0  # too short to halve usefully
        worst = int(np.argmax(score))
        if score[worst] < 0:
            return
        breaks = np.insert(breaks, worst + 1, 0.5 * (breaks[worst] + breaks[worst + 1]))


def fit_within(reference: Pieces, board_z: float, max_pieces: int, tolerance: float) -> Refit | None:
    """The fit of the greedy sequence with the most pieces (at most ``max_pieces``) that is within
    ``tolerance`` (m) of ``reference``, the exact pieces when they fit, or None (no search beyond)."""
    problem = _problem(reference, board_z)
    if reference.count <= max_pieces:
        return Refit(reference, True, 0.0, problem.contact)
    best = None
    for result in _sequence(problem, min(reference.count - 1, max_pieces)):
        if result.max_deviation <= tolerance:
            best = result
    return best


def refit(
    reference: Pieces, board_z: float, max_pieces: int, tolerance: float, *, label: str = "", one_stroke: bool = False
) -> Refit:
    """At most ``max_pieces`` degree-7 pieces within ``tolerance`` (m) of ``reference`` (see the module doc).

    Args:
        reference: the exact pieces of the trajectory (or of a part of it) in the board frame.
        board_z: height of the board surface (m), for the contact intervals.
        max_pieces: the most pieces allowed, >= 1.
        tolerance: the largest accepted deviation, m.
        label: what to call it in the error message (e.g. the trajectory's name).
        one_stroke: ``reference`` is one stroke of ``--split-strokes`` (changes the advice given).

    Raises:
        ToleranceError: the deviation exceeds ``tolerance`` (or the contact could not be kept);
            the message gives the deviation and the smallest ``max_pieces`` that meets it.
    """
    if not (isinstance(max_pieces, (int, np.integer)) and not isinstance(max_pieces, bool) and max_pieces >= 1):
        raise InputError(f"--max-pieces must be an integer >= 1, got {max_pieces!r}")
    problem = _problem(reference, board_z)
    if reference.count <= max_pieces:
        return Refit(reference, True, 0.0, problem.contact)
    at_n, best_ok, smallest = None, None, None
    for result in _sequence(problem, min(reference.count - 1, PIECE_LIMIT)):
        count, ok = result.pieces.count, result.max_deviation <= tolerance
        if count <= max_pieces:
            at_n = result
            best_ok = result if ok else best_ok
        if ok and smallest is None:
            smallest = count
        if count >= max_pieces and smallest is not None:
            break
    if at_n is not None and at_n.max_deviation <= tolerance:
        return at_n
    if best_ok is not None:  # a shorter fit of the sequence met it where the longest did not
        return best_ok
    if smallest is None and reference.count <= PIECE_LIMIT:
        smallest = reference.count  # the exact pieces
    raise ToleranceError(
        _message(label, max_pieces, at_n, tolerance, smallest, one_stroke),
        math.inf if at_n is None else at_n.max_deviation,
        smallest,
    )


def _message(label: str, max_pieces: int, chosen: Refit | None, tolerance: float, smallest: int | None, one_stroke: bool) -> str:
    name = f"{label}: " if label else ""
    if chosen is None or chosen.pieces.count > max_pieces:
        got = f"--max-pieces {max_pieces} is fewer than its contact transitions need"
    elif math.isinf(chosen.max_deviation):
        got = f"--max-pieces {max_pieces} cannot keep the brush's contact intervals"
    else:
        got = f"--max-pieces {max_pieces} deviates up to {chosen.max_deviation * 1e3:.2f} mm from the trajectory"
    got += f" (--tolerance-mm {tolerance * 1e3:g})"
    advice = "the stroke must be split" if one_stroke else "split it with --split-strokes"
    if smallest is None:
        return f"{name}{got}; no --max-pieces up to {PIECE_LIMIT} meets it: {advice}"
    hint = "" if smallest <= PIECES_PER_UPLOAD else f" (more than the {PIECES_PER_UPLOAD} pieces one upload holds: {advice})"
    return f"{name}{got}; the smallest --max-pieces that meets it is {smallest}{hint}"
