"""Options of the brush path (:class:`PathOptions`), validated when made. NumPy-free."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..errors import InputError
from ..turning import DEFAULT_THRESHOLD

__all__ = ["PathOptions"]

_POSITIVE = (
    "writing_speed",
    "transit_speed",
    "vertical_speed",
    "lift_height",
    "min_move_time",
    "dot_time",
    "settle_time",
    "transit_spacing",
    "waypoint_interval",
    "touchdown_speed",
    "stroke_spacing",
    "contact_weight",
    "threshold",
    "ink_tolerance",
)
_FINITE = ("press_depth", "press_min", "press_max", "clearance", "board_z")
_NONNEGATIVE = ("writing_accel", "transit_accel", "vertical_accel", "approach_time", "touchdown_height")


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclasses.dataclass(frozen=True)
class PathOptions:
    """Physical defaults for the brush path (SI units).

    Sized for the paper's vehicle (about 1 kg, 40 cm motor to motor, tracked by motion capture,
    brush 0.3 m below it) writing a 1 m character in about a minute and a half: 光's six strokes
    (2.25 m of ink on a 1 m box) take 39 s on the board plus 39 s of descents, lifts, transits
    and hovers (77 s; 成 89 s).

    Attributes:
        writing_speed: top brush speed on the board, m/s (the mean speed of timestamped input).
        writing_accel: acceleration along the stroke when the brush starts, stops and takes a
            corner, m/s^2. The UAV tilts ``a / g`` to accelerate, which moves the tip
            ``L a / g`` (1.5 mm at 0.05 m/s^2 with the 0.3 m brush). 0: constant speed.
        transit_speed: top horizontal speed between strokes at the lift height, m/s.
        transit_accel: acceleration and braking of a transit, m/s^2 (it arrives at rest).
            0: constant speed.
        approach_time: hover above each stroke start after a transit, before the descent, s:
            lets the outer loop's x/y error from the transit die out (the paper's x/y poles
            give a ~1.1 s time constant) so the brush touches down where the stroke starts.
        waypoint_interval: longest time between waypoints near the board (descents, lifts,
            strokes, hovers), s: the spline only fits waypoints, and a long gap lets z ring.
        vertical_speed: top speed of the lift and the descent, m/s.
        vertical_accel: acceleration and braking of the lift and the descent, m/s^2.
            0: constant speed.
        touchdown_speed: descent speed over the last ``touchdown_height`` above the board and
            into the press, m/s (the brush meets the board gently and on time).
        touchdown_height: height above the board where the slow part of the descent starts, m.
        lift_height: brush-tip height above the board during transits, m (a few times the
            vehicle's z tracking error near the pad, where ground effect pushes it).
        press_depth: commanded tip depth below the surface while writing, m, when the input
            has no pressure.
        press_min, press_max: depth at pressure 0 and at pressure 1, m.
        min_move_time: shortest time of one lift, descent or transit leg, s.
        dot_time: time the brush stays down on a dot (a one-point stroke), s.
        settle_time: pause above the first stroke before the descent (``approach_time``
            after a transit), after pressing down, before lifting and above each stroke end, s
            (the brush stops at the ends of a stroke, as a calligrapher's does). 0: none.
        transit_spacing: longest distance between waypoints at the lift height, m.
        stroke_spacing: longest distance between waypoints on the board, m.
        contact_weight: fit weight of the waypoints where the brush goes down and comes up
            (and the ones above them), relative to 1 for the other turning points.
        threshold: split-and-merge threshold on the board, m.
        clearance: smallest tip height above the board accepted during a transit, m.
        ink_tolerance: largest accepted distance of the pen-down path to its input stroke, m.
        board_z: height of the board surface, m.
        uniform_width: no width profile (:mod:`jaxcalli.path.press`): every stroke pressed
            ``press_depth`` (or by its pressure), as before the profiles.
        follow_stroke: the waypoints between turning points lie on the input stroke (at the
            share of its arc between the two turning points that they have of the chord), so a
            curved stroke is written along its curve. False: on the chord, as before: a polygon
            up to ``threshold`` off the curve, while the ink is compared with the curve (a path
            ``e`` off a stroke of width ``w`` keeps an IoU of ``(w - e) / (w + e)``, 0.86 at 1 mm
            off 13 mm).
    """

    writing_speed: float = 0.1
    writing_accel: float = 0.05
    transit_speed: float = 0.25
    transit_accel: float = 0.25
    approach_time: float = 1.5
    waypoint_interval: float = 0.3
    vertical_speed: float = 0.1
    vertical_accel: float = 0.3
    touchdown_speed: float = 0.03
    touchdown_height: float = 0.005
    lift_height: float = 0.08
    press_depth: float = 0.01
    press_min: float = 0.004
    press_max: float = 0.02
    min_move_time: float = 0.4
    dot_time: float = 0.4
    settle_time: float = 0.3
    transit_spacing: float = 0.1
    stroke_spacing: float = 0.03
    contact_weight: float = 100.0
    threshold: float = DEFAULT_THRESHOLD
    clearance: float = 0.02
    ink_tolerance: float = 0.008
    board_z: float = 0.0
    uniform_width: bool = False
    follow_stroke: bool = True

    def __post_init__(self) -> None:
        for name in ("uniform_width", "follow_stroke"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name} must be True or False, got {getattr(self, name)!r}")
        for name in _POSITIVE:
            v = getattr(self, name)
            if not (_number(v) and v > 0):
                raise InputError(f"{name} must be a positive number, got {v!r}")
        for name in _FINITE:
            v = getattr(self, name)
            if not _number(v):
                raise InputError(f"{name} must be a finite number, got {v!r}")
        for name in _NONNEGATIVE:
            v = getattr(self, name)
            if not (_number(v) and v >= 0):
                raise InputError(f"{name} must be a number >= 0, got {v!r}")
        if self.press_depth < 0 or self.press_min < 0 or self.press_max < self.press_min:
            raise InputError(
                f"need 0 <= press_min <= press_max and press_depth >= 0, got {self.press_min}, {self.press_max}, {self.press_depth}"
            )
        if not 0 <= self.clearance < self.lift_height:
            raise InputError(f"clearance ({self.clearance} m) must be in [0, lift_height = {self.lift_height} m)")

    def replace(self, **changes: Any) -> PathOptions:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)
