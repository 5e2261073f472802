"""The Evrard (1988) sphere: cold gas with rho ~ 1/r collapsing under its own gravity.

M = R = G = 1, rho(r) = 1 / (2 pi r) for r <= 1, u = 0.05, at rest (gamma =
5/3). Saitoh & Makino (2010)'s first test. Two samplings:

* ``"lattice"``: a cubic lattice inside the unit sphere stretched radially,
  r -> r^(3/2), which maps the uniform enclosed mass r^3 onto r^2;
* ``"random"``: Monte-Carlo radii r = X^(1/2) (X uniform) and isotropic
  directions.
"""

from __future__ import annotations

import numpy as np

from .. import checks
from ..errors import ParameterError
from ..particles import Particles
from .lattice import smoothing_guess

__all__ = ["evrard"]


def evrard(n: int, *, sampling: str = "lattice", u: float = 0.05, seed: int = 0, n_neighbours: float = 58.0,
           converter=None) -> Particles:
    """About ``n`` gas particles (exactly n for ``"random"``) of an Evrard sphere, N-body units."""
    if not (isinstance(n, (int, np.integer)) and n >= 8):
        raise ParameterError(f"evrard: n must be an integer >= 8, got {n}")
    n_neighbours = checks.real_scalar("evrard", "n_neighbours", n_neighbours)
    if n_neighbours <= 1:
        raise ParameterError(f"evrard: n_neighbours must be > 1, got {n_neighbours}")
    checks.seed("evrard", seed)
    if sampling == "lattice":
        side = int(np.ceil((6 * n / np.pi) ** (1 / 3)))  # lattice points in [-1, 1]^3 inside the sphere ~ n
        g = (np.arange(side) + 0.5) / side * 2 - 1
        x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        r0 = np.linalg.norm(x, axis=1)
        x = x[r0 < 1]
        r0 = r0[r0 < 1]
        x *= np.sqrt(r0)[:, None]  # |x| -> r0^(3/2)
    elif sampling == "random":
        rng = np.random.default_rng(seed)
        r = np.sqrt(rng.random(n))
        d = rng.normal(size=(n, 3))
        x = r[:, None] * d / np.linalg.norm(d, axis=1)[:, None]
    else:
        raise ParameterError(f"evrard: sampling must be 'lattice' or 'random', got {sampling!r}")
    m = np.full(len(x), 1.0 / len(x))
    r = np.maximum(np.linalg.norm(x, axis=1), 1e-3)
    rho = 1.0 / (2 * np.pi * r)
    return Particles(len(x), converter=converter, fields=("u", "h", "rho"), mass=m, position=x,
                     velocity=np.zeros_like(x), u=np.full(len(x), u), h=smoothing_guess(m, rho, n_neighbours),
                     rho=rho)
