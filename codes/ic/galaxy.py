"""A dark-matter-dominated disk galaxy in equilibrium: live Hernquist halo, stellar disk, gas disk.

Three components, each of equal-mass particles, in N-body units (G = 1) with
a converter (default ``nbody_units(mass=1e10 Msun, length=1 kpc)``: one speed
unit is 207.4 km/s, one time unit 4.715 Myr). Default model (physical):

* halo: Hernquist (1990) profile, M_h = 1e11 Msun (the model's total mass),
  a = 10 kpc, sampled inside r_max = 100 kpc (82.6% of M_h);
* stellar disk: exponential, M_* = 5e9 Msun, R_d = 2.5 kpc, sech^2(z/z_0)
  vertical profile with z_0 = 0.3 kpc, Toomre Q = 1.5 at R = 2.43 R_d;
* gas disk: exponential, M_g = 1.5e9 Msun, R_g = 5 kpc (2 R_d), sech^2 with a
  fixed z_g = 0.1 kpc, T = 1e4 K, mu = 1.22 (neutral), gamma = 5/3.

Both disks are sampled out to 10 scale lengths (a fraction 11 e^-10 = 5e-4 of
their mass lies beyond). Every component's particles carry its model mass
inside its cut; the particle mass of a component is that mass over its count.

Positions invert each profile's cumulative mass at stratified ("quiet")
uniform numbers, and each component is half drawn, half the mirror image
(-x, -v) of the drawn half, so every component is centred exactly on the others.

Velocities (docs/galaxy_ic.md gives the equations and what is approximate):

* halo: isotropic, from the distribution function f(E) of the Hernquist
  density in the halo's potential plus the disks' mass taken as spherical,
  by Eddington's (1916) inversion on a grid, sampled by rejection; without
  disks this is Hernquist (1990) eq. 17;
* stars: v_c^2 = R dPhi/dR at each particle's (R, z) from a tree field of all
  particles (softened as the gravity code will be, ``softening``),
  sigma_z^2 = pi G Sigma z_0 (isothermal sheet), sigma_R^2 proportional to
  Sigma normalised by Q (Hernquist 1993), sigma_phi from the epicyclic ratio
  kappa^2 / (4 Omega^2) and the mean rotation from the asymmetric-drift
  equation (Hernquist 1993; Springel, Di Matteo & Hernquist 2005);
* gas: rotation at that v_c corrected for pressure support,
  v_phi^2 = v_c^2 + (R / rho) dP/dR, no dispersion.

Particle types follow GADGET: 1 halo, 4 stars, 0 gas.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import astropy.constants as const
import astropy.units as u
import numpy as np

from .. import checks
from ..errors import ParameterError, ParticleError, UnitError
from ..gravity.octree import TreeField
from ..particles import Particles
from ..units import (
    DIMENSIONLESS,
    LENGTH,
    MASS,
    SPECIFIC_ENERGY,
    NBodyUnits,
    nbody_units,
    to_code,
)
from .lattice import smoothing_guess

__all__ = [
    "DEFAULT_CONVERTER",
    "Galaxy",
    "GalaxyModel",
    "HaloDF",
    "exponential_disk_vc2",
    "galaxy",
    "galaxy_model",
    "halo_df",
    "hernquist_mass",
    "hernquist_sigma_r2",
]

DEFAULT_CONVERTER = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)
"""The converter a galaxy gets when none is given: 1e10 Msun, 1 kpc, G = 1."""

DISK_CUT = 10.0
"""Both disks are sampled out to this many scale lengths."""

Q_RADIUS = 2.43
"""Radius (in R_d) where Toomre's Q is imposed (Hernquist 1993: the solar radius 8.5 kpc / 3.5 kpc)."""

GAMMA = 5.0 / 3.0
"""Adiabatic index of the gas (monatomic)."""

