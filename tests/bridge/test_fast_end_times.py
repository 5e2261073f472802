"""FAST ends exactly at any requested time (issue 11, item 2), FAST and Ind alike.

Eras end on multiples of dt_max; a requested end off that ladder is made a
sync point by running the last stretch on a ladder rescaled to end there
(codes.timeline.final_ladder). What would break: an end time a tick off the
request, particles left mid-step, a sliver step (all particles forced through
steps of a tick), or an energy error worse than the on-grid runs around it.
"""

import numpy as np
import pytest
from helpers import tol

from bridge.scenes import evrard, galaxy
from codes import timeline as tl
from codes.errors import TimeError


def _run(scene, integrator, times, n):
    system, gas, _ = galaxy.build(n, integrator) if scene == "galaxy" else evrard.build(scene, n, integrator)
    e0 = system.energy()
    for t in times:
        system.evolve(t)
    e = system.energy()
    return system, gas, abs(e["budget"] - e0["budget"]) / abs(e0["total"])


CASES = [("evrard", 0.123, 0.0625, 0.125, 600), ("evrard", 0.8, 0.75, 0.8125, 600),
         ("galaxy", 0.3, 0.25, 0.5, 600)]


@pytest.mark.parametrize("integrator", ["fast", "ind"])
@pytest.mark.parametrize("scene,t,lo,hi,n", CASES)
def test_an_off_grid_end_is_reached_to_the_bit_with_an_error_bracketed_by_the_grid(scene, t, lo, hi, n, integrator):
    system, gas, err = _run(scene, integrator, [t], n)
    assert system.time == t and all(s.time == t for s in system.systems)
    assert gas.synchronised.all()
    _, _, err_lo = _run(scene, integrator, [lo], n)
    s_hi, _, err_hi = _run(scene, integrator, [hi], n)
    assert err <= tol("end_time.bracket_factor") * max(err_lo, err_hi)
    assert system.counters.gravity_steps <= tol("end_time.work_factor") * s_hi.counters.gravity_steps


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_stepping_through_next_sync_time_is_the_same_run_bit_for_bit(integrator):
    # what the runner does between checkpoints: the same steps as one evolve
    a, ga, _ = _run("evrard", integrator, [0.8], 400)
    b, gb, _ = evrard.build("evrard", 400, integrator)
    stops = []
    while b.time < 0.8:
        b.evolve(b.next_sync_time(0.8))
        stops.append(b.time)
    # the era ends (multiples of dt_max = 1/16) up to the last stretch [0.75, 0.8], then the end itself
    assert stops == [k / 16 for k in range(1, 13)] + [0.8]
    for f in ("position", "velocity", "u"):
        assert np.array_equal(ga.particles.raw(f), gb.particles.raw(f))


def test_after_an_off_grid_end_the_run_goes_back_to_the_dt_max_ladder():
    system, gas, _ = evrard.build("evrard", 400, "fast")
    e0 = system.energy()["total"]
    for t in (0.123, 0.2, 0.25, 0.3125):
        system.evolve(t)
        assert system.time == t and gas.time == t and gas.synchronised.all()
    assert system._dt == system.dt_max  # 0.3125 lies on the ladder re-anchored at 0.2
    assert abs(system.energy()["total"] / e0 - 1) < tol("fast.evrard_energy_t05")


def test_an_end_closer_than_the_deepest_step_is_refused_before_anything_moves():
    system, gas, _ = evrard.build("evrard", 400, "fast")
    x = gas.positions.copy()
    with pytest.raises(TimeError, match="t_end"):
        system.evolve(1e-25)
    assert system.time == 0.0 and np.array_equal(gas.positions, x)


@pytest.mark.parametrize("span", [1e-7, 0.01, 0.0625, 0.4, 0.5, 0.74, 0.99, 1.0, 1.2, 1.999])
def test_final_ladder_keeps_every_step_within_half_its_size_and_ends_exactly(span):
    dt_max, K = 1.0, 30
    dt, stop = tl.final_ladder(span, dt_max, K)
    assert dt_max / 2 < dt <= dt_max
    assert stop * (dt / 2**K) == span  # exact: powers of two only
    assert stop in (2 << K, *(1 << k for k in range(K + 1)))


def test_final_ladder_refuses_a_stretch_below_the_deepest_step():
    with pytest.raises(TimeError, match="max_level"):
        tl.final_ladder(1e-12, 1.0, 30)
    with pytest.raises(TimeError):
        tl.final_ladder(2.0, 1.0, 30)


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_ends_inside_an_era_leave_no_hydro_step_across_the_next_sync_point(integrator):
    # galaxy dt_max = 0.25: 0.0625 and 0.125 are on the ladder but inside the first era. Ind once
    # kept the hydro code's start-up level at the start of the era 0 -> 0.0625: a hydro step
    # across the sync point, and the next kick found gas mid-step (StateError)
    system, gas, _ = galaxy.build(400, integrator)
    for t in (0.0625, 0.125, 0.3):
        system.evolve(t)
        assert system.time == t and gas.synchronised.all()
