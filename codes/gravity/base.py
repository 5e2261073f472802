"""What every particle-holding code of point masses shares: its particle set and the array layer.

:class:`ParticleSystem` holds the particles (validated on add: finite, mass > 0)
and implements positions, velocities, masses, kicks and kinetic energy once;
the drift-only :class:`codes.collisionless.Collisionless` is one. A gravity
backend subclasses :class:`ParticleGravityCode` and writes ``field_at``,
``self_field``, ``potential`` and ``evolve``.
"""

from __future__ import annotations

import numpy as np

from .. import checks
from ..errors import ParticleError
from ..interface import BlockStepGravity, Code, System
from ..particles import Particles, check_finite

__all__ = ["ParticleGravityCode", "ParticleSystem", "check_gravity_particles"]


def check_gravity_particles(name: str, mass: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
    """Refuse what a gravity code cannot integrate, naming the field and particle."""
    check_finite(name, position=pos, velocity=vel, mass=mass)
    if mass.size and mass.min() <= 0:
        i = int(np.argmin(mass))
        raise ParticleError(
            f"{name}: particle {i} has mass {mass[i]}; gravity codes need mass > 0 "
            "(model massless tracers as points passed to field_at instead)"
        )


class ParticleSystem(Code, System):
    """A code that owns a :class:`Particles` set of point masses in its code units."""

    def __init__(self, converter=None, **parameters):
        super().__init__(converter, **parameters)
        self.particles = Particles(0, converter=converter)
        self.particles._listener = self
        self._t = 0.0

    # particle bookkeeping ---------------------------------------------------
    def _add_particles(self, other):
        """Validate and append ``other`` (any particle set); nothing changes on error."""
        self._check_running()
        merged = Particles.concatenate([self.particles, other])
        check_gravity_particles(self.name, merged.raw("mass"), merged.raw("position"), merged.raw("velocity"))
        old = len(self.particles)
        self._store(merged)
        self._particles_modified("mass")
        return self.particles[old:]

    def _store(self, merged: Particles) -> None:
        """Take over the arrays of ``merged`` as this code's storage (backends may override)."""
        self.particles._data = merged._data
        self.particles._n = merged._n

    def _particles_modified(self, name: str) -> None:
        """Called after any write to the code's particles; backends drop caches here."""

    # array layer -------------------------------------------------------------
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

    def kick(self, indices, dv) -> None:
        self._check_running()
        v = self.velocities
        indices = checks.indices(f"{self.name}.kick", indices, len(v), unique=True)
        n = len(v) if indices is None else len(indices)
        dv = checks.real_array(f"{self.name}.kick", "dv", dv, (n, 3))
        if indices is None:
            v += dv
        else:
            v[indices] += dv
        self._particles_modified("velocity")

    def kinetic(self) -> float:
        v = self.velocities
        return 0.5 * float(np.dot(self.masses, np.einsum("ij,ij->i", v, v)))


class ParticleGravityCode(ParticleSystem, BlockStepGravity):
    """A gravity code that owns a :class:`Particles` set in its code units (FAST can drive it)."""

    def softening(self, targets) -> float:
        """One softening length for all particles (``parameters.epsilon``)."""
        return float(self.parameters.epsilon)

