"""Tree gravity: accuracy against the direct oracle, the NumPy twin, reuse, block steps, bad input."""

import itertools

import numpy as np
import pytest
from helpers import rel_err, tol

from codes import Particles
from codes._native import _core
from codes.errors import ParameterError, ParticleError, TimeError
from codes.gravity import TreeField, TreeGravity, direct_field, direct_field_numpy
from codes.gravity import tree_numpy as twin
from codes.ic import plummer


def sphere(n, seed=1):
    p = plummer(n, seed=seed)
    return p.raw("position").copy(), p.raw("mass").copy()


def errors(field, exact):
    e = np.linalg.norm(field - exact, axis=1) / np.linalg.norm(exact, axis=1)
    return float(np.sqrt(np.mean(e**2))), float(np.percentile(e, 99))


@pytest.fixture(scope="module")
def big():
    x, m = sphere(100_000, seed=7)
    idx = np.random.default_rng(3).choice(len(m), 1000, replace=False)
    exact = direct_field(x[idx], x, m, 1e-3, self_index=idx)
    return x, m, idx, exact


def test_rms_error_at_theta_07_with_quadrupoles_meets_the_bound(big):
    x, m, idx, exact = big
    f = TreeField(x, m, 1e-3, theta=0.7).field()
    rms, p99 = errors(f.acceleration[idx], exact.acceleration)
    assert rms <= tol("tree.rms_theta07")
    assert p99 <= tol("tree.p99_theta07")
    assert rel_err(f.potential[idx], exact.potential) < tol("tree.rms_theta07")


def test_error_falls_with_theta_and_quadrupole_beats_monopole():
    x, m = sphere(20_000, seed=2)
    idx = np.random.default_rng(1).choice(len(m), 500, replace=False)
    exact = direct_field(x[idx], x, m, 1e-3, self_index=idx).acceleration
    rms = {}
    for quad in (True, False):
        for theta in (1.0, 0.7, 0.5, 0.3):
            rms[quad, theta] = errors(TreeField(x, m, 1e-3, theta=theta, quadrupole=quad).field().acceleration[idx],
                                      exact)[0]
    for quad in (True, False):
        r = [rms[quad, t] for t in (1.0, 0.7, 0.5, 0.3)]
        assert all(a > b for a, b in itertools.pairwise(r)), r
    for theta in (1.0, 0.7, 0.5, 0.3):
        assert rms[True, theta] < tol("tree.quad_gain") * rms[False, theta]


@pytest.mark.parametrize("softening", ["plummer", "spline"])
@pytest.mark.parametrize("quadrupole", [True, False])
def test_compiled_kernels_match_the_numpy_twin(softening, quadrupole, rng):
    n = 300
    x = rng.normal(size=(n, 3)) * rng.uniform(0.1, 2, size=(n, 1))
    m = rng.uniform(0.5, 1.5, n) / n
    eps = rng.uniform(0.01, 0.05, n)  # per-particle softening
    t = _core.octree_build(x, 4, 1)
    ref = twin.octree_build(x, 4)
    for k in ("order", "begin", "end", "next", "depth"):
        assert np.array_equal(t[k], ref[k]), k
    tf = TreeField(x, m, eps, theta=0.6, softening=softening, quadrupole=quadrupole, leaf_size=4, group_size=16,
                   kernel="scalar")
    rec, quad = twin.moments(tf.begin, tf.end, tf.pos, tf.mass, tf.eps, 0.6)
    assert rel_err(tf.rec[:, :4], rec[:, :4]) < tol("tree.twin_rel")
    assert np.allclose(tf.rec, rec, rtol=tol("tree.moments_rtol"), atol=1e-15)
    assert np.allclose(tf.quad, quad, rtol=tol("tree.quad_rtol"), atol=1e-18)
    offset, node = twin.groups(tf.begin, tf.end, tf.next, 16)
    assert np.array_equal(tf.group_offset, offset) and np.array_equal(tf.group_node, node)
    lo, hi = np.empty((len(tf.begin), 3)), np.empty((len(tf.begin), 3))
    _core.octree_bounds(tf.begin, tf.end, tf.next, tf.pos, lo, hi, 1)
    assert np.array_equal((lo, hi), twin.node_bounds(tf.begin, tf.end, tf.pos)) 
    acc, pot, npp, npn = twin.walk(tf.begin, tf.end, tf.next, tf.rec, tf.quad, tf.pos, tf.mass, tf.eps, tf.pos,
                                   tf.eps, tf.self_slots, tf.group_offset, tf.group_node, softening, quadrupole)
    f = tf.field()
    assert rel_err(f.acceleration[tf.order], acc) < tol("tree.twin_rel")
    assert rel_err(f.potential[tf.order], pot) < tol("tree.twin_rel")
    assert (tf.counters.pp, tf.counters.pn) == (npp, npn)
    assert npn > 0 and npp > 0  # both kinds of interaction are exercised


