"""The Kelvin-Helmholtz test of McNally, Lyra & Passy (2012): the reference, the measure and SPH against them.

codes/analytic/kelvin_helmholtz.py gives the smoothed set-up (density
contrast 2), the mode amplitude of McNally et al. eqs. 10-13 and the linear
growth rate of the smoothed profile's unstable mode (derived there; 2.82 for
the published parameters) and the linearised initial-value problem from the
same seed (the reference M(t), transient included). The references are
checked against the vortex-sheet limits and against each other; the measure
against the seed; SPH (bridge/scenes/kelvin_helmholtz.py) against the
reference over the linear phase FIT. DISPH (Saitoh & Makino 2013) must grow
at the reference rate within 20% (the issue; n = 64, slow) and run ahead of
standard SPH; standard density-energy SPH lags (its amplitude stays far
below linear theory: measured and reported in docs/results/hydro_validation.md).
No code may run ahead of linear theory from the same seed by more than 20%.
The DISPH tests skip in a build whose SPH code does not declare ``formulation = "disph"``;
where DISPH misses a claim the test is a strict xfail naming the measured numbers.
"""

import numpy as np
import pytest
from helpers import tol

from bridge.scenes.kelvin_helmholtz import FIT, fit_rate, reference, run_kh
from bridge.variants import VARIANTS, resolve
from codes.analytic.kelvin_helmholtz import (MCNALLY, growth_rate, linear_amplitude, mcnally_profile,
                                             mode_amplitude, vortex_sheet_rate)
from codes.hydro import SPH
from codes.ic import kelvin_helmholtz

K = 4 * np.pi


def _compressible_sheet_rate(rho1, rho2, u1, u2, P0, gamma):
    """k Im c of rho1 W1^2 / kappa1 + rho2 W2^2 / kappa2 = 0, kappa_j = k sqrt(1 - W_j^2 / c_j^2) (Miles 1958)."""

    def f(c):
        out = 0
        for rho, u in ((rho1, u1), (rho2, u2)):
            W = u - c
            kappa = np.sqrt(1 - W**2 * rho / (gamma * P0) + 0j)
            out += rho * W**2 / (kappa if kappa.real > 0 else -kappa)
        return out

    c0 = (rho1 * u1 + rho2 * u2) / (rho1 + rho2) + 1j * np.sqrt(rho1 * rho2) * abs(u1 - u2) / (rho1 + rho2)
    c1 = 0.99 * c0
    for _ in range(50):
        if abs(c1 - c0) < 1e-13:
            break
        c0, c1 = c1, c1 - f(c1) * (c1 - c0) / (f(c1) - f(c0))
    return K * c1.imag


def test_the_growth_rate_has_the_vortex_sheet_limits_and_is_converged():
    sheet = vortex_sheet_rate(K, 1.0, 2.0, 0.5, -0.5)
    assert sheet == pytest.approx(K * np.sqrt(2) / 3, rel=1e-15)
    assert growth_rate(L=1e-4, P0=1e7) == pytest.approx(sheet, rel=tol("kh.sheet_limit_rel"))
    compressible = _compressible_sheet_rate(1.0, 2.0, 0.5, -0.5, 2.5, 5 / 3)
    assert compressible < 0.99 * sheet  # Mach ~0.3: compressibility slows the sheet measurably
    assert growth_rate(L=1e-4) == pytest.approx(compressible, rel=tol("kh.sheet_limit_rel"))
    sigma = growth_rate()
    assert growth_rate(steps=800) == pytest.approx(sigma, rel=tol("kh.steps_rel"))
    assert 0.3 * sheet < sigma < 0.7 * sheet  # k L = 0.31: the smoothed layer grows well below the sheet


def test_the_slab_and_the_mode_measure_reproduce_the_seed():
    p, box = kelvin_helmholtz(16)
    x, v = p.raw("position"), p.raw("velocity")
    assert tuple(box) == (1.0, 1.0, 6 / 16)
    m = p.raw("mass")
    assert np.all(m == m[0])
    # density 2 in the middle strip, 1 outside, from equal masses: particles per unit volume
    mid = (x[:, 1] >= 0.25) & (x[:, 1] < 0.75)
    assert mid.sum() == 2 * (~mid).sum()
    rho, u = mcnally_profile(x[:, 1])
    assert np.allclose(v[:, 0], u) and np.allclose(p.raw("u") * (5 / 3 - 1) * rho, MCNALLY["P0"])
    vol = m / np.where(mid, 2.0, 1.0)
    assert mode_amplitude(x[:, 0], x[:, 1], v[:, 1], vol) == pytest.approx(0.01, rel=tol("kh.seed_rel"))
    # the measure is the amplitude whatever the phase, and linear in it
    shifted = 0.03 * np.cos(K * x[:, 0] + 0.7)
    assert mode_amplitude(x[:, 0], x[:, 1], shifted, vol) == pytest.approx(0.03, rel=tol("kh.seed_rel"))