# name: (default, dimension, what it is); the dimension picks the conversion.
_PARAMETERS = {
    "halo_mass": (1e11 * u.Msun, MASS, "Hernquist mass M_h of the halo model (infinite extent)"),
    "halo_scale": (10.0 * u.kpc, LENGTH, "Hernquist scale radius a"),
    "halo_rmax": (100.0 * u.kpc, LENGTH, "halo particles are sampled inside this radius"),
    "disk_mass": (5e9 * u.Msun, MASS, "stellar disk mass M_*"),
    "disk_scale": (2.5 * u.kpc, LENGTH, "stellar disk scale length R_d"),
    "disk_height": (0.3 * u.kpc, LENGTH, "stellar sech^2 scale height z_0"),
    "toomre_q": (1.5, DIMENSIONLESS, "Toomre Q of the stars at R = 2.43 R_d"),
    "gas_mass": (1.5e9 * u.Msun, MASS, "gas disk mass M_g (0 with n_gas = 0: no gas)"),
    "gas_scale": (5.0 * u.kpc, LENGTH, "gas disk scale length R_g"),
    "gas_height": (0.1 * u.kpc, LENGTH, "gas sech^2 scale height z_g (fixed)"),
    "gas_temperature": (1e4 * u.K, None, "gas temperature T (kelvin)"),
    "mu": (1.22, DIMENSIONLESS, "mean molecular weight of the gas (1.22: neutral H + He)"),
    "softening": (0.0 * u.kpc, LENGTH, "Plummer softening of the gravity the galaxy will run under"),
    "n_neighbours": (58.0, DIMENSIONLESS, "SPH neighbour number for the initial smoothing-length guess"),
}


# --- analytic profiles ------------------------------------------------------------------------


def hernquist_mass(r, mass: float, a: float) -> np.ndarray:
    """Enclosed mass M(<r) = M r^2 / (r + a)^2 (Hernquist 1990 eq. 3)."""
    r = np.asarray(r, dtype=np.float64)
    return mass * r * r / (r + a) ** 2


def hernquist_sigma_r2(r, mass: float, a: float) -> np.ndarray:
    """Isotropic one-dimensional velocity dispersion squared (Hernquist 1990 eq. 10), G = 1.

    Two large terms cancel at r >> a (relative round-off ~1e-16 (r/a)^4), so
    this is accurate to ~1e-10 out to r ~ 100 a.
    """
    s = np.asarray(r, dtype=np.float64) / a
    return mass / (12.0 * a) * (12.0 * s * (1 + s) ** 3 * np.log1p(1.0 / s)
                                - s / (1 + s) * (25 + 52 * s + 42 * s**2 + 12 * s**3))


# Integral representations of the modified Bessel functions (Abramowitz & Stegun 9.6.19, 9.6.24),
# scaled by e^(-y) (I) and e^(+y) (K) so that their products stay finite at any y:
#   I_n(y) e^-y = (1/pi) int_0^pi exp(y (cos th - 1)) cos(n th) dth,
#   K_n(y) e^y  = int_0^inf exp(-y (cosh t - 1)) cosh(n t) dt.
# Both integrands are even about 0 and negligible at the upper end, so the trapezoid rule
# converges exponentially (checked against the Kepler limit in tests/ic/test_galaxy.py).
_NQ = 513
_TH = np.linspace(0.0, np.pi, _NQ)
_S = np.linspace(0.0, 1.0, _NQ)
_W = np.full(_NQ, 1.0 / (_NQ - 1))
_W[[0, -1]] *= 0.5


def _exp_neg(x):
    """exp(-x), flushed to 0 below e^-600, so that products with it do not underflow either."""
    return np.where(x < 600.0, np.exp(-np.minimum(x, 600.0)), 0.0)


def _bessel_ik_difference(y: np.ndarray) -> np.ndarray:
    """I0(y) K0(y) - I1(y) K1(y) for y > 0 (1-D array), by the quadratures above."""
    y = np.asarray(y, dtype=np.float64)[:, None]
    ei = _exp_neg(y * (1.0 - np.cos(_TH)))
    i0 = ei @ _W
    i1 = (ei * np.cos(_TH)) @ _W
    tmax = np.arccosh(1.0 + 40.0 / y)  # exp(-40) of the integrand's peak is left out
    t = tmax * _S
    ek = np.exp(-y * (np.cosh(t) - 1.0)) * tmax
    k0 = ek @ _W
    k1 = (ek * np.cosh(t)) @ _W
    return i0 * k0 - i1 * k1


def exponential_disk_vc2(R, mass: float, scale: float) -> np.ndarray:
    """Circular speed squared in the midplane of a razor-thin exponential disk (Freeman 1970), G = 1.

    v_c^2 = 4 pi G Sigma_0 R_d y^2 [I0(y) K0(y) - I1(y) K1(y)], y = R / (2 R_d),
    Sigma_0 = M / (2 pi R_d^2) (Binney & Tremaine 2008 eq. 2.165).
    """
    R = np.asarray(R, dtype=np.float64)
    y = np.maximum(R.ravel(), 1e-12 * scale) / (2.0 * scale)
    sigma0 = mass / (2 * np.pi * scale**2)
    return (4 * np.pi * sigma0 * scale * y * y * _bessel_ik_difference(y)).reshape(R.shape)


