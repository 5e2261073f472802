"""Supernova-like feedback: Poisson event times, dense-gas choice, booking, and stiff point injections.

The event times depend on the seed only (two integrators see the same
events), the choice is uniform among dense particles (else the densest), the
energy goes through inject_energy (prompt response + limiter) and is booked;
injections of 1e4 - 1e6 times a particle's thermal energy conserve energy.
"""

import astropy.units as u
import numpy as np
import pytest
from helpers import tol

from codes import CodeError, ParameterError, UnitError, nbody_units
from codes.hydro import SPH, Cooling, SupernovaFeedback
from codes.ic import lattice

CONV = nbody_units(mass=1e5 * u.Msun, length=100 * u.pc)


def draw_events(fb, n):
    times = []
    for _ in range(n):
        times.append(fb.next_time())
        fb.record(times[-1], 0, 0)
    return np.array(times)


def test_event_times_are_the_seeded_poisson_process():
    rate, n = 50.0, 4000
    times = draw_events(SupernovaFeedback(rate, 1.0, seed=7), n)
    rng = np.random.default_rng(7)  # the same Generator: one exponential wait and one uniform per event
    ref = np.cumsum([(rng.exponential(1.0 / rate), rng.random())[0] for _ in range(n)])
    assert np.array_equal(times, ref)
    waits = np.diff(np.concatenate([[0.0], times]))
    assert abs(waits.mean() * rate - 1.0) < tol("cooling.poisson_sigmas") / np.sqrt(n)  # exponential: sd = mean
    counts = np.bincount(np.floor(times).astype(int))[:-1]  # events per unit time: Poisson, variance = mean
    assert abs(counts.mean() - rate) < tol("cooling.poisson_sigmas") * np.sqrt(rate / len(counts))


def test_state_restores_the_draws():
    fb = SupernovaFeedback(10.0, 1.0, seed=3)
    draw_events(fb, 5)
    fb.next_time()  # a pending draw is not part of the state
    state, t_last = fb.state, fb.last_event_time
    ahead = draw_events(fb, 5)
    other = SupernovaFeedback(10.0, 1.0, seed=99)
    other.state, other.last_event_time = state, t_last
    assert np.array_equal(draw_events(other, 5), ahead)


def test_choice_is_uniform_among_dense_particles_else_the_densest():
    rho = np.arange(100) / 100.0
    fb = SupernovaFeedback(1.0, 1.0, density_threshold=0.895, seed=1)
    n = 3000
    picks = []
    for _ in range(n):
        picks.append(fb.choose(rho))
        fb.record(0.0, picks[-1], 0)
    picks = np.array(picks)
    assert picks.min() == 90  # only rho > 0.895
    counts = np.bincount(picks - 90, minlength=10)
    sd = np.sqrt(n * 0.1 * 0.9)
    assert np.all(np.abs(counts - n / 10) < tol("cooling.poisson_sigmas") * sd)
    assert SupernovaFeedback(1.0, 1.0, density_threshold=2.0).choose(rho) == 99  # none dense: the densest


def test_a_particle_crossing_the_threshold_changes_the_choice_only_when_it_wins():
    # two runs that differ by round-off differ in a marginal candidate or two; the other picks must not shift
    rng = np.random.default_rng(3)
    rho = rng.uniform(0.0, 1.0, 500)
    a, b = (SupernovaFeedback(1.0, 1.0, density_threshold=0.5, seed=8) for _ in range(2))
    marginal = np.argsort(np.abs(rho - 0.5))[:3]
    rho_b = rho.copy()
    rho_b[marginal] = 1.0 - rho_b[marginal]  # three particles cross the threshold one way or the other
    same, n = 0, 400
    for _ in range(n):
        pa, pb = a.choose(rho), b.choose(rho_b)
        same += pa == pb
        a.record(0.0, pa, 0)
        b.record(0.0, pb, 0)
    assert same >= n * (1 - tol("cooling.choice_shift"))  # ~3 of ~250 candidates: ~1% of the picks may differ


def run_with_feedback(cfl, timestep, t_end=0.04):
    fb = SupernovaFeedback(rate=100.0, energy_per_event=0.02, density_threshold=1.0, n_heated="kernel", seed=5)
    p = lattice((10, 10, 10), 0.1, u=1e-3, perturb=0.3, seed=2)
    code = SPH(timestep=timestep, box=(1.0, 1.0, 1.0), cfl=cfl, feedback=fb)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    e0 = code.kinetic() + code.thermal()
    code.evolve_model(t_end)
    err = (code.kinetic() + code.thermal() - e0 - code.injected_energy) / code.injected_energy
    return code, fb.events, err


def test_two_integrators_see_the_same_events_and_the_energy_is_booked():
    code_a, ev_a, err_a = run_with_feedback(0.3, 0.25)
    code_b, ev_b, err_b = run_with_feedback(0.15, 0.5)
    assert len(ev_a) >= 3 and np.array_equal(ev_a["time"], ev_b["time"])
    for code, ev in ((code_a, ev_a), (code_b, ev_b)):
        # applied after the first step end at or after the event: never early, at most one longest step late
        delay = ev["t_applied"] - ev["time"]
        assert np.all((delay >= 0) & (delay <= code.parameters.timestep))
        assert code.injected_energy == pytest.approx(len(ev) * 0.02, rel=1e-13)
        assert np.all(code.particles.raw("rho")[ev["index"]] > 0.5)  # dense at the time (threshold 1 at t)
        assert np.array_equal(code.particles.raw("id")[ev["index"]], ev["id"])
    assert abs(err_a) < tol("cooling.feedback_energy") and abs(err_b) < tol("cooling.feedback_energy")


