"""Regressions for bugs found in review of the foundation (one test per bug)."""

import astropy.units as u
import numpy as np
import pytest

from bridge import Bridge
from codes import Particles, nbody, nbody_units
from codes.errors import ParticleError, UnitError
from codes.gravity import DirectGravity


def _one(conv=None):
    g = DirectGravity(conv, timestep=0.01)
    g.particles.add_particles(Particles(1, converter=conv, mass=[1.0] * (u.Msun if conv else 1)))
    return g


def test_later_plain_timestep_wins_over_earlier_pending_physical_one():
    b = Bridge()
    b.timestep = 1 * u.yr
    b.timestep = 0.001
    b.add_system(_one())
    assert b._dt == 0.001


def test_failed_add_system_changes_nothing():
    conv = nbody_units(mass=1 * u.Msun, length=1 * u.au)
    b = Bridge(timestep=0.01)
    with pytest.raises(UnitError):
        b.add_system(_one(conv), (_one(),))  # partner in plain N-body units
    assert b.converter is None and b.systems == []
    b.add_system(_one())  # a valid first add still works


def test_particle_quantities_are_read_only():
    p = Particles(2, mass=[1.0, 1.0])
    with pytest.raises(ValueError, match="read-only"):
        p.position[0] = [1, 2, 3] * nbody.length
    conv = nbody_units(mass=1 * u.Msun, length=1 * u.au)
    q = Particles(2, converter=conv)
    with pytest.raises(ValueError, match="read-only"):
        q.position[0] = [1, 2, 3] * u.au


def test_failed_step_leaves_particles_and_clock_as_they_were():
    g = DirectGravity(epsilon=0.0, timestep=0.5)
    # nearly massless, so they meet exactly (x = 0) at the end of the first drift
    g.particles.add_particles(Particles(2, mass=[1e-300, 1e-300], position=[[-1, 0, 0], [1, 0, 0]],
                                        velocity=[[2, 0, 0], [-2, 0, 0]]))
    x0, v0 = g.positions.copy(), g.velocities.copy()
    with pytest.raises(ParticleError, match="coincident"):
        g.evolve_model(0.5)
    assert g.time == 0.0 and np.array_equal(g.positions, x0) and np.array_equal(g.velocities, v0)


def test_evolving_to_model_time_after_a_unit_round_trip_is_a_no_op():
    conv = nbody_units(mass=1e5 * u.Msun, length=10 * u.pc)
    for t in np.linspace(0.001, 0.05, 40):
        g = _one(conv)
        g.evolve_model(t)
        g.evolve_model(g.model_time)  # may come back an ulp below t
        assert g.time == t


def test_eps_equal_to_the_codes_epsilon_up_to_round_off_is_accepted():
    conv = nbody_units(mass=1e5 * u.Msun, length=10 * u.pc)
    g = DirectGravity(conv, epsilon=0.001)
    g.particles.add_particles(Particles(1, converter=conv, mass=[1] * u.Msun))
    for eps in np.linspace(0.0001, 0.01, 50):
        g.parameters.epsilon = eps
        g.get_gravity_at_point(eps * 10 * u.pc, [1] * u.pc, [0] * u.pc, [0] * u.pc)


def test_duplicate_ids_are_refused():
    with pytest.raises(ParticleError, match="unique"):
        Particles(2, id=[7, 7])


def test_bridge_kick_with_wrong_shape_is_a_particle_error():
    b = Bridge(timestep=0.01)
    b.add_system(_one())
    with pytest.raises(ParticleError, match="dv"):
        b.kick([0], np.zeros((2, 3)))
