"""Radiative cooling, integrated exactly with Townsend's (2009) scheme (docs/sph.md, "Cooling").

At fixed density over a step the gas cools as

    du/dt = -n_H^2 Lambda(T) / rho,  n_H = X rho / m_H,  T = (gamma - 1) mu m_H u / k_B,

that is dT/dt = -C rho Lambda(T) with C = (gamma - 1) mu X^2 / (k_B m_H) (cgs), for
a cooling function Lambda(T) (erg cm^3 s^-1, normalised to the volume rate
n_H^2 Lambda) that is a power law on each segment between nodes T_k:
Lambda = Lambda_k (T / T_k)^alpha_k. Townsend (2009, ApJS 181, 391; "exact
integration scheme", sec. 2.2) defines the temporal evolution function

    Y(T) = (Lambda_N / T_N) int_T^{T_N} dT' / Lambda(T')          (eq. 24)

with the top node as reference, so that Y(T(t)) = Y(T_0) + t / t_cool,N with
t_cool,N = T_N / (C rho Lambda_N) (eq. 25): the update is exact for any step.
On segment k (eq. 26, and its alpha = 1 limit with the logarithm)

    Y(T) = Y_k - c_k phi_k(ln(T / T_k)),  c_k = (Lambda_N / Lambda_k)(T_k / T_N),
    phi_k(x) = expm1((1 - alpha_k) x) / (1 - alpha_k)   (= x for alpha_k = 1),

and its inverse (eq. 26 solved for T, written the same way) is
T = T_k exp(x), x = log1p((1 - alpha_k) z) / (1 - alpha_k) (= z for alpha_k = 1),
z = (Y_k - Y) / c_k. Written with expm1/log1p the two branches join smoothly as
alpha_k -> 1. Inside the start segment the same equations are counted from
T_0 itself, ln(T / T_0) = phi_k^-1(-dt / t_cool(T_0)), so a step that stays in
its segment (always, for a single power law) is exact to round-off whatever
the size of Y elsewhere; only steps that cross nodes go through the node values Y_k.

Below the floor T_floor (the first node) Lambda = 0: gas never cools below it,
and gas that starts below it does not cool. Above the top node the top
segment's power law continues.

Mean molecular weight: one constant ``mu`` (default 0.59, ionised solar gas).
Townsend's scheme needs T(u) monotone, and with a constant mu it is linear and
exact. Neutral gas (T < 1e4 K, mu ~ 1.22 in truth) is then given a temperature
~2x below its true one for the same u; set ``mu = 1.22`` for runs of cold gas only.
"""

from __future__ import annotations

import astropy.constants as const
import astropy.units as u
import numpy as np

from .. import checks
from ..errors import ParameterError, UnitError
from ..units import DENSITY, SPECIFIC_ENERGY, NBodyUnits

__all__ = ["DEFAULT_LOG_LAMBDA", "DEFAULT_LOG_T", "Cooling", "CoolingTable"]

# Default table: log10 T [K], log10 Lambda [erg cm^3 s^-1] (volume rate n_H^2 Lambda),
# solar metallicity. Our own nodes read off the published curves' shape, an
# approximate fit good to ~a factor 2, not a copy of anybody's table:
# * 10 K - 1e4 K: the Koyama & Inutsuka (2002, ApJ 564, L97, eq. 4) fit to
#   Dalgarno & McCray (1972)-type fine-structure (C+, O) and metastable-line
#   cooling, Lambda = 2e-26 [1e7 exp(-1.184e5 / (T + 1000)) + 1.4e-2 sqrt(T)
#   exp(-92 / T)], evaluated at the nodes and rounded;
# * 1e4 K - 1e9 K: Sutherland & Dopita (1993, ApJS 88, 253) collisional-
#   ionisation-equilibrium cooling for [Fe/H] = 0: the H peak (1.6-2e4 K), the
#   C/O peak (~2e5 K, ~7e-22), the Fe bump (~1e6 K), the minimum near 3e7 K and
#   bremsstrahlung (Lambda ~ T^0.5) above ~1e8 K, which the top segment continues.
DEFAULT_LOG_T = np.array([
    1.0, 1.3, 1.5, 1.7, 2.0, 2.5, 3.0, 3.5, 3.7, 3.9,  # Koyama & Inutsuka (2002) fit
    4.0, 4.1, 4.2, 4.3, 4.5, 4.7, 5.0, 5.35, 5.6, 5.8, 6.0, 6.3, 6.6, 7.0, 7.4, 7.8, 8.0, 8.5, 9.0,  # SD93 CIE
])
DEFAULT_LOG_LAMBDA = np.array([
    -31.05, -28.9, -28.15, -27.5, -26.95, -26.43, -26.1, -25.82, -25.7, -24.4,
    -23.4, -22.3, -21.8, -21.7, -21.85, -21.6, -21.25, -21.15, -21.45, -21.75, -21.7, -21.9, -22.3, -22.6,
    -22.75, -22.7, -22.65, -22.4, -22.15,
])