def _exponential_fraction(x):
    """Mass fraction inside R = x R_d of an exponential disk: 1 - (1 + x) e^-x."""
    return -np.expm1(-x) - x * _exp_neg(x)


def _invert_increasing(func, target: np.ndarray, hi: float) -> np.ndarray:
    """x in [0, hi] with func(x) = target, by bisection (func increasing; 60 halvings: exact to round-off)."""
    lo = np.zeros_like(target)
    up = np.full_like(target, hi)
    for _ in range(60):
        mid = 0.5 * (lo + up)
        below = func(mid) < target
        lo = np.where(below, mid, lo)
        up = np.where(below, up, mid)
    return 0.5 * (lo + up)


# --- the model --------------------------------------------------------------------------------


@dataclass(frozen=True)
class GalaxyModel:
    """The model's parameters in code units (N-body, G = 1), and its midplane rotation curve."""

    halo_mass: float
    halo_scale: float
    halo_rmax: float
    disk_mass: float
    disk_scale: float
    disk_height: float
    toomre_q: float
    gas_mass: float
    gas_scale: float
    gas_height: float
    gas_u: float
    mu: float
    softening: float
    n_neighbours: float

    @property
    def halo_mass_sampled(self) -> float:
        """Mass the halo particles carry: M(< r_max)."""
        return float(hernquist_mass(self.halo_rmax, self.halo_mass, self.halo_scale))

    @property
    def disk_mass_sampled(self) -> float:
        """Mass the star particles carry: the disk's mass inside DISK_CUT R_d."""
        return self.disk_mass * float(_exponential_fraction(DISK_CUT))

    @property
    def gas_mass_sampled(self) -> float:
        """Mass the gas particles carry: the gas disk's mass inside DISK_CUT R_g."""
        return self.gas_mass * float(_exponential_fraction(DISK_CUT))

    def circular_speed2(self, R) -> np.ndarray:
        """v_c^2(R) = R dPhi/dR in the midplane: the Hernquist halo (its sampled part, exact inside
        r_max) plus both disks as razor-thin exponential disks (Freeman 1970)."""
        R = np.asarray(R, dtype=np.float64)
        rh = np.minimum(R, self.halo_rmax)
        vc2 = hernquist_mass(rh, self.halo_mass, self.halo_scale) / np.maximum(R, 1e-300)
        vc2 = vc2 + exponential_disk_vc2(R, self.disk_mass, self.disk_scale)
        if self.gas_mass > 0:
            vc2 = vc2 + exponential_disk_vc2(R, self.gas_mass, self.gas_scale)
        return vc2

    def rotation_tables(self, r_max: float, n: int = 2048):
        """(R, v_c^2, kappa^2) on a logarithmic grid up to ``r_max``.

        kappa^2 = R d(Omega^2)/dR + 4 Omega^2 = (1/R) dv_c^2/dR + 2 v_c^2 / R^2
        (Binney & Tremaine 2008 eq. 3.80), the derivative by second-order
        differences on the grid.
        """
        R = np.geomspace(1e-5 * min(self.disk_scale, self.gas_scale), r_max, n)
        vc2 = self.circular_speed2(R)
        kappa2 = np.gradient(vc2, R) / R + 2 * vc2 / R**2
        return R, vc2, kappa2


# --- the halo's distribution function -----------------------------------------------------------


def _disks(m: GalaxyModel):
    return [(md, rd) for md, rd in ((m.disk_mass, m.disk_scale), (m.gas_mass, m.gas_scale)) if md > 0]


