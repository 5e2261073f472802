"""The Kelvin-Helmholtz initial conditions of McNally, Lyra & Passy (2012) as a thin periodic 3D slab.

The unit square of McNally et al. (codes/analytic/kelvin_helmholtz.py gives
the profile) times ``layers`` cells in z, periodic on every axis. Particles
have equal masses: the light strips (rho_1 = 1) are a simple-cubic lattice of
cell d = 1/n, the dense strip (rho_2 = 2) a body-centred lattice of the same
cell (two particles per cell), so the density ratio 2 is exact and both
lattices are periodic with the box. The particle density is a step at the
lattice joints (y = 1/4, 3/4), smoothed by the kernel (support 2.4 d in the
light gas); the velocity U(y) and the specific energy u = P_0 / ((gamma - 1)
rho(y)) follow the smoothed profile (eqs. 1-4), the seed is
v_y = 0.01 sin(4 pi x). The kernel-smoothed step is not the exp ramp, so the
code's pressure at t = 0 departs from P_0 within a kernel of the joints (by up
to 8% at n = 16, 6% at n = 32; tests/hydro/test_kh.py) and is P_0 to 0.5-2%
beyond.
"""

from __future__ import annotations

import numpy as np

from ..analytic.kelvin_helmholtz import MCNALLY, mcnally_profile
from ..errors import ParameterError
from ..particles import Particles
from .lattice import _cells, smoothing_guess

__all__ = ["kelvin_helmholtz"]


def kelvin_helmholtz(n: int, layers: int = 6, *, n_neighbours: float = 58.0, amplitude: float = 0.01):
    """The slab with ``n`` cells across x (``n`` divisible by 4); returns (particles, box)."""
    if n < 8 or n % 4:
        raise ParameterError(f"kelvin_helmholtz: n = {n}: give a multiple of 4, >= 8 (cells across the unit x)")
    if layers < 5:
        raise ParameterError(f"kelvin_helmholtz: layers = {layers}: the kernel (2.4 cells) must stay below half "
                             "the box in z; give layers >= 5")
    d = 1.0 / n
    q = n // 4
    light = np.concatenate([_cells((n, q, layers), d, "sc"), _cells((n, q, layers), d, "sc", (0.0, 0.75, 0.0))])
    # shifted by d/4 so that each row of either lattice owns an equal slab (d: sc, d/2: bcc rows) and the
    # slabs tile y without overlap or gap at both joints
    dense = _cells((n, 2 * q, layers), d, "bcc", (0.0, 0.25 + 0.25 * d, 0.0))
    pos = np.concatenate([light, dense])
    rho1, rho2, P0, gamma = MCNALLY["rho1"], MCNALLY["rho2"], MCNALLY["P0"], MCNALLY["gamma"]
    m = rho1 * d**3
    n_p = len(pos)
    rho, ux = mcnally_profile(pos[:, 1])
    vel = np.zeros((n_p, 3))
    vel[:, 0] = ux
    vel[:, 1] = amplitude * np.sin(4.0 * np.pi * pos[:, 0])
    lattice_rho = np.where(np.arange(n_p) < len(light), rho1, rho2)
    p = Particles(n_p, fields=("u", "h", "rho"), mass=np.full(n_p, m), position=pos, velocity=vel,
                  u=P0 / ((gamma - 1.0) * rho), h=smoothing_guess(m, lattice_rho, n_neighbours), rho=lattice_rho)
    return p, np.array([1.0, 1.0, layers * d])
