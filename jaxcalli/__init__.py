"""jaxcalli: handwriting to jerk-optimal B-spline trajectories for calligraphy drones, in JAX.

The public API is re-exported here. The errors are imported at once; everything else on first
use (PEP 562), so that ``import jaxcalli`` and the ``jaxcalli --help`` command do not pay for
importing JAX and matplotlib until they are needed. ``from jaxcalli import X`` works as usual.

jaxcalli plans in float64: call ``jax.config.update("jax_enable_x64", True)`` once at start-up.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import (
    InfeasibleError as InfeasibleError,
    InputError as InputError,
    JaxcalliError as JaxcalliError,
    PrecisionError as PrecisionError,
    SolverError as SolverError,
    SourceError as SourceError,
    TrajectoryFileError as TrajectoryFileError,
)

__version__ = "0.1.0"

#: public name -> module (relative to the package) that defines it
_EXPORTS = {
    # spline and objective (paper eq. 16-37, 45-52)
    "Spline": "spline",
    "MinJerkProblem": "objective",
    "QPData": "objective",
    "qp_data": "objective",
    # the planner (sec. 5)
    "DEFAULT_W_G": "planner",
    "MinJerkSolution": "planner",
    "make_problem": "planner",
    "min_jerk_spline": "planner",
    "plan_waypoints": "planner",
    "solve_min_jerk": "planner",
    # bounds and the bounded QP (eq. 12-15, 44, 53-54)
    "BoundSpec": "bounds",
    "Bounds": "bounds",
    "verify_bounds": "bounds",
    "BoundedMinJerkSolution": "qp_bounded",
    "envelope_grad": "qp_bounded",
    "min_jerk_bounded": "qp_bounded",
    "shortest_feasible_duration": "qp_bounded",
    # time re-segmentation and batches (sec. 5.4)
    "TimingOptions": "timing",
    "ResegmentResult": "timing",
    "resegment": "timing",
    "segment_cost": "timing",
    "segment_cost_grad": "timing",
    "BatchPlan": "batch",
    "plan_batch": "batch",
    # flight simulation (sec. 3, 6)
    "FlightOptions": "sim",
    "fly_files": "sim",
    "fly_trajectories": "sim",
    # trajectories and their file
    "Trajectory": "trajectory",
    "read_trajectory": "trajectory",
    "write_trajectory": "trajectory",
    # handwriting in (sec. 2, 4)
    "Stroke": "strokes",
    "Frame": "strokes",
    "Character": "strokes",
    "load": "sources",
    "builtin_character": "sources",
    "LayoutOptions": "layout",
    "layout_character": "layout",
    "layout_text": "layout",
    "split_and_merge": "turning",
    "PathOptions": "path",
    "Waypoints": "path",
    "build_waypoints": "path",
    "check_plan": "path",
}

__all__ = sorted(
    [
        "InfeasibleError",
        "InputError",
        "JaxcalliError",
        "PrecisionError",
        "SolverError",
        "SourceError",
        "TrajectoryFileError",
        *_EXPORTS,
    ]
)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxcalli' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from .bounds import BoundSpec as BoundSpec, Bounds as Bounds, verify_bounds as verify_bounds
    from .layout import LayoutOptions as LayoutOptions, layout_character as layout_character, layout_text as layout_text
    from .objective import MinJerkProblem as MinJerkProblem, QPData as QPData, qp_data as qp_data
    from .path import PathOptions as PathOptions, Waypoints as Waypoints, build_waypoints as build_waypoints, check_plan as check_plan
    from .planner import (
        DEFAULT_W_G as DEFAULT_W_G,
        MinJerkSolution as MinJerkSolution,
        make_problem as make_problem,
        min_jerk_spline as min_jerk_spline,
        plan_waypoints as plan_waypoints,
        solve_min_jerk as solve_min_jerk,
    )
    from .qp_bounded import (
        BoundedMinJerkSolution as BoundedMinJerkSolution,
        envelope_grad as envelope_grad,
        min_jerk_bounded as min_jerk_bounded,
        shortest_feasible_duration as shortest_feasible_duration,
    )
    from .batch import BatchPlan as BatchPlan, plan_batch as plan_batch
    from .sim import FlightOptions as FlightOptions, fly_files as fly_files, fly_trajectories as fly_trajectories
    from .sources import builtin_character as builtin_character, load as load
    from .timing import (
        ResegmentResult as ResegmentResult,
        TimingOptions as TimingOptions,
        resegment as resegment,
        segment_cost as segment_cost,
        segment_cost_grad as segment_cost_grad,
    )
    from .spline import Spline as Spline
    from .strokes import Character as Character, Frame as Frame, Stroke as Stroke
    from .trajectory import Trajectory as Trajectory, read_trajectory as read_trajectory, write_trajectory as write_trajectory
    from .turning import split_and_merge as split_and_merge
