"""A glass: particles relaxed from random positions to a disordered, nearly force-free state.

:func:`glass` draws N uniform random positions in a periodic box and lets SPH
pressure forces (isothermal, c = 1) push them apart while every velocity is
removed after each step (kinetic-energy damping, as for the glass files of
GADGET and SWIFT). The result has no preferred direction (unlike a lattice)
and density scatter falling with the number of steps (measured: 0.7% after
150 steps for N = 4096).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..particles import Particles
from .lattice import smoothing_guess

__all__ = ["glass"]


def glass(n: int, box: float = 1.0, *, steps: int = 100, seed: int = 0, rho: float = 1.0, u: float = 1.0,
          n_neighbours: float = 58.0) -> Particles:
    """N particles of a glass filling the periodic cube [0, box)^3 (density rho, specific energy u)."""
    from ..hydro import SPH  # the relaxation runs the SPH code itself

    if n < 2 * n_neighbours or steps < 1 or box <= 0:
        raise ParameterError(f"glass: need n >= {2 * n_neighbours}, steps >= 1 and box > 0")
    rng = np.random.default_rng(seed)
    m = np.full(n, rho * box**3 / n)
    p = Particles(n, fields=("u", "h", "rho"), mass=m, position=rng.uniform(0.0, box, (n, 3)), u=u,
                  h=smoothing_guess(m, rho, n_neighbours), rho=rho)
    dt = 0.02 * box  # ~ 0.3 h / c at these densities: every particle on the longest step
    code = SPH(timestep=dt, box=(box, box, box), eos="isothermal", sound_speed=1.0, n_neighbours=n_neighbours)
    code.particles.add_particles(p)
    for k in range(1, steps + 1):
        code.evolve_model(k * dt)
        code.kick(None, -code.velocities)  # damping: all kinetic energy removed
    out = Particles(n, fields=("u", "h", "rho"), mass=m, position=code.particles.raw("position"), u=u,
                    h=code.particles.raw("h"), rho=code.particles.raw("rho"))
    return out