_K_B = const.k_B.cgs.value  # erg / K
_M_H = (const.m_p + const.m_e).cgs.value  # g, the hydrogen atom


def _as_kelvin(v, name):
    if isinstance(v, u.Quantity):
        try:
            return np.asarray(v.to_value(u.K, equivalencies=u.temperature()), dtype=np.float64)
        except u.UnitConversionError:
            raise UnitError(f"Cooling: {name} has unit {v.unit}; expected a temperature (K)") from None
    return checks.numbers("Cooling", name, v)


def _as_lambda(v, name):
    unit = u.erg * u.cm**3 / u.s
    if isinstance(v, u.Quantity):
        try:
            return np.asarray(v.to_value(unit), dtype=np.float64)
        except u.UnitConversionError:
            raise UnitError(f"Cooling: {name} has unit {v.unit}; expected erg cm^3 / s") from None
    return checks.numbers("Cooling", name, v)


def _phi(x, one_minus_alpha):
    """expm1((1 - alpha) x) / (1 - alpha), x at alpha = 1 (Townsend eq. 26 in one form)."""
    s = np.where(one_minus_alpha == 0.0, 1.0, one_minus_alpha)
    return np.where(one_minus_alpha == 0.0, x, np.expm1(s * x) / s)


def _phi_inverse(z, one_minus_alpha):
    """The x with phi(x) = z: log1p((1 - alpha) z) / (1 - alpha), z at alpha = 1."""
    s = np.where(one_minus_alpha == 0.0, 1.0, one_minus_alpha)
    arg = np.maximum(s * z, -1.0 + 1e-16)  # only rounding can reach -1 (z below the segment's end)
    return np.where(one_minus_alpha == 0.0, z, np.log1p(arg) / s)


