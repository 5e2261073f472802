import astropy.units as u
import pytest

from codes import ParameterError, UnitError, nbody_units
from codes.gravity import DirectGravity, ReboundGravity


def test_parameters_convert_quantities_to_code_units():
    conv = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)
    g = DirectGravity(conv, epsilon=100 * u.pc, timestep=conv.time_si * u.s / 8)
    assert g.parameters.epsilon == pytest.approx(0.1, rel=1e-14)
    assert g.parameters.timestep == pytest.approx(0.125, rel=1e-14)
    assert g.parameters.quantity("epsilon").to_value(u.pc) == pytest.approx(100.0, rel=1e-14)


def test_unknown_parameter_is_named_with_the_known_ones():
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) \['theta'\].*epsilon"):
        DirectGravity(theta=0.5)
    g = DirectGravity()
    with pytest.raises(ParameterError, match="no parameter 'eps'"):
        g.parameters.eps = 0.1


def test_choices_ranges_and_dimensions_are_checked():
    with pytest.raises(ParameterError, match="choose one of"):
        ReboundGravity(integrator="mercurius")
    with pytest.raises(ParameterError, match="plummer"):
        ReboundGravity(softening="spline")  # rebound has Plummer softening only
    with pytest.raises(ParameterError, match="> 0"):
        DirectGravity(timestep=0.0)
    with pytest.raises(UnitError, match="timestep.*expected time"):
        DirectGravity(timestep=1 * u.kg)
    g = DirectGravity(epsilon=0.1)
    with pytest.raises(ParameterError):
        g.parameters.threads = -2
    assert g.parameters.epsilon == 0.1 and g.parameters.threads == 0
