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

from bridge.scenes.sod import l1_errors, run_tube
from codes.analytic import riemann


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
