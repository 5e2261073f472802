"""Equations of state: ideal gas and isothermal (NumPy; the C++ predictor has the same two).

``pressure(rho, u)`` and ``sound_speed(u)`` work on whole arrays, in code units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["IdealGas", "Isothermal", "EOS_NAMES"]

EOS_NAMES = ("ideal", "isothermal")


@dataclass(frozen=True)
class IdealGas:
    """P = (gamma - 1) rho u, c = sqrt(gamma (gamma - 1) u); u evolves with du/dt."""

    gamma: float = 5.0 / 3.0
    code = 0
    evolves_u = True

    def pressure(self, rho, u):
        return (self.gamma - 1.0) * rho * u

    def sound_speed(self, u):
        return np.sqrt(self.gamma * (self.gamma - 1.0) * np.maximum(u, 0.0))


@dataclass(frozen=True)
class Isothermal:
    """P = c^2 rho with a fixed sound speed c; u is carried but does not evolve."""

    c: float = 1.0
    gamma = 1.0
    code = 1
    evolves_u = False

    def pressure(self, rho, u):
        return self.c**2 * np.asarray(rho, dtype=np.float64)

    def sound_speed(self, u):
        return np.full(np.shape(u), self.c)
