"""Block time steps on the integer timeline: levels, the growth rule and the limiter's wake tick.

Level k has the step ``dt_max / 2**k``, i.e. ``2**(max_level - k)`` ticks
(codes.timeline.Timeline). The rules (design.md sec. 3; fast-notes sec. 3.3 and 5):

* quantise: the longest level step not above the wanted step (:func:`level_for`);
* a step may shrink at any of its boundaries, but grow by one level only,
  and only where the current tick is a multiple of the doubled step
  (:func:`next_level`);
* a step must start on a multiple of its own length (:func:`aligned_level`
  gives the longest step allowed to start at a tick);
* the Saitoh & Makino (2009) limiter wakes a particle at the first multiple of
  its capped step after now (:func:`wake_tick`).

All functions work on whole int64 arrays.
"""

from __future__ import annotations

import numpy as np

__all__ = ["level_ticks", "level_for", "next_level", "aligned_level", "wake_tick"]


def level_ticks(level, max_level: int):
    """Ticks in a step of ``level``."""
    return np.left_shift(np.int64(1), (max_level - np.asarray(level, dtype=np.int64)))


def level_for(dt_wanted, dt_max: float):
    """Smallest level k >= 0 with dt_max / 2**k <= dt_wanted (may exceed max_level: caller checks)."""
    dt_wanted = np.asarray(dt_wanted, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        ratio = np.where(dt_wanted > 0, dt_max / dt_wanted, np.inf)
        k = np.ceil(np.log2(np.maximum(ratio, 1.0)))
    k = np.where(np.isfinite(k), k, 10**6).astype(np.int64)
    # guard against log2 round-off: make sure the step really is <= dt_wanted
    too_long = dt_max / np.exp2(k.astype(np.float64)) > dt_wanted
    return k + too_long


def next_level(k_old, k_wanted, tick: int, max_level: int):
    """Level after a step ends at ``tick``: shrink freely, grow one level only on a tick aligned to 2x the old step."""
    k_old = np.asarray(k_old, dtype=np.int64)
    k_wanted = np.asarray(k_wanted, dtype=np.int64)
    can_grow = (k_old > 0) & (np.asarray(tick, dtype=np.int64) % (2 * level_ticks(np.maximum(k_old, 1), max_level)) == 0)
    grown = np.where(can_grow, k_old - 1, k_old)
    return np.where(k_wanted >= k_old, k_wanted, grown)


def aligned_level(tick: int, max_level: int) -> int:
    """The lowest level whose steps may start at ``tick`` (0 for tick 0)."""
    tick = int(tick)
    if tick == 0:
        return 0
    trailing = (tick & -tick).bit_length() - 1
    return max(0, max_level - trailing)


def wake_tick(tick: int, level, max_level: int):
    """First multiple of a level-``level`` step strictly after ``tick``."""
    s = level_ticks(level, max_level)
    return (np.int64(tick) // s + 1) * s
