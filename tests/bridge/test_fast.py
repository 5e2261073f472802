"""FAST and its Ind baseline: the split integrator on real codes (SPH, tree, collisionless)."""

import itertools

import numpy as np
import pytest
from helpers import tol

from bridge.fast import FAST
from codes.collisionless import Collisionless
from codes.errors import ParameterError, ParticleError, TimeError
from codes.gravity import TreeGravity
from codes.hydro import SPH
from codes.ic import evrard, plummer


def gas_sphere(n=600, u=0.05):
    gas = SPH(cfl=0.3)
    gas.particles.add_particles(evrard(n, u=u))
    return gas


def run(systems, t_end, eps=0.02, **kw):
    f = FAST(TreeGravity(epsilon=eps, theta=0.5), systems, dt_max=1 / 16, **kw)
    e0 = f.energy()["total"]
    for t in np.arange(1, round(t_end * 16) + 1) / 16:
        f.evolve(t)
    return f, f.energy()["total"] / e0 - 1


def test_collisionless_fast_is_a_second_order_block_step_leapfrog():
    errs = []
    for c in (0.2, 0.1):
        dm = Collisionless()
        dm.particles.add_particles(plummer(1000, seed=1))
        f, err = run([dm], 1.0, step_factor=c)
        errs.append(abs(err))
        assert f.time == 1.0 and dm.time == 1.0
    assert errs[1] < errs[0] / tol("fast.order2_ratio")
    assert errs[1] < tol("fast.plummer_energy")


def test_fast_with_one_global_step_reproduces_the_bridge():
    from bridge import Bridge
    from codes.gravity import DirectGravity

    dt, eps = 1 / 64, 0.05
    a, b = plummer(60, seed=4), plummer(40, seed=5)
    b.position = b.raw("position") + [2.0, 0, 0]
    # Bridge: two codes with their own self-gravity, kicked by each other
    ca, cb = DirectGravity(epsilon=eps, timestep=dt), DirectGravity(epsilon=eps, timestep=dt)
    ca.particles.add_particles(a)
    cb.particles.add_particles(b)
    br = Bridge(timestep=dt)
    br.add_system(ca, (cb,))
    br.add_system(cb, (ca,))
    # FAST: both as drift systems, all gravity from one code, one global step (huge step factor)
    da, db = Collisionless(), Collisionless()
    da.particles.add_particles(a)
    db.particles.add_particles(b)
    f = FAST(DirectGravity(epsilon=eps), [da, db], dt_max=dt, step_factor=1e6)
    br.evolve_model(10 * dt)
    f.evolve(10 * dt)
    assert np.all(f.level == 0)
    for bridged, fast in ((ca, da), (cb, db)):
        assert np.allclose(fast.positions, bridged.positions, rtol=0, atol=tol("fast.bridge_atol"))
        assert np.allclose(fast.velocities, bridged.velocities, rtol=0, atol=tol("fast.bridge_atol"))


def test_fast_with_no_ratio_is_ind_bit_for_bit():
    out = {}
    for integ, m in (("fast", 0), ("ind", 10)):
        gas = gas_sphere(400)
        run([gas], 0.25, integrator=integ, max_ratio_level=m)
        out[integ] = gas.particles.raw("position").copy()
    assert np.array_equal(out["fast"], out["ind"])


def test_evrard_collapse_conserves_energy_and_ends_synchronised():
    for integ in ("fast", "ind"):
        gas = gas_sphere(2000)
        f, err = run([gas], 0.5, integrator=integ)
        assert abs(err) < tol("fast.evrard_energy_t05")
        assert gas.synchronised.all() and gas.time == 0.5


def test_evrard_bounce_conserves_energy_because_gas_velocities_are_predicted_with_gravity():
    # without set_velocity_prediction the SPH terms saw velocities short of the closing
    # gravity half kick: 4.6% energy error at t = 1, first order in the step (docs/results/evrard.md)
    gas = gas_sphere(2000)
    f, err = run([gas], 1.0)
    assert abs(err) < tol("fast.evrard_energy_t1")


def test_velocity_prediction_enters_the_evaluation_only():
    a, b = gas_sphere(300), gas_sphere(300)
    for code in (a, b):
        code.parameters.timestep = 1 / 16
    n = len(b.particles)
    b.set_velocity_prediction(np.arange(n), np.zeros((n, 3)), 0.0)
    a.evolve(1 / 16)
    b.evolve(1 / 16)
    assert np.array_equal(a.particles.raw("velocity"), b.particles.raw("velocity"))  # zero acc: no effect
    # a real acceleration changes the evaluation, never the published (committed) velocities
    b.set_velocity_prediction(np.arange(n), np.full((n, 3), 5.0), 1 / 16)
    b.evolve(2 / 16)
    sync = b.synchronised
    assert sync.any() and np.array_equal(b.particles.raw("velocity")[sync], b._v0[sync])
    with pytest.raises(ParticleError, match=r"acc has shape \(3, 3\), expected \(2, 3\)"):
        b.set_velocity_prediction([0, 1], np.zeros((3, 3)), 0.0)


