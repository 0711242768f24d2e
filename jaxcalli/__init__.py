"""jaxcalli: handwriting to jerk-optimal B-spline trajectories for calligraphy drones, in JAX."""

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
from .objective import MinJerkProblem as MinJerkProblem, QPData as QPData, qp_data as qp_data
from .planner import (
    DEFAULT_W_G as DEFAULT_W_G,
    MinJerkSolution as MinJerkSolution,
    make_problem as make_problem,
    min_jerk_spline as min_jerk_spline,
    plan_waypoints as plan_waypoints,
    solve_min_jerk as solve_min_jerk,
)
from .spline import Spline as Spline
from .trajectory import Trajectory as Trajectory, read_trajectory as read_trajectory, write_trajectory as write_trajectory
