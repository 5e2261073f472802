"""A point mass (M = 1, the gas mass) at the centre of a warm gas sphere, under FAST and Ind.

Stresses: gas falling onto the point mass needs gravity steps 2^9 and more
below dt_max (dt = C sqrt(eps / |a|) with |a| ~ M / eps^2 next to it), so the
gravity levels go deep, change every few steps and the hydro steps must tile
them (dt_h <= dt_g); the point mass itself is a collisionless particle kicked
by light neighbours on their short steps. What would break: a hydro step
longer than its gravity step (the nesting), a kick of the wrong length when a
level changes, or the underflow check (a step below dt_max / 2^max_level must
stop the run, naming the particle).
"""

import re

import numpy as np
import pytest
from helpers import tol

from bridge.fast import FAST
from codes import Particles
from codes.collisionless import Collisionless
from codes.errors import TimeError
from codes.gravity import TreeGravity, direct_field_numpy
from codes.hydro import SPH
from codes.ic import evrard

EPS = 0.01


def build(integrator, step_factor=0.1, n=300, **kw):
    gas = SPH(cfl=0.3)
    gas.particles.add_particles(evrard(n, u=0.3))
    point = Collisionless()
    point.particles.add_particles(Particles(1, mass=np.ones(1), position=np.zeros((1, 3)), velocity=np.zeros((1, 3))))
    f = FAST(TreeGravity(epsilon=EPS, theta=0.5), [gas, point], dt_max=1 / 16, step_factor=step_factor,
             integrator=integrator, **kw)
    return f, gas, point


def energy_error(integrator, t_end, step_factor=0.1):
    f, gas, _ = build(integrator, step_factor)
    e0 = f.energy()["total"]
    deepest = 0
    for t in np.arange(1, round(16 * t_end) + 1) / 16:
        f.evolve(t)
        deepest = max(deepest, int(f.level.max()))
        if integrator == "fast":
            # nesting: the hydro steps chosen at a sync point stay under the ceiling of the gravity
            # step that ended there (Ind has no ceiling of its own: a gas particle's gravity step is
            # its hydro step, which may grow at the sync point like any other)
            assert np.all(gas.levels >= f.level[: len(gas.particles)])
    return abs(f.energy()["total"] / e0 - 1), deepest


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_gas_around_a_point_mass_goes_deep_and_conserves_energy(integrator, measured):
    err, deepest = energy_error(integrator, 1 / 8)
    measured(energy_error=err, deepest_gravity_level=deepest)
    assert deepest >= 8  # steps of dt_max / 256 and shorter
    assert err < tol("stiff.point_mass_energy")


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_point_mass_energy_error_falls_at_second_order_in_the_step_factor(integrator, measured):
    e1, _ = energy_error(integrator, 0.25, 0.1)
    e2, deepest = energy_error(integrator, 0.25, 0.05)
    measured(step_factor=[0.1, 0.05], energy_error=[e1, e2], ratio=e1 / e2, deepest_gravity_level=deepest)
    assert deepest >= 10
    assert e1 / e2 > tol("stiff.point_mass_order2_ratio")


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_gravity_step_underflow_stops_the_run_naming_the_deepest_particle(integrator):
    # max_level 6: steps below dt_max / 64 are refused; gas falling onto the point mass needs them
    # within the first era (the run stops there: the runner then goes back to its last checkpoint)
    f, gas, point = build(integrator, max_level=6, max_ratio_level=2)
    with pytest.raises(TimeError, match="gravity step underflow") as err:
        f.evolve(1 / 16)
    i = int(re.search(r"particle (\d+) needs", str(err.value)).group(1))
    x = np.concatenate([gas.positions, point.positions])
    m = np.concatenate([gas.masses, point.masses])
    a = np.linalg.norm(direct_field_numpy(x, x, m, EPS, "plummer", self_index=np.arange(len(m))).acceleration, axis=1)
    # at the failure (every system is at that time): the named particle needs the shortest step, so
    # its |a| is the largest, up to the tree's force error (the lattice puts several particles at one
    # distance from the point mass)
    assert a[i] > (1 - tol("tree.rms_theta05_small")) * a.max()