class CoolingTable:
    """A piecewise power-law Lambda(T) and Townsend's Y(T), in physical units (K, erg cm^3 s^-1, cgs).

    ``T_nodes`` strictly increasing, > 0; ``Lambda_nodes`` > 0 at every node.
    The first node is the floor (Lambda = 0 below it); above the last node the
    last segment's power law continues.
    """

    def __init__(self, T_nodes, Lambda_nodes):
        T = _as_kelvin(T_nodes, "T_nodes")
        L = _as_lambda(Lambda_nodes, "Lambda_nodes")
        if T.ndim != 1 or L.shape != T.shape or len(T) < 2:
            raise ParameterError(f"Cooling: T_nodes and Lambda_nodes must be 1-d of one length >= 2, got shapes "
                                 f"{T.shape} and {L.shape}")
        if not (np.isfinite(T).all() and np.isfinite(L).all()) or T.min() <= 0 or L.min() <= 0:
            raise ParameterError("Cooling: T_nodes and Lambda_nodes must be finite and > 0 (a power law per "
                                 "segment needs Lambda > 0 at every node; Lambda = 0 below the first node)")
        if np.any(np.diff(T) <= 0):
            raise ParameterError("Cooling: T_nodes must be strictly increasing")
        self.T = T
        self.Lambda = L
        lnT = np.log(T)
        self._lnT = lnT
        self.alpha = np.diff(np.log(L)) / np.diff(lnT)  # slope of segment k = [T_k, T_k+1]
        self._oma = 1.0 - self.alpha
        self._oma[np.abs(self._oma) < 1e-12] = 0.0  # the log branch of eq. 26
        # c_k = (Lambda_N / Lambda_k)(T_k / T_N), reference node N = the top one (Townsend eq. 24)
        self._c = (L[-1] / L[:-1]) * (T[:-1] / T[-1])
        width = self._c * _phi(np.diff(lnT), self._oma)  # Y_k - Y_k+1
        self.Y = np.concatenate([np.cumsum(width[::-1])[::-1], [0.0]])  # Y at the nodes, Y_N = 0

    @property
    def T_floor(self) -> float:
        return float(self.T[0])

    def _segment(self, T):
        return np.clip(np.searchsorted(self.T, T, side="right") - 1, 0, len(self.T) - 2)

    def cooling_function(self, T) -> np.ndarray:
        """Lambda(T) in erg cm^3 s^-1 (0 below the floor)."""
        T = np.asarray(T, dtype=np.float64)
        inside = T >= self.T[0]
        Ts = np.where(inside, T, self.T[0])
        k = self._segment(Ts)
        return np.where(inside, self.Lambda[k] * np.exp(self.alpha[k] * (np.log(Ts) - self._lnT[k])), 0.0)

    def evolve(self, T, s) -> np.ndarray:
        """T after cooling for s = dt / t_cool,N (Townsend eq. 25: Y(T_new) = Y(T) + s), exact.

        Vectorised over T and s (broadcast). Never above T, never below the floor;
        T below the floor is returned unchanged.
        """
        T, s = np.broadcast_arrays(np.asarray(T, dtype=np.float64), np.asarray(s, dtype=np.float64))
        below = ~(T > self.T[0])  # also NaN-safe: such T is returned as given
        Ts = np.where(below, self.T[0], T)
        k0 = self._segment(Ts)
        x0 = np.log(Ts) - self._lnT[k0]
        oma0 = self._oma[k0]
        # Inside the start segment, counted from T0 itself: with tau0 = t_cool(T0) / t_cool,N
        # = c_k0 (T0 / T_k0)^(1 - alpha) and sigma = s / tau0 = dt / t_cool(T0), eq. 26 gives
        # ln(T / T0) = phi^-1(-sigma), and the lower node is reached at sigma = D0 = -phi(-x0).
        tau0 = self._c[k0] * np.exp(oma0 * x0)
        D0 = -_phi(-x0, oma0)
        sigma = s / tau0
        T_in = Ts * np.exp(_phi_inverse(-np.minimum(sigma, D0), oma0))
        rem = tau0 * (D0 - sigma)  # Y_k0 - Y_new
        # below the start segment: segment k of Y_new (Y_k+1 < Y_new <= Y_k; Y falls along the
        # nodes), T = T_k exp(phi^-1(z)) from its lower node with z = (Y_k - Y_new) / c_k
        y_new = self.Y[k0] - rem
        k = np.minimum(np.clip(np.searchsorted(-self.Y, -y_new, side="right") - 1, 0, len(self.T) - 2), k0)
        z = np.clip(((self.Y[k] - self.Y[k0]) + rem) / self._c[k], 0.0, None)
        T_out = self.T[k] * np.exp(_phi_inverse(z, self._oma[k]))
        floor = (self.Y[0] - self.Y[k0]) + rem <= 0  # Y_new >= Y_0: the floor is reached
        T_new = np.where(floor, self.T[0], np.clip(np.where(sigma < D0, T_in, T_out), self.T[0], Ts))
        return np.where(below, T, np.where(s > 0, T_new, Ts))


