"""The FAST-facing interface of the SPH code (codes.interface.BlockStepHydro): kicks, exact end times,
predicted positions, step levels and their rules, ceilings, injection ledger, counters."""

import numpy as np
import pytest

import codes
from codes import HydroCode
from codes.errors import ParameterError, StateError
from codes.hydro import SPH
from codes import timeline as ts
from codes.ic import lattice


def hot_spot_box(**params):
    """Cold lattice with a hot centre: several step levels at once."""
    p = lattice((10, 10, 10), 0.1, u=0.01, perturb=0.1, seed=2)
    x = p.raw("position")
    r = np.linalg.norm(x - 0.5, axis=1)
    p.u = np.where(r < 0.2, 10.0, 0.01)
    params.setdefault("timestep", 0.2)
    code = SPH(box=(1.0, 1.0, 1.0), **params)
    code.particles.add_particles(p)
    return code


def state(code):
    names = ("_x0", "_v0", "_u0", "_a", "_dudt", "_H0", "_rho0", "_t0", "_t1", "_level")
    return {n: getattr(code, n).copy() for n in names} | {
        f: code.particles.raw(f).copy() for f in ("position", "velocity", "u", "h", "rho")}


def test_registered_as_a_hydro_code():
    assert codes.get("sph") is SPH and issubclass(SPH, HydroCode)


def test_zero_kick_changes_nothing():
    a, b = hot_spot_box(), hot_spot_box()
    for c in (a, b):
        c.evolve_model(0.0125)
    sync = np.flatnonzero(a.synchronised)
    assert 0 < sync.size < len(a.particles)
    a.kick(sync, np.zeros((sync.size, 3)))
    for c in (a, b):
        c.evolve_model(0.05)
    sa, sb = state(a), state(b)
    assert all(np.array_equal(sa[k], sb[k]) for k in sa)


def test_kick_only_synchronised_particles():
    code = hot_spot_box()
    code.evolve_model(0.0125)
    sync = code.synchronised
    late = np.flatnonzero(~sync)
    before = state(code)
    with pytest.raises(StateError, match="mid-step"):
        code.kick(late[:3], np.ones((3, 3)))
    after = state(code)
    assert all(np.array_equal(before[k], after[k]) for k in before)
    i = np.flatnonzero(sync)[:5]
    v = code.velocities[i].copy()
    code.kick(i, np.full((5, 3), 0.25))
    assert np.array_equal(code.velocities[i], v + 0.25)


def test_evolve_stops_exactly_on_and_off_the_grid():
    code = hot_spot_box()
    code.evolve_model(0.0125)  # on the grid (timestep / 16)
    assert code.time == 0.0125 and code.model_time.value == 0.0125
    due = code.synchronised
    assert due.any() and not due.all()  # long-step particles are mid-step
    # particles due at t are synchronised: their step starts at the tick of t
    assert np.all(code._t0[due] == code._T)
    t = 0.0125 + 1e-3 * np.pi  # off the grid: everybody ends a short step there
    code.evolve_model(t)
    assert code.time == t and code.synchronised.all()
    code.evolve_model(0.06)
    assert code.time == 0.06


def test_predicted_positions_are_at_model_time():
    code = hot_spot_box()
    code.evolve_model(0.0125)
    x = code.predicted_positions()
    d = code._t - code._t0f
    want = code._x0 + d[:, None] * (code._v0 + 0.5 * d[:, None] * code._a)
    want = np.mod(want, 1.0)
    assert np.allclose(x, want, rtol=0, atol=1e-14)
    assert np.array_equal(x, code.positions)
    with pytest.raises(ValueError):
        code.positions[0, 0] = 1.0  # read-only view


def test_step_rules_align_and_grow_one_level_at_a_time(monkeypatch):
    code = hot_spot_box()
    code.evolve_model(0.0)
    L = code.parameters.max_level
    seen = []
    orig = code._advance

    def spy(T, act, **kw):
        old = code._level[act].copy()
        orig(T, act, **kw)
        if T is not None:
            seen.append((T, old, code._level[act].copy()))

    monkeypatch.setattr(code, "_advance", spy)
    code.evolve_model(0.2)
    assert len(seen) > 8 and len(np.unique(code.levels)) >= 2
    for T, old, new in seen:
        assert np.all(new >= old - 1)
        grew = new < old
        assert np.all(T % (2 * ts.level_ticks(old[grew], L)) == 0)
        assert np.all(T % ts.level_ticks(new, L) == 0)  # a step starts on a multiple of itself
    assert np.all(code._t0 % ts.level_ticks(code._level, L) == 0)


