"""DirectGravity: the C++ kernel against its NumPy twin and against analytic limits."""

import numpy as np
import pytest
from helpers import rel_err, tol

from codes._native import _core
from codes.gravity import direct_field, direct_field_numpy

SIMD = [True, False] if _core.simd_available() else [False]


@pytest.mark.parametrize("softening", ["plummer", "spline"])
@pytest.mark.parametrize("simd", SIMD)
def test_cpp_kernel_matches_numpy_twin_on_a_subset_of_targets(plummer2000, softening, simd, rng):
    x, m = plummer2000.raw("position"), plummer2000.raw("mass")
    idx = np.sort(rng.choice(len(m), 301, replace=False))  # odd count: exercises the SIMD tail
    a = direct_field(x[idx], x, m, 0.05, softening, self_index=idx, simd=simd)
    b = direct_field_numpy(x[idx], x, m, 0.05, softening, self_index=idx)
    assert rel_err(a.acceleration, b.acceleration) < tol("direct.twin_rel")
    assert rel_err(a.potential, b.potential) < tol("direct.twin_rel")


@pytest.mark.parametrize("simd", SIMD)
def test_separate_source_set_matches_twin(rng, simd):
    src, tgt = rng.normal(size=(1003, 3)), rng.normal(size=(17, 3)) * 3
    m = rng.uniform(0.1, 1.0, 1003)
    a = direct_field(tgt, src, m, 0.0, simd=simd)
    b = direct_field_numpy(tgt, src, m, 0.0)
    assert rel_err(a.acceleration, b.acceleration) < tol("direct.twin_rel")


def test_two_body_analytic_force_and_potential():
    src = np.array([[0.0, 0.0, 0.0]])
    pts = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, -0.5]])
    f = direct_field(pts, src, np.array([3.0]), 0.0, G=2.0)
    assert np.allclose(f.acceleration, [[-1.5, 0, 0], [0, 0, 24.0]], rtol=1e-15)
    assert np.allclose(f.potential, [-3.0, -12.0], rtol=1e-15)


def test_newtons_third_law_to_round_off(plummer2000):
    x, m = plummer2000.raw("position"), plummer2000.raw("mass")
    for soft in ("plummer", "spline"):
        a = direct_field(x, x, m, 0.01, soft, self_index=np.arange(len(m))).acceleration
        net = np.abs((m[:, None] * a).sum(axis=0)).max()
        assert net < tol("direct.newton3_rel") * np.sum(m * np.linalg.norm(a, axis=1))


@pytest.mark.parametrize("softening", ["plummer", "spline"])
def test_eps_to_zero_recovers_point_masses(rng, softening):
    src = rng.normal(size=(200, 3))
    pts = src[:20] + 0.1 * rng.normal(size=(20, 3))
    m = np.full(200, 1 / 200)
    exact = direct_field_numpy(pts, src, m, 0.0)
    errs = [rel_err(direct_field(pts, src, m, e, softening).acceleration, exact.acceleration) for e in (1e-4, 1e-5)]
    assert errs[1] < tol("direct.point_mass_rel") and errs[1] <= errs[0]
    if softening == "spline":  # compact: exactly Newtonian beyond 2.8 eps
        far = direct_field(pts, src, m, 1e-3, "spline")
        d = np.linalg.norm(pts[:, None] - src[None], axis=2).min()
        assert d > 2.8e-3 and rel_err(far.acceleration, exact.acceleration) < tol("direct.twin_rel")


def test_large_eps_recovers_analytic_plummer_potential(rng):
    cluster = 1e-3 * rng.normal(size=(500, 3))
    cluster -= cluster.mean(axis=0)  # centred: the deviation is then second order in size/eps
    m = np.full(500, 2.0 / 500)
    eps = 1.0
    r = np.linspace(0.0, 5.0, 11)
    pts = np.stack([r, np.zeros_like(r), np.zeros_like(r)], axis=1)
    f = direct_field(pts, cluster, m, eps)
    phi = -2.0 / np.sqrt(r**2 + eps**2)
    acc = -2.0 * r / (r**2 + eps**2) ** 1.5
    assert rel_err(f.potential, phi) < tol("direct.plummer_limit_rel")
    assert np.max(np.abs(f.acceleration[:, 0] - acc)) < tol("direct.plummer_limit_rel") * np.abs(acc).max()


def test_coincident_particles_with_zero_softening_are_an_error_not_a_nan():
    from codes import ParticleError, Particles
    from codes.gravity import DirectGravity

    g = DirectGravity(epsilon=0.0)
    g.particles.add_particles(Particles(2, mass=[1.0, 1.0]))  # both at the origin
    with pytest.raises(ParticleError, match="coincident"):
        g.self_field()
