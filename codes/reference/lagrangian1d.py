"""A 1D spherical Lagrangian hydro solver with self-gravity: the independent reference for the Evrard collapse.

Written apart from the SPH code and the tree (it shares no code with either)
so that a 3D run can be checked against something that is not itself. The
scheme is the classical staggered-mesh one (von Neumann & Richtmyer 1950,
J. Appl. Phys. 21, 232, for the viscosity; Richtmyer & Morton 1967 for the
Lagrangian mesh):

* shells of fixed mass between interfaces ``r[0] = 0 < r[1] < ... < r[N]``;
  velocities live on the interfaces (nodes), density, specific internal
  energy and pressure in the zones between them;
* node i carries half of each adjacent zone's mass (node 1 also the half of
  zone 0 that would sit on the fixed centre), and feels
  ``a_i = -4 pi r_i^2 ((P + q)_(i+1/2) - (P + q)_(i-1/2)) / m_i - G M_i / r_i^2``,
  with zero pressure beyond the outer surface (gas next to vacuum);
* gravity is that of thin shells at the nodes: ``M_i`` is the mass of the nodes
  inside node i plus half its own, the exact field of that mass distribution,
  so the potential energy ``W = -G sum_i m_i M_i / r_i`` is the one whose
  gradient the force is (the scheme conserves energy to its time error);
* the quadratic artificial viscosity ``q = rho (c_2 dv^2 + c_1 c_s |dv|)`` in
  compressing zones (dv = v_(i+1) - v_i < 0) spreads shocks over ~3 zones;
* kick-drift-kick in time with the zone energy updated by the time-centred
  ``de = -(P_mid + q) d(1/rho)``, solved exactly for P_new of an ideal gas;
* the step is ``cfl`` times the smaller of the sound-plus-viscosity crossing
  time of every zone and ``sqrt(dr / |a|)`` of every node.

NumPy over shells; the only Python loop is over steps. The caller must keep
shells from crossing (a tangled mesh raises).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["Lagrangian1D", "evrard_shells"]


@dataclass
class Lagrangian1D:
    """State of the shells: interface radii ``r`` and velocities ``v`` (N + 1), zone masses ``dm`` and energies ``e`` (N)."""

    r: np.ndarray
    v: np.ndarray
    dm: np.ndarray
    e: np.ndarray
    gamma: float = 5.0 / 3.0
    G: float = 1.0
    cfl: float = 0.25
    c2: float = 2.0
    c1: float = 0.5
    t: float = 0.0
    steps: int = 0

    def __post_init__(self):
        self.r, self.v = np.array(self.r, dtype=np.float64), np.array(self.v, dtype=np.float64)
        self.dm, self.e = np.array(self.dm, dtype=np.float64), np.array(self.e, dtype=np.float64)
        n = len(self.dm)
        if not (n >= 2 and self.r.shape == self.v.shape == (n + 1,) and self.e.shape == (n,)):
            raise ParameterError("Lagrangian1D: r, v need N + 1 entries and dm, e N (N >= 2)")
        if self.r[0] != 0 or np.any(np.diff(self.r) <= 0) or np.any(self.dm <= 0) or np.any(self.e < 0):
            raise ParameterError("Lagrangian1D: r must rise from 0, dm > 0 and e >= 0")
        m = np.zeros(n + 1)
        m[1:] += 0.5 * self.dm
        m[:-1] += 0.5 * self.dm
        m[1] += m[0]  # the centre is fixed: its half-zone rides on node 1
        m[0] = 0.0
        self.m = m
        self.M = np.cumsum(m) - 0.5 * m  # mass inside each node shell, plus half its own
        self.v[0] = 0.0
        self._update_zones()
        self.q = np.zeros(n)
        self.a = self._acceleration()

    # zone quantities
    def _update_zones(self):
        self.rho = self.dm / (4.0 / 3.0 * np.pi * np.diff(self.r**3))
        self.p = (self.gamma - 1.0) * self.rho * self.e

    def _acceleration(self):
        ptot = np.append(self.p + self.q, 0.0)  # vacuum beyond the surface
        a = np.zeros_like(self.r)
        r = self.r[1:]
        a[1:] = -4.0 * np.pi * r**2 * np.diff(ptot) / self.m[1:] - self.G * self.M[1:] / r**2
        return a

    def _viscosity(self, dv, rho):
        c = np.sqrt(self.gamma * self.p / self.rho)
        return np.where(dv < 0, rho * (self.c2 * dv * dv + self.c1 * c * np.abs(dv)), 0.0)

    def timestep(self) -> float:
        dr = np.diff(self.r)
        dv = np.minimum(np.diff(self.v), 0.0)
        c = np.sqrt(self.gamma * self.p / self.rho)
        t_zone = dr / (c + 2.0 * self.c2 * np.abs(dv) + 1e-300)
        dr_node = np.minimum(np.append(dr, np.inf)[1:], dr)  # the narrower zone next to node i >= 1
        t_node = np.sqrt(dr_node / (np.abs(self.a[1:]) + 1e-300))
        return self.cfl * float(min(t_zone.min(), t_node.min()))

    def step(self, dt: float):
        """One kick-drift-kick step of length ``dt``."""
        self.v[1:] += 0.5 * dt * self.a[1:]
        r_new = self.r + dt * self.v
        if np.any(np.diff(r_new) <= 0):
            raise ParameterError(f"Lagrangian1D: shells crossed at t = {self.t} (step too long)")
        tau_old = 1.0 / self.rho
        self.r = r_new
        rho_new = self.dm / (4.0 / 3.0 * np.pi * np.diff(self.r**3))
        dtau = 1.0 / rho_new - tau_old
        q_old, self.q = self.q, self._viscosity(np.diff(self.v), 2.0 / (tau_old + 1.0 / rho_new))
        # e_new = e - (0.5 (p_old + p_new) + 0.5 (q_old + q_new)) dtau, p_new = (gamma - 1) rho_new e_new:
        # the same P + q the two half-kicks of this step use, so the heating matches their work
        e_new = ((self.e - (0.5 * (self.p + q_old + self.q)) * dtau)
                 / (1.0 + 0.5 * (self.gamma - 1.0) * rho_new * dtau))
        self.e = np.maximum(e_new, 0.0)
        self._update_zones()
        self.a = self._acceleration()
        self.v[1:] += 0.5 * dt * self.a[1:]
        self.t += dt
        self.steps += 1

    def evolve(self, t_end: float, max_steps: int = 10**7):
        """Step until ``t`` equals ``t_end`` exactly (the last step is cut to land on it)."""
        while self.t < t_end:
            if self.steps >= max_steps:
                raise ParameterError(f"Lagrangian1D: more than {max_steps} steps before t = {t_end}")
            left = t_end - self.t
            dt = left / np.ceil(left / self.timestep())  # equal steps to t_end: no sliver last step
            self.step(dt)
            if dt == left:
                self.t = float(t_end)
        return self

    def energy(self) -> dict:
        """Kinetic, thermal, potential (thin-shell, consistent with the force) and total energy."""
        k = 0.5 * float(np.sum(self.m * self.v**2))
        u = float(np.sum(self.dm * self.e))
        w = -self.G * float(np.sum(self.m[1:] * self.M[1:] / self.r[1:]))
        return {"kinetic": k, "thermal": u, "potential": w, "total": k + u + w}

    def profiles(self) -> dict:
        """Zone profiles: mass coordinate at the zone centre, radius (volume centre), rho, v, p, e, q."""
        mass = np.cumsum(self.dm) - 0.5 * self.dm
        rc = (0.5 * (self.r[1:] ** 3 + self.r[:-1] ** 3)) ** (1.0 / 3.0)
        vc = 0.5 * (self.v[1:] + self.v[:-1])
        return {"mass": mass, "r": rc, "rho": self.rho, "v": vc, "p": self.p, "e": self.e, "q": self.q}

    def shock_radius(self) -> float:
        """Radius of the zone with the largest viscous pressure relative to the total: the shock."""
        return float(self.profiles()["r"][np.argmax(self.q / (self.p + self.q + 1e-300))])


def evrard_shells(n: int, u: float = 0.05, gamma: float = 5.0 / 3.0, **kw) -> Lagrangian1D:
    """The Evrard (1988) sphere on ``n`` equal-mass shells: rho = 1 / (2 pi r), M = R = G = 1, at rest.

    The enclosed mass is r^2, so the interfaces of equal-mass shells are at
    r_i = sqrt(i / n), and each zone's density is its exact average.
    """
    if not (isinstance(n, (int, np.integer)) and n >= 2):
        raise ParameterError(f"evrard_shells: n must be an integer >= 2, got {n}")
    r = np.sqrt(np.arange(n + 1) / n)
    return Lagrangian1D(r=r, v=np.zeros(n + 1), dm=np.full(n, 1.0 / n), e=np.full(n, float(u)), gamma=gamma, **kw)
