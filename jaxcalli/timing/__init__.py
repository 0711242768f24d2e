"""Time re-segmentation (paper sec. 5.4): the cost ``f(T)``, its gradients, and the optimisers.

* :mod:`~jaxcalli.timing.cost`: ``f(T)``, the optimal QP value for segment durations ``T``;
* :mod:`~jaxcalli.timing.gradients`: ``df/dT`` by AD, the envelope theorem, forward and central differences;
* :mod:`~jaxcalli.timing.projection`: the feasible durations (``T_i >= T_min``, total time kept or not);
* :mod:`~jaxcalli.timing.descent`: scaled projected gradient descent with Armijo backtracking;
* :mod:`~jaxcalli.timing.lbfgs`: projected L-BFGS;
* :mod:`~jaxcalli.timing.newton`: projected L-BFGS until the active set settles, then Newton steps
  on the exact Hessian (:mod:`~jaxcalli.timing.hessian`: structured banded form, the tracking term
  included, or AD with bounds): the default optimiser, to KKT 1e-6;
* :mod:`~jaxcalli.timing.driver`: :func:`resegment_batch`, the one driver (padded batches, progress,
  bounds), and :func:`resegment`, a batch of one.

Why a time cost: with free total time, stretching every duration by ``s`` scales the jerk term by
``s**-5`` and leaves the fit term unchanged when the shape is kept, so ``f`` alone decreases
without bound as the total time grows. ``k_T`` (m^2/s, :data:`~jaxcalli.options.DEFAULT_K_T`)
prices a second of flight in the units of ``f``.
"""

import jax as _jax

from ..options import GRADIENTS, MODES, TimingOptions
from ..spans import default_spans
from .cost import SegmentCost, durations, segment_cost, segment_cost_for, with_durations
from .driver import PROGRESS_EVERY, resegment
from .gradients import fd_directions, segment_cost_grad, segment_stats
from .hessian import ad_hessian, structured_hessian
from .lbfgs import kkt_residual
from .projection import project
from .result import ResegmentResult

_jax.tree_util.register_dataclass(TimingOptions)  # static fields from their metadata; the numbers are traced

__all__ = [
    "GRADIENTS",
    "MODES",
    "PROGRESS_EVERY",
    "ResegmentResult",
    "TimingOptions",
    "SegmentCost",
    "ad_hessian",
    "default_spans",
    "durations",
    "fd_directions",
    "kkt_residual",
    "project",
    "resegment",
    "segment_cost",
    "segment_cost_for",
    "segment_cost_grad",
    "segment_stats",
    "structured_hessian",
    "with_durations",
]
