"""A system whose only internal dynamics is the drift: dark matter and stars under a coupler.

Under FAST (and in a Bridge whose partners supply all the gravity) collisionless
particles feel only the kicks the coupler gives them; between kicks they move
on straight lines, ``x += v dt``. :class:`Collisionless` is that system: it
holds a :class:`~codes.particles.Particles` set, ``evolve(t)`` drifts every
particle to ``t`` exactly, ``kick(indices, dv)`` adds velocities in place. It
computes no forces, so it costs O(N) per call and nothing else.
"""

from __future__ import annotations

import numpy as np

from .errors import ParticleError
from .gravity.base import check_gravity_particles
from .interface import Code, System, check_target_time
from .particles import Particles
from .registry import register

__all__ = ["Collisionless"]


@register
class Collisionless(Code, System):
    """Particles that drift between the kicks of a coupler (no forces of their own)."""

    name = "collisionless"
    declared_parameters = []

    def __init__(self, converter=None, **parameters):
        super().__init__(converter, **parameters)
        self.particles = Particles(0, converter=converter)
        self.particles._listener = self
        self._t = 0.0

    def _add_particles(self, other):
        self._check_running()
        merged = Particles.concatenate([self.particles, other])
        check_gravity_particles(self.name, merged.raw("mass"), merged.raw("position"), merged.raw("velocity"))
        old = len(self.particles)
        self.particles._data = merged._data
        self.particles._n = merged._n
        return self.particles[old:]

    def _particles_modified(self, name: str) -> None:
        """Nothing is cached: a write is simply the new state."""

    @property
    def time(self) -> float:
        return self._t

    @property
    def positions(self) -> np.ndarray:
        return self.particles.raw("position")

    @property
    def velocities(self) -> np.ndarray:
        return self.particles.raw("velocity")

    @property
    def masses(self) -> np.ndarray:
        return self.particles.raw("mass")

    def evolve(self, t_end: float) -> None:
        self._check_running()
        t_end = check_target_time(self.name, float(t_end), self._t)
        if t_end > self._t:
            self.positions[...] += (t_end - self._t) * self.velocities
        self._t = t_end

    def kick(self, indices, dv) -> None:
        self._check_running()
        dv = np.asarray(dv, dtype=np.float64)
        n = len(self.masses) if indices is None else len(indices)
        if dv.shape != (n, 3):
            raise ParticleError(f"{self.name}.kick: dv has shape {dv.shape}, expected ({n}, 3)")
        if not np.isfinite(dv).all():
            raise ParticleError(f"{self.name}.kick: dv must be finite")
        if indices is None:
            self.velocities[...] += dv
        else:
            self.velocities[np.asarray(indices)] += dv

    def kinetic(self) -> float:
        v = self.velocities
        return 0.5 * float(np.dot(self.masses, np.einsum("ij,ij->i", v, v)))
