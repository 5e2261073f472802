"""Sedov-Taylor point explosion in a uniform, cold, ideal gas (spherical): the similarity solution.

With E the blast energy and rho0 the ambient density, the shock is at
R(t) = xi0 (E t^2 / rho0)^(1/5) (Sedov 1959; Kamm & Timmes 2007, the
"standard" case j = 3, w = 0). Behind it, with xi = r / R and Rdot = 2R/(5t),

    v = Rdot f(xi),  rho = rho0 g(xi),  p = rho0 Rdot^2 k(xi).

Mass, momentum and entropy conservation for this ansatz give three linear
ODEs in f, g, k (derived in docs/sph.md; equivalent to Sedov's), solved for
f', g', k' at each xi and integrated inward from the strong-shock
Rankine-Hugoniot values f = k = 2/(gamma+1), g = (gamma+1)/(gamma-1) at
xi = 1 with classical RK4 on a grid in ln xi. The energy integral

    E = (16 pi / 25) xi0^5 E  int_0^1 (g f^2 / 2 + k / (gamma - 1)) xi^2 dxi

then fixes xi0 (1.15166 for gamma = 5/3; 1.0328 for gamma = 1.4, Taylor's 1.033;
tests/hydro/test_analytic.py checks them and the energy integral of ``profile``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["sedov", "SedovSolution"]


def _rhs(xi, y, g):
    f, gg, k = y
    a = f - xi
    hg = k / gg
    df = (1.5 * f * a - hg * (3.0 - 2.0 * g * f / xi)) / (a * a - g * hg)
    dg = gg * (-2.0 * f / xi - df) / a
    dk = k * (3.0 / a + g * dg / gg)
    return np.array([df, dg, dk])


@dataclass(frozen=True)
class SedovSolution:
    gamma: float
    xi0: float
    xi: np.ndarray  # increasing, up to 1
    f: np.ndarray
    g: np.ndarray
    k: np.ndarray

    def shock_radius(self, t: float, E: float = 1.0, rho0: float = 1.0) -> float:
        return self.xi0 * (E * t * t / rho0) ** 0.2

    def profile(self, r, t: float, E: float = 1.0, rho0: float = 1.0):
        """(rho, v, p) at radii r and time t (ambient cold gas at rest outside the shock)."""
        R = self.shock_radius(t, E, rho0)
        Rdot = 0.4 * R / t
        x = np.asarray(r, dtype=np.float64) / R
        inside = x < 1.0
        rho = np.where(inside, rho0 * np.interp(x, self.xi, self.g), rho0)
        v = np.where(inside, Rdot * x * np.interp(x, self.xi, self.f / self.xi), 0.0)  # core: v ~ r
        p = np.where(inside, rho0 * Rdot**2 * np.interp(x, self.xi, self.k), 0.0)
        return rho, v, p


def sedov(gamma: float = 5.0 / 3.0, n: int = 4000, xi_min: float = 0.03) -> SedovSolution:
    """The similarity solution for adiabatic index ``gamma`` (spherical, uniform ambient density)."""
    g = float(gamma)
    if not 1.0 < g < 3.0:
        raise ParameterError(f"sedov: gamma must be in (1, 3), got {gamma}")
    s = np.linspace(0.0, np.log(xi_min), n)  # s = ln xi, integrated from 0 down
    ys = np.empty((n, 3))
    ys[0] = (2.0 / (g + 1.0), (g + 1.0) / (g - 1.0), 2.0 / (g + 1.0))
    h = s[1] - s[0]
    for i in range(n - 1):  # dy/ds = xi dy/dxi
        x0 = np.exp(s[i])
        y = ys[i]
        k1 = x0 * _rhs(x0, y, g)
        xm = np.exp(s[i] + 0.5 * h)
        k2 = xm * _rhs(xm, y + 0.5 * h * k1, g)
        k3 = xm * _rhs(xm, y + 0.5 * h * k2, g)
        x1 = np.exp(s[i + 1])
        k4 = x1 * _rhs(x1, y + h * k3, g)
        ys[i + 1] = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    xi = np.exp(s)[::-1]
    f, gg, k = ys[::-1].T
    integrand = (0.5 * gg * f * f + k / (g - 1.0)) * xi**2
    I = float(np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(xi)))
    # below xi_min the gas is an isobaric, near-empty core (g < 1e-6 there): the ODEs
    # lose precision as g -> 0, so the core adds its pressure term analytically
    I += k[0] / (g - 1.0) * xi[0] ** 3 / 3.0
    xi0 = (25.0 / (16.0 * np.pi * I)) ** 0.2
    return SedovSolution(g, xi0, xi, f, gg, k)
