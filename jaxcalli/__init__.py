"""jaxcalli: handwriting to jerk-optimal B-spline trajectories for calligraphy drones, in JAX.

The public API is re-exported here. The errors and the status enum are imported at once;
everything else on first use (PEP 562), so that ``import jaxcalli`` and the ``jaxcalli --help``
command do not pay for importing JAX and matplotlib until they are needed. ``from jaxcalli
import X`` works as usual.

jaxcalli plans in float64: call ``jax.config.update("jax_enable_x64", True)`` once at start-up.
"""

import importlib as _importlib
import typing as _typing

from ._version import __version__ as __version__
from .errors import BoundsFitWarning as BoundsFitWarning
from .errors import InfeasibleError as InfeasibleError
from .errors import InputError as InputError
from .errors import JaxcalliError as JaxcalliError
from .errors import PlanCheckError as PlanCheckError
from .errors import PrecisionError as PrecisionError
from .errors import SolverError as SolverError
from .errors import SourceError as SourceError
from .errors import TrajectoryFileError as TrajectoryFileError
from .status import Status as Status

#: public name -> module (relative to the package) that defines it
_EXPORTS = {
    # the pipeline in one call
    "Plan": "plan_result",
    "PlanOptions": "options",
    "ProgressEvent": "plan_step",
    "plan_character": "pipeline",
    "plan_characters": "pipeline",
    # spline and objective (paper eq. 16-37, 45-52)
    "Spline": "spline",
    "MinJerkProblem": "objective",
    "QPData": "objective",
    "qp_data": "objective",
    # the planner (sec. 5)
    "DEFAULT_W_G": "options",
    "MinJerkSolution": "assemble",
    "QPSolution": "qp",
    "QPSolver": "qp",
    "get_solver": "qp",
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
        "BoundsFitWarning",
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
    from .assemble import MinJerkSolution as MinJerkSolution
    from .batched import BatchPlan as BatchPlan
    from .batched import plan_batch as plan_batch
    from .bounds import Bounds as Bounds
    from .bounds import BoundSpec as BoundSpec
    from .bounds import verify_bounds as verify_bounds
    from .layout import LayoutOptions as LayoutOptions
    from .layout import join_on_board as join_on_board
    from .layout import layout_character as layout_character
    from .layout import layout_text as layout_text
    from .objective import MinJerkProblem as MinJerkProblem
    from .objective import QPData as QPData
    from .objective import qp_data as qp_data
    from .options import DEFAULT_W_G as DEFAULT_W_G
    from .options import PlanOptions as PlanOptions
    from .options import TimingOptions as TimingOptions
    from .path import PathOptions as PathOptions
    from .path import PlanCheck as PlanCheck
    from .path import Waypoints as Waypoints
    from .path import build_waypoints as build_waypoints
    from .path import check_plan as check_plan
    from .pipeline import plan_character as plan_character
    from .pipeline import plan_characters as plan_characters
    from .plan_result import Plan as Plan
    from .plan_step import ProgressEvent as ProgressEvent
    from .planner import make_problem as make_problem
    from .planner import min_jerk_spline as min_jerk_spline
    from .planner import plan_waypoints as plan_waypoints
    from .planner import solve_min_jerk as solve_min_jerk
    from .qp import QPSolution as QPSolution
    from .qp import QPSolver as QPSolver
    from .qp import get_solver as get_solver
    from .qp.bounded import envelope_grad as envelope_grad
    from .qp.feasibility import shortest_feasible_duration as shortest_feasible_duration
    from .sim import FlightOptions as FlightOptions
    from .sim import fly_files as fly_files
    from .sim import fly_trajectories as fly_trajectories
    from .sources import builtin_character as builtin_character
    from .sources import load as load
    from .spans import default_spans as default_spans
    from .spline import Spline as Spline
    from .strokes import Character as Character
    from .strokes import Frame as Frame
    from .strokes import Stroke as Stroke
    from .timing import ResegmentResult as ResegmentResult
    from .timing import durations as durations
    from .timing import resegment as resegment
    from .timing import segment_cost as segment_cost
    from .timing import segment_cost_grad as segment_cost_grad
    from .timing import with_durations as with_durations
    from .trajectory import Trajectory as Trajectory
    from .trajectory import read_trajectory as read_trajectory
    from .trajectory import write_trajectory as write_trajectory
    from .turning import split_and_merge as split_and_merge
