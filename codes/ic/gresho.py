"""The Gresho-Chan vortex (codes/analytic/gresho.py) as a thin periodic 3D slab on a lattice.

A simple-cubic lattice of n x n x ``layers`` cells filling [0, 1)^2 x
[0, layers / n), rho = 1, gamma = 5/3 (Springel 2010, sec. 8.4), the vortex
centred at (1/2, 1/2): v = v_phi(r) e_phi and u = P(r) / ((gamma - 1) rho).
The vortex ends at r = 0.4, inside the unit square, so the periodic copies
see uniform gas at rest.
"""

from __future__ import annotations

import numpy as np

from ..analytic.gresho import GRESHO_RHO, gresho_pressure, gresho_velocity
from ..errors import ParameterError
from .lattice import lattice

__all__ = ["gresho_vortex", "CENTRE"]

CENTRE = (0.5, 0.5)


def gresho_vortex(n: int, layers: int = 6, *, gamma: float = 5.0 / 3.0, n_neighbours: float = 58.0):
    """The vortex on n cells across the unit square; returns (particles, box)."""
    if n < 10 or layers < 5:
        raise ParameterError(f"gresho_vortex: n = {n}, layers = {layers}: need n >= 10 and layers >= 5 (the "
                             "kernel, 2.4 cells, must stay below half the box in z)")
    p = lattice((n, n, layers), 1.0 / n, rho=GRESHO_RHO, u=1.0, n_neighbours=n_neighbours)
    x = p.raw("position")
    dx, dy = x[:, 0] - CENTRE[0], x[:, 1] - CENTRE[1]
    r = np.hypot(dx, dy)
    vphi = gresho_velocity(r)
    safe = np.where(r > 0, r, 1.0)
    v = np.zeros_like(x)
    v[:, 0] = -vphi * dy / safe
    v[:, 1] = vphi * dx / safe
    p.raw("velocity")[:] = v
    p.raw("u")[:] = gresho_pressure(r) / ((gamma - 1.0) * GRESHO_RHO)
    return p, np.array([1.0, 1.0, layers / n])
