"""Bad input: clear, typed errors naming the field, before anything changes."""

import numpy as np
import pytest

from codes import Particles
from codes.errors import ParameterError, ParticleError, StateError, TimeError
from codes.hydro import SPH
from codes.ic import lattice


def gas(n=6, **fields):
    p = lattice((n, n, n), 1.0 / n, u=1.0)
    for k, v in fields.items():
        setattr(p, k, v)
    return p


def fresh():
    return SPH(timestep=0.05, box=(1.0, 1.0, 1.0))


@pytest.mark.parametrize("field, value, match", [
    ("u", -1.0, "u = -1.0; specific internal energy must be >= 0"),
    ("h", 0.0, "h = 0.0; set particles.h > 0"),
])
def test_bad_particle_fields_are_refused_before_anything_changes(field, value, match):
    code = fresh()
    code.particles.add_particles(gas())
    n0 = len(code.particles)
    bad = gas()
    vals = bad.raw(field).copy()
    vals[3] = value
    bad._data[field] = vals  # bypass the particle set's own check (u, h >= 0) to reach the code's
    with pytest.raises(ParticleError, match=match):
        code.particles.add_particles(bad)
    assert len(code.particles) == n0


def test_nan_u_is_refused_by_the_particle_set():
    p = gas()
    with pytest.raises(ParticleError, match="u: particle 0 has a non-finite value"):
        p.u = np.full(len(p), np.nan)


def test_particle_outside_the_periodic_box():
    p = gas()
    x = p.raw("position").copy()
    x[5] = [0.5, 7.0, 0.5]
    p.position = x
    code = fresh()
    with pytest.raises(ParticleError, match=r"particle 5 has position\[1\] = 7.0 outside the periodic box"):
        code.particles.add_particles(p)
    assert len(code.particles) == 0


def test_all_coincident_particles():
    n = 100
    p = Particles(n, fields=("u", "h"), mass=np.full(n, 0.01), position=np.full((n, 3), 0.3), u=1.0, h=0.1)
    with pytest.raises(ParticleError, match="100 particles share the position"):
        fresh().particles.add_particles(p)


def test_two_coincident_particles_are_refused():
    # r_ij = 0 in the pair terms: even two particles at one point give NaN forces
    p = gas(6)
    x = p.raw("position").copy()
    x[37] = x[11]
    p.position = x
    code = fresh()
    with pytest.raises(ParticleError, match=r"2 particles share the position .* \(particle 11 and others\)"):
        code.particles.add_particles(p)
    assert len(code.particles) == 0


def test_too_many_neighbours_is_an_error_and_changes_nothing():
    p = gas(8)
    x = p.raw("position").copy()
    x[:80] = x[0] + 1e-9 * np.arange(80)[:, None]  # 80 particles piled within 1e-7 (not coincident: see above)
    p.position = x
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), max_neighbours=64)
    code.particles.add_particles(p)
    with pytest.raises(ParticleError, match="more than parameters.max_neighbours = 64"):
        code.evolve_model(0.01)
    assert code.time == 0.0 and np.array_equal(code.particles.raw("position"), x)


def test_kernel_larger_than_half_the_box():
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), n_neighbours=200)
    code.particles.add_particles(gas(6))
    with pytest.raises(ParticleError, match="half the periodic box"):
        code.evolve_model(0.01)


def test_parameter_and_call_errors():
    with pytest.raises(ParameterError, match="box"):
        SPH(box=(1.0, -1.0, 1.0))
    with pytest.raises(ParameterError, match="kernel"):
        SPH(kernel="gauss")
    code = SPH(box=(1.0, 1.0, 1.0))
    code.particles.add_particles(gas())
    with pytest.raises(ParameterError, match="timestep"):
        code.evolve_model(0.1)
    code.parameters.timestep = 0.05
    code.evolve_model(0.1)
    with pytest.raises(TimeError, match="earlier"):
        code.evolve_model(0.05)
    with pytest.raises(ParticleError, match="shape"):
        code.kick([0, 1], np.zeros((3, 3)))
    with pytest.raises(ParticleError, match="out of range"):
        code.inject_energy([10**6], [1.0])
    with pytest.raises(ParticleError, match="u = .* < 0"):
        code.inject_energy([0], [-100.0])
    with pytest.raises(ParticleError, match="unique"):
        code.inject_energy([0, 0], [1.0, 1.0])
    code.stop()
    with pytest.raises(StateError):
        code.evolve_model(0.2)


def test_too_few_particles_for_the_neighbour_number():
    code = SPH(timestep=0.1, n_neighbours=500)
    code.particles.add_particles(gas(4))
    with pytest.raises(ParameterError, match="n_neighbours"):
        code.evolve_model(0.1)


def test_step_underflow_stops_with_a_clear_error():
    code = SPH(timestep=10.0, max_level=2, box=(1.0, 1.0, 1.0))
    code.particles.add_particles(gas())
    with pytest.raises(TimeError, match="step underflow"):
        code.evolve_model(1.0)
