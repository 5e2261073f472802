"""Plummer (1911) sphere sampled as in Aarseth, Henon & Wielen (1974, A&A 37, 183).

N-body units (Henon 1971): M = G = 1, E = -1/4, so the scale radius is
a = 3 pi / 16 and the virial radius 1. Radii are cut at 99.9% of the mass
(r < ~ 22 a) as in AHW74, positions and velocities isotropic, and the set is
moved to its centre-of-mass frame.
"""

from __future__ import annotations

import numpy as np

from .. import checks
from ..errors import ParameterError, ParticleError
from ..particles import Particles

__all__ = ["plummer", "plummer_potential", "PLUMMER_A"]

PLUMMER_A = 3.0 * np.pi / 16.0
"""Scale radius of the Plummer sphere in Henon units."""


def plummer_potential(r, mass: float = 1.0, a: float = PLUMMER_A) -> np.ndarray:
    """Analytic potential -G M / sqrt(r^2 + a^2) (Plummer 1911)."""
    return -mass / np.sqrt(np.asarray(r, dtype=np.float64) ** 2 + a * a)


def _isotropic(rng, n):
    z = rng.uniform(-1.0, 1.0, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def plummer(n: int, seed: int | None = 0, mass: float = 1.0, converter=None) -> Particles:
    """``n`` equal-mass particles of a Plummer sphere (total mass ``mass``, Henon units).

    With a ``converter`` the set carries it, so its values read out in physical units."""
    if not (checks.is_integer(n) and n >= 1):
        raise ParticleError(f"plummer: n must be an integer >= 1, got {n!r}")
    mass = checks.real_scalar("plummer", "mass", mass)
    if mass <= 0:
        raise ParameterError(f"plummer: mass must be > 0, got {mass}")
    checks.converter("plummer", converter)
    rng = np.random.default_rng(checks.seed("plummer", seed))
    # Mass fraction -> radius (AHW74 eq. A2), cut at 99.9% of the mass.
    x = rng.uniform(0.0, 0.999, n)
    r = PLUMMER_A / np.sqrt(x ** (-2.0 / 3.0) - 1.0)
    pos = r[:, None] * _isotropic(rng, n)
    # Speed by von Neumann rejection on g(q) = q^2 (1 - q^2)^(7/2) (AHW74 eq. A4-A5).
    q = np.empty(n)
    todo = np.arange(n)
    while todo.size:
        qq = rng.uniform(0.0, 1.0, todo.size)
        yy = rng.uniform(0.0, 0.1, todo.size)
        ok = yy < qq**2 * (1.0 - qq**2) ** 3.5
        q[todo[ok]] = qq[ok]
        todo = todo[~ok]
    vesc = np.sqrt(2.0 * mass) * (r * r + PLUMMER_A**2) ** -0.25
    vel = (q * vesc)[:, None] * _isotropic(rng, n)
    m = np.full(n, mass / n)
    pos -= np.average(pos, axis=0, weights=m)
    vel -= np.average(vel, axis=0, weights=m)
    return Particles(n, converter=converter, mass=m, position=pos, velocity=vel)
