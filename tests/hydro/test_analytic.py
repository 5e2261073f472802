"""The exact solutions in codes/analytic against published values and their own conservation laws.

The Sod and Sedov tests judge SPH by these solutions, so the solutions
themselves are checked here: Toro's star states (Toro 2009, Table 4.3, five or
six significant figures), conservation of mass, momentum and energy by the
sampled Riemann fan, the Sedov constant xi0 and the energy integral of the
profile it returns.
"""

import numpy as np
import pytest
from helpers import tol

from codes.analytic import riemann, sedov
from codes.errors import ParameterError

# Toro (2009) Tables 4.1 and 4.3, gamma = 1.4: left, right (rho, u, p); p*, u*, rho*_L, rho*_R as printed
TORO = [
    ("sod", (1.0, 0.0, 1.0), (0.125, 0.0, 0.1), ("0.30313", "0.92745", "0.42632", "0.26557")),
    ("123", (1.0, -2.0, 0.4), (1.0, 2.0, 0.4), ("0.00189", "0.00000", "0.02185", "0.02185")),
    ("blast_left", (1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), ("460.894", "19.5975", "0.57506", "5.99924")),
    ("blast_right", (1.0, 0.0, 0.01), (1.0, 0.0, 100.0), ("46.0950", "-6.19633", "5.99242", "0.57511")),
    ("collision", (5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950), ("1691.64", "8.68975", "14.2823", "31.0426")),
]


def _half_last_digit(s: str) -> float:
    return 0.5 * 10.0 ** -(len(s.split(".")[1]))


@pytest.mark.parametrize("name,left,right,star", TORO, ids=[t[0] for t in TORO])
def test_star_states_match_toro_to_the_printed_digits(name, left, right, star):
    sol = riemann(left, right, gamma=1.4)
    t = 0.1
    # sample just either side of the contact: the star densities
    eps = 1e-9
    rho, u, p = sol.sample(np.array([sol.u_star * t - eps, sol.u_star * t + eps]), t)
    got = (sol.p_star, sol.u_star, rho[0], rho[1])
    for g, s in zip(got, star):
        # the printed value is the exact one rounded: within half its last digit, plus the
        # rounding of Toro's own inputs (five or six digits) carried through
        assert abs(g - float(s)) <= _half_last_digit(s) + tol("analytic.toro_rel") * abs(float(s)), (name, g, s)
    assert np.all(p == sol.p_star) and np.all(u == sol.u_star)


@pytest.mark.parametrize("name,left,right,star", TORO, ids=[t[0] for t in TORO])
def test_sampled_solution_conserves_mass_momentum_and_energy(name, left, right, star):
    # over a box wide enough that no wave reaches its ends, each integral changes by the flux
    # difference of the two end states: d/dt int rho u dx = (rho u^2 + p)_L - (rho u^2 + p)_R, etc.
    g, t = 1.4, 0.05
    sol = riemann(left, right, gamma=g)
    x = np.linspace(-10.0, 10.0, 400001)
    rho, u, p = sol.sample(x, t)
    E = 0.5 * rho * u * u + p / (g - 1.0)

    def integral(q):
        return float(np.sum(0.5 * (q[1:] + q[:-1]) * np.diff(x)))

    rl, ul, pl = left
    rr, ur, pr = right
    el, er = 0.5 * rl * ul * ul + pl / (g - 1), 0.5 * rr * ur * ur + pr / (g - 1)
    start = {"mass": rl * (0 - x[0]) + rr * x[-1], "mom": rl * ul * (0 - x[0]) + rr * ur * x[-1],
             "energy": el * (0 - x[0]) + er * x[-1]}
    flux = {"mass": rl * ul - rr * ur, "mom": rl * ul * ul + pl - rr * ur * ur - pr,
            "energy": ul * (el + pl) - ur * (er + pr)}
    got = {"mass": integral(rho), "mom": integral(rho * u), "energy": integral(E)}
    dx = x[1] - x[0]
    for k, q in (("mass", rho), ("mom", rho * u), ("energy", E)):
        expected = start[k] + t * flux[k]
        # the trapezoid rule over a jump of size J costs at most J dx / 2 <= dx max|q|, and the fan
        # has at most two jumps (shock, contact); rarefactions are continuous
        assert abs(got[k] - expected) <= tol("analytic.fan_jumps") * dx * np.abs(q).max(), (k, got[k], expected)


def test_vacuum_and_bad_states_are_refused():
    with pytest.raises(ParameterError, match="vacuum"):
        riemann((1.0, -10.0, 0.1), (1.0, 10.0, 0.1))
    with pytest.raises(ParameterError, match="> 0"):
        riemann((1.0, 0.0, -1.0), (1.0, 0.0, 1.0))


def test_sedov_constant_converges_to_the_classical_values(measured):
    # xi0 = 1.15166 for gamma = 5/3 (five decimals) and Taylor's (1950) 1.033 for gamma = 1.4 (air)
    fine = {g: sedov(g, n=16000, xi_min=0.01).xi0 for g in (5 / 3, 1.4)}
    default = {g: sedov(g).xi0 for g in (5 / 3, 1.4)}
    measured(xi0_gamma_5_3=default[5 / 3], xi0_gamma_1_4=default[1.4],
             default_over_fine_grid=[abs(default[g] / fine[g] - 1) for g in (5 / 3, 1.4)])
    assert abs(default[5 / 3] - 1.15166) < 1e-5 and abs(fine[5 / 3] - 1.15166) < 1e-5
    assert abs(default[1.4] - 1.033) < 5e-4 and abs(fine[1.4] - 1.033) < 5e-4
    for g in fine:  # the default grid is converged to the digits the tests use
        assert abs(default[g] / fine[g] - 1) < tol("analytic.sedov_xi0_grid")


@pytest.mark.parametrize("gamma", [5 / 3, 1.4])
@pytest.mark.parametrize("E,rho0,t", [(1.0, 1.0, 0.1), (2.5, 3.0, 0.7)])
def test_sedov_profile_carries_the_blast_energy_and_the_shock_jump(gamma, E, rho0, t):
    s = sedov(gamma)
    R = s.shock_radius(t, E, rho0)
    assert R == pytest.approx(s.xi0 * (E * t * t / rho0) ** 0.2, rel=1e-15)
    r = np.linspace(0.0, R * (1 - 1e-12), 200001)
    rho, v, p = s.profile(r, t, E, rho0)
    e = (0.5 * rho * v * v + p / (gamma - 1.0)) * 4.0 * np.pi * r * r
    total = float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(r)))
    assert abs(total / E - 1) < tol("analytic.sedov_energy")
    # strong-shock Rankine-Hugoniot just inside R; the ambient gas outside is cold and at rest
    assert rho[-1] == pytest.approx(rho0 * (gamma + 1) / (gamma - 1), rel=1e-9)
    assert v[-1] == pytest.approx(2 / (gamma + 1) * 0.4 * R / t, rel=1e-9)
    out = s.profile(np.array([1.01 * R]), t, E, rho0)
    assert out[0][0] == rho0 and out[1][0] == 0 and out[2][0] == 0
    # the core moves homologously, v -> (r / t) (2 / (5 gamma))  (f -> xi / gamma)
    assert v[100] / r[100] == pytest.approx(0.4 / (gamma * t), rel=1e-4)
