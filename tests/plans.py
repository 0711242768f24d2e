"""A stand-in for ``jaxcalli.trajectory.Trajectory`` in simulator tests, independent of the planner."""

import numpy as np
from scipy.interpolate import make_interp_spline


class QuinticPlan:
    """A C4 tip path: quintic interpolation of ``points`` at ``times``, at rest at both ends."""

    def __init__(self, times, points, name="", strokes=None, board_z=0.0):
        rest = [(1, np.zeros(3)), (2, np.zeros(3))]
        self.spline = make_interp_spline(np.asarray(times, float), np.asarray(points, float), k=5, bc_type=(rest, rest))
        self.duration, self.name, self.board_z, self.strokes = float(times[-1]), name, board_z, strokes

    def position(self, t):
        return self.spline(t)

    def velocity(self, t):
        return self.spline(t, 1)

    def acceleration(self, t):
        return self.spline(t, 2)

    def jerk(self, t):
        return self.spline(t, 3)
