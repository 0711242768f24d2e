"""A setpoint stream: position, velocity and acceleration at a fixed rate, for offboard control.

Columns ``t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,ax_m_s2,ay_m_s2,az_m_s2,yaw_rad,pen_down``, one
row every ``1 / rate`` seconds from 0, plus a last row at the end time if the rate does not
divide it. The values are the spline's own derivatives (``scipy.interpolate.BSpline``), not
differences, placed in the world by the board pose.

Frames: ``enu`` (default): the world frame as it is (x east, y north, z up; the Crazyflie's and
ROS's convention). ``ned`` (PX4, MAVSDK, MAVLink ``MAV_FRAME_LOCAL_NED``): north = world y,
east = world x, down = -world z, so the columns read north, east, down. The UAV keeps facing
world +x (east) all along: ``yaw_rad`` is 0 in ENU (counter-clockwise from east) and pi/2 in NED
(clockwise from north). ``pen_down`` is 1 where the brush tip is on or below the board surface.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .placement import Pose

__all__ = ["COLUMNS", "FRAMES", "sample_times", "setpoint_table", "setpoints_csv", "to_frame"]

COLUMNS = ("t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "ax_m_s2", "ay_m_s2", "az_m_s2", "yaw_rad", "pen_down")
FRAMES = ("enu", "ned")
_YAW = {"enu": 0.0, "ned": math.pi / 2}  # facing world +x (east)


def sample_times(duration: float, rate_hz: float) -> np.ndarray:
    """``k / rate`` for ``k = 0, 1, ...`` up to ``duration``, and ``duration`` itself last, s."""
    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise InputError(f"--rate must be a positive number of setpoints per second, got {rate_hz!r}")
    count = int(math.floor(duration * rate_hz + 1e-9)) + 1
    t = np.arange(count) / rate_hz
    t = t[t < duration - 1e-12]
    return np.concatenate([t, [duration]])


def to_frame(vectors: np.ndarray, frame: str) -> np.ndarray:
    """World (ENU) vectors ``(..., 3)`` in ``frame``: unchanged for ``enu``; ``(y, x, -z)`` for ``ned``."""
    if frame == "enu":
        return np.asarray(vectors)
    if frame == "ned":
        v = np.asarray(vectors)
        return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)
    raise InputError(f"--frame must be one of {', '.join(FRAMES)}, got {frame!r}")


def setpoint_table(trajectory, pose: Pose, rate_hz: float = 100.0, frame: str = "enu") -> np.ndarray:
    """``(K, 12)`` rows of :data:`COLUMNS` for a trajectory placed by ``pose``."""
    t = sample_times(trajectory.duration, rate_hz)
    spline = trajectory.to_scipy()
    board = spline(t)
    p = to_frame(pose.points(board), frame)
    v = to_frame(pose.vectors(spline(t, 1)), frame)
    a = to_frame(pose.vectors(spline(t, 2)), frame)
    yaw = np.full((t.shape[0], 1), _YAW[frame])
    pen = (board[:, 2] <= trajectory.board_z).astype(np.float64)[:, None]
    return np.concatenate([t[:, None], p, v, a, yaw, pen], axis=1)


def setpoints_csv(table: np.ndarray) -> str:
    """The CSV text of a :func:`setpoint_table` (17 significant digits; ``pen_down`` as 0/1)."""
    lines = [",".join(COLUMNS)]
    for row in table:
        lines.append(",".join([*(f"{v:.17g}" for v in row[:-1]), str(int(row[-1]))]))
    return "\n".join(lines) + "\n"
