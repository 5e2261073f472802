"""SPH.adopt_timeline: a coupler's step grid (origin + k dt_max / 2**max_level) taken over at a synchronised time."""

import numpy as np
import pytest
from helpers import tol

from codes.errors import ParameterError, StateError, TimeError
from codes.hydro import SPH
from codes.ic import lattice

FIELDS = ("position", "velocity", "u", "h", "rho")
DT = 1 / 16  # a power of two: every tick time is exact, so one grid shifted by whole dt_max is the same grid


def box(**params):
    """A disordered periodic box with a sinusoidal u: steps on several levels."""
    p = lattice((10, 10, 10), 0.1, u=1.0, perturb=0.4, seed=3)
    p.u = 1.0 + 0.5 * np.sin(2 * np.pi * p.raw("position")[:, 0])
    code = SPH(box=(1.0, 1.0, 1.0), **params)
    code.particles.add_particles(p)
    return code


def state(code):
    return [code.particles.raw(f).copy() for f in FIELDS] + [code.levels, code._t0f.copy(), code._t1 - code._t0]


def assert_same(a, b):
    for x, y in zip(state(a), state(b), strict=True):
        assert np.array_equal(x, y)


def test_before_the_start_it_sets_the_parameters_and_changes_no_bit():
    ref = box(timestep=DT, max_level=20)
    ref.evolve(0.25)
    code = box()
    code.adopt_timeline(0.0, DT, 20)
    assert code.parameters.timestep == DT and code.parameters.max_level == 20
    code.evolve(0.25)
    assert_same(code, ref)


def test_adopting_the_same_timeline_at_a_synchronised_time_changes_no_bit():
    ref = box(timestep=DT)
    ref.evolve(0.5)
    code = box(timestep=DT)
    code.evolve(0.25)
    assert code.synchronised.all() and len(np.unique(code.levels)) >= 2
    code.adopt_timeline(0.25, DT, 30)
    code.evolve(0.5)
    assert_same(code, ref)


def test_re_anchoring_keeps_levels_and_starts_every_step_at_tick_0():
    code = box(timestep=DT)
    code.evolve(0.25)
    levels = code.levels
    code.adopt_timeline(0.25, 2 * DT, 25)
    assert np.array_equal(code.levels, levels)
    assert np.array_equal(code.steps, 2 * DT / 2.0**levels)  # each level's step on the new ladder
    assert code._origin == 0.25 and code._T == 0 and code._tick == 2 * DT / 2**25
    assert np.all(code._t0 == 0) and np.all(code._t0f == 0.25) and np.array_equal(code._t1, 2 ** (25 - levels))
    assert code.synchronised.all() and code.parameters.max_level == 25


def test_refused_mid_step_or_off_model_time_or_too_shallow_and_nothing_changes():
    code = box(timestep=DT)
    code.evolve(DT + DT / 4)  # the longer steps are mid-step here
    assert not code.synchronised.all()
    before = state(code) + [code._t0.copy(), code._origin, code._T]

    def unchanged():
        for x, y in zip(before, state(code) + [code._t0, code._origin, code._T], strict=True):
            assert np.array_equal(x, y)
        assert code.parameters.timestep == DT and code.parameters.max_level == 30

    with pytest.raises(StateError, match=r"particle \d+ \(and \d+ more\) is mid-step at t = 0.078125; adopt a "
                       r"timeline only where every particle is synchronised"):
        code.adopt_timeline(code.time, DT, 30)
    unchanged()
    with pytest.raises(StateError, match=r"origin = 0.0 is not model_time = 0.078125; .* pass origin = code.time"):
        code.adopt_timeline(0.0, DT, 30)
    unchanged()
    with pytest.raises(ParameterError, match=r"parameters.max_level = 0: must be an integer in 1..60"):
        code.adopt_timeline(code.time, DT, 0)
    unchanged()
    code.evolve(2 * DT)
    deepest = int(code.levels.max())
    with pytest.raises(TimeError, match=rf"deeper than max_level = {deepest - 1}; adopt max_level >= {deepest}"):
        code.adopt_timeline(code.time, DT, deepest - 1)
    assert code.parameters.max_level == 30
    fresh = box()
    with pytest.raises(StateError, match=r"origin = 0.5 is not model_time = 0.0"):
        fresh.adopt_timeline(0.5, DT, 30)
    assert fresh.parameters.timestep is None


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_a_run_continued_on_a_rescaled_ladder_is_stable_and_conserves_energy(scale):
    """The box of tests/hydro/test_energy.py (bound sph.energy_box), its ladder halved or doubled at t = 0.1.

    Measured: 3.6e-5 (halved), 1.7e-5 (doubled), 3.0e-5 unchanged; the levels shift by one, the steps stay.
    """
    p = lattice((12, 12, 12), 1 / 12, u=1.0, perturb=0.4, seed=3)
    p.u = 1.0 + 0.5 * np.sin(2 * np.pi * p.raw("position")[:, 0])
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), cfl=0.3)
    code.particles.add_particles(p)
    code.evolve(0.0)
    e0 = code.kinetic() + code.thermal()
    code.evolve(0.1)
    code.adopt_timeline(0.1, 0.05 * scale, 30)
    code.evolve(0.3)
    assert code.synchronised.all() and code.parameters.timestep == 0.05 * scale
    assert len(np.unique(code.levels)) >= 2  # still individual steps
    assert abs(code.kinetic() + code.thermal() - e0) / e0 < tol("sph.energy_box")