def test_cfl_criterion_sets_the_steps():
    # the CFL criterion alone (limiter off, the energy criterion out of reach): each step is the
    # longest ladder step not above C_CFL 2h / v_sig, so in (want / 2, want], or dt_max where want is longer
    code = hot_spot_box(limiter=False, energy_factor=1e12)
    code.evolve_model(0.0)
    p = code.parameters
    dt = code.steps
    want = p.cfl * code._H0 / code._vsig  # C_CFL 2h / v_sig
    assert np.all(dt <= want * (1 + 1e-12))
    top = want >= p.timestep
    assert np.all(dt[top] == p.timestep)
    assert np.all(dt[~top] > want[~top] / 2)
    assert (~top).sum() >= 100 and len(np.unique(code._level)) >= 3  # the hot spot's levels are tested too


def test_step_ceiling_from_outside():
    code = hot_spot_box()
    code.evolve_model(0.0)
    n = len(code.particles)
    code.set_step_ceiling(np.arange(n // 2), 0.05 / 16)
    assert np.all(code.steps[: n // 2] <= 0.05 / 16)
    code.evolve_model(0.05)
    assert np.all(code.steps[: n // 2] <= 0.05 / 16)
    with pytest.raises(ParameterError, match="dt must be > 0"):
        code.set_step_ceiling([0], 0.0)


def test_mid_step_ceiling_wakes_the_particle():
    code = hot_spot_box()
    code.evolve_model(0.0125)
    late = np.flatnonzero(~code.synchronised)[:4]
    code.set_step_ceiling(late, 0.05 / 64)
    code.evolve_model(0.0125 + 0.05 / 64)
    assert code.synchronised[late].all()


def test_inject_energy_books_the_ledger_and_shortens_the_step():
    code = hot_spot_box()
    code.evolve_model(0.0125)
    i = np.flatnonzero(~code.synchronised)[:2]
    old_steps = code.steps[i]
    u_before = code.thermal()
    m = code.particles.raw("mass")[i]
    code.inject_energy(i, [5.0, 7.0])
    assert code.injected_energy == pytest.approx(float(m @ [5.0, 7.0]), rel=1e-15)
    assert code.synchronised[i].all()  # prompt response: the step ended now
    assert np.all(code.steps[i] < old_steps / 4)
    assert code.thermal() > u_before


def test_counters_and_timers_are_read_after_each_call():
    code = hot_spot_box()
    code.evolve_model(0.05)
    c = code.counters
    assert c.steps > 0 and c.particle_steps >= c.steps and c.interactions > c.particle_steps
    assert c.tree_builds >= 1 and c.seconds_density > 0 and c.seconds_force > 0 and c.seconds_tree > 0
    assert c.seconds_predict > 0 and c.seconds_total >= c.seconds_density + c.seconds_force
    before = c.as_dict()
    code.evolve_model(0.1)
    assert code.counters.particle_steps > before["particle_steps"]


def test_no_gravity_anywhere():
    # Hydro scales with P/rho: multiplying every mass by 1e6 changes no trajectory; any
    # gravity term (G m / r^2) would. And pressure-free gas at rest stays at rest.
    runs = []
    for scale in (1.0, 1e6):
        p = lattice((8, 8, 8), 0.125, u=0.5, perturb=0.3, seed=4)
        p.mass = p.raw("mass") * scale
        code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0))
        code.particles.add_particles(p)
        code.evolve_model(0.1)
        runs.append(code.particles.raw("position").copy())
    assert np.allclose(runs[0], runs[1], rtol=0, atol=1e-12)
    p = lattice((8, 8, 8), 0.125, u=0.0, perturb=0.3, seed=4)
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0))
    code.particles.add_particles(p)
    code.evolve_model(0.2)
    assert np.all(code.particles.raw("velocity") == 0.0)