@dataclass(frozen=True)
class HaloDF:
    """Isotropic f(eps) of the Hernquist halo in the spherically averaged total potential (Eddington 1916).

    The potential is the Hernquist halo's (untruncated) plus both disks' mass
    taken as spherical, M_disk(<r) = M_d [1 - (1 + r/R_d) e^(-r/R_d)]. f is
    tabulated in xi = ln(e / (1 - e)), e = eps / Psi_0, with Psi_0 = Psi(0),
    so that both ends (eps -> 0 and the cusp, eps -> Psi_0) are power laws in
    the table; ``f`` interpolates ln f linearly in xi.
    """

    model: GalaxyModel
    psi0: float
    xi: np.ndarray
    e_grid: np.ndarray
    log_f: np.ndarray

    def psi(self, r) -> np.ndarray:
        """Relative potential Psi = -Phi (Hernquist 1990 eq. 5 plus the spherical disks)."""
        m = self.model
        r = np.asarray(r, dtype=np.float64)
        out = m.halo_mass / (r + m.halo_scale)
        for md, rd in _disks(m):
            # Phi = -G M(<r)/r - G int_r^inf dM/r' = -M_d [F(x)/r + e^(-x)/R_d]
            out = out + md * (_exponential_fraction(r / rd) / r + _exp_neg(r / rd) / rd)
        return out

    def depth(self, r) -> np.ndarray:
        """Psi_0 - Psi(r), computed without cancellation near the centre."""
        m = self.model
        r = np.asarray(r, dtype=np.float64)
        out = m.halo_mass * r / (m.halo_scale * (r + m.halo_scale))
        for md, rd in _disks(m):
            x = r / rd
            out = out + md / rd * (-np.expm1(-x) - _exponential_fraction(x) / x)
        return out

    def f(self, e, one_minus_e) -> np.ndarray:
        """f at e = eps / Psi_0 in (0, 1); give 1 - e too, for accuracy near the centre."""
        return np.exp(np.interp(np.log(e) - np.log(one_minus_e), self.xi, self.log_f))


def _halo_profile_terms(m: GalaxyModel, r: np.ndarray):
    """rho_h, rho_h', rho_h'' (Hernquist 1990 eq. 2) and Psi', Psi'' of the total spherical potential."""
    M, a = m.halo_mass, m.halo_scale
    rho = M * a / (2 * np.pi * r * (r + a) ** 3)
    c = 1.0 / r + 3.0 / (r + a)
    drho = -rho * c
    d2rho = rho * (c * c + 1.0 / r**2 + 3.0 / (r + a) ** 2)
    mass = hernquist_mass(r, M, a)
    dmass = 2 * M * a * r / (r + a) ** 3
    for md, rd in _disks(m):
        x = r / rd
        mass = mass + md * _exponential_fraction(x)
        dmass = dmass + md * x * _exp_neg(x) / rd
    dpsi = -mass / r**2
    d2psi = -dmass / r**2 + 2 * mass / r**3
    return rho, drho, d2rho, dpsi, d2psi


def halo_df(m: GalaxyModel, n_e: int = 801, n_tau: int = 800) -> HaloDF:
    """The halo's isotropic distribution function by Eddington's formula (BT08 eq. 4.46b):

        f(eps) = 1 / (sqrt(8) pi^2) int_0^eps d^2rho/dPsi^2 dPsi / sqrt(eps - Psi)

    (the boundary term (drho/dPsi)_0 / sqrt(eps) vanishes: rho ~ Psi^4 far
    out). With h = drho/dPsi = rho'/Psi' as a function of r, d^2rho/dPsi^2
    dPsi = h'(r) dr, and the substitution r = r_eps exp(tau^2), where
    Psi(r_eps) = eps, removes the inverse square root: the tau integral
    (midpoint rule, tau^2 up to ln 1e6) has a smooth integrand.
    """
    probe = HaloDF(m, 0.0, np.empty(0), np.empty(0), np.empty(0))
    psi0 = m.halo_mass / m.halo_scale + sum(md / rd for md, rd in _disks(m))
    xi = np.linspace(-25.0, 25.0, n_e)
    e = 1.0 / (1.0 + np.exp(-xi))
    ome = 1.0 / (1.0 + np.exp(xi))
    # r_eps by bisection in ln r: Psi(r) > eps (or, near the centre, depth(r) < Psi_0 (1 - e)).
    lo = np.full(n_e, np.log(1e-16 * m.halo_scale))
    hi = np.full(n_e, np.log(1e16 * m.halo_scale))
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        rm = np.exp(mid)
        inside = np.where(e < 0.5, probe.psi(rm) > e * psi0, probe.depth(rm) < ome * psi0)
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    r_eps = np.exp(0.5 * (lo + hi))
    tau_max = np.sqrt(np.log(1e6))
    tau = (np.arange(n_tau) + 0.5) * (tau_max / n_tau)
    r = r_eps[:, None] * np.exp(tau * tau)
    _, drho, d2rho, dpsi, d2psi = _halo_profile_terms(m, r)
    dh = (d2rho * dpsi - drho * d2psi) / dpsi**2
    gap = np.where((e < 0.5)[:, None], e[:, None] * psi0 - probe.psi(r), probe.depth(r) - ome[:, None] * psi0)
    integrand = -dh * r * 2 * tau / np.sqrt(gap)
    f = integrand.sum(axis=1) * (tau_max / n_tau) / (np.sqrt(8.0) * np.pi**2)
    return HaloDF(m, psi0, xi, e, np.log(f))


