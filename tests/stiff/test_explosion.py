"""The explosion scene (bridge/scenes/evrard.py, "explosion") under FAST and Ind, with the issue's energy bound.

A cold Evrard sphere (u = 5e-5) with 0.1 |W| put into the kernel of its
densest particle at t = 0: a strong blast (1e3x the local thermal energy)
inside a self-gravitating cloud. Stresses: the limiter and prompt response
spread short hydro steps from the heated kernel through gas on long steps,
while FAST keeps gas gravity steps apart from the hydro ones. What would
break: energy injected and not conserved (the bound is the issue's 2% for
explosions), or FAST's split changing the blast (FAST and Ind must agree on
the blast's extent to the integration error).
"""

import numpy as np
from helpers import tol

from bridge.scenes import evrard as scene


def blast(integrator):
    system, gas, _ = scene.build("explosion", 1000, integrator)
    u0 = gas.particles.raw("u")
    hot = u0 > 10 * np.median(u0)  # the heated kernel
    e0 = system.energy()
    system.evolve(1 / 32)
    hot_deeper = np.median(gas.levels[hot]) > np.median(gas.levels[~hot])
    system.evolve(0.5)
    e = system.energy()
    r = np.linalg.norm(gas.positions - np.average(gas.positions, axis=0, weights=gas.masses), axis=1)
    return abs(e["budget"] - e0["budget"]) / (abs(e0["total"]) + e["injected"]), r, hot_deeper


def test_explosion_conserves_energy_under_fast_and_ind_and_both_agree(measured):
    err_f, r_f, deeper_f = blast("fast")
    err_i, r_i, deeper_i = blast("ind")
    measured(energy_error_fast=err_f, energy_error_ind=err_i,
             **{f"radius_{q}_fast_over_ind": abs(np.percentile(r_f, q) / np.percentile(r_i, q) - 1) for q in (50, 90)})
    assert err_f < tol("fast.injection_energy") and err_i < tol("fast.injection_energy")
    # the blast's kernel runs on shorter hydro steps (its Courant steps) than the cold gas around it
    # (whose steps the gravity ceiling sets): the level contrast the limiter and prompt response act on
    assert deeper_f and deeper_i
    # the cloud's response (radii of the 50% and 90% mass shells) agrees between the integrators
    for q in (50, 90):
        assert abs(np.percentile(r_f, q) / np.percentile(r_i, q) - 1) < tol("stiff.explosion_fast_vs_ind"), q
