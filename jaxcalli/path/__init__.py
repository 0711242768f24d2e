"""The brush path: turning points to 3-D waypoints with pen-up transits and times, and its check.

* :mod:`~jaxcalli.path.options`: :class:`PathOptions` (speeds, heights, spacings, tolerances);
* :mod:`~jaxcalli.path.speed`: speed profiles from rest to rest (leg times);
* :mod:`~jaxcalli.path.legs`: :func:`build_waypoints`, the waypoints of a character on the board;
* :mod:`~jaxcalli.path.check`: :func:`check_plan`, the pen-up guarantee on a planned trajectory.
"""

from .check import PlanCheck, check_plan
from .legs import Waypoints, build_waypoints, turning_indices
from .options import PathOptions

__all__ = ["PathOptions", "PlanCheck", "Waypoints", "build_waypoints", "check_plan", "turning_indices"]
