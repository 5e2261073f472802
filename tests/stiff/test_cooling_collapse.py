"""Runaway cooling collapse: a virialised gas sphere whose cooling time is ~1e-4 of its dynamical time.

Evrard-like sphere (rho ~ 1/r) with u = 1/3 (2U ~ |W|, T = 6.8e5 K in units
of 1e10 Msun and 1 kpc, n_H ~ 70 cm^-3): exact (Townsend 2009) cooling
removes the pressure support within the first hydro step, and the gas falls
in as a cold collapse. Stresses: cooling far faster than any step (u must
land on the floor, never below it, never negative), hydro steps that shrink
by 2^3 as the centre collapses under FAST's longer gravity steps, and the
energy ledger (K + U + W + radiated) across both. What would break: cooling
applied over the wrong sub-step length, negative or NaN u from a long step,
a radiated-energy ledger that misses sub-steps.
"""

import astropy.units as u
import numpy as np
import pytest
from helpers import tol

from bridge.fast import FAST
from codes import nbody_units
from codes.gravity import TreeGravity
from codes.hydro import SPH, Cooling
from codes.ic import evrard

CONV = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)


def collapse(integrator, cooling):
    cool = Cooling(CONV)
    gas = SPH(CONV, cfl=0.3, cooling=cool if cooling else None)
    gas.particles.add_particles(evrard(500, u=1 / 3, converter=CONV))
    f = FAST(TreeGravity(CONV, epsilon=0.02, theta=0.5), [gas], dt_max=1 / 16, integrator=integrator)
    rho0 = gas.particles.raw("rho").copy()
    u0 = gas.particles.raw("u").copy()
    assert np.max(cool.cooling_time(u0, rho0)) < 1e-2 * f.dt_max  # stiff: t_cool << the longest step
    e0 = f.energy()
    for t in np.arange(1, 9) / 16:
        f.evolve(t)
    return f, gas, cool, e0


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_runaway_cooling_collapse_keeps_u_on_the_floor_and_the_ledger_closed(integrator, measured):
    f, gas, cool, e0 = collapse(integrator, cooling=True)
    _, hot, _, _ = collapse(integrator, cooling=False)
    e = f.energy()
    ucode = gas.particles.raw("u")
    measured(budget_error=abs(e["budget"] - e0["budget"]) / abs(e0["total"]),
             peak_density_over_adiabatic=gas.particles.raw("rho").max() / hot.particles.raw("rho").max())
    assert np.isfinite(ucode).all() and np.all(cool.temperature(ucode) >= cool.T_floor * (1 - 1e-12))
    assert e["thermal"] < 1e-3 * e0["thermal"]  # radiated away, and the compression heat with it
    assert e["radiated"] > e0["thermal"]
    # the cold gas collapses; the adiabatic sphere (the same run without cooling) barely contracts
    assert gas.particles.raw("rho").max() > tol("stiff.cooling_density_gain") * hot.particles.raw("rho").max()
    assert abs(e["budget"] - e0["budget"]) < tol("stiff.cooling_budget") * abs(e0["total"])
    assert gas.levels.max() >= 6  # the collapsed centre takes short hydro steps
