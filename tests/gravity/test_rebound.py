"""ReboundGravity: agreement with DirectGravity, zero-copy views, exact end times."""

import numpy as np
import pytest
from helpers import rel_err, tol

from codes import Particles
from codes.gravity import DirectGravity, ReboundGravity


def test_rebound_and_direct_accelerations_agree_on_plummer_sphere(plummer2000):
    codes_ = [DirectGravity(epsilon=0.01), ReboundGravity(epsilon=0.01)]
    for c in codes_:
        c.particles.add_particles(plummer2000)
    a_direct, a_rebound = (c.self_field().acceleration for c in codes_)
    assert rel_err(a_rebound, a_direct) < tol("rebound.agree_rel")
    pts = np.random.default_rng(3).normal(size=(50, 3))
    assert rel_err(codes_[1].field_at(pts).acceleration, codes_[0].field_at(pts).acceleration) < tol("rebound.agree_rel")


def test_particle_arrays_are_views_of_rebound_memory():
    g = ReboundGravity()
    g.particles.add_particles(Particles(3, mass=[1.0, 2.0, 3.0]))
    g.particles.position = [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    assert g.sim.particles[1].y == 5.0
    g.sim.particles[2].vx = -4.0
    assert g.velocities[2, 0] == -4.0
    assert g.masses[2] == 3.0


@pytest.mark.parametrize("integrator", ["ias15", "whfast", "leapfrog"])
def test_evolve_ends_exactly_and_conserves_kepler_energy(integrator):
    g = ReboundGravity(integrator=integrator, timestep=2 * np.pi / 1000)
    g.particles.add_particles(Particles(2, mass=[1.0, 1e-3], position=[[0, 0, 0], [1, 0, 0]],
                                        velocity=[[0, 0, 0], [0, 1.0, 0]]))
    e0 = g.kinetic() + g.potential()
    for t in (0.37, 1.0 / 3.0 + 0.37, 6.1):
        g.evolve_model(t)
        assert g.time == t and g.sim.t == t
    assert abs((g.kinetic() + g.potential()) / e0 - 1) < 1e-4


def test_field_evaluation_leaves_the_integrating_simulation_alone():
    g = ReboundGravity(integrator="ias15")
    g.particles.add_particles(Particles(2, mass=[1.0, 1e-3], position=[[0, 0, 0], [1, 0, 0]], velocity=[[0, 0, 0], [0, 1, 0]]))
    g.evolve_model(0.5)
    before = (g.positions.copy(), g.velocities.copy(), g.sim.N)
    g.field_at(np.zeros((5, 3)) + 3.0)
    g.self_field()
    assert np.array_equal(before[0], g.positions) and np.array_equal(before[1], g.velocities) and g.sim.N == before[2]
