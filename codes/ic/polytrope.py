"""A self-gravitating polytrope in hydrostatic equilibrium: P = K rho^(1 + 1/n), M = R = G = 1.

The Lane-Emden equation theta'' + (2 / xi) theta' + theta^n = 0, theta(0) = 1,
theta'(0) = 0 (Chandrasekhar 1939, ch. IV) is integrated by RK4 to its first
zero xi_1 (3.65375 for n = 3/2); then rho = rho_c theta^n with r = xi / xi_1,
rho_c = xi_1^3 / (4 pi (-xi_1^2 theta'(xi_1))) and K = 4 pi rho_c^(1 - 1/n) /
((n + 1) xi_1^2). Particles sit on a cubic lattice inside the unit sphere
stretched radially so that a lattice point at r0 moves to the radius enclosing
the mass fraction r0^3; u = K rho^(1/n) / (gamma - 1) with gamma = 1 + 1/n, the
adiabat the SPH code must then hold.
"""

from __future__ import annotations

import numpy as np

from .. import checks
from ..errors import ParameterError
from ..particles import Particles
from .lattice import smoothing_guess

__all__ = ["polytrope", "lane_emden"]


def lane_emden(n: float, steps: int = 20000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xi, theta, -xi^2 theta') from the centre to the first zero of theta (the last point is at it)."""
    n = checks.real_scalar("lane_emden", "index", n)
    if not 0 < n < 5:
        raise ParameterError(f"lane_emden: the index must be in (0, 5) (a finite radius), got {n}")

    def rhs(x, y):
        return np.array([y[1], -np.maximum(y[0], 0.0) ** n - 2.0 * y[1] / x])

    h = 12.0 / steps  # xi_1 < 12 for n < 4.5
    x = 1e-6
    y = np.array([1.0 - x * x / 6.0, -x / 3.0])  # the series at the centre
    xs, ys = [x], [y]
    while y[0] > 0:
        k1 = rhs(x, y)
        k2 = rhs(x + h / 2, y + h / 2 * k1)
        k3 = rhs(x + h / 2, y + h / 2 * k2)
        k4 = rhs(x + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x += h
        xs.append(x)
        ys.append(y)
    xs, ys = np.array(xs), np.array(ys)
    # the zero by linear interpolation of the last step
    x1 = xs[-2] + h * ys[-2, 0] / (ys[-2, 0] - ys[-1, 0])
    dth1 = np.interp(x1, xs[-2:], ys[-2:, 1])
    xs[-1], ys[-1] = x1, (0.0, dth1)
    return xs, ys[:, 0], -xs**2 * ys[:, 1]


def polytrope(n: int, index: float = 1.5, n_neighbours: float = 58.0) -> Particles:
    """About ``n`` equal-mass SPH particles of a polytrope of ``index`` (M = R = G = 1), at rest."""
    if not (isinstance(n, (int, np.integer)) and n >= 8):
        raise ParameterError(f"polytrope: n must be an integer >= 8, got {n}")
    n_neighbours = checks.real_scalar("polytrope", "n_neighbours", n_neighbours)
    if n_neighbours <= 1:
        raise ParameterError(f"polytrope: n_neighbours must be > 1, got {n_neighbours}")
    xi, theta, mu = lane_emden(index)
    xi1, mu1 = xi[-1], mu[-1]
    rho_c = xi1**3 / (4 * np.pi * mu1)
    K = 4 * np.pi * rho_c ** (1 - 1 / index) / ((index + 1) * xi1**2)
    side = int(np.ceil((6 * n / np.pi) ** (1 / 3)))
    g = (np.arange(side) + 0.5) / side * 2 - 1
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    r0 = np.linalg.norm(x, axis=1)
    x, r0 = x[r0 < 1], r0[r0 < 1]
    r = np.interp(r0**3, mu / mu1, xi / xi1)  # radius enclosing the mass fraction r0^3
    x *= (r / np.maximum(r0, 1e-12))[:, None]  # (a lattice point at the centre stays there)
    rho = rho_c * np.interp(r * xi1, xi, theta) ** index
    m = np.full(len(x), 1.0 / len(x))
    rho_h = np.maximum(rho, 1e-3 * rho_c)  # the surface: h from a floor, not from rho -> 0
    return Particles(len(x), fields=("u", "h", "rho"), mass=m, position=x, velocity=np.zeros_like(x),
                     u=index * K * rho ** (1 / index), h=smoothing_guess(m, rho_h, n_neighbours), rho=rho)