def test_hot_gas_takes_far_fewer_gravity_steps_under_fast_at_a_bounded_error():
    res = {}
    for integ in ("fast", "ind"):
        gas = gas_sphere(600, u=200.0)  # hot: hydro steps far below the gravity steps
        dm = Collisionless()
        dm.particles.add_particles(plummer(600, seed=2))
        f, err = run([gas, dm], 0.25, eps=0.3, integrator=integ, step_factor=0.2)
        res[integ] = (f.counters.gravity_particle_steps, abs(err))
    assert res["fast"][0] * tol("fast.hot_gain") < res["ind"][0]
    assert res["fast"][1] < tol("fast.hot_energy") and res["ind"][1] < tol("fast.hot_energy")


@pytest.mark.parametrize("factor", [1e4, 1e5, 1e6])
def test_huge_injection_into_one_particle_runs_with_bounded_energy_error_in_both_integrators(factor):
    res = {}
    for integ in ("fast", "ind"):
        gas = gas_sphere(1000)
        f = FAST(TreeGravity(epsilon=0.02, theta=0.5), [gas], dt_max=1 / 16, integrator=integ, max_level=40)
        e0 = f.energy()
        i = int(np.argmax(gas.particles.raw("rho")))
        gas.inject_energy([i], factor * gas.particles.raw("u")[i])  # 1e4..1e6 times its thermal energy
        deep = int(gas.levels.max())
        f.evolve(0.25)
        e = f.energy()
        res[integ] = gas.counters.steps
        assert deep >= 6  # the heated particle's hydro step fell by >= 2^6
        assert np.isfinite(gas.positions).all() and (gas.particles.raw("u") > 0).all()
        assert abs(e["budget"] - e0["budget"]) / (abs(e0["total"]) + e["injected"]) < tol("fast.injection_energy")
    # the same hydro work: Ind once locked a heated particle at its deepest level (two
    # one-level growth rules a step apart), taking 24x FAST's hydro steps at 1e6
    assert abs(res["ind"] - res["fast"]) <= tol("fast.injection_hydro_steps") * res["fast"]


def test_bad_setups_are_refused():
    gas = gas_sphere(200)
    with pytest.raises(ParameterError, match="integrator"):
        FAST(TreeGravity(epsilon=0.02), [gas], dt_max=0.1, integrator="leapfrog")
    full = TreeGravity(epsilon=0.02)
    full.particles.add_particles(plummer(10, seed=1))
    with pytest.raises(ParameterError, match="start empty"):
        FAST(full, [gas], dt_max=0.1)
    with pytest.raises(ParameterError, match="BlockStepGravity"):
        FAST(object(), [gas], dt_max=0.1)
    f = FAST(TreeGravity(epsilon=0.02), [gas], dt_max=1 / 16)
    with pytest.raises(TimeError, match="model_time"):
        f.evolve(-1.0)
    with pytest.raises(TimeError, match="too far"):
        f.evolve(1e30)


def test_evolve_ends_exactly_on_the_timeline_with_everything_synchronised():
    gas = gas_sphere(400)
    dm = Collisionless()
    dm.particles.add_particles(plummer(300, seed=3))
    f = FAST(TreeGravity(epsilon=0.02, theta=0.5), [gas, dm], dt_max=1 / 16)
    e0 = f.energy()["total"]
    for t in (3 / 64, 0.125, 0.3125):  # within eras and on their ends
        f.evolve(t)
        assert f.time == t and gas.time == t and dm.time == t
        assert gas.synchronised.all()
    assert abs(f.energy()["total"] / e0 - 1) < tol("fast.evrard_energy_t05")


@pytest.mark.slow
def test_evrard_30k_through_t3_conserves_energy_and_places_the_shock():
    from bridge.scenes import evrard as sc

    system, gas, _ = sc.build("evrard", 30000, "fast", dt_max=0.05)
    e0 = system.energy()["total"]
    system.evolve(0.8)
    r_shock = sc.shock_radius(sc.profiles(gas))
    assert tol("fast.shock_lo") < r_shock < tol("fast.shock_hi")
    system.evolve(3.0)
    assert abs(system.energy()["total"] / e0 - 1) < tol("fast.evrard_energy_t3")


def test_self_gravitating_gas_converges_at_second_order_in_the_step():
    # one global step for gravity and hydro (huge step factor, CFL out of the way), a smooth
    # phase of the collapse: successive halvings of dt shrink the trajectory change ~4x
    xs = []
    for dt in (1 / 32, 1 / 64, 1 / 128):
        gas = SPH(cfl=0.99, energy_factor=100.0)
        gas.particles.add_particles(evrard(500))
        f = FAST(TreeGravity(epsilon=0.05, theta=0.3, kernel="double"), [gas], dt_max=dt, step_factor=1e6)
        f.evolve(0.25)
        assert np.all(gas.levels == 0)
        xs.append(gas.particles.raw("position").copy())
    d = [np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))) for a, b in itertools.pairwise(xs)]
    order = np.log2(d[0] / d[1])
    assert tol("fast.order_min") < order < tol("fast.order_max")
