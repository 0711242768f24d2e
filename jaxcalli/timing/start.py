"""Where the optimisers start (``TimingOptions.start``): the given durations, or the holds at the floor.

A *hold* is a segment between two equal waypoints: one of the path's pauses (the brush pressed
before a stroke moves, stopped before it lifts, hovering before it moves across:
``PathOptions.settle_time``, 0.3 s each; 44 of 光's 333 segments). Every converged re-timing
measured in issue 21 (光 成 永 一 马 当 先 山 川 口 人, ``tests/data/tablet.json`` and a line of four
characters, fixed and free total time, with the tracking term) ends with every hold at the floor
``min_segment_time``: a pause moves nothing, so its time is better spent on the moves (fixed total
time) or saved (free). From the given durations the optimiser spends its first few dozen
iterations finding that out; ``"holds_at_floor"`` starts there:

* each hold above the floor starts at ``min_segment_time``;
* fixed total time: the time this frees is shared by the other segments in proportion to their
  durations (the total is kept; the optimiser's projection lifts any that fall below the floor);
  free total time: the other segments keep theirs.

It is only a start: a hold still leaves the floor where the gradient raises it. On those sources
and the 16-character line the Newton re-timing then takes 0.67 of the iterations at fixed total
time (median of 14 runs, 0.56-0.80; 光 127 -> 84) and as many at free total time (median 1.00),
so it is the default at fixed total time only; the runs end in the same local minimum on 6 of the
14 (1e-9) and in neighbouring ones on the others, -1.0e-3 to +2.6e-4 relative
(``benchmarks/results/start.md``). Problems without holds (no repeated waypoint) start exactly as
before.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from ..options import STARTS, TimingOptions
from .projection import FLOOR_RTOL

__all__ = ["SAME_POINT", "STARTS", "holds", "start_durations"]

SAME_POINT = 1e-9
"""m: two waypoints this close in every coordinate are one point (the path's own pauses differ by
rounding, 7e-18 m in z on 光)."""


def holds(waypoints: Array, mask: Array) -> Array:
    """``(N - 1,)`` bool: the real segments (``mask``) between two equal waypoints (``(N, 3)``, m;
    equal: within :data:`SAME_POINT` in every coordinate)."""
    still = jnp.max(jnp.abs(jnp.diff(waypoints, axis=0)), axis=-1) <= SAME_POINT
    return jnp.asarray(mask, bool) & still


def start_durations(waypoints: Array, T0: Array, mask: Array, o: TimingOptions) -> Array:
    """``(N - 1,)`` the durations (s) the optimiser starts from, for the given ``T0`` (0 on padded
    segments, ``mask`` False): ``T0`` itself for ``o.start == "given"``, else with the holds above
    the floor at ``o.min_segment_time`` (see the module doc). ``T0`` exactly where no hold is above
    the floor."""
    if o.start == "given":
        return T0
    mask = jnp.asarray(mask, bool)
    t_min = jnp.asarray(o.min_segment_time, T0.dtype)
    hold = holds(waypoints, mask)
    lower = hold & (T0 > t_min * (1.0 + FLOOR_RTOL))
    T = jnp.where(lower, t_min, T0)
    if o.mode == "fixed":
        moving = jnp.sum(jnp.where(mask & ~hold, T0, 0.0))
        spare = jnp.sum(jnp.where(mask, T0, 0.0)) - jnp.sum(jnp.where(hold, T, 0.0))
        usable = (moving > 0) & (spare > 0)
        T = jnp.where(mask & ~hold, T0 * jnp.where(usable, spare / jnp.where(usable, moving, 1.0), 1.0), T)
        lower = lower & usable
    return jnp.where(jnp.any(lower), T, T0)
