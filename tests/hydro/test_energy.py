"""Energy conservation of the grad-h density-energy scheme on block steps (SH02; Price 2012)."""

import numpy as np
from helpers import tol

from codes.hydro import SPH
from codes.ic import lattice


def perturbed_box(cfl, t_end=0.3, **params):
    # A disordered lattice with a sinusoidal u: pressure-driven motion, shocks from
    # the noise, steps on three levels.
    p = lattice((12, 12, 12), 1 / 12, u=1.0, perturb=0.4, seed=3)
    p.u = 1.0 + 0.5 * np.sin(2 * np.pi * p.raw("position")[:, 0])
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), cfl=cfl, **params)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    e0 = code.kinetic() + code.thermal()
    code.evolve_model(t_end)
    assert code.synchronised.all()
    return (code.kinetic() + code.thermal() - e0) / e0, code


def test_energy_conserved_and_error_falls_at_second_order():
    err_03, code = perturbed_box(0.3)
    assert len(np.unique(code.levels)) >= 2  # really individual steps
    assert abs(err_03) < tol("sph.energy_box")
    err_15, _ = perturbed_box(0.15)
    err_075, _ = perturbed_box(0.075)
    assert abs(err_075) < tol("sph.energy_cfl_ratio") * abs(err_15)


def test_open_boundaries_conserve_energy_and_momentum():
    # a hot cube expanding into vacuum (no box): momentum stays zero, energy conserved
    p = lattice((10, 10, 10), 0.1, u=1.0, perturb=0.2, seed=1)
    code = SPH(timestep=0.05)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    e0 = code.kinetic() + code.thermal()
    code.evolve_model(0.2)
    m = code.particles.raw("mass")
    mom = (m[:, None] * code.particles.raw("velocity")).sum(0)
    assert np.abs(mom).max() < tol("sph.momentum_block") * np.sum(m * np.linalg.norm(code.particles.raw("velocity"), axis=1))
    assert abs(code.kinetic() + code.thermal() - e0) / e0 < tol("sph.energy_vacuum")
    assert code.kinetic() > 0.05 * e0  # it did expand


def test_results_do_not_depend_on_the_thread_count():
    # 17^3 = 4913 particles: above the one-thread threshold, so 2 threads really split
    # the walk groups; every per-particle sum runs in a fixed order either way.
    runs = []
    for threads in (1, 2):
        p = lattice((17, 17, 17), 1 / 17, u=1.0, perturb=0.4, seed=3)
        code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), threads=threads)
        code.particles.add_particles(p)
        code.evolve_model(0.05)
        runs.append({f: code.particles.raw(f).copy() for f in ("position", "velocity", "u", "h", "rho")})
    assert all(np.array_equal(runs[0][f], runs[1][f]) for f in runs[0])
