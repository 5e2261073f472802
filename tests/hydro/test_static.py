"""A perfect lattice in a periodic box is an exact SPH equilibrium: it must stay static."""

import numpy as np
import pytest
from helpers import tol

from codes.hydro import KERNELS, SPH
from codes.ic import lattice


@pytest.mark.parametrize("kind", ["sc", "bcc"])
@pytest.mark.parametrize("kernel", KERNELS)
def test_lattice_stays_static(kind, kernel):
    n = 10 if kernel != "wendland_c4" else 12
    p = lattice((n, n, n), 1.0 / n, u=1.0, kind=kind)
    code = SPH(timestep=0.02, box=(1.0, 1.0, 1.0), kernel=kernel)
    code.particles.add_particles(p)
    x0 = p.raw("position")
    code.evolve_model(0.4)  # ~ 20 steps, a quarter of a sound crossing of the box
    c = np.sqrt(10.0 / 9.0)
    v = code.particles.raw("velocity")
    assert np.max(np.linalg.norm(v, axis=1)) / c < tol("sph.static_v_over_c")
    d = code.particles.raw("position") - x0
    d -= np.round(d)
    assert np.abs(d).max() < tol("sph.static_v_over_c") * c * 0.4
    assert code.counters.steps >= 10


def test_isothermal_lattice_stays_static():
    p = lattice((10, 10, 10), 0.1, u=0.0)
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), eos="isothermal", sound_speed=1.0)
    code.particles.add_particles(p)
    code.evolve_model(0.5)
    assert np.abs(code.particles.raw("velocity")).max() < tol("sph.static_v_over_c")
    assert np.all(code.particles.raw("u") == 0.0)


def test_glass_relaxes_and_stays_quasi_static():
    from codes.ic import glass

    rough = glass(2000, steps=20, seed=1)
    g = glass(2000, steps=80, seed=1)
    assert g.raw("rho").std() < tol("sph.glass_rho_scatter") < rough.raw("rho").std()
    code = SPH(timestep=0.02, box=(1.0, 1.0, 1.0))
    code.particles.add_particles(g)
    c = np.sqrt(10.0 / 9.0)
    for t in (0.1, 0.3, 0.6):  # ~ half a sound crossing of the box
        code.evolve_model(t)
        v = np.linalg.norm(code.velocities, axis=1) / c
        assert np.sqrt(np.mean(v**2)) < tol("sph.glass_v_rms") and v.max() < tol("sph.glass_v_max")