class Cooling:
    """Radiative cooling of SPH gas in code units: ``u_new = cooling(u, rho, dt)``.

    Built from a converter (``codes.units.nbody_units``): all factors from code
    units to K, g cm^-3 and s are taken here, once, so a call is float64 NumPy
    only. ``T_nodes`` (K) and ``Lambda_nodes`` (erg cm^3 s^-1; Quantities or
    plain numbers in those units) default to the solar-metallicity table of
    this module (Sutherland & Dopita 1993 above 1e4 K, Koyama & Inutsuka 2002
    below; ~factor 2). ``T_floor`` (default: the first node, 10 K for the
    default table) may cut the table higher. ``mu`` is one constant mean
    molecular weight, ``X`` the hydrogen mass fraction, ``gamma`` must equal
    the SPH code's.
    """

    def __init__(self, converter, T_nodes=None, Lambda_nodes=None, *, T_floor=None, mu: float = 0.59,
                 X: float = 0.7, gamma: float = 5.0 / 3.0):
        if not isinstance(converter, NBodyUnits):
            raise UnitError("Cooling: converter must come from codes.units.nbody_units(...) (cooling needs physical "
                            f"units to convert u to K and rho to g/cm^3), got {type(converter).__name__}")
        if (T_nodes is None) != (Lambda_nodes is None):
            raise ParameterError("Cooling: give both T_nodes and Lambda_nodes, or neither (the default table)")
        if T_nodes is None:
            T_nodes, Lambda_nodes = 10.0**DEFAULT_LOG_T, 10.0**DEFAULT_LOG_LAMBDA
        mu, X, gamma = (checks.real_scalar("Cooling", k, v) for k, v in (("mu", mu), ("X", X), ("gamma", gamma)))
        for name, v, ok in (("mu", mu, mu > 0), ("X", X, 0 < X <= 1), ("gamma", gamma, gamma > 1)):
            if not ok:
                raise ParameterError(f"Cooling: {name} = {v} is out of range (mu > 0, 0 < X <= 1, gamma > 1)")
        table = CoolingTable(T_nodes, Lambda_nodes)
        if T_floor is not None:
            table = _cut_at_floor(table, float(_as_kelvin(T_floor, "T_floor")))
        self.table = table
        self.converter = converter
        self.mu, self.X, self.gamma = float(mu), float(X), float(gamma)
        # T = (gamma - 1) mu m_H u / k_B with u in cgs (1 m^2/s^2 = 1e4 cm^2/s^2)
        self._kelvin_per_u = (gamma - 1.0) * mu * _M_H / _K_B * converter.scale_si(SPECIFIC_ENERGY) * 1e4
        rho_cgs = converter.scale_si(DENSITY) * 1e-3  # 1 kg/m^3 = 1e-3 g/cm^3
        C = (gamma - 1.0) * mu * X**2 / (_K_B * _M_H)  # dT/dt = -C rho Lambda(T)
        # s = dt / t_cool,N = dt C rho Lambda_N / T_N (Townsend eq. 25), per code rho and code dt
        self._s_per_rho_dt = converter.time_si * C * rho_cgs * table.Lambda[-1] / table.T[-1]
        self._nH_per_rho = X * rho_cgs / _M_H

    @property
    def T_floor(self) -> float:
        """The floor temperature in K."""
        return self.table.T_floor

    def temperature(self, u) -> np.ndarray:
        """T in K of code-unit specific energy u."""
        return np.asarray(u, dtype=np.float64) * self._kelvin_per_u

    def specific_energy(self, T) -> np.ndarray:
        """Code-unit u of temperature T (K, or a Quantity)."""
        return _as_kelvin(T, "T") / self._kelvin_per_u

    def hydrogen_density(self, rho) -> np.ndarray:
        """n_H in cm^-3 of code-unit mass density rho."""
        return np.asarray(rho, dtype=np.float64) * self._nH_per_rho

    def cooling_time(self, u, rho) -> np.ndarray:
        """t_cool = u / |du/dt| in code time (inf at and below the floor)."""
        T = self.temperature(u)
        lam = self.table.cooling_function(T)
        t_ref = 1.0 / (self._s_per_rho_dt * np.asarray(rho, dtype=np.float64))  # t_cool,N (Townsend eq. 25)
        ratio = T * self.table.Lambda[-1] / (np.where(lam > 0, lam, 1.0) * self.table.T[-1])
        return np.where(lam > 0, ratio * t_ref, np.inf)

    def __call__(self, u, rho, dt) -> np.ndarray:
        """u after cooling for dt at fixed density rho (code units; arrays broadcast), exact.

        Never above u, never below the floor's u; u below the floor, and dt = 0,
        give u back unchanged (bit for bit).
        """
        u = np.asarray(u, dtype=np.float64)
        T = u * self._kelvin_per_u
        s = self._s_per_rho_dt * np.asarray(rho, dtype=np.float64) * np.asarray(dt, dtype=np.float64)
        T_new = self.table.evolve(T, s)
        u_floor = self.table.T_floor / self._kelvin_per_u
        u_new = np.maximum(T_new / self._kelvin_per_u, u_floor)
        return np.where(T_new < T, np.minimum(u_new, u), u)

    def __repr__(self) -> str:
        t = self.table
        return (f"Cooling({len(t.T)} nodes {t.T[0]:.3g}-{t.T[-1]:.3g} K, floor {t.T_floor:.3g} K, mu={self.mu}, "
                f"X={self.X}, gamma={self.gamma:.6g})")


def _cut_at_floor(table: CoolingTable, T_floor: float) -> CoolingTable:
    """The table with Lambda = 0 below T_floor (a node is put at the floor on its segment's power law)."""
    if not (np.isfinite(T_floor) and table.T[0] <= T_floor < table.T[-1]):
        raise ParameterError(f"Cooling: T_floor = {T_floor} K must lie within the table's nodes "
                             f"[{table.T[0]:.6g}, {table.T[-1]:.6g}) K")
    keep = table.T > T_floor
    T = np.concatenate([[T_floor], table.T[keep]])
    return CoolingTable(T, np.concatenate([table.cooling_function(T_floor)[None], table.Lambda[keep]]))