@pytest.mark.skipif(not _core.simd_available(), reason="needs a vector instruction set (codes._native.info())")
def test_simd_kernels_agree_with_the_scalar_kernel():
    x, m = sphere(20_000, seed=8)
    f = {k: TreeField(x, m, 1e-3, theta=0.6, kernel=k).field() for k in ("scalar", "double", "mixed")}
    assert rel_err(f["double"].acceleration, f["scalar"].acceleration) < tol("tree.twin_rel")
    assert rel_err(f["double"].potential, f["scalar"].potential) < tol("tree.twin_rel")
    assert rel_err(f["mixed"].acceleration, f["scalar"].acceleration) < tol("tree.mixed_rel")
    assert rel_err(f["mixed"].potential, f["scalar"].potential) < tol("tree.mixed_rel")


def test_per_particle_softening_uses_the_larger_of_each_pair(rng):
    n = 2000
    x, m = sphere(n, seed=4)
    eps = np.where(rng.random(n) < 0.5, 0.002, 0.05)
    f = TreeField(x, m, eps, theta=0.5).field()
    # direct oracle with max(eps_i, eps_j): sum over the two softening classes
    exact = np.zeros((n, 3))
    for e_src in (0.002, 0.05):
        src = eps == e_src
        for e_tgt in (0.002, 0.05):
            tgt = np.flatnonzero(eps == e_tgt)
            self_idx = np.where(src[tgt], np.cumsum(src)[tgt] - 1, -1)
            exact[tgt] += direct_field_numpy(x[tgt], x[src], m[src], max(e_src, e_tgt),
                                             self_index=self_idx).acceleration
    uniform = TreeField(x, m, 0.002, theta=0.5).field().acceleration
    exact_uniform = direct_field(x, x, m, 0.002, self_index=np.arange(n)).acceleration
    assert errors(f.acceleration, exact)[0] < tol("tree.mixed_eps_factor") * errors(uniform, exact_uniform)[0]


def test_spline_softening_agrees_with_direct_spline():
    x, m = sphere(5000, seed=5)
    f = TreeField(x, m, 0.02, theta=0.5, softening="spline").field()
    exact = direct_field(x, x, m, 0.02, "spline", self_index=np.arange(len(m))).acceleration
    assert errors(f.acceleration, exact)[0] <= tol("tree.rms_theta05_small")


def test_a_subset_gets_bit_for_bit_the_forces_of_the_full_evaluation_at_its_share_of_the_cost(big):
    x, m, idx, _ = big
    tf = TreeField(x, m, 1e-3, theta=0.7)
    c = tf.counters
    full = tf.field()
    n_full = c.interactions
    sub = tf.field(idx[::-1])  # 1% of the particles, scattered, any order
    assert np.array_equal(sub.acceleration, full.acceleration[idx[::-1]])
    assert np.array_equal(sub.potential, full.potential[idx[::-1]])
    # cost follows the work: 0.1% of the targets cost ~0.1% of the interactions
    before = c.interactions
    tf.field(idx[:100])
    assert c.interactions - before < tol("tree.subset_share") * n_full


def test_field_at_arbitrary_points_keeps_the_accuracy(big):
    x, m, idx, _ = big
    tf = TreeField(x, m, 1e-3, theta=0.7)
    pts = x[idx] + 1e-7  # points next to (not at) particles: no self exclusion
    at = tf.field_at(pts, eps=1e-3)
    ex_pts = direct_field(pts, x, m, 1e-3)
    assert errors(at.acceleration, ex_pts.acceleration)[0] <= tol("tree.rms_theta07")


