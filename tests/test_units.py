import astropy.constants as const
import astropy.units as u
import numpy as np
import pytest
from helpers import tol

from codes import Particles, UnitError, nbody, nbody_units
from codes.units import LENGTH, SPEED, TIME, from_code, to_code


def test_G_is_one_in_code_units():
    conv = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)
    G_code = const.G.si.value * conv.mass_si * conv.time_si**2 / conv.length_si**3
    assert G_code == pytest.approx(1.0, rel=tol("units.roundtrip_rel"))


@pytest.mark.parametrize(
    "given",
    [
        dict(mass=1 * u.Msun, length=1 * u.au),
        dict(mass=1 * u.Msun, time=1 * u.yr),
        dict(mass=1 * u.Msun, speed=30 * u.km / u.s),
        dict(length=1 * u.au, time=1 * u.yr),
        dict(length=1 * u.kpc, speed=200 * u.km / u.s),
        dict(time=1 * u.Myr, speed=1 * u.km / u.s),
    ],
)
def test_any_two_base_quantities_define_the_same_system(given):
    conv = nbody_units(**given)
    for key, q in given.items():
        dim = {"mass": (1, 0, 0), "length": LENGTH, "time": TIME, "speed": SPEED}[key]
        assert to_code(q, dim, conv, key) == pytest.approx(1.0, rel=tol("units.roundtrip_rel"))
    # Kepler's third law in code units: a 1 AU orbit around 1 Msun has period 2 pi / sqrt(G M).
    assert const.G.si.value * conv.mass_si * conv.time_si**2 / conv.length_si**3 == pytest.approx(1.0, rel=1e-12)


def test_round_trip_physical_code_physical():
    conv = nbody_units(mass=1e5 * u.Msun, length=2 * u.pc)
    v = [1.0, -2.5, 300.0] * u.km / u.s
    back = from_code(to_code(v, SPEED, conv, "v"), SPEED, conv)
    assert np.allclose(back.to_value(u.km / u.s), v.value, rtol=tol("units.roundtrip_rel"), atol=0)


def test_wrong_dimension_names_field_and_expected_dimension():
    conv = nbody_units(mass=1 * u.Msun, length=1 * u.au)
    with pytest.raises(UnitError, match=r"velocity.*expected speed"):
        Particles(1, converter=conv, velocity=[[1, 0, 0]] * u.kg)


def test_physical_units_without_converter_are_refused():
    with pytest.raises(UnitError, match="position.*no unit converter"):
        Particles(1, position=[[1, 0, 0]] * u.kpc)


def test_nbody_quantities_need_no_converter():
    p = Particles(1, position=[[2, 0, 0]] * nbody.length)
    assert p.raw("position")[0, 0] == 2.0
    assert p.position.unit == nbody.length


@pytest.mark.parametrize("given", [dict(mass=1 * u.Msun), dict(mass=1 * u.Msun, length=1 * u.au, time=1 * u.yr)])
def test_converter_needs_exactly_two(given):
    with pytest.raises(UnitError, match="exactly two"):
        nbody_units(**given)


def test_converter_refuses_wrong_dimension_and_non_positive():
    with pytest.raises(UnitError, match="length"):
        nbody_units(mass=1 * u.Msun, length=1 * u.s)
    with pytest.raises(UnitError, match="positive"):
        nbody_units(mass=-1 * u.Msun, length=1 * u.au)
