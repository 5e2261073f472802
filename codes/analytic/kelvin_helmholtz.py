"""The Kelvin-Helmholtz test of McNally, Lyra & Passy (2012, ApJS 201, 18): profile, mode amplitude, growth rate.

**Set-up** (their sec. 3, eqs. 1-4) on the periodic unit square: two strips of
density rho_1 = 1 moving at U_1 = +0.5 (y < 0.25 and y >= 0.75) around a strip
of rho_2 = 2 moving at U_2 = -0.5, joined by exponential ramps of width
L = 0.025 (rho_m = (rho_1 - rho_2)/2, U_m = (U_1 - U_2)/2)::

    y < 1/4:         rho = rho_1 - rho_m e^{(y - 1/4)/L},  U = U_1 - U_m e^{(y - 1/4)/L}
    1/4 <= y < 1/2:  rho = rho_2 + rho_m e^{(1/4 - y)/L},  U = U_2 + U_m e^{(1/4 - y)/L}
    1/2 <= y < 3/4:  rho = rho_2 + rho_m e^{(y - 3/4)/L},  U = U_2 + U_m e^{(y - 3/4)/L}
    3/4 <= y:        rho = rho_1 - rho_m e^{(3/4 - y)/L},  U = U_1 - U_m e^{(3/4 - y)/L}

uniform pressure P = 2.5, gamma = 5/3, seeded with v_y = 0.01 sin(4 pi x).

**Mode amplitude** (their eqs. 10-13): with weights w_i = exp(-4 pi |y_i - 1/4|)
(y_i < 1/2) or exp(-4 pi |(1 - y_i) - 1/4|) (y_i >= 1/2) and the volume of each
element V_i (their cell area h_i^2; for particles m_i / rho_i),
s = sum v_y V w sin(4 pi x), c = sum v_y V w cos(4 pi x), d = sum V w and
M = 2 sqrt((s/d)^2 + (c/d)^2); M(0) = 0.01.

**Linear growth rate** (derived here for this profile; the reference the tests
and the report compare with). Perturbations ~ exp(i k (x - c t)) of one
interface, W = U(y) - c, obey the linearised compressible Euler equations at
uniform pressure P_0 (adiabatic):

    v' = (U'/W) v + i k p (1/(rho W) - W/(gamma P_0)),     p' = -i k rho W v,

with solutions decaying as exp(-kappa |y|), kappa = k sqrt(1 - rho W^2/(gamma P_0))
(Re kappa > 0) in the uniform gas on both sides. The eigenvalue c makes the
impedance p/v of the two decaying solutions equal at the interface; it is
found by a secant iteration from the vortex-sheet value
c = (rho_1 U_1 + rho_2 U_2)/(rho_1 + rho_2) + i sqrt(rho_1 rho_2) |U_1 - U_2|/(rho_1 + rho_2)
(Chandrasekhar 1961, sec. 101), each side integrated by RK4 from 20 L away.
The growth rate is sigma = k Im c. The two interfaces are 0.5 apart, so their
coupling ~ exp(-k / 2) = 2e-3 is neglected.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["MCNALLY", "mcnally_profile", "mode_amplitude", "growth_rate", "vortex_sheet_rate", "linear_amplitude"]

MCNALLY = {"rho1": 1.0, "rho2": 2.0, "u1": 0.5, "u2": -0.5, "L": 0.025, "P0": 2.5, "gamma": 5.0 / 3.0,
           "amplitude": 0.01, "wavelength": 0.5}
"""The parameters of McNally et al. (2012), sec. 3."""


def mcnally_profile(y, rho1=1.0, rho2=2.0, u1=0.5, u2=-0.5, L=0.025):
    """Density and x-velocity of McNally et al. (2012) eqs. 1-4 at heights y in [0, 1)."""
    y = np.asarray(y, dtype=np.float64)
    rm, um = 0.5 * (rho1 - rho2), 0.5 * (u1 - u2)
    # the distance to the nearest interface, signed: < 0 on the light (outer) side
    below = y < 0.5
    d = np.where(below, y - 0.25, 0.75 - y)
    e = np.exp(-np.abs(d) / L)
    light = d < 0
    rho = np.where(light, rho1 - rm * e, rho2 + rm * e)
    u = np.where(light, u1 - um * e, u2 + um * e)
    return rho, u


def mode_amplitude(x, y, vy, volume, wavelength: float = 0.5) -> float:
    """McNally et al. (2012) eqs. 10-13: the amplitude of the seeded mode at the interfaces."""
    k = 2.0 * np.pi / wavelength
    y = np.asarray(y, dtype=np.float64)
    w = np.where(y < 0.5, np.exp(-k * np.abs(y - 0.25)), np.exp(-k * np.abs((1.0 - y) - 0.25))) * volume
    d = np.sum(w)
    s = np.sum(vy * w * np.sin(k * np.asarray(x)))
    c = np.sum(vy * w * np.cos(k * np.asarray(x)))
    return float(2.0 * np.hypot(s / d, c / d))


def vortex_sheet_rate(k, rho1, rho2, u1, u2) -> float:
    """Incompressible vortex-sheet growth rate k sqrt(rho1 rho2) |u1 - u2| / (rho1 + rho2) (Chandrasekhar 1961)."""
    return float(k * np.sqrt(rho1 * rho2) * abs(u1 - u2) / (rho1 + rho2))


def _impedance(c, k, side, rho1, rho2, u1, u2, L, P0, gamma, steps):
    """p/v at the interface of the solution decaying away from it on ``side`` (-1: light gas, +1: dense)."""
    rm, um = 0.5 * (rho1 - rho2), 0.5 * (u1 - u2)

    def state(y):
        e = np.exp(-abs(y) / L)
        if y < 0:
            return rho1 - rm * e, u1 - um * e, -um * e / L  # rho, U, dU/dy
        return rho2 + rm * e, u2 + um * e, -um * e / L

    def rhs(y, z):
        rho, U, dU = state(y)
        W = U - c
        v, p = z
        return np.array([dU / W * v + 1j * k * p * (1.0 / (rho * W) - W / (gamma * P0)), -1j * k * rho * W * v])

    y0 = side * 20.0 * L
    rho, U, _ = state(y0)
    W = U - c
    kappa = k * np.sqrt(1.0 - rho * W**2 / (gamma * P0) + 0j)
    if kappa.real < 0:
        kappa = -kappa
    # decaying away from the interface: p ~ exp(-side kappa y), v = -p'/(i k rho W)
    z = np.array([side * kappa / (1j * k * rho * W), 1.0 + 0j])
    h = -y0 / steps
    y = y0
    for _ in range(steps):  # RK4 towards the interface
        a = rhs(y, z)
        b = rhs(y + h / 2, z + h / 2 * a)
        cc = rhs(y + h / 2, z + h / 2 * b)
        d = rhs(y + h, z + h * cc)
        z = z + h / 6 * (a + 2 * b + 2 * cc + d)
        y += h
    return z[1] / z[0]


def growth_rate(rho1=1.0, rho2=2.0, u1=0.5, u2=-0.5, L=0.025, P0=2.5, gamma=5.0 / 3.0, wavelength=0.5,
                steps=400, tol=1e-10) -> float:
    """The linear growth rate sigma = k Im c of one smoothed interface of the McNally profile (module doc)."""
    if not (L > 0 and P0 > 0 and gamma > 1 and rho1 > 0 and rho2 > 0 and wavelength > 0):
        raise ParameterError("growth_rate: need L, P0, rho1, rho2, wavelength > 0 and gamma > 1")
    k = 2.0 * np.pi / wavelength
    args = (k, rho1, rho2, u1, u2, L, P0, gamma, steps)

    def mismatch(c):
        return _impedance(c, k, -1, *args[1:]) - _impedance(c, k, +1, *args[1:])

    c0 = (rho1 * u1 + rho2 * u2) / (rho1 + rho2) + 1j * np.sqrt(rho1 * rho2) * abs(u1 - u2) / (rho1 + rho2)
    c1 = c0 * (1 - 1e-3)
    f0, f1 = mismatch(c0), mismatch(c1)
    for _ in range(60):
        if f1 == f0:  # converged to round-off
            return float(k * c1.imag)
        c2 = c1 - f1 * (c1 - c0) / (f1 - f0)
        if abs(c2 - c1) < tol * abs(c1):
            return float(k * c2.imag)
        c0, f0, c1, f1 = c1, f1, c2, mismatch(c2)
    raise ParameterError("growth_rate: the secant iteration did not converge (no unstable mode near the "
                         "vortex-sheet value for these parameters)")


def linear_amplitude(times, ny: int = 256, rho1=1.0, rho2=2.0, u1=0.5, u2=-0.5, L=0.025, P0=2.5,
                     gamma=5.0 / 3.0, amplitude=0.01, wavelength=0.5, cfl=0.8) -> np.ndarray:
    """The mode amplitude M(t) of the linearised initial-value problem: the seed, both interfaces, all transients.

    The linearised compressible Euler equations about the McNally profile (uniform P_0, so the density
    perturbation decouples), for the x-mode exp(i k x), on the periodic y in [0, 1):

        du/dt = -i k U u - U' v - i k p / rho,   dv/dt = -i k U v - p_y / rho,
        dp/dt = -i k U p - gamma P_0 (i k u + v_y),

    y-derivatives spectral (FFT, ``ny`` points: 6.4 per L at 256, M within 5e-5 of 512 points), RK4 with
    dt = cfl 2.8 / (c_max pi ny + k |U|_max) (RK4 is stable to |lambda dt| = 2.8 on the imaginary axis), from
    v = -i amplitude (v_y = amplitude sin(k x)), u = p = 0. M is eqs. 10-13 of McNally et al. (2012) on
    v_y(x, y) = Re(v(y) e^{ikx}): M = |sum_y w v| / sum_y w. Its late-time slope is the growth rate of
    :func:`growth_rate` (tested), its early part the seed's transient the fitted window must avoid."""
    k = 2.0 * np.pi / wavelength
    y = (np.arange(ny) + 0.5) / ny
    rho, U = mcnally_profile(y, rho1, rho2, u1, u2, L)
    ky = 2.0 * np.pi * np.fft.fftfreq(ny, d=1.0 / ny)

    def dy(f):
        return np.fft.ifft(1j * ky * np.fft.fft(f))

    dU = dy(U.astype(complex)).real
    w = np.where(y < 0.5, np.exp(-k * np.abs(y - 0.25)), np.exp(-k * np.abs((1.0 - y) - 0.25)))

    def rhs(z):
        u, v, p = z
        return np.array([-1j * k * U * u - dU * v - 1j * k * p / rho, -1j * k * U * v - dy(p) / rho,
                         -1j * k * U * p - gamma * P0 * (1j * k * u + dy(v))])

    c_max = np.sqrt(gamma * P0 / rho.min())
    dt_max = cfl * 2.8 / (c_max * np.pi * ny + k * np.abs(U).max())
    z = np.array([np.zeros(ny, complex), np.full(ny, -1j * amplitude), np.zeros(ny, complex)])
    t, out = 0.0, []
    for t_out in np.asarray(times, dtype=np.float64):
        if t_out < t:
            raise ParameterError("linear_amplitude: times must be increasing and >= 0")
        steps = int(np.ceil((t_out - t) / dt_max))
        h = (t_out - t) / steps if steps else 0.0
        for _ in range(steps):
            a = rhs(z)
            b = rhs(z + h / 2 * a)
            c = rhs(z + h / 2 * b)
            d = rhs(z + h * c)
            z = z + h / 6 * (a + 2 * b + 2 * c + d)
        t = t_out
        out.append(abs(np.sum(w * z[1])) / np.sum(w))
    return np.array(out)
