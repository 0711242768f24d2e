"""Options of the whole pipeline, with every default defined once (no JAX import here).

:class:`PlanOptions` gathers what :func:`jaxcalli.plan_character` needs: the layout on the board
(:class:`~jaxcalli.layout.LayoutOptions`), the brush path (:class:`~jaxcalli.path.PathOptions`),
the spline and its solver (``w_g``, ``solver``), optional vehicle bounds
(:class:`~jaxcalli.bounds.BoundSpec`) and the time re-segmentation (:class:`TimingOptions`).
Every option type is a frozen dataclass, validated when it is made, with ``replace(**changes)``
and ``to_dict()`` (JSON-ready, for manifests and the handwriting pad).

:class:`TimingOptions` is also a JAX pytree (registered by :mod:`jaxcalli.timing`): fields marked
``static`` in their metadata shape the compiled program (a new value compiles again), the others
are traced data (a new value does not).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

from .errors import InputError
from .layout import LayoutOptions
from .path.options import PathOptions

if TYPE_CHECKING:
    from .bounds import BoundSpec

__all__ = [
    "DEFAULT_K_T",
    "DEFAULT_KNOT_INTERVAL",
    "DEFAULT_MIN_SEGMENT_TIME",
    "DEFAULT_TRACKING_WEIGHT",
    "DEFAULT_W_G",
    "LayoutOptions",
    "NEWTON_MAX_SEGMENTS",
    "PathOptions",
    "PlanOptions",
    "SOLVERS",
    "TimingOptions",
]

DEFAULT_W_G = 1e-4
"""Default jerk weight ``w_g`` in s^5.

For a character about 1 m across written at about 0.1 m/s with the default knot spacing
(:data:`DEFAULT_KNOT_INTERVAL`), this keeps the pen-down path within a few millimetres of the
input strokes (measured for 光, 成, 永 by ``jaxcalli write``: 1.8, 1.7, 2.0 mm) while the jerk term
still rounds the corners; 1e-3 strays 9 to 13 mm on the same characters."""

DEFAULT_KNOT_INTERVAL = 0.5
"""Longest default knot spacing in seconds (the time resolution of the default spline)."""

DEFAULT_K_T = 4e-4
"""Default time cost ``k_T`` in m^2/s for free total time.

At the optimum ``df/dT_i = -k_T`` for every segment above the minimum duration, so ``k_T`` is
the increase of ``f`` accepted to save a second: 4e-4 m^2/s is, per second saved, a 2 mm error on
each of 100 waypoints. It must stand against the whole QP value, which since the tracking term
(:data:`DEFAULT_TRACKING_WEIGHT`) is about 1e-3 m^2 for a character: chosen on the flown ink of
光, 成 and 一马当先 (``experiments/retiming_ink.py``, ``experiments/results/retiming_ink.md``):
with weight 30 the plans are 28-36 % shorter than the path's time, ink IoU >= 0.86 and RMS
<= 2.8 mm while writing; the former 1e-4 (chosen with weight 0) shortened them by only 1-12 %.
Much smaller values (1e-6) lengthen the flight instead: the jerk term wins. Scale it with ``w_g``
and the tracking weight. With fixed total time no ``k_T`` is used."""

DEFAULT_TRACKING_WEIGHT = 30.0
"""Default weight ``w`` (1/s) of the predicted tip error in the re-timed plan's QP
(:mod:`jaxcalli.qp.tip`): measured on 光, 成 and 一马当先 (``experiments/results/retiming_ink.md``,
``retiming_tracking.md``), the flown ink of every one better than at weight 0 and than at the
path's own times, the re-timing converging in as many iterations (``--tracking-weight``)."""

DEFAULT_MIN_SEGMENT_TIME = 0.05
"""Shortest duration between consecutive waypoints, seconds (a tenth of the default knot spacing)."""

