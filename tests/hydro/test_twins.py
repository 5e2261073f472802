"""The C++ SPH loops against their brute-force NumPy twins (codes.hydro.density)."""

import numpy as np
import pytest
from helpers import tol

from codes import Particles
from codes.hydro import SPH, density_numpy, force_numpy, limiter_numpy
from codes.ic import smoothing_guess


def random_gas(rng, n, box):
    pos = rng.uniform(0.0, 1.0, (n, 3)) * (box if box is not None else 1.0)
    m = np.full(n, 1.0 / n)
    return Particles(n, fields=("u", "h"), mass=m, position=pos, velocity=rng.normal(0, 0.3, (n, 3)),
                     u=rng.uniform(0.5, 1.5, n), h=smoothing_guess(m, 1.0, 32))


CASES = [(k, b, "constant alpha") for k in ("cubic", "wendland_c2", "wendland_c4") for b in (None, (1.0, 1.0, 1.0))]
CASES += [("cubic", b, signal) for b in (None, (1.0, 1.0, 1.0)) for signal in ("pressure", "velocity")]


@pytest.mark.parametrize("kernel,box,terms", CASES)
def test_density_and_forces_match_brute_force(rng, kernel, box, terms):
    n, ngb = 400, 40.0
    # with "pressure"/"velocity": a switch's per-particle alpha and conductivity with that signal velocity
    extra = {} if terms == "constant alpha" else {"conductivity": 0.7, "viscosity_switch": "morris-monaghan",
                                                  "conductivity_signal": terms}
    code = SPH(timestep=0.1, kernel=kernel, n_neighbours=ngb, h_tolerance=1e-12, box=box, threads=2, **extra)
    code.particles.add_particles(random_gas(rng, n, None if box is None else np.array(box)))
    code._ensure_state()
    alpha = code.parameters.alpha
    if terms != "constant alpha":  # a switch's per-particle alpha: the force again with random alpha
        code._alpha[:] = rng.uniform(0.05, 1.0, n)
        code._advance(0, np.arange(n, dtype=np.int64), initial=True)  # dt = 0: alpha kept (to round-off)
        alpha = code._alpha.copy()
        assert alpha.std() > 0.2
    x, v, m, u = code._x0, code._v0, code._mass, code._u0
    L = None if box is None else np.array(box)
    H, rho, omega, divv, curl, n_in = density_numpy(x, v, m, code._H0, kernel, ngb, L)
    assert np.max(np.abs(code._H0 / H - 1)) < tol("sph.twin_H_rel")
    assert np.max(np.abs(code._rho0 / rho - 1)) < tol("sph.twin_rho_rel")
    assert np.max(np.abs(code._omega - omega)) < tol("sph.twin_rho_rel") * 10
    scale = np.abs(divv).max()
    assert np.max(np.abs(code._divv - divv)) < 1e-7 * scale
    assert np.max(np.abs(code._curl - curl)) < 1e-7 * scale
    eos = code._eos
    c = eos.sound_speed(u)
    bal = np.abs(divv) / (np.abs(divv) + curl + 1e-4 * c / (0.5 * H) + 1e-300)
    A = eos.pressure(rho, u) / (omega * rho**2)
    acc, dudt, vsig = force_numpy(x, v, m, H, rho, A, c, bal, kernel, alpha, L, u=u, alpha_u=code._alpha_u,
                                  signal=code.parameters.conductivity_signal, gamma=code.parameters.gamma)
    rms = np.sqrt(np.mean(acc**2))
    assert np.max(np.abs(code._a - acc)) < tol("sph.twin_force_rel") * rms
    assert np.max(np.abs(code._dudt - dudt)) < tol("sph.twin_force_rel") * np.sqrt(np.mean(dudt**2))
    assert np.allclose(code._vsig, vsig, rtol=1e-9)
    # sum m a = 0 (pair antisymmetry), sum m (v.a + du/dt) = 0 (energy) to round-off
    assert np.abs((m[:, None] * code._a).sum(0)).max() < 1e-10 * np.sum(m * np.linalg.norm(code._a, axis=1))
    power = np.sum(m * (np.einsum("ij,ij->i", v, code._a) + code._dudt))
    assert abs(power) < 1e-10 * np.sum(m * np.abs(code._dudt))


def test_limiter_scatter_matches_brute_force(rng):
    n = 400
    code = SPH(timestep=0.1, n_neighbours=40.0, box=(1.0, 1.0, 1.0))
    code.particles.add_particles(random_gas(rng, n, np.ones(3)))
    code._ensure_state()
    code._predict(code._t)
    code._refresh_bounds()
    targets = rng.choice(n, 30, replace=False)
    levels = rng.integers(0, 8, 30)
    mark = np.full(n, -1, dtype=np.int64)
    code._scatter(np.ascontiguousarray(code._slot[targets]), levels, mark, 2)
    got = np.empty(n, dtype=np.int64)
    got[code._order] = mark
    want = limiter_numpy(code._x0, code._H0, targets, levels, np.ones(3))
    assert np.array_equal(got, want)
