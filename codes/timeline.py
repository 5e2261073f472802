"""The integer timeline: every step boundary is ``origin + tick * dt``, never a sum.

AMUSE's codes overshoot or undershoot the requested time (AMUSE issue #562)
because they accumulate ``t += dt``. Here a step boundary is computed from an
integer tick by one multiplication, and the last boundary of an
``evolve_model(t_end)`` is ``t_end`` itself, so every code ends exactly there.

Steps live on a binary hierarchy: the tick is ``dt_max / 2**max_level``, level
``k`` has step ``dt_max / 2**k`` (SWIFT's ``integertime_t`` bins; ASURA's
``MAXIMUM_TIME_HIERARCHY``). The shared-step codes and the Bridge use level 0.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import TimeError

__all__ = ["Timeline"]

# A requested end closer than this fraction of a step to a grid point is taken
# as that grid point, so round-off never creates a sliver step of ~1e-16 dt.
SNAP = 1e-9


class Timeline:
    """Step boundaries on an integer grid anchored at ``origin``."""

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