def point_injection(factor, rings, n=12):
    # cold gas on long steps (0.25, level 1), one particle gets factor x its thermal energy mid-step
    p = lattice((n, n, n), 1.0 / n, u=1e-2)
    code = SPH(timestep=0.5, box=(1.0, 1.0, 1.0), prompt_response_rings=rings)
    code.particles.add_particles(p)
    code.evolve_model(0.125)
    assert not code.synchronised.any()
    e0 = code.kinetic() + code.thermal()
    x = code.particles.raw("position")
    c = int(np.argmin(np.linalg.norm(x - 0.5, axis=1)))
    code.inject_energy([c], factor * code.particles.raw("u")[c])
    E = code.injected_energy
    code.evolve_model(0.125 + np.sqrt(0.25**5 / E))  # Sedov: the blast reaches r = 0.25 (~ 2h)
    u_end = code.particles.raw("u")
    assert np.isfinite(u_end).all() and u_end.min() > 0
    return abs(code.kinetic() + code.thermal() - e0 - E) / E, code


@pytest.mark.parametrize("factor", [1e4, 1e5, 1e6])
def test_point_injection_of_up_to_1e6_times_the_thermal_energy_conserves_energy(factor):
    err, code = point_injection(factor, rings=2)
    assert code.levels.max() - code.levels.min() >= 5  # the blast ran on much shorter steps
    assert err < tol("cooling.point_injection")


def test_point_injection_needs_the_second_ring():
    # the same 1e6 injection with only the heated particle's kernel synchronised: far off in
    # energy (10^3: 94%), or (12^3) the kicked second ring collapses a step to underflow
    try:
        err, _ = point_injection(1e6, rings=1)
    except CodeError as exc:
        assert "step underflow" in str(exc) or "went bad" in str(exc)
    else:
        assert err > tol("cooling.point_injection_one_ring")


def test_units_and_bad_input():
    fb = SupernovaFeedback(1 / u.Myr, 1e51 * u.erg, 1e-24 * u.g / u.cm**3, converter=CONV)
    assert fb.rate == pytest.approx(CONV.time_si / 3.15576e13, rel=1e-12)
    assert fb.energy_per_event == pytest.approx(1e44 / (CONV.mass_si * (CONV.length_si / CONV.time_si) ** 2),
                                                rel=1e-12)
    assert fb.density_threshold == pytest.approx(1e-21 / (CONV.mass_si / CONV.length_si**3), rel=1e-12)
    with pytest.raises(UnitError, match="mass density"):
        SupernovaFeedback(1 / u.Myr, 1e51 * u.erg, 1.0 / u.cm**3, converter=CONV)
    with pytest.raises(UnitError, match="energy"):
        SupernovaFeedback(1 / u.Myr, 1.0 * u.K, converter=CONV)
    with pytest.raises(UnitError, match="converter"):
        SupernovaFeedback(1 / u.Myr, 1e51 * u.erg)
    with pytest.raises(ParameterError, match="n_heated"):
        SupernovaFeedback(1.0, 1.0, n_heated=2)
    with pytest.raises(ParameterError, match="rate"):
        SupernovaFeedback(0.0, 1.0)
    with pytest.raises(ParameterError, match="seed"):
        SupernovaFeedback(1.0, 1.0, seed=-1)
    with pytest.raises(ParameterError, match="feedback.*SupernovaFeedback"):
        SPH(feedback=3)
    with pytest.raises(ParameterError, match="cooling.*Cooling"):
        SPH(cooling="yes")
    p = lattice((8, 8, 8), 1 / 8, u=1.0)
    code = SPH(timestep=0.1, eos="isothermal", sound_speed=1.0, cooling=Cooling(CONV))
    code.particles.add_particles(p)
    with pytest.raises(ParameterError, match="eos = 'ideal'"):
        code.evolve_model(0.1)
    assert code.radiated_energy == 0.0 and code.time == 0.0  # nothing changed
    code = SPH(CONV, timestep=0.1, cooling=Cooling(nbody_units(mass=1 * u.Msun, length=1 * u.pc)))
    with pytest.raises(ParameterError, match="converter"):
        code.evolve_model(0.1)


def test_events_before_model_time_are_applied_at_once():
    # an event process that starts before the code's time (a restart, a late start)
    p = lattice((8, 8, 8), 1 / 8, u=1e-2)
    code = SPH(timestep=0.1, box=(1.0, 1.0, 1.0))
    code.particles.add_particles(p)
    code.evolve_model(0.2)
    fb = SupernovaFeedback(rate=20.0, energy_per_event=1e-3, seed=4)  # events from t = 0 on
    code.parameters.feedback = fb
    e0 = code.kinetic() + code.thermal()
    code.evolve_model(0.3)
    ev = fb.events
    early = ev["time"] <= 0.2
    assert early.any() and np.all(ev["t_applied"][early] == pytest.approx(0.2, abs=1e-12))
    assert np.all(np.diff(ev["t_applied"]) >= 0) and code.time == 0.3
    assert code.injected_energy == pytest.approx(1e-3 * len(ev), rel=1e-13)
    assert abs(code.kinetic() + code.thermal() - e0 - code.injected_energy) < tol("cooling.feedback_energy") * (
        code.injected_energy)
