"""jaxcalli: handwriting to jerk-optimal B-spline trajectories for calligraphy drones, in JAX.

The public API is re-exported here. The errors and the status enum are imported at once;
everything else on first use (PEP 562), so that ``import jaxcalli`` and the ``jaxcalli --help``
command do not pay for importing JAX and matplotlib until they are needed. ``from jaxcalli
import X`` works as usual.

jaxcalli plans in float64: call ``jax.config.update("jax_enable_x64", True)`` once at start-up.
"""

import importlib as _importlib
import typing as _typing

from .errors import (
    InfeasibleError as InfeasibleError,
    InputError as InputError,
    JaxcalliError as JaxcalliError,
    PlanCheckError as PlanCheckError,
    PrecisionError as PrecisionError,
    SolverError as SolverError,
    SourceError as SourceError,
    TrajectoryFileError as TrajectoryFileError,
)
from .status import Status as Status

__version__ = "0.1.0"

#: public name -> module (relative to the package) that defines it
_EXPORTS = {
    # the pipeline in one call
    "Plan": "pipeline",
    "PlanOptions": "options",
    "ProgressEvent": "pipeline",
    "plan_character": "pipeline",
    "plan_characters": "pipeline",
    # spline and objective (paper eq. 16-37, 45-52)
    "Spline": "spline",
    "MinJerkProblem": "objective",
    "QPData": "objective",
    "qp_data": "objective",
    # the planner (sec. 5)
    "DEFAULT_W_G": "options",
    "MinJerkSolution": "planner",
    "QPSolution": "qp",
    "default_spans": "spans",
    "make_problem": "planner",
    "min_jerk_spline": "planner",
    "plan_waypoints": "planner",
    "solve_min_jerk": "planner",
    # bounds and the bounded QP (eq. 12-15, 44, 53-54)
    "BoundSpec": "bounds",
    "Bounds": "bounds",
    "verify_bounds": "bounds",
    "envelope_grad": "qp.bounded",
    "shortest_feasible_duration": "qp.feasibility",
    # time re-segmentation and batches (sec. 5.4)
    "TimingOptions": "options",
    "ResegmentResult": "timing",
    "durations": "timing",
    "resegment": "timing",
    "segment_cost": "timing",
    "segment_cost_grad": "timing",
    "with_durations": "timing",
    "BatchPlan": "batched",
    "plan_batch": "batched",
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
    "join_on_board": "layout",
    "layout_character": "layout",
    "layout_text": "layout",
    "split_and_merge": "turning",
    "PathOptions": "path",
    "PlanCheck": "path",
    "Waypoints": "path",
    "build_waypoints": "path",
    "check_plan": "path",
}

__all__ = sorted(
    [
        "InfeasibleError",
        "InputError",
        "JaxcalliError",
        "PlanCheckError",
        "PrecisionError",
        "SolverError",
        "SourceError",
        "Status",
        "TrajectoryFileError",
        *_EXPORTS,
    ]
)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxcalli' has no attribute {name!r}")
    value = getattr(_importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list:
    return sorted(set(__all__) | {"__version__"})


if _typing.TYPE_CHECKING:  # for type checkers and IDEs: the same names (tests/test_api.py keeps them in step)
    from .batched import BatchPlan as BatchPlan, plan_batch as plan_batch
    from .bounds import BoundSpec as BoundSpec, Bounds as Bounds, verify_bounds as verify_bounds
    from .layout import (
        LayoutOptions as LayoutOptions,
        join_on_board as join_on_board,
        layout_character as layout_character,
        layout_text as layout_text,
    )
    from .objective import MinJerkProblem as MinJerkProblem, QPData as QPData, qp_data as qp_data
    from .options import DEFAULT_W_G as DEFAULT_W_G, PlanOptions as PlanOptions, TimingOptions as TimingOptions
    from .path import (
        PathOptions as PathOptions,
        PlanCheck as PlanCheck,
        Waypoints as Waypoints,
        build_waypoints as build_waypoints,
        check_plan as check_plan,
    )
    from .pipeline import (
        Plan as Plan,
        ProgressEvent as ProgressEvent,
        plan_character as plan_character,
        plan_characters as plan_characters,
    )
    from .planner import (
        MinJerkSolution as MinJerkSolution,
        make_problem as make_problem,
        min_jerk_spline as min_jerk_spline,
        plan_waypoints as plan_waypoints,
        solve_min_jerk as solve_min_jerk,
    )
    from .qp import QPSolution as QPSolution
    from .qp.bounded import envelope_grad as envelope_grad
    from .qp.feasibility import shortest_feasible_duration as shortest_feasible_duration
    from .sim import FlightOptions as FlightOptions, fly_files as fly_files, fly_trajectories as fly_trajectories
    from .sources import builtin_character as builtin_character, load as load
    from .spans import default_spans as default_spans
    from .spline import Spline as Spline
    from .strokes import Character as Character, Frame as Frame, Stroke as Stroke
    from .timing import (
        ResegmentResult as ResegmentResult,
        durations as durations,
        resegment as resegment,
        segment_cost as segment_cost,
        segment_cost_grad as segment_cost_grad,
        with_durations as with_durations,
    )
    from .trajectory import Trajectory as Trajectory, read_trajectory as read_trajectory, write_trajectory as write_trajectory
    from .turning import split_and_merge as split_and_merge