def test_refresh_keeps_accuracy_and_rebuilds_only_when_the_tree_degrades(rng):
    x, m = sphere(20_000, seed=6)
    tf = TreeField(x, m, 1e-3, theta=0.5, rebuild_growth=1.3)
    idx = rng.choice(len(m), 300, replace=False)
    x1 = x + 0.002 * rng.normal(size=x.shape)
    assert tf.refresh(x1) is False and tf.counters.builds == 1 and tf.counters.refreshes == 1
    assert 1.0 < tf.growth < 1.3
    exact = direct_field(x1[idx], x1, m, 1e-3, self_index=idx).acceleration
    assert errors(tf.field(idx).acceleration, exact)[0] <= tol("tree.rms_theta05_small")
    x2 = x + 0.05 * rng.normal(size=x.shape)  # scrambles the leaves: the tree must rebuild
    assert tf.refresh(x2) is True and tf.counters.builds == 2
    assert tf.growth == 1.0
    exact = direct_field(x2[idx], x2, m, 1e-3, self_index=idx).acceleration
    assert errors(tf.field(idx).acceleration, exact)[0] <= tol("tree.rms_theta05_small")


def test_block_steps_conserve_energy_of_a_plummer_sphere_over_ten_crossing_times():
    code = TreeGravity(epsilon=0.02, theta=0.5, dt_max=1 / 16, step_factor=0.05)
    code.particles.add_particles(plummer(1000, seed=11))
    e0 = code.kinetic() + code.potential()
    t_cross = 2 * np.sqrt(2)  # Henon units: 2 r_v / sigma, r_v = 1, E = -1/4
    levels = set()
    for t in np.linspace(0, 10 * t_cross, 11)[1:]:
        code.evolve_model(t)
        levels |= set(np.unique(code.levels).tolist())
    assert code.time == 10 * t_cross
    e1 = code.kinetic() + code.potential()
    assert abs(e1 / e0 - 1) <= tol("tree.energy_10tcross")
    assert len(levels) >= 3  # the steps really are individual
    assert code.counters.particle_steps < code.counters.steps * len(code.masses)


def test_block_steps_report_underflow_and_need_softening():
    code = TreeGravity(epsilon=0.0, dt_max=0.1)
    code.particles.add_particles(plummer(100, seed=1))
    with pytest.raises(ParameterError, match="softening > 0"):
        code.evolve_model(0.1)
    code = TreeGravity(epsilon=1e-12, dt_max=0.1, max_level=4)
    code.particles.add_particles(plummer(100, seed=1))
    snap = code.positions.copy()
    with pytest.raises(TimeError, match="step underflow.*particle"):
        code.evolve_model(0.1)
    assert np.array_equal(code.positions, snap) and code.time == 0.0


def test_an_evolve_that_fails_in_a_later_era_puts_everything_back():
    # a binary that closes in the third era: the underflow happens mid-call
    code = TreeGravity(epsilon=1e-5, dt_max=0.1, max_level=10)
    r = 0.5
    v = np.sqrt(1 / (2 * r)) * 0.05  # nearly radial infall from r = 0.5
    code.particles.add_particles(Particles(2, mass=np.full(2, 0.5), position=[[-r / 2, 0, 0], [r / 2, 0, 0]],
                                           velocity=[[0, v, 0], [0, -v, 0]]))
    x0, v0 = code.positions.copy(), code.velocities.copy()
    with pytest.raises(TimeError, match="step underflow at t = (?!0.0)"):
        code.evolve_model(2.0)
    assert code.time == 0.0
    assert np.array_equal(code.positions, x0) and np.array_equal(code.velocities, v0)


def test_parameter_changes_refresh_cached_forces_and_counters_accumulate():
    code = TreeGravity(epsilon=0.05, dt_max=0.01)
    code.particles.add_particles(plummer(300, seed=9))
    code.evolve_model(0.01)
    n1 = code.tree_counters.interactions
    code.parameters.epsilon = 0.5  # a new tree and new forces
    code.evolve_model(0.02)
    exact_eps = direct_field(code.positions, code.positions, code.masses, 0.5, self_index=np.arange(300))
    assert code._acc_key == code._settings()
    assert rel_err(code._acc, exact_eps.acceleration) < 1e-2
    assert code.tree_counters.builds >= 2 and code.tree_counters.interactions > n1


