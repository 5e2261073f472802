"""A Kepler orbit split across two codes in a Bridge: second order, closes, exact times."""

import astropy.units as u
import numpy as np
import pytest
from helpers import measured_order, tol

from bridge import Bridge
from codes import Particles, nbody_units
from codes.errors import ParameterError, TimeError
from codes.gravity import DirectGravity, ReboundGravity

M_STAR, M_PLANET, A, ECC = 1.0, 1e-3, 1.0, 0.5
GM = M_STAR + M_PLANET
PERIOD = 2 * np.pi * np.sqrt(A**3 / GM)


def kepler_relative(t):
    """Analytic relative position (planet - star), starting at periapsis on +x."""
    mean = 2 * np.pi * np.asarray(t) / PERIOD
    E = mean.copy()
    for _ in range(50):  # Newton on E - e sin E = M
        E = E - (E - ECC * np.sin(E) - mean) / (1 - ECC * np.cos(E))
    return np.stack([A * (np.cos(E) - ECC), A * np.sqrt(1 - ECC**2) * np.sin(E), 0 * E], axis=-1)


def kepler_pair(ecc=ECC, conv_star=None, conv_planet=None, unit=None):
    """Star and planet in the centre-of-mass frame, as two particle sets."""
    rp = A * (1 - ecc)
    vp = np.sqrt(GM * (1 + ecc) / (A * (1 - ecc)))
    f_s, f_p = -M_PLANET / GM, M_STAR / GM
    pos, vel = np.array([[rp, 0, 0]]), np.array([[0, vp, 0]])
    lu, vu, mu = (1, 1, 1) if unit is None else unit
    star = Particles(1, converter=conv_star, mass=[M_STAR] * mu, position=f_s * pos * lu, velocity=f_s * vel * vu)
    planet = Particles(1, converter=conv_planet, mass=[M_PLANET] * mu, position=f_p * pos * lu, velocity=f_p * vel * vu)
    return star, planet


def split_kepler(dt, ecc=ECC):
    star_code = DirectGravity(timestep=dt)
    planet_code = ReboundGravity(integrator="leapfrog", timestep=dt)
    s, p = kepler_pair(ecc)
    star_code.particles.add_particles(s)
    planet_code.particles.add_particles(p)
    b = Bridge(timestep=dt)
    b.add_system(star_code, (planet_code,))
    b.add_system(planet_code, (star_code,))
    return b, star_code, planet_code


def errors(dt):
    b, s, p = split_kepler(dt)
    e0 = b.energy().total
    de = 0.0
    for t in PERIOD * np.arange(1, 21) / 20:
        b.evolve_model(t)
        assert b.time == t and s.time == t and p.time == t
        de = max(de, abs(b.energy().total / e0 - 1))
    rel = p.positions[0] - s.positions[0]
    ref = kepler_relative(PERIOD)
    phase = abs(np.arctan2(rel[1], rel[0]) - np.arctan2(ref[1], ref[0]))
    return de, phase


def test_energy_and_phase_errors_fall_as_dt_squared():
    dts = PERIOD / np.array([200, 400, 800])
    de, ph = zip(*(errors(dt) for dt in dts))
    for errs in (de, ph):
        order = measured_order(dts, errs)
        assert tol("kepler.order_min") <= order <= tol("kepler.order_max"), (errs, order)


def test_orbit_closes_at_small_step():
    b, s, p = split_kepler(PERIOD / 20000, ecc=0.1)
    start = p.positions[0] - s.positions[0]
    b.evolve_model(PERIOD)
    assert np.linalg.norm(p.positions[0] - s.positions[0] - start) < tol("kepler.closure")


def test_kick_work_balances_kinetic_energy_change():
    b, s, p = split_kepler(PERIOD / 100)
    k0 = b.energy()
    b.evolve_model(0.3 * PERIOD)
    k1 = b.energy()
    # single-particle codes only drift, so every change of K is bridge kick work
    dk = sum(k1.kinetic.values()) - sum(k0.kinetic.values())
    assert dk == pytest.approx(sum(k1.kick_work.values()), rel=1e-12, abs=1e-15)
    assert len(k1.cross) == 1  # a two-way pair is one interaction energy


def test_nested_bridge_is_a_system_and_a_field():
    dt = PERIOD / 300
    flat, s1, p1 = split_kepler(dt)
    flat.evolve_model(0.4 * PERIOD)

    s2 = DirectGravity(timestep=dt)
    p2 = ReboundGravity(integrator="leapfrog", timestep=dt)
    a, b_ = kepler_pair()
    s2.particles.add_particles(a)
    p2.particles.add_particles(b_)
    inner = Bridge(timestep=dt)
    inner.add_system(s2)  # the star wrapped in a bridge of its own
    outer = Bridge(timestep=dt)
    outer.add_system(inner, (p2,))
    outer.add_system(p2, (inner,))
    outer.evolve_model(0.4 * PERIOD)
    assert np.array_equal(s1.positions, s2.positions) and np.array_equal(p1.positions, p2.positions)
    assert np.array_equal(inner.field_at(p2.positions).acceleration, s2.field_at(p2.positions).acceleration)


def test_one_way_coupling_leaves_the_source_alone():
    dt = PERIOD / 200
    star = DirectGravity(timestep=dt)
    planet = DirectGravity(timestep=dt)
    s, p = kepler_pair()
    star.particles.add_particles(s)
    planet.particles.add_particles(p)
    b = Bridge(timestep=dt)
    b.add_system(planet, (star,))
    b.add_system(star)
    v0 = star.velocities.copy()
    b.evolve_model(0.5 * PERIOD)
    assert np.array_equal(star.velocities, v0)  # never kicked
    assert not np.array_equal(planet.velocities, p.raw("velocity"))


def test_codes_in_different_units_couple_consistently():
    dt = PERIOD / 400
    ref, s_ref, p_ref = split_kepler(dt)
    ref.evolve_model(0.25 * PERIOD)

    c_au = nbody_units(mass=1 * u.Msun, length=1 * u.au)  # code units of the reference run
    c_2au = nbody_units(mass=1 * u.Msun, length=2 * u.au)
    speed = c_au.length_si / c_au.time_si * u.m / u.s
    tunit = c_au.time_si * u.s
    s, p = kepler_pair()
    s_code = DirectGravity(converter=c_au, timestep=dt * tunit)
    p_code = DirectGravity(converter=c_2au, timestep=dt * tunit)
    for code, ps in ((s_code, s), (p_code, p)):
        code.particles.add_particles(Particles(1, converter=c_au, mass=ps.raw("mass") * u.Msun,
                                               position=ps.raw("position") * u.au, velocity=ps.raw("velocity") * speed))
    b = Bridge(timestep=dt * tunit, converter=c_au)
    b.add_system(s_code, (p_code,))
    b.add_system(p_code, (s_code,))
    b.evolve_model(0.25 * PERIOD * tunit)
    got = p_code.particles.position.to_value(u.au) - s_code.particles.position.to_value(u.au)
    assert np.allclose(got, p_ref.positions - s_ref.positions, rtol=1e-9, atol=1e-12)


def test_bridge_refuses_bad_setup_before_running():
    b, s, p = split_kepler(PERIOD / 100)
    with pytest.raises(TimeError, match="earlier"):
        b.evolve_model(-1.0)
    with pytest.raises(ParameterError, match="timestep"):
        b.timestep = -0.1
    with pytest.raises(TypeError, match="System"):
        b.add_system(object())
    with pytest.raises(ValueError, match="already"):
        b.add_system(s)
    assert b.time == 0.0