@dataclass(frozen=True)
class Galaxy:
    """The three particle sets of a galaxy and the model they sample."""

    halo: Particles
    stars: Particles
    gas: Particles
    model: GalaxyModel
    converter: NBodyUnits


def _count(name: str, n, minimum: int) -> int:
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < minimum:
        raise ParticleError(f"galaxy: {name} must be an integer >= {minimum}, got {n!r}")
    return int(n)


def galaxy_model(converter: NBodyUnits | None = None, **model) -> GalaxyModel:
    """The model in code units from the defaults overridden by ``model`` (Quantities or plain
    numbers in N-body units; the temperature in kelvin)."""
    conv = DEFAULT_CONVERTER if converter is None else converter
    if not isinstance(conv, NBodyUnits):
        raise ParameterError("galaxy: converter must come from codes.nbody_units(...), "
                             f"got {type(conv).__name__}")
    unknown = sorted(set(model) - set(_PARAMETERS))
    if unknown:
        raise ParameterError(f"galaxy: unknown model parameter(s) {unknown}; known: {sorted(_PARAMETERS)}")
    values = {}
    for name, (default, dim, doc) in _PARAMETERS.items():
        given = model.get(name, default)
        field = f"galaxy.{name}"
        if dim is None:  # temperature: a Quantity in K or a number of kelvin
            try:
                value = float(u.Quantity(given, u.K).value)
            except (u.UnitsError, TypeError, ValueError) as exc:
                raise UnitError(f"{field}: expected a temperature (e.g. 1e4 * u.K), got {given!r}") from exc
        else:
            value = to_code(given, dim, conv, field)
            if np.ndim(value) != 0:
                raise ParameterError(f"{field} must be a single number, got shape {np.shape(value)}")
            value = float(value)
        zero_ok = name in ("gas_mass", "softening")
        if not np.isfinite(value) or value < 0 or (value == 0 and not zero_ok):
            raise ParameterError(f"{field} ({doc}) must be finite and {'>= 0' if zero_ok else '> 0'}, "
                                 f"got {given!r}")
        values[name] = value
    # u = k T / ((gamma - 1) mu m_p): ideal monatomic gas
    u_si = const.k_B.si.value * values.pop("gas_temperature") / ((GAMMA - 1) * values["mu"] * const.m_p.si.value)
    values["gas_u"] = float(u_si / conv.scale_si(SPECIFIC_ENERGY))
    return GalaxyModel(**{f.name: values[f.name] for f in fields(GalaxyModel)})


def _quiet_uniform(rng, n: int) -> np.ndarray:
    """n numbers in [0, 1), one in each interval [i/n, (i+1)/n), in random order: stratified
    ("quiet", Sellwood 1983) sampling, so a profile drawn by inverting its cumulative mass holds the
    model's enclosed mass to one particle at every radius instead of to sqrt(n)."""
    return (rng.permutation(n) + rng.uniform(0.0, 1.0, n)) / n