SOLVERS = ("auto", "kkt", "elimination", "banded", "interior", "proxsuite")
"""Solvers of the equality-constrained QP (see :func:`jaxcalli.qp.solve`)."""

EXECUTORS = ("auto", "vmap", "loop", "threads")
"""How :func:`jaxcalli.plan_batch` runs several problems (see :data:`jaxcalli.batched.EXECUTORS`)."""

MODES = ("fixed", "free")
"""Re-segmentation modes: total time kept, or free with a time cost ``k_T``."""

NEWTON_MAX_SEGMENTS = 2047
"""Most durations (padded, for a batch) that ``method="newton"`` gives its Newton end game *with
bounds*: their Hessian is AD's dense ``(S, S)`` matrix (34 MB at 2047, the KanjiVG bucket of 2048
waypoints). Longer bounded paths run the first phase, projected L-BFGS, alone, to the same ``tol``
and ``max_iter``. Without bounds there is no limit: the Newton step comes from the Hessian's band
(:mod:`jaxcalli.timing.newton_band`)."""

METHODS = ("newton", "lbfgs", "gradient")
"""Re-segmentation optimisers: projected L-BFGS with a Newton end game on the exact Hessian
(default), projected L-BFGS alone, the paper's projected gradient descent (the baseline)."""
GRADIENTS = ("ad", "envelope", "forward", "central")
STARTS = ("holds_at_floor", "given")
"""``TimingOptions.start``: where the optimiser starts (:mod:`jaxcalli.timing.start`)."""


def _static(default: Any) -> Any:
    return dataclasses.field(default=default, metadata={"static": True})


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_positive(obj: Any, names: tuple[str, ...], what: str = "a positive number") -> None:
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, (str, bytes, bool)) or _is_number(v) and not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be {what}, got {v!r}")


