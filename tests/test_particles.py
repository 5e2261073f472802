import astropy.units as u
import numpy as np
import pytest

from codes import Particles, ParticleError, UnitError, nbody_units


@pytest.fixture
def conv():
    return nbody_units(mass=1 * u.Msun, length=1 * u.au)


def test_fields_are_declared_with_dtype_and_unit(conv):
    p = Particles(3, converter=conv, fields=("u", "h"))
    assert set(p.fields) == {"mass", "position", "velocity", "id", "u", "h"}
    assert p.raw("position").shape == (3, 3) and p.raw("position").dtype == np.float64
    assert p.raw("id").dtype == np.int64 and len(np.unique(p.raw("id"))) == 3
    p.position = [[1, 2, 3]] * 3 * u.au
    assert p.position.unit == u.au


def test_raw_is_the_live_array_not_a_copy():
    p = Particles(4)
    raw = p.raw("mass")
    p.mass = [1.0, 2.0, 3.0, 4.0]
    assert raw[2] == 3.0 and np.shares_memory(raw, p.raw("mass"))


def test_subsets_write_through_to_the_parent():
    p = Particles(5, mass=np.ones(5))
    p[p.raw("mass") > 0][1:3].mass = [7.0, 8.0]
    assert list(p.raw("mass")) == [1.0, 7.0, 8.0, 1.0, 1.0]
    sub = p[[4, 0]]
    sub.velocity = [[1, 0, 0], [0, 2, 0]]
    assert p.raw("velocity")[4, 0] == 1.0 and p.raw("velocity")[0, 1] == 2.0


def test_concatenation_converts_units_and_keeps_ids(conv):
    a = Particles(2, converter=conv, mass=[1, 1] * u.Msun)
    conv2 = nbody_units(mass=2 * u.Msun, length=1 * u.au)
    b = Particles(1, converter=conv2, mass=[1] * u.Msun, fields=("u",))
    c = a + b
    assert len(c) == 3 and "u" in c.fields
    assert np.allclose(c.mass.to_value(u.Msun), [1, 1, 1])
    assert list(c.raw("id")) == list(a.raw("id")) + list(b.raw("id"))


def test_channel_copies_by_id_and_converts(conv):
    mine = Particles(3, converter=conv, mass=[1, 2, 3] * u.Msun)
    conv_km = nbody_units(mass=1 * u.Msun, length=1e3 * u.km)
    theirs = Particles(0, converter=conv_km)
    theirs.add_particles(mine[::-1])
    theirs.position = np.arange(9.0).reshape(3, 3) * 1e3 * u.km
    theirs.new_channel_to(mine).copy(attributes=["position"])
    # theirs holds mine in reverse order: matching is by id, not by position in the set
    assert np.allclose(mine.position.to_value(u.km)[::-1], np.arange(9.0).reshape(3, 3) * 1e3)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("position", np.full((3, 2), 1.0), r"shape \(3, 2\).*expected \(3, 3\)"),
        ("position", [[np.nan, 0, 0]] * 3, "non-finite"),
        ("velocity", [[np.inf, 0, 0]] * 3, "non-finite"),
        ("mass", [1.0, -1.0, 1.0], "negative"),
        ("mass", [1.0, 2.0], r"shape \(2,\)"),
        ("mass", [1.0, 1.0, 1.0] * u.m, "mass.*expected mass"),
    ],
)
def test_bad_values_are_refused_and_nothing_changes(field, value, match):
    p = Particles(3, mass=np.ones(3))
    before = {f: p.raw(f).copy() for f in p.fields}
    with pytest.raises((ParticleError, UnitError), match=match):
        setattr(p, field, value)
    for f in p.fields:
        assert np.array_equal(before[f], p.raw(f))


def test_unknown_field_is_named():
    with pytest.raises(ParticleError, match="unknown particle field 'colour'"):
        Particles(2, colour=[1, 2])
    with pytest.raises(AttributeError, match="add_field"):
        Particles(2).rho
