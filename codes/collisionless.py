"""A system whose only internal dynamics is the drift: dark matter and stars under a coupler.

Under FAST (and in a Bridge whose partners supply all the gravity) collisionless
particles feel only the kicks the coupler gives them; between kicks they move
on straight lines, ``x += v dt``. :class:`Collisionless` is that system: it
holds a :class:`~codes.particles.Particles` set, ``evolve(t)`` drifts every
particle to ``t`` exactly, ``kick(indices, dv)`` adds velocities in place. It
computes no forces, so it costs O(N) per call and nothing else.
"""

from __future__ import annotations

from .gravity.base import ParticleSystem
from .interface import check_target_time
from .registry import register

__all__ = ["Collisionless"]


@register
class Collisionless(ParticleSystem):
    """Particles that drift between the kicks of a coupler (no forces of their own)."""

    name = "collisionless"
    declared_parameters = []

    def evolve(self, t_end: float) -> None:
        self._check_running()
        t_end = check_target_time(self.name, t_end, self._t)
        if t_end > self._t:
            self.positions[...] += (t_end - self._t) * self.velocities
        self._t = t_end
