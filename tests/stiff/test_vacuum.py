"""Gas ejected into vacuum: a sphere 3000x hotter than its binding energy expands freely, under FAST and Ind.

Stresses: a free surface with no outside pressure, smoothing lengths growing
by 30x, particles leaving the tree's first bounding box, and hydro levels
that grow one level per aligned tick as the gas cools. The expansion becomes
homologous (r ~ v t), and in a homologous adiabatic expansion each particle's
entropy A = u / rho^(2/3) is constant: SPH's only change of it is its time
integration error, second order in the step, which the energy criterion
dt <= energy_factor u / |du/dt| sets here (the CFL step grows as the gas cools).
What would break: a step that grows faster than the rules allow (entropy
error of order one), a lost neighbour at the surface (NaN), momentum from
unpaired kicks.
"""

import numpy as np
import pytest
from helpers import tol

from bridge.fast import FAST
from codes.gravity import TreeGravity
from codes.hydro import SPH
from codes.ic import evrard


def expand(integrator, energy_factor=0.5):
    gas = SPH(cfl=0.3, energy_factor=energy_factor)
    gas.particles.add_particles(evrard(400, u=2000.0))
    f = FAST(TreeGravity(epsilon=0.3, theta=0.5), [gas], dt_max=1 / 16, step_factor=0.2, integrator=integrator)
    e0 = f.energy()["total"]
    out = []
    for t in (1 / 8, 1 / 4):
        f.evolve(t)
        rho, u = gas.particles.raw("rho"), gas.particles.raw("u")
        out.append((u / rho ** (2 / 3), np.linalg.norm(gas.positions, axis=1)))
    growth = float(np.median(out[1][0] / out[0][0]) - 1)  # entropy change from t = 1/8 to 1/4
    stretch = out[1][1] / out[0][1]
    m, v = gas.masses, gas.velocities
    momentum = np.abs((m[:, None] * v).sum(axis=0)).max() / np.sum(m * np.linalg.norm(v, axis=1))
    return growth, stretch, abs(f.energy()["total"] / e0 - 1), momentum


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_free_expansion_is_homologous_adiabatic_and_conserves_energy_and_momentum(integrator, measured):
    growth, stretch, err, momentum = expand(integrator)
    assert np.all(np.abs(np.percentile(stretch, [5, 50]) - 2) < 0.02)  # r ~ v t: doubled with t
    assert 0 < growth < tol("stiff.vacuum_entropy_growth")
    assert err < tol("fast.hot_energy")
    assert momentum < tol("sph.momentum_block")
    growth_half, _, _, _ = expand(integrator, energy_factor=0.25)
    measured(entropy_growth=growth, entropy_growth_half_energy_factor=growth_half, energy_error=err,
             momentum=momentum)
    assert growth / growth_half > tol("stiff.vacuum_entropy_order2_ratio")
