"""The integer timeline and every block-step rule: small pure functions over integer ticks.

Every step boundary is ``origin + ticks * tick``, computed by one
multiplication from an integer, never a sum: AMUSE's codes overshoot or
undershoot a requested time because they accumulate ``t += dt`` (AMUSE issue
#562). Steps live on a binary ladder (SWIFT's ``timeline.h`` and
``integertime_t``; ASURA's ``MAXIMUM_TIME_HIERARCHY``): the tick is
``dt_max / 2**max_level`` and level ``k`` has the step ``dt_max / 2**k``, i.e.
``2**(max_level - k)`` ticks. Shared-step codes and the Bridge use level 0.

The rules (Saitoh & Makino 2010 sec. 3; Springel 2005 sec. 4 for the ladder,
Saitoh & Makino 2009 for the limiter), each one function here and nowhere else:

* **level from a wanted step** (:func:`level_for`), the one rounding rule:
  the longest ladder step *not above* the wanted step, exactly (a log2
  estimate corrected so that ``dt_max / 2**k <= dt_wanted`` holds in floating
  point); zero, negative and NaN wanted steps give an unreachable level;
* **which particles end a step at a tick** (:func:`step_ends`, :func:`active`);
* **alignment**: a step starts on a multiple of its own length
  (:func:`aligned_level`, :func:`fit_levels`, which also makes it end by a
  sync point);
* **growth**: shrink at any boundary, grow by one level only where the tick
  is a multiple of the doubled old step (:func:`next_level`);
* **sync points**: eras end on multiples of the level-0 step (:func:`era_end`);
  a requested end off the ladder is made a sync point by re-anchoring the
  last stretch on a rescaled ladder (:func:`final_ladder`);
* **the ceiling between gravity and hydro levels** (FAST's dt_g = 2^m dt_h,
  m <= max_ratio_level; ASURA's MAX_K_GRAVITY): :func:`gravity_floor_level`;
* **the limiter's wake-up**: a particle whose step must shrink mid-step ends
  it at the first multiple of the shorter step after now (:func:`wake_tick`).

All functions take and return int64 NumPy arrays (or Python ints where noted).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import TimeError

__all__ = ["Timeline", "SNAP", "UNREACHABLE", "level_ticks", "level_for", "step_ends", "active", "next_level",
           "aligned_level", "fit_levels", "gravity_floor_level", "wake_tick", "era_end", "ticks_on_grid", "resolves_ticks", "tick_length", "tick_before", "tick_at_or_after",
           "final_ladder"]

# A requested end closer than this fraction of a step to a grid point is taken
# as that grid point, so round-off never creates a sliver step of ~1e-16 dt.
SNAP = 1e-9

# The level level_for gives a step it cannot represent (zero, negative, NaN):
# deeper than any max_level, so the caller's underflow check names the particle.
UNREACHABLE = 10**6


def level_ticks(level, max_level: int):
    """Ticks in a step of ``level``."""
    return np.left_shift(np.int64(1), (max_level - np.asarray(level, dtype=np.int64)))


def level_for(dt_wanted, dt_max: float):
    """The one rounding rule: smallest level k >= 0 with dt_max / 2**k <= dt_wanted.

    May exceed the caller's max_level (the caller checks and names the
    particle); ``UNREACHABLE`` for a wanted step that is not > 0 (NaN included).
    """
    dt_wanted = np.asarray(dt_wanted, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        ratio = np.where(dt_wanted > 0, dt_max / dt_wanted, np.inf)
        k = np.ceil(np.log2(np.maximum(ratio, 1.0)))
    k = np.where(np.isfinite(k), k, UNREACHABLE).astype(np.int64)
    # log2 round-off: make sure the step really is <= dt_wanted
    too_long = dt_max / np.exp2(k.astype(np.float64)) > dt_wanted
    return k + too_long


def step_ends(start, level, max_level: int):
    """Tick at which each step (starting at ``start``, of ``level``) ends."""
    return np.asarray(start, dtype=np.int64) + level_ticks(level, max_level)


def active(start, level, tick: int, max_level: int):
    """Indices of the steps that end at ``tick``."""
    return np.flatnonzero(step_ends(start, level, max_level) == tick)


def next_level(k_old, k_wanted, tick: int, max_level: int):
    """Level after a step ends at ``tick``: shrink freely, grow one level only on a tick aligned to 2x the old step."""
    k_old = np.asarray(k_old, dtype=np.int64)
    k_wanted = np.asarray(k_wanted, dtype=np.int64)
    can_grow = (k_old > 0) & (np.asarray(tick, dtype=np.int64) % (2 * level_ticks(np.maximum(k_old, 1), max_level)) == 0)
    grown = np.where(can_grow, k_old - 1, k_old)
    return np.where(k_wanted >= k_old, k_wanted, grown)


def aligned_level(tick: int, max_level: int) -> int:
    """The lowest level whose steps may start at ``tick`` (0 for tick 0); a Python int."""
    tick = int(tick)
    if tick == 0:
        return 0
    trailing = (tick & -tick).bit_length() - 1
    return max(0, max_level - trailing)


def fit_levels(level, start, stop: int, max_level: int):
    """Deepen levels until each step starting at ``start`` is aligned there and ends by ``stop``."""
    level = np.array(level, dtype=np.int64)
    start = np.asarray(start, dtype=np.int64)
    while True:
        length = level_ticks(level, max_level)
        bad = ((start % length) != 0) | (start + length > stop)
        if not bad.any():
            return level
        level[bad] += 1


def gravity_floor_level(hydro_level, max_ratio_level: int):
    """Shallowest gravity level allowed over a hydro level: dt_g <= 2**max_ratio_level dt_h (ASURA's MAX_K_GRAVITY)."""
    return np.asarray(hydro_level, dtype=np.int64) - max_ratio_level


def wake_tick(tick: int, level, max_level: int):
    """First multiple of a level-``level`` step strictly after ``tick``."""
    s = level_ticks(level, max_level)
    return (np.int64(tick) // s + 1) * s


def era_end(tick: int, max_level: int) -> int:
    """The first multiple of the level-0 step strictly after ``tick`` (a Python int): the next sync point."""
    top = 1 << max_level
    return (int(tick) // top + 1) * top


def ticks_on_grid(t: float, origin: float, tick: float) -> int | None:
    """The integer tick of time ``t`` if it lies on the grid, else None.

    A time the grid itself produced (``origin + T * tick``, as a coupler passes
    its step ends) round-trips exactly, however large ``origin`` is; any other
    time within 1e-6 tick plus 1e-14 of the count of a grid point (the
    round-off of a user's arithmetic) is that point. (A tolerance of 1e-12 of
    the count, as once here, is more than a whole tick at max_level 40.)
    """
    T_f = (t - origin) / tick
    if not np.isfinite(T_f) or abs(T_f) > 2**62:
        raise TimeError(f"t = {t} is too far on this timeline ({tick:.3e} per tick from {origin})")
    T = int(round(T_f))
    if origin + T * tick == t:
        return T
    return T if abs(T_f - T) <= 1e-6 + 1e-14 * abs(T_f) else None


def tick_length(dt_max: float, max_level: int) -> float:
    """The tick, dt_max / 2**max_level: the deepest level's step."""
    return dt_max / 2.0**max_level


def tick_before(t: float, origin: float, tick: float) -> int:
    """The last tick at or before time ``t``."""
    return int(np.floor((t - origin) / tick))


def tick_at_or_after(t: float, origin: float, tick: float) -> int | None:
    """The first tick at or after time ``t`` (e.g. of a feedback event), None beyond 2**62 ticks or at inf."""
    T = np.ceil((t - origin) / tick)
    return int(T) if T < 2**62 else None


def resolves_ticks(t: float, tick: float) -> bool:
    """Whether float64 times near ``t`` tell neighbouring ticks apart (an ulp under a quarter tick)."""
    return math.ulp(abs(t)) < 0.25 * tick


def final_ladder(span: float, dt_max: float, max_level: int) -> tuple[float, int]:
    """A ladder that ends a stretch of ``span`` exactly: (its level-0 step dt', the stretch in its ticks).

    A requested end off the ladder is made a sync point by re-anchoring the
    last stretch at its start on a ladder whose level-0 step dt' lies in
    (dt_max / 2, dt_max], so no level's step grows and none shrinks by 2x or
    more: a stretch up to dt_max is one level-j step (dt' = span 2**j); a
    stretch in (dt_max, 2 dt_max) is two level-0 steps of span / 2. (The
    caller merges a remainder below dt_max / 2 with the era before it, so the
    last steps are never cut short for want of room.)
    """
    if not (np.isfinite(span) and 0 < span < 2 * dt_max):
        raise TimeError(f"a stretch to re-anchor must be within (0, 2 dt_max = {2 * dt_max}), got {span}")
    top = 1 << max_level
    if span > dt_max:
        return 0.5 * span, 2 * top
    j = math.floor(math.log2(dt_max / span))
    while math.ldexp(span, j) > dt_max:  # log2 round-off
        j -= 1
    while math.ldexp(span, j + 1) <= dt_max:
        j += 1
    if j > max_level:
        raise TimeError(f"a stretch of {span} is shorter than the deepest step dt_max / 2**max_level = "
                        f"{dt_max / top:.3e}; raise max_level")
    return math.ldexp(span, j), top >> j


class Timeline:
    """Step boundaries on an integer grid anchored at ``origin`` (shared-step codes and the Bridge)."""

    def __init__(self, origin: float, dt_max: float, max_level: int = 0):
        if not (np.isfinite(origin)):
            raise TimeError(f"timeline origin must be finite, got {origin}")
        if not (np.isfinite(dt_max) and dt_max > 0):
            raise TimeError(f"timestep must be finite and > 0, got {dt_max}")
        if not (0 <= max_level <= 62):
            raise TimeError(f"max_level must be within 0..62, got {max_level}")
        self.origin = float(origin)
        self.dt_max = float(dt_max)
        self.max_level = int(max_level)
        self.tick = self.dt_max / 2**self.max_level

    def time(self, ticks: int) -> float:
        """Time of an integer tick count."""
        return self.origin + ticks * self.tick

    def ticks_at(self, t: float) -> float:
        return (t - self.origin) / self.tick

    def level_ticks(self, level: int) -> int:
        """Length of a level-``level`` step in ticks."""
        return 1 << (self.max_level - level)

    def boundaries(self, t_now: float, t_end: float, level: int = 0) -> list[float]:
        """Step ends from ``t_now`` to ``t_end``: the level's grid points in between, then ``t_end``.

        The first step may be short (``t_now`` off the grid, e.g. after a
        timestep change), the last is short when ``t_end`` is off the grid.
        """
        if t_end < t_now:
            raise TimeError(f"t_end = {t_end} is before the current time {t_now}")
        if t_end == t_now:
            return []
        step = self.level_ticks(level)
        k_now = math.floor(self.ticks_at(t_now) / step + SNAP)
        k_end = self.ticks_at(t_end) / step
        if not np.isfinite(k_end) or k_end - k_now > 2**53:
            raise TimeError(f"too many steps of {step * self.tick} to reach t_end = {t_end}")
        out = []
        k = k_now + 1
        while k < k_end - SNAP:
            out.append(self.time(k * step))
            k += 1
        out.append(float(t_end))
        return out