def test_the_code_s_initial_pressure_is_uniform_but_near_the_lattice_joints():
    # the kernel-smoothed density step of the lattices is not the exp ramp the energies follow:
    # the SPH pressure at t = 0 departs from P0 within a kernel of the joints (a set-up error of
    # this IC, reported in docs/results/hydro_validation.md), and is P0 beyond
    p, box = kelvin_helmholtz(16)
    code = SPH(timestep=1 / 16, box=tuple(box), gamma=MCNALLY["gamma"])
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    y = code.particles.raw("position")[:, 1]
    dev = np.abs((MCNALLY["gamma"] - 1) * code.particles.raw("rho") * code.particles.raw("u") / MCNALLY["P0"] - 1)
    far = np.minimum(np.abs(y - 0.25), np.abs(y - 0.75)) > 2 * code.particles.raw("h")
    assert dev[far].max() < tol("kh.ic_pressure_far") and dev.max() < tol("kh.ic_pressure_joint")


def test_linear_theory_grows_at_the_unstable_mode_s_rate_after_the_seed_s_transient():
    # two independent routes to the same number: the eigenvalue (ODE shooting) and the
    # initial-value problem (spectral in y, RK4 in t) of the linearised equations
    t = np.arange(1.25, 1.76, 0.125)
    M = linear_amplitude(t)
    assert np.polyfit(t, np.log(M), 1)[0] == pytest.approx(growth_rate(), rel=tol("kh.ivp_rate_rel"))
    assert linear_amplitude([0.0])[0] == pytest.approx(0.01, rel=tol("kh.seed_rel"))


def _variant(name):
    params, why = resolve(VARIANTS[name])
    if params is None:
        pytest.skip(f"{name}: {why}")
    return params


def _run(n, name):
    r = run_kh(n, FIT[1], **_variant(name))
    ref = reference(r["t"])
    window = (r["t"] >= FIT[0]) & (r["t"] <= FIT[1])
    return {"rate": fit_rate(r["t"], r["M"]), "ref_rate": fit_rate(r["t"], ref),
            "ratio": r["M"][window] / ref[window], "gain": r["M"][window][-1] / r["M"][window][0]}


@pytest.fixture(scope="module")
def standard_16():
    return _run(16, "density-energy")


def test_standard_sph_recovers_from_the_seed_transient_but_lags_linear_theory(standard_16):
    # over the linear phase the amplitude rises again from the seed's transient minimum, and no
    # code may run ahead of linear theory from the same seed (beyond the 20%): standard
    # SPH stays well below it (at n = 64 it stalls at about half the seed, docs/results/figure_kh.json)
    assert standard_16["gain"] > tol("kh.ssph_gain_min")
    assert standard_16["ratio"].max() < 1 + tol("kh.rate_rel")


@pytest.fixture(scope="module")
def disph_16():
    return _run(16, "disph")


def test_disph_does_not_run_ahead_of_linear_theory(disph_16):
    assert disph_16["ratio"].max() < 1 + tol("kh.rate_rel")


@pytest.mark.xfail(strict=True, reason="missed (measured by this test's two runs; docs/sph.md, DISPH): at n = 16, t = 1.25 DISPH's M / M_linear "
                   "is 0.19 against standard SPH's 0.23 (DISPH is ahead over t = 0.3-1.1, 0.70 against 0.33 at "
                   "t = 0.69, and falls behind at the end)")
def test_disph_runs_ahead_of_standard_sph(standard_16, disph_16):
    assert disph_16["ratio"][-1] > standard_16["ratio"][-1]


@pytest.mark.slow
def test_disph_grows_at_the_linear_rate_at_n64():
    disph = _run(64, "disph")
    assert disph["rate"] == pytest.approx(disph["ref_rate"], rel=tol("kh.rate_rel"))
    assert disph["ratio"].max() < 1 + tol("kh.rate_rel")