def _isotropic(rng, n: int) -> np.ndarray:
    z = rng.uniform(-1.0, 1.0, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def _halo_speeds(rng, r: np.ndarray, df: HaloDF) -> np.ndarray:
    """Speeds at radii ``r`` from p(v) ~ v^2 f(Psi(r) - v^2/2) on [0, v_esc], by rejection.

    In w = v / v_esc, e = eps / Psi_0 = (Psi / Psi_0) (1 - w^2). The envelope
    at a particle is the maximum of w^2 f_env over w at the next tabulated Psi
    above its own, where f_env (the running maximum of f over e) rises with e,
    so it bounds w^2 f there; 10% covers the maximum's discretisation in w.
    """
    psi, depth = df.psi(r), df.depth(r)
    w2 = np.geomspace(1e-16, 1.0, 2001)[:-1]  # w = 1 (eps = 0) has f = 0
    e_grid = df.e_grid[:, None]
    env = np.maximum.accumulate(df.log_f)
    xi = np.log(e_grid * (1.0 - w2)) - np.log1p(-e_grid + e_grid * w2)
    table = (w2 * np.exp(np.interp(xi, df.xi, env, left=-np.inf))).max(axis=1)
    k = np.minimum(np.searchsorted(df.xi, np.log(psi / depth)), len(df.xi) - 1)
    bound = 1.1 * table[k]
    w = np.empty(len(r))
    todo = np.arange(len(r))
    while todo.size:
        wt = rng.uniform(0.0, 1.0, todo.size)
        yt = rng.uniform(0.0, 1.0, todo.size) * bound[todo]
        e = psi[todo] * (1.0 - wt * wt) / df.psi0
        ome = (depth[todo] + psi[todo] * wt * wt) / df.psi0
        ok = yt < wt * wt * df.f(e, ome)
        w[todo[ok]] = wt[ok]
        todo = todo[~ok]
    return w * np.sqrt(2.0 * psi)


def _sample_halo(rng, n: int, m: GalaxyModel):
    a = m.halo_scale
    # Radii: invert M(<r)/M = (r / (r + a))^2 (Hernquist 1990 eq. 3) below the cut.
    xcut = (m.halo_rmax / (m.halo_rmax + a)) ** 2
    sq = np.sqrt(xcut * _quiet_uniform(rng, n))
    r = a * sq / (1.0 - sq)
    pos = r[:, None] * _isotropic(rng, n)
    vel = _halo_speeds(rng, r, halo_df(m))[:, None] * _isotropic(rng, n)
    return pos, vel


def _sample_disk(rng, n: int, scale: float, height: float):
    """Positions of an exponential disk with a sech^2(z / z_0) profile, and their R."""
    target = float(_exponential_fraction(DISK_CUT)) * _quiet_uniform(rng, n)
    R = scale * _invert_increasing(_exponential_fraction, target, DISK_CUT)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    # sech^2: the cumulative fraction is (1 + tanh(z / z_0)) / 2
    t = np.clip(2.0 * _quiet_uniform(rng, n) - 1.0, -1.0 + 1e-15, 1.0 - 1e-15)
    z = height * np.arctanh(t)
    pos = np.stack([R * np.cos(phi), R * np.sin(phi), z], axis=1)
    return pos, R, phi


def _rotation_of_particles(pos: np.ndarray, mass: np.ndarray, m: GalaxyModel, n_R: int = 64, n_z: int = 12,
                           n_phi: int = 16):
    """v_c^2(R, |z|) = -R a_R of the particles ``(pos, mass)``, averaged over azimuth and +-z, as a
    function that interpolates it bilinearly in (ln R, |z|).

    The field is a Barnes-Hut tree's (theta = 0.5, quadrupoles) softened by ``m.softening``, on a
    grid of n_R radii (logarithmic, 0.01 to 10.1 disk scale lengths) by n_z heights (up to 6 scale
    heights, denser near the plane), n_phi azimuths at each.
    """
    scales = (m.disk_scale, m.gas_scale) if m.gas_mass > 0 else (m.disk_scale,)
    heights = (m.disk_height, m.gas_height) if m.gas_mass > 0 else (m.disk_height,)
    R = np.geomspace(0.01 * min(scales), 1.01 * DISK_CUT * max(scales), n_R)
    z = 6.0 * max(heights) * np.linspace(0.0, 1.0, n_z) ** 2
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    RR, ZZ, PP, SS = np.meshgrid(R, z, phi, (1.0, -1.0), indexing="ij")
    points = np.stack([RR * np.cos(PP), RR * np.sin(PP), SS * ZZ], axis=-1).reshape(-1, 3)
    acc = TreeField(pos, mass, m.softening, theta=0.5).field_at(points, m.softening).acceleration
    a_R = (acc[:, 0] * np.cos(PP.ravel()) + acc[:, 1] * np.sin(PP.ravel())).reshape(RR.shape).mean(axis=(2, 3))
    table = -R[:, None] * a_R
    lnR = np.log(R)

    def vc2(Rp, zp):
        u = np.clip(np.log(np.maximum(Rp, R[0])), lnR[0], lnR[-1])
        i = np.clip(np.searchsorted(lnR, u) - 1, 0, n_R - 2)
        fu = (u - lnR[i]) / (lnR[i + 1] - lnR[i])
        w = np.clip(np.abs(zp), 0.0, z[-1])
        j = np.clip(np.searchsorted(z, w) - 1, 0, n_z - 2)
        fw = (w - z[j]) / (z[j + 1] - z[j])
        return ((1 - fu) * ((1 - fw) * table[i, j] + fw * table[i, j + 1])
                + fu * ((1 - fw) * table[i + 1, j] + fw * table[i + 1, j + 1]))

    return vc2


def _cylindrical_to_cartesian(phi, v_R, v_phi, v_z):
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([v_R * c - v_phi * s, v_R * s + v_phi * c, v_z], axis=1)


def galaxy(n_halo: int, n_disk: int, n_gas: int, *, seed: int | None = 0, converter: NBodyUnits | None = None,
           **model) -> Galaxy:
    """A disk galaxy in equilibrium: ``n_halo`` dark-matter, ``n_disk`` star and ``n_gas`` gas particles.

    ``model`` overrides the defaults of the module docstring (names in
    ``codes.ic.galaxy._PARAMETERS``: halo_mass, halo_scale, halo_rmax,
    disk_mass, disk_scale, disk_height, toomre_q, gas_mass, gas_scale,
    gas_height, gas_temperature, mu, softening, n_neighbours), as astropy
    Quantities or plain numbers in N-body units of ``converter`` (default
    1e10 Msun, 1 kpc). ``softening`` is the Plummer softening of the gravity
    code the galaxy will run under (default 0): the disks' rotation balances
    that softened force. ``n_gas = 0`` with ``gas_mass = 0`` makes a gas-free
    galaxy.

    Particle masses: the default model has 8.26e10 Msun of halo and 5e9 Msun
    of stars, so ``n_halo = 16.5 n_disk`` gives equal dark and star particle
    masses, the ideal; dark particles heavier than the stars heat the disk by
    their encounters (Lacey & Ostriker 1985), so keep m_dark / m_star below
    ~5-10 (the equilibrium test runs 30000 + 4000: 2.2). Gas particles of the
    default model are 1.5 / 5 of the star mass for n_gas = n_disk.

    Returns a :class:`Galaxy` (halo, stars, gas, model, converter); the sets
    carry the converter, so their values read out in physical units.
    """
    n_halo = _count("n_halo", n_halo, 1)
    n_disk = _count("n_disk", n_disk, 1)
    n_gas = _count("n_gas", n_gas, 0)
    conv = DEFAULT_CONVERTER if converter is None else converter
    m = galaxy_model(conv, **model)
    if (n_gas == 0) != (m.gas_mass == 0):
        raise ParameterError(f"galaxy: n_gas = {n_gas} with gas_mass = {m.gas_mass} (code units); "
                             "give both as 0 for a gas-free galaxy, or both > 0")
    rng = np.random.default_rng(checks.seed("galaxy", seed))
    # Each component is drawn as ceil(n/2) particles and their mirror images (-x, -v), which keep a
    # rotating disk rotating: the halo's and disks' centres then coincide exactly (a plain sample's
    # density centre is off by its noise, ~ r_half / sqrt(n), and the disk would oscillate through
    # the halo), and the first moments vanish.
    kh, kd, kg = (n_halo + 1) // 2, (n_disk + 1) // 2, (n_gas + 1) // 2

    def mirror(a, n):
        return np.concatenate([a, -a])[:n]

    h_pos, h_vel = _sample_halo(rng, kh, m)
    s_pos, R, phi = _sample_disk(rng, kd, m.disk_scale, m.disk_height)
    g_pos, Rg, phig = _sample_disk(rng, kg, m.gas_scale, m.gas_height)

    # The radial force the disks' particles feel, from all particles (so it includes the disks'
    # thickness, the height of each particle and the softening), averaged over azimuth.
    vc2_at = _rotation_of_particles(
        np.concatenate([mirror(h_pos, n_halo), mirror(s_pos, n_disk), mirror(g_pos, n_gas)]),
        np.concatenate([np.full(n_halo, m.halo_mass_sampled / n_halo), np.full(n_disk, m.disk_mass_sampled / n_disk),
                        np.full(n_gas, m.gas_mass_sampled / max(n_gas, 1))]), m)
    # kappa and Omega, for the shape of the velocity ellipsoid, from the analytic midplane curve.
    R_tab, vc2_tab, kappa2_tab = m.rotation_tables(1.01 * DISK_CUT * max(m.disk_scale, m.gas_scale))
    lnR_tab = np.log(R_tab)

    def midplane(R):
        lnR = np.log(np.maximum(R, R_tab[0]))
        return np.interp(lnR, lnR_tab, vc2_tab), np.interp(lnR, lnR_tab, kappa2_tab)

    # Stellar disk (Hernquist 1993; Springel, Di Matteo & Hernquist 2005).
    sigma0 = m.disk_mass / (2 * np.pi * m.disk_scale**2)
    Sigma = sigma0 * np.exp(-R / m.disk_scale)
    vc2_mid, kappa2 = midplane(R)
    # Isothermal sheet with rho ~ sech^2(z / z_0): sigma_z^2 = pi G Sigma z_0 (Spitzer 1942).
    sz2 = np.pi * Sigma * m.disk_height
    # sigma_R^2 ~ Sigma, normalised so that Q = sigma_R kappa / (3.36 G Sigma) (Toomre 1964)
    # equals toomre_q at R = Q_RADIUS R_d.
    Sigma_q = sigma0 * np.exp(-Q_RADIUS)
    sR2_q = (3.36 * m.toomre_q * Sigma_q) ** 2 / midplane(np.array([Q_RADIUS * m.disk_scale]))[1][0]
    sR2 = sR2_q * Sigma / Sigma_q
    # Epicyclic approximation: sigma_phi^2 = sigma_R^2 kappa^2 / (4 Omega^2) (BT08 eq. 3.100).
    ratio = kappa2 * np.maximum(R, R_tab[0]) ** 2 / (4 * vc2_mid)
    sphi2 = sR2 * ratio
    # Asymmetric drift from the radial Jeans equation with rho sigma_R^2 ~ Sigma^2 ~ exp(-2R/R_d)
    # (BT08 eq. 4.228; Hernquist 1993): v_phi^2 = v_c^2 + sigma_R^2 (1 - kappa^2/(4 Omega^2) - 2R/R_d),
    # v_c^2 = R dPhi/dR at the particle, clipped at 0 near the centre, where the disk is too hot for it.
    vphi_mean = np.sqrt(np.maximum(vc2_at(R, s_pos[:, 2]) + sR2 * (1 - ratio - 2 * R / m.disk_scale), 0.0))
    s_vel = _cylindrical_to_cartesian(phi,
                                      rng.normal(size=kd) * np.sqrt(sR2),
                                      vphi_mean + rng.normal(size=kd) * np.sqrt(sphi2),
                                      rng.normal(size=kd) * np.sqrt(sz2))

    # Gas disk: isothermal (u fixed), so P = (gamma - 1) rho u and, at fixed z_g,
    # (R / rho) dP/dR = -(gamma - 1) u R / R_g: v_phi^2 = v_c^2 - (gamma - 1) u R / R_g.
    vphig = np.sqrt(np.maximum(vc2_at(Rg, g_pos[:, 2]) - (GAMMA - 1) * m.gas_u * Rg / m.gas_scale, 0.0))
    g_vel = _cylindrical_to_cartesian(phig, np.zeros(kg), vphig, np.zeros(kg))
    sigma0g = m.gas_mass / (2 * np.pi * m.gas_scale**2)
    rho = sigma0g * np.exp(-Rg / m.gas_scale) / (2 * m.gas_height) / np.cosh(g_pos[:, 2] / m.gas_height) ** 2
    g_h = smoothing_guess(m.gas_mass_sampled / max(n_gas, 1), rho, m.n_neighbours)

    def make(n, kind, total, pos, vel, **extra):
        """n particles of mass total / n: the drawn ones and their mirror images, in their
        centre-of-mass frame (which moves them only for odd n, by the unpaired particle)."""
        pos, vel = mirror(pos, n), mirror(vel, n)
        if n:
            pos = pos - pos.mean(axis=0)
            vel = vel - vel.mean(axis=0)
        extra = {k: np.concatenate([v, v])[:n] for k, v in extra.items()}
        return Particles(n, converter=conv, fields=("type", *extra), mass=np.full(n, total / max(n, 1)),
                         position=pos, velocity=vel, type=np.full(n, kind), **extra)

    return Galaxy(halo=make(n_halo, 1, m.halo_mass_sampled, h_pos, h_vel),
                  stars=make(n_disk, 4, m.disk_mass_sampled, s_pos, s_vel),
                  gas=make(n_gas, 0, m.gas_mass_sampled, g_pos, g_vel, u=np.full(kg, m.gas_u), h=g_h),
                  model=m, converter=conv)
