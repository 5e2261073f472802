"""The 1D spherical Lagrangian reference (codes/reference/lagrangian1d.py) checked on its own.

Before it can judge the 3D codes on the Evrard collapse it must pass what
any hydro code must: the exact potential energy of the initial sphere, energy
conservation at its time order, and profiles that converge as shells are added.
"""

import numpy as np
import pytest
from helpers import tol

from codes.errors import ParameterError
from codes.reference import Lagrangian1D, evrard_shells


def test_initial_potential_energy_converges_to_the_exact_value_at_order_three_halves(measured):
    # rho = 1 / (2 pi r), M(r) = r^2: W = -int_0^1 G M(r) dM / r = -int 2 r^2 dr = -2/3
    errs = [evrard_shells(n).energy()["potential"] + 2.0 / 3.0 for n in (50, 100, 200, 400)]
    assert all(e > 0 for e in errs)  # lumping mass on nodes underestimates |W|
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    measured(shells=[50, 100, 200, 400], w_error=errs, ratio_per_doubling=ratios)
    assert np.all(ratios > tol("reference1d.w0_ratio"))
    assert errs[-1] < tol("reference1d.w0_err_400")


def test_energy_is_conserved_through_the_collapse_at_second_order_in_the_step(measured):
    errs = []
    for cfl in (0.25, 0.125):
        s = evrard_shells(200, cfl=cfl)
        e0 = s.energy()["total"]
        s.evolve(0.8)
        assert s.t == 0.8
        errs.append(abs(s.energy()["total"] / e0 - 1))
    measured(cfl=[0.25, 0.125], energy_error=errs, ratio=errs[0] / errs[1])
    assert errs[0] < tol("reference1d.energy_t08")
    assert errs[0] / errs[1] > tol("reference1d.energy_cfl_ratio")


def _l1(fine, coarse, key):
    """Mass-weighted mean |q_coarse - q_fine| with the finer profile interpolated in the mass coordinate."""
    return float(np.mean(np.abs(coarse[key] - np.interp(coarse["mass"], fine["mass"], fine[key]))))


def test_profiles_at_t08_converge_with_the_shell_count(measured):
    # first order where the shock is (the viscosity spreads it over ~3 zones): each doubling
    # of the shells must cut the difference to the next resolution, in v and in log rho
    prof = {}
    for n in (100, 200, 400, 800):
        s = evrard_shells(n)
        s.evolve(0.8)
        p = s.profiles()
        p["log_rho"] = np.log(p["rho"])
        prof[n] = p
    for key in ("v", "log_rho", "e"):
        d = [_l1(prof[2 * n], prof[n], key) for n in (100, 200, 400)]
        measured(**{f"l1_{key}_100_200_400": d, f"fall_{key}": [d[0] / d[1], d[1] / d[2]]})
        assert d[0] / d[1] > tol("reference1d.profile_fall") and d[1] / d[2] > tol("reference1d.profile_fall"), key
    r_shock = evrard_shells(800).evolve(0.8).shock_radius()
    measured(shock_radius_800=r_shock)
    assert tol("reference1d.shock_lo") < r_shock < tol("reference1d.shock_hi")


def test_uniform_pressure_pushes_only_the_surface_into_vacuum():
    # uniform density and energy, no gravity: equal pressures on both sides of every interior
    # interface cancel exactly; the surface node has vacuum outside and is pushed out
    n = 20
    r = np.linspace(0, 1, n + 1)
    dm = 4.0 / 3.0 * np.pi * np.diff(r**3)
    hot = Lagrangian1D(r=r, v=np.zeros(n + 1), dm=dm, e=np.ones(n), G=0.0)
    assert hot.a[-1] > 0 and np.all(np.abs(hot.a[1:-1]) < 1e-12 * hot.a[-1])


def test_bad_shells_are_refused():
    with pytest.raises(ParameterError, match="rise from 0"):
        Lagrangian1D(r=[0.0, 0.5, 0.4], v=np.zeros(3), dm=[1.0, 1.0], e=[1.0, 1.0])
    with pytest.raises(ParameterError, match="N \\+ 1"):
        Lagrangian1D(r=[0.0, 0.5], v=np.zeros(2), dm=[1.0, 1.0], e=[1.0, 1.0])
    with pytest.raises(ParameterError, match="n must be"):
        evrard_shells(1)
