"""Exact solution of the Riemann problem of the 1D Euler equations, ideal gas (Toro 2009, ch. 4).

``riemann(left, right, gamma)`` returns a :class:`RiemannSolution`; its
``sample(x, t, x0)`` gives density, velocity and pressure at positions x and
time t for a discontinuity initially at x0. The star pressure solves
f_L(p) + f_R(p) + (u_R - u_L) = 0 (Toro eq. 4.5) by Newton-Raphson from the
two-rarefaction guess (eq. 4.46), and sampling follows Toro sec. 4.5
(Fig. 4.14). Vacuum generation is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["riemann", "RiemannSolution"]


def _f(p, rho, pk, ck, g):
    """Toro eqs. 4.6-4.7: f_K(p) and its derivative."""
    if p > pk:  # shock
        A = 2.0 / ((g + 1.0) * rho)
        B = (g - 1.0) / (g + 1.0) * pk
        s = np.sqrt(A / (p + B))
        return (p - pk) * s, s * (1.0 - 0.5 * (p - pk) / (B + p))
    r = p / pk  # rarefaction
    return 2.0 * ck / (g - 1.0) * (r ** ((g - 1.0) / (2.0 * g)) - 1.0), r ** (-(g + 1.0) / (2.0 * g)) / (rho * ck)


@dataclass(frozen=True)
class RiemannSolution:
    left: tuple[float, float, float]  # (rho, u, p)
    right: tuple[float, float, float]
    gamma: float
    p_star: float
    u_star: float

    def sample(self, x, t: float, x0: float = 0.0):
        """(rho, u, p) arrays at positions ``x`` and time ``t`` > 0."""
        g = self.gamma
        rl, ul, pl = self.left
        rr, ur, pr = self.right
        cl, cr = np.sqrt(g * pl / rl), np.sqrt(g * pr / rr)
        ps, us = self.p_star, self.u_star
        s = (np.asarray(x, dtype=np.float64) - x0) / t
        rho, u, p = np.empty_like(s), np.empty_like(s), np.empty_like(s)
        gm, gp = (g - 1.0) / (g + 1.0), 2.0 / (g + 1.0)
        # left of the contact
        L = s <= us
        if ps > pl:  # left shock (Toro 4.50, 4.52)
            rsl = rl * (ps / pl + gm) / (gm * ps / pl + 1.0)
            sl = ul - cl * np.sqrt((g + 1.0) / (2.0 * g) * ps / pl + (g - 1.0) / (2.0 * g))
            pre, star = L & (s < sl), L & (s >= sl)
            rho[pre], u[pre], p[pre] = rl, ul, pl
            rho[star], u[star], p[star] = rsl, us, ps
        else:  # left rarefaction (Toro 4.53-4.56)
            rsl = rl * (ps / pl) ** (1.0 / g)
            csl = cl * (ps / pl) ** ((g - 1.0) / (2.0 * g))
            shl, stl = ul - cl, us - csl
            pre, fan, star = L & (s < shl), L & (s >= shl) & (s < stl), L & (s >= stl)
            rho[pre], u[pre], p[pre] = rl, ul, pl
            rho[star], u[star], p[star] = rsl, us, ps
            sf = s[fan]
            k = gp + gm / cl * (ul - sf)
            rho[fan] = rl * k ** (2.0 / (g - 1.0))
            u[fan] = gp * (cl + (g - 1.0) / 2.0 * ul + sf)
            p[fan] = pl * k ** (2.0 * g / (g - 1.0))
        R = ~L
        if ps > pr:  # right shock
            rsr = rr * (ps / pr + gm) / (gm * ps / pr + 1.0)
            sr = ur + cr * np.sqrt((g + 1.0) / (2.0 * g) * ps / pr + (g - 1.0) / (2.0 * g))
            post, star = R & (s > sr), R & (s <= sr)
            rho[post], u[post], p[post] = rr, ur, pr
            rho[star], u[star], p[star] = rsr, us, ps
        else:  # right rarefaction
            rsr = rr * (ps / pr) ** (1.0 / g)
            csr = cr * (ps / pr) ** ((g - 1.0) / (2.0 * g))
            shr, str_ = ur + cr, us + csr
            post, fan, star = R & (s > shr), R & (s <= shr) & (s > str_), R & (s <= str_)
            rho[post], u[post], p[post] = rr, ur, pr
            rho[star], u[star], p[star] = rsr, us, ps
            sf = s[fan]
            k = gp - gm / cr * (ur - sf)
            rho[fan] = rr * k ** (2.0 / (g - 1.0))
            u[fan] = gp * (-cr + (g - 1.0) / 2.0 * ur + sf)
            p[fan] = pr * k ** (2.0 * g / (g - 1.0))
        return rho, u, p


def riemann(left, right, gamma: float = 1.4, tol: float = 1e-12, max_iter: int = 100) -> RiemannSolution:
    """Solve the Riemann problem with states ``left``/``right`` = (rho, u, p)."""
    rl, ul, pl = (float(v) for v in left)
    rr, ur, pr = (float(v) for v in right)
    g = float(gamma)
    if min(rl, rr, pl, pr) <= 0 or g <= 1:
        raise ParameterError("riemann: densities and pressures must be > 0 and gamma > 1")
    cl, cr = np.sqrt(g * pl / rl), np.sqrt(g * pr / rr)
    if 2.0 * (cl + cr) / (g - 1.0) <= ur - ul:
        raise ParameterError("riemann: these states generate a vacuum (Toro eq. 4.40); not supported")
    z = (g - 1.0) / (2.0 * g)
    p = ((cl + cr - 0.5 * (g - 1.0) * (ur - ul)) / (cl / pl**z + cr / pr**z)) ** (1.0 / z)  # eq. 4.46
    p = max(p, 1e-14 * min(pl, pr))
    for _ in range(max_iter):
        fl, dl = _f(p, rl, pl, cl, g)
        fr, dr = _f(p, rr, pr, cr, g)
        p_new = p - (fl + fr + ur - ul) / (dl + dr)
        if p_new <= 0:
            p_new = 0.5 * p
        if abs(p_new - p) <= tol * 0.5 * (p_new + p):
            p = p_new
            break
        p = p_new
    else:
        raise ParameterError("riemann: the star-pressure iteration did not converge")
    fl, _ = _f(p, rl, pl, cl, g)
    fr, _ = _f(p, rr, pr, cr, g)
    u = 0.5 * (ul + ur) + 0.5 * (fr - fl)  # eq. 4.9
    return RiemannSolution((rl, ul, pl), (rr, ur, pr), g, p, u)