@dataclasses.dataclass(frozen=True)
class TimingOptions:
    """Settings of the time re-segmentation (:func:`jaxcalli.timing.resegment`, paper sec. 5.4).

    Attributes:
        mode: ``"fixed"`` keeps the total time; ``"free"`` lets it change, with the time cost.
        method: the optimiser: ``"newton"`` (default), projected L-BFGS until the set of
            durations at the floor settles, then Newton steps on the exact Hessian
            (:mod:`jaxcalli.timing.newton`; with bounds up to :data:`NEWTON_MAX_SEGMENTS`
            durations, L-BFGS alone beyond), stopped by the KKT residual ``tol``; ``"lbfgs"``, projected L-BFGS with
            an active set at the floor (:mod:`jaxcalli.timing.lbfgs`), stopped the same way; or
            ``"gradient"``, the paper's scaled projected gradient descent with Armijo backtracking
            (:mod:`jaxcalli.timing.descent`), stopped by ``rtol`` / ``gtol``, kept for comparison.
        k_T: time cost in m^2/s (``mode="free"`` only), default :data:`DEFAULT_K_T`.
        min_segment_time: shortest duration between consecutive waypoints, s.
        max_iter: iteration cap.
        tol: ``"lbfgs"`` and ``"newton"`` stop when the KKT residual
            (:func:`jaxcalli.timing.kkt_residual`, relative) is at most this; default (None):
            1e-6 for ``"newton"`` (converged: every executor and batch size gives the same plan),
            1e-3 for ``"lbfgs"``.
        rtol: stop when the objective fell by less than ``rtol`` (relative) per iteration, on
            average over the last ``window`` iterations (``"lbfgs"``: a stall guard).
        window: iterations averaged by the ``rtol`` test.
        gtol: ``"gradient"`` stops when the projected scaled gradient
            ``max_i |P(T - T^2 grad F / |F_0|) - T|_i / T_i`` is below this.
        gradient: how ``df/dT`` is computed (:mod:`jaxcalli.timing.gradients`): ``"ad"``, automatic
            differentiation through the QP solve; ``"envelope"``, ``jax.grad`` of the Lagrangian at
            the solution (the same numbers to 1e-9 for half the cost: no adjoint solve);
            ``"forward"`` or ``"central"`` differences (``"gradient"`` only). Default (None):
            ``"envelope"`` for ``"newton"`` and ``"lbfgs"``, ``"ad"`` for ``"gradient"``.
        h: finite-difference step (s), ``None`` for the method's default.
        armijo: sufficient-decrease constant ``c`` of ``F(x) <= F(T) + c grad F . (x - T)``.
        shrink: backtracking factor of the step.
        grow: ``"gradient"``: factor on the last accepted step for the next first trial.
        max_backtracks: backtracking steps before the line search gives up.
        first_step: largest relative duration change of the first trial step.
        trial: ``"gradient"``: first trial step, ``"bb"`` (Barzilai-Borwein) or ``"grow"``.
        nonmonotone: ``"gradient"``: Armijo's reference is the largest of the last
            ``nonmonotone`` objective values (1: the classical monotone test, as in the paper).
        memory: ``"lbfgs"``, ``"newton"``: curvature pairs kept.
        newton_after: ``"newton"``: L-BFGS iterations with an unchanged set of durations at the
            floor before the Newton steps on the exact Hessian start (:mod:`jaxcalli.timing.newton`).
        newton_start: ``"newton"``: the KKT residual below which the Newton steps may start
            (default 0.05: a Newton step costs a few QP solves (:mod:`jaxcalli.timing.newton_band`),
            so starting early pays, but from 0.1 the ``vmap``-ed plan of 川 ended in another local
            minimum than the single plan, 26 mm apart; from 0.05 and 0.03 they agree to 1e-4 mm; on
            the 16-character line, 6,180 durations, L-BFGS does not reach 0.01 in 500 iterations,
            and from 0.05 Newton converges in 375).
        start: where the optimiser starts (:mod:`jaxcalli.timing.start`): ``"holds_at_floor"``,
            the given durations with every hold (a segment between two equal waypoints: the
            path's pauses) at ``min_segment_time``, the time this frees shared by the other
            segments at fixed total time (every converged re-timing measured in issue 21 puts
            the holds there); ``"given"``, the given durations. Default (None):
            ``"holds_at_floor"`` for ``"newton"`` and ``"lbfgs"`` at fixed total time (0.67 of
            the iterations, median of 14 runs: ``benchmarks/results/start.md``); ``"given"`` at
            free total time (no fewer iterations there) and for ``"gradient"`` (the paper's
            method, as published). The result's ``initial_durations`` and ``initial_value`` are
            the given durations' either way.
        tracking_weight: ``w`` (1/s, >= 0) of the predicted-tracking-error term: the re-timed plan
            is the minimum-jerk QP's with ``w P`` in its objective (:mod:`jaxcalli.qp.tip`, ``P`` the
            predicted tip swing over the pen-down segments, m^2 s) and the re-timing minimises that
            QP's optimal value (:mod:`jaxcalli.timing.tracking`); default
            :data:`DEFAULT_TRACKING_WEIGHT`; 0: the minimum-jerk QP alone, the plans before the term,
            bit for bit. Needs solver ``"banded"`` or ``"interior"`` (the others raise).

    Static fields (``mode``, ``method``, ``max_iter``, ``window``, ``gradient``, ``h``,
    ``max_backtracks``, ``trial``, ``nonmonotone``, ``memory``, ``newton_after``, ``start``) compile a new program when
    changed; the numbers are traced.
    """

    mode: str = _static("fixed")
    method: str = _static("newton")
    k_T: float = DEFAULT_K_T
    min_segment_time: float = DEFAULT_MIN_SEGMENT_TIME
    max_iter: int = _static(500)
    tol: float = None  # type: ignore[assignment]  # None: the method's default, set in __post_init__
    rtol: float = 1e-5
    window: int = _static(5)
    gtol: float = 1e-6
    gradient: str | None = _static(None)
    h: float | None = _static(None)
    armijo: float = 1e-4
    shrink: float = 0.5
    grow: float = 2.0
    max_backtracks: int = _static(40)
    first_step: float = 0.1
    trial: str = _static("bb")
    nonmonotone: int = _static(1)
    memory: int = _static(10)
    newton_after: int = _static(5)
    newton_start: float = 0.05
    start: str = _static(None)  # None: the method's default, set in __post_init__
    tracking_weight: float = DEFAULT_TRACKING_WEIGHT

    def __post_init__(self) -> None:
        # Only Python values are checked: JAX rebuilds the object with traced leaves under jit.
        if self.mode not in MODES:
            raise InputError(f"mode must be 'fixed' (keep the total time) or 'free' (with a time cost k_T), got {self.mode!r}")
        if self.method not in METHODS:
            raise InputError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.tol is None:
            object.__setattr__(self, "tol", 1e-6 if self.method == "newton" else 1e-3)
        if self.start is None:
            object.__setattr__(self, "start", "holds_at_floor" if self.mode == "fixed" and self.method != "gradient" else "given")
        if self.start not in STARTS:
            raise InputError(f"start must be one of {STARTS}, got {self.start!r}")
        if self.gradient is None:
            object.__setattr__(self, "gradient", "ad" if self.method == "gradient" else "envelope")
        if self.gradient not in GRADIENTS:
            raise InputError(f"gradient must be one of {GRADIENTS}, got {self.gradient!r}")
        if self.trial not in ("bb", "grow"):
            raise InputError(f"trial must be 'bb' or 'grow', got {self.trial!r}")
        _check_positive(self, ("min_segment_time", "tol", "rtol", "gtol", "armijo", "first_step", "newton_start"))
        if self.method != "gradient" and self.gradient not in ("ad", "envelope"):
            raise InputError(
                f"method={self.method!r} takes gradient='ad' or 'envelope', got {self.gradient!r} (use method='gradient')"
            )
        if _is_number(self.k_T) and not (math.isfinite(self.k_T) and self.k_T >= 0):
            raise InputError(f"k_T must be a number >= 0 (time cost in m^2/s), got {self.k_T!r}")
        if self.mode == "free" and _is_number(self.k_T) and self.k_T == 0:
            raise InputError("mode='free' needs k_T > 0: without a time cost f decreases for ever as the total time grows")
        if isinstance(self.tracking_weight, (str, bool)) or self.tracking_weight is None:
            raise InputError(f"tracking_weight must be a number >= 0 (1/s), got {self.tracking_weight!r}")
        if _is_number(self.tracking_weight) and not (math.isfinite(self.tracking_weight) and self.tracking_weight >= 0):
            raise InputError(
                f"tracking_weight must be a number >= 0 (1/s; 0 turns the tracking term off), got {self.tracking_weight!r}"
            )
        if _is_number(self.shrink) and not 0 < self.shrink < 1:
            raise InputError(f"shrink must be in (0, 1), got {self.shrink!r}")
        if _is_number(self.grow) and not self.grow >= 1:
            raise InputError(f"grow must be >= 1, got {self.grow!r}")
        for name in ("max_iter", "window", "max_backtracks", "nonmonotone", "memory", "newton_after"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"{name} must be an integer >= 1, got {v!r}")
        if self.h is not None and not (_is_number(self.h) and math.isfinite(self.h) and self.h > 0):
            raise InputError(f"h must be a positive step in seconds or None, got {self.h!r}")

    def check(self, segments: int, total: float) -> None:
        """Raise :class:`InputError` if these options cannot work for ``segments`` durations summing to ``total`` s."""
        if self.mode == "fixed" and total <= segments * self.min_segment_time:
            raise InputError(
                f"the total time {total:g} s cannot hold {segments} segments of at least min_segment_time = "
                f"{self.min_segment_time:g} s: lower min_segment_time or use mode='free'"
            )

    def replace(self, **changes: Any) -> TimingOptions:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The options as a JSON-ready dict."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class PlanOptions:
    """Everything :func:`jaxcalli.plan_character` needs, with the defaults of ``jaxcalli write``.

    Attributes:
        layout: where the character goes on the board; ``None`` when the sources are already in
            board metres (e.g. several characters joined on one board).
        path: the brush path (speeds, lift height, turning-point threshold, checks).
        w_g: jerk weight in s^5.
        solver: the QP solver of the plan (one of :data:`SOLVERS`). ``"auto"``: the banded
            Cholesky without bounds (dense KKT for small plans), the banded interior-point method
            with bounds (proxsuite where it does not converge); ``"proxsuite"`` for the reference.
        bounds: optional vehicle bounds; ``None`` for none.
        timing: time re-segmentation options; ``None`` keeps the path's times.
        retries: how often a plan that fails its checks is planned again, each time with all
            waypoint times 1.5 times longer.
        executor: how unbounded plans are run (:data:`jaxcalli.batched.EXECUTORS`): ``"auto"``
            picks per-character programs on a CPU (a thread each core) and one ``vmap``-ed
            program on an accelerator.
        max_duration: optional limit on a plan's total time (s): a character whose plan (with
            bounds: the fastest that meets them, :mod:`jaxcalli.scale_search`) takes longer fails
            with an :class:`~jaxcalli.errors.InfeasibleError` that names the time it needs.
    """

    layout: LayoutOptions | None = LayoutOptions()
    path: PathOptions = PathOptions()
    w_g: float = DEFAULT_W_G
    solver: str = "auto"
    bounds: BoundSpec | None = None
    timing: TimingOptions | None = TimingOptions()
    retries: int = 2
    executor: str = "auto"
    max_duration: float | None = None

    def __post_init__(self) -> None:
        if self.max_duration is not None and not (
            _is_number(self.max_duration) and math.isfinite(self.max_duration) and self.max_duration > 0
        ):
            raise InputError(f"max_duration must be a positive number of seconds or None, got {self.max_duration!r}")
        if self.layout is not None and not isinstance(self.layout, LayoutOptions):
            raise InputError(f"layout must be a LayoutOptions or None, got {type(self.layout).__name__}")
        if not isinstance(self.path, PathOptions):
            raise InputError(f"path must be a PathOptions, got {type(self.path).__name__}")
        if not (_is_number(self.w_g) and math.isfinite(self.w_g) and self.w_g > 0):
            raise InputError(f"w_g must be a positive number (jerk weight in s^5), got {self.w_g!r}")
        if self.solver not in SOLVERS:
            raise InputError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.bounds is not None:
            from .bounds import BoundSpec

            if not isinstance(self.bounds, BoundSpec):
                raise InputError(f"bounds must be a jaxcalli.BoundSpec or None, got {type(self.bounds).__name__}")
            if self.bounds.is_empty:
                object.__setattr__(self, "bounds", None)
        if self.timing is not None and not isinstance(self.timing, TimingOptions):
            raise InputError(f"timing must be a TimingOptions or None, got {type(self.timing).__name__}")
        if isinstance(self.retries, bool) or not isinstance(self.retries, int) or self.retries < 0:
            raise InputError(f"retries must be an integer >= 0, got {self.retries!r}")
        if self.executor not in EXECUTORS:
            raise InputError(f"executor must be one of {EXECUTORS}, got {self.executor!r}")

    def replace(self, **changes: Any) -> PlanOptions:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The options as a JSON-ready nested dict (``None`` for options not set)."""
        return {f.name: _as_dict(getattr(self, f.name)) for f in dataclasses.fields(self)}


def _as_dict(value: Any) -> Any:
    if value is None or isinstance(value, (int, float, str, bool)):
        return value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    return value._asdict()