def test_one_and_two_particles():
    one = TreeField(np.zeros((1, 3)), [1.0], 0.1).field()
    assert np.all(one.acceleration == 0) and np.all(one.potential == 0)
    two = TreeField(np.array([[0.0, 0, 0], [1.0, 0, 0]]), [1.0, 2.0], 0.0).field()
    assert np.allclose(two.acceleration, [[2.0, 0, 0], [-1.0, 0, 0]], rtol=1e-15)
    assert np.allclose(two.potential, [-2.0, -1.0], rtol=1e-15)


@pytest.mark.skipif(not _core.simd_available(), reason="needs a vector instruction set (codes._native.info())")
def test_mixed_kernel_stays_finite_for_a_tiny_cluster_with_large_softening(rng):
    x = rng.random((3000, 3)) * 1e-20
    m = np.full(3000, 1 / 3000)
    mixed = TreeField(x, m, 1.0, kernel="mixed").field()
    double = TreeField(x, m, 1.0, kernel="double").field()
    assert rel_err(mixed.potential, double.potential) < tol("tree.mixed_rel")


def test_bad_input_gives_clear_errors_or_finite_documented_results():
    x, m = sphere(1000, seed=3)
    bad = x.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ParticleError, match="particle 5 has a non-finite position"):
        TreeField(bad, m, 0.01)
    with pytest.raises(ParticleError, match="at least one particle"):
        TreeField(np.empty((0, 3)), np.empty(0), 0.01)
    with pytest.raises(ParameterError, match="theta"):
        TreeField(x, m, 0.01, theta=0.0)
    with pytest.raises(ParticleError, match="eps"):
        TreeField(x, m, -1.0)
    with pytest.raises(ParticleError, match="mass must be a scalar or have shape"):
        TreeField(x, m[:-1], 0.01)
    with pytest.raises(ParticleError, match="span more than the float64 range"):
        TreeField(np.array([[-1e308, 0, 0], [1e308, 0, 0]]), [1.0, 1.0], 0.01)
    tf = TreeField(x, m, 0.01)
    with pytest.raises(ParticleError, match="non-finite position"):
        tf.refresh(bad)
    assert tf.counters.refreshes == 0
    for eps in (np.nan, -1.0, np.ones(3)):
        with pytest.raises(ParticleError, match="eps"):
            tf.field_at(np.zeros((2, 3)), eps=eps)
    # all particles at one point, eps > 0: zero force, phi = -(M - m_i)/eps
    one = np.full((500, 3), 0.25)
    f = TreeField(one, np.full(500, 1 / 500), 0.1).field()
    assert np.all(f.acceleration == 0)
    assert rel_err(f.potential, np.full(500, -(1 - 1 / 500) / 0.1)) < tol("tree.coincident_rel")
    # eps = 0 and coincident particles: the code refuses the infinite field
    code = TreeGravity(epsilon=0.0)
    code.particles.add_particles(Particles(2, mass=np.ones(2), position=np.zeros((2, 3))))
    with np.errstate(all="ignore"), pytest.raises(ParticleError, match="coincident particles"):
        code.self_field()
    with np.errstate(all="ignore"), pytest.raises(ParticleError, match="coincident particles"):
        TreeField(np.zeros((2, 3)), [1.0, 1.0], 0.0).field()


def test_extreme_dynamic_range_of_positions_stays_finite_and_accurate(rng):
    # 1e-10 .. 1e10: a tight binary-like clump and far outliers; leaves at the
    # key resolution hold many particles (walked pairwise), still exact-ish.
    r = 10 ** rng.uniform(-10, 10, 2000)
    d = rng.normal(size=(2000, 3))
    x = r[:, None] * d / np.linalg.norm(d, axis=1)[:, None]
    m = np.full(2000, 1 / 2000)
    f = TreeField(x, m, 0.0, theta=0.5).field()
    exact = direct_field(x, x, m, 0.0, self_index=np.arange(2000))
    assert np.isfinite(f.acceleration).all() and np.isfinite(f.potential).all()
    assert errors(f.acceleration, exact.acceleration)[1] < tol("tree.extreme_p99")
