"""Sod shock tube in a 3D periodic box against the exact Riemann solution (Toro ch. 4).

The set-up and the error measure are the `sod` scene's (bridge/scenes/sod.py):
the tube is codes.ic.shock_tube: bcc lattices of equal-mass particles, the
left state on [0, 1), the right on [1, 2), periodic in all three directions;
errors are measured on 0.6 < x < 1.4 at t = 0.2, which the waves from the
second (mirrored) interface at x = 0 do not reach by then.
"""

import numpy as np
import pytest
from helpers import tol

from bridge.scenes.sod import LEFT, RIGHT, l1_errors, run_tube
from codes.analytic import riemann


def star_region_errors(code, x0, gamma=1.4, t=0.2):
    """The issue's three measures of the Sod star region at t (Toro ch. 4 exact solution):

    * plateau: median density between contact + h and shock - h over the exact post-shock density, minus 1;
    * v noise: rms (v_x - u*) / u* from the rarefaction tail + h to the shock - h;
    * blip: the largest |P - p*| / p* of the pressure averaged in slabs of the left spacing 1/48, within
      H of the contact (H = 2h, median there).
    """
    sol = riemann((LEFT[0], LEFT[2], LEFT[1]), (RIGHT[0], RIGHT[2], RIGHT[1]), gamma)
    ps, us = sol.p_star, sol.u_star
    c3 = np.sqrt(gamma * LEFT[1] / LEFT[0]) * (ps / LEFT[1]) ** ((gamma - 1) / (2 * gamma))
    x_tail, x_c = x0 + (us - c3) * t, x0 + us * t
    xs = np.linspace(x_c, x0 + 0.5, 20001)
    x_shock = xs[np.flatnonzero(sol.sample(xs, t, x0)[0] > 1.0001 * RIGHT[0])[-1]]
    rho2 = sol.sample(np.array([0.5 * (x_c + x_shock)]), t, x0)[0][0]
    pr = code.particles
    x, rho, v = pr.raw("position")[:, 0], pr.raw("rho"), pr.raw("velocity")[:, 0]
    P, H = (gamma - 1) * rho * pr.raw("u"), 2 * pr.raw("h")
    H_c = np.median(H[np.abs(x - x_c) < 0.05])
    h_s = 0.5 * np.median(H[(x > x_c) & (x < x_shock)])
    plateau = np.median(rho[(x > x_c + h_s) & (x < x_shock - h_s)]) / rho2 - 1
    star = (x > x_tail + 0.5 * H_c) & (x < x_shock - h_s)
    noise = np.sqrt(np.mean((v[star] - us) ** 2)) / us
    near = np.abs(x - x_c) < H_c
    slab = np.floor(x[near] * 48).astype(int)
    P_slab = np.bincount(slab - slab.min(), P[near]) / np.maximum(np.bincount(slab - slab.min()), 1)
    blip = np.max(np.abs(P_slab[np.bincount(slab - slab.min()) > 0] / ps - 1))
    return plateau, noise, blip


@pytest.mark.parametrize("gamma", [1.4, 5.0 / 3.0])
def test_sod_l1_errors_below_bounds_and_falling_with_resolution(gamma):
    left, right = (1.0, 1.0, 0.0), (0.125, 0.1, 0.0)
    errs = []
    for n in (16, 24):
        code, x0, e0 = run_tube(n, gamma)
        errs.append(l1_errors(code, x0, gamma, left, right, 0.2))
        e = code.kinetic() + code.thermal()
        assert abs(e - e0) / e0 < tol("sph.energy_sod")
        assert code.time == 0.2 and code.synchronised.any()
    l1_rho, l1_v, l1_p = errs[-1]
    assert l1_rho < tol("sph.sod_l1_rho")
    assert l1_v < tol("sph.sod_l1_v")
    assert l1_p < tol("sph.sod_l1_p")
    assert errs[1][0] < tol("sph.sod_l1_fall") * errs[0][0]
    assert errs[1][2] < tol("sph.sod_l1_fall") * errs[0][2]


@pytest.mark.slow
def test_sod_converges_at_higher_resolution():
    gamma, left, right = 1.4, (1.0, 1.0, 0.0), (0.125, 0.1, 0.0)
    errs = [l1_errors(*run_tube(n, gamma)[:2], gamma, left, right, 0.2) for n in (24, 36, 48)]
    rho = [e[0] for e in errs]
    assert rho[2] < rho[1] < rho[0]


def test_strong_shock_pressure_ratio_1e5_is_stable():
    # Toro's test 3 in this tube: p_L / p_R = 1e5, equal densities, t = 0.012.
    gamma, left, right, t = 1.4, (1.0, 1000.0, 0.0), (1.0, 0.01, 0.0), 0.012
    code, x0, e0 = run_tube(12, gamma, left=left, right=right, t_end=t)
    u = code.particles.raw("u")
    assert np.isfinite(code.particles.raw("velocity")).all() and u.min() > 0
    e = code.kinetic() + code.thermal()
    assert abs(e - e0) / e0 < tol("sph.energy_strong")
    # the shock has formed where the exact solution has it: the compressed shell's
    # density peak lies within 2 smoothing lengths of the exact shock position
    sol = riemann((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), gamma)
    xs = np.linspace(x0, 1.5, 4000)
    rho_exact = sol.sample(xs, t, x0)[0]
    x_shock = xs[np.flatnonzero(rho_exact > 1.01)[-1]]
    x = code.particles.raw("position")[:, 0]
    right_half = (x > x0) & (x < 1.5)  # the mirrored shock from x = 2 is near 1.72
    x_peak = x[right_half][np.argmax(code.particles.raw("rho")[right_half])]
    h = np.median(code.particles.raw("h"))
    assert abs(x_peak - x_shock) < 4 * h


def test_conductivity_removes_most_of_the_contact_pressure_blip():
    # n_left = 24, gamma 1.4; conductivity with the pressure signal (Price 2008): the blip at the contact
    # and the low plateau are what it fixes (the issue: plateau 5% low, a pressure blip at the contact)
    code, x0, e0 = run_tube(24, 1.4)
    plateau0, _, blip0 = star_region_errors(code, x0)
    code, x0, e0 = run_tube(24, 1.4, conductivity=True)
    plateau, noise, blip = star_region_errors(code, x0)
    assert abs(code.kinetic() + code.thermal() - e0) / e0 < tol("sph.energy_sod")
    assert blip0 > tol("sph.sod_blip_off_min")  # without: a real blip, so the test can fail
    assert blip < tol("sph.sod_blip_24")
    assert abs(plateau) < tol("sph.sod_plateau_24")
    assert abs(plateau) < abs(plateau0)
    l1 = l1_errors(code, x0, 1.4)
    assert l1[0] < tol("sph.sod_l1_rho") and l1[1] < tol("sph.sod_l1_v") and l1[2] < tol("sph.sod_l1_p")


@pytest.mark.slow
def test_sod_star_region_with_conductivity_at_n_left_48():
    code, x0, e0 = run_tube(48, 1.4, conductivity=True)
    plateau, noise, blip = star_region_errors(code, x0)
    assert abs(plateau) < tol("sph.sod_plateau")
    assert noise < tol("sph.sod_v_noise")
    assert blip < tol("sph.sod_blip_48")
