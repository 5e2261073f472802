"""A hydrostatic n = 3/2 polytrope (gamma = 5/3, M = R = G = 1) must stay in equilibrium under FAST and Ind.

codes.ic.polytrope puts the Lane-Emden profile on a stretched lattice; u is
then reset to the polytrope's adiabat at the SPH density (the kernel smooths
the centre), so pressure and gravity balance to the resolution. Stresses: a
pressure-supported state over many dynamical times (t_dyn = sqrt(R^3 / GM) = 1)
with gravity and hydro both acting on every step: any systematic error of the
split (a kick of the wrong length, a hydro step off its gravity step, a lag
in the velocity prediction) pumps energy into the breathing mode or drains it,
and the star then expands or collapses secularly. What remains is SPH particle
noise, which falls as N grows.
"""

import numpy as np
import pytest
from helpers import tol

from bridge.fast import FAST
from codes.gravity import TreeGravity
from codes.hydro import SPH
from codes.ic import lane_emden, polytrope


def test_lane_emden_recovers_the_classical_constants():
    # Chandrasekhar (1939) Table 4: xi_1 and -xi_1^2 theta'(xi_1) to the printed digits; n = 1 is exact (pi, pi)
    for n, xi1, mu1 in ((1.0, np.pi, np.pi), (1.5, 3.65375, 2.71406), (3.0, 6.89685, 2.01824)):
        xi, theta, mu = lane_emden(n)
        assert abs(xi[-1] - xi1) < 1e-5 and abs(mu[-1] - mu1) < 1e-5, n


def star(n, integrator):
    gas = SPH(cfl=0.3)
    ic = polytrope(n)
    gas.particles.add_particles(ic)
    # step factor 0.4: gravity steps (C sqrt(eps / |a|)) above the hydro steps, so FAST's split is at work
    f = FAST(TreeGravity(epsilon=0.05, theta=0.5), [gas], dt_max=1 / 8, step_factor=0.4, integrator=integrator)
    gas.levels  # noqa: B018  (starts the SPH code: densities and smoothing lengths of the IC)
    rho = gas.particles.raw("rho")
    gas.particles.u = ic.raw("u") * (rho / ic.raw("rho")) ** (2 / 3)  # P = K rho^(5/3) at the SPH density
    return f, gas


def evolve(n, integrator, t_end):
    f, gas = star(n, integrator)
    e0 = f.energy()["total"]
    m = gas.masses

    def half_mass_radius():
        x = gas.positions - np.average(gas.positions, axis=0, weights=m)
        return float(np.median(np.linalg.norm(x, axis=1)))

    r0 = half_mass_radius()
    drift, vrms = [], []
    for t in np.arange(1, t_end + 1, dtype=float):
        f.evolve(t)
        drift.append(half_mass_radius() / r0 - 1)
        vrms.append(float(np.sqrt(np.average(np.sum(gas.velocities**2, axis=1), weights=m))))
    split = f.counters.gravity_particle_steps / gas.counters.particle_steps  # gravity per hydro step
    return np.array(drift), np.array(vrms), abs(f.energy()["total"] / e0 - 1), split


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_polytrope_stays_in_equilibrium_for_five_dynamical_times(integrator, measured):
    drift, vrms, err, split = evolve(500, integrator, 5)
    measured(half_mass_radius_drift=np.abs(drift).max(), vrms_max=vrms.max(), energy_error=err,
             gravity_per_hydro_step=split)
    # v_vir = sqrt(GM / R) = 1: the motions stay at the particle-noise level
    assert np.abs(drift).max() < tol("stiff.polytrope_radius_500")
    assert vrms.max() < tol("stiff.polytrope_vrms_500")
    assert err < tol(f"stiff.polytrope_energy_{integrator}")
    assert split < 0.9 if integrator == "fast" else split > 1.0  # FAST evaluates gravity less often


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_polytrope_at_4x_the_particles_stays_closer_to_equilibrium_for_twenty_dynamical_times(integrator, measured):
    drift, vrms, err, _ = evolve(2000, integrator, 20)
    measured(half_mass_radius_drift=np.abs(drift).max(), vrms_max=vrms.max(), energy_error=err)
    assert np.abs(drift).max() < tol("stiff.polytrope_radius_2000")
    assert vrms.max() < tol("stiff.polytrope_vrms_2000")
    assert err < tol(f"stiff.polytrope_energy_{integrator}")
