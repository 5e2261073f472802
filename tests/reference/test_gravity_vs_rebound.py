"""Gravity-only scenes against rebound (IAS15, WHFast) driven directly by codes/reference/nbody.py.

Each code under test integrates the same softened equations as the
reference; what separates them is the code's time step (and, for the tree,
its force error), so the difference must fall at the code's order as its
step shrinks. What would break these: a wrong kick or drift length on the
block ladder, a level change off an aligned tick, a wrong softening law,
a Bridge kick of the wrong length or at the wrong time.
"""

import astropy.units as u
import numpy as np
import pytest
from helpers import tol

from codes import Particles
from codes.gravity import TreeGravity
from codes.ic import plummer
from codes.reference import rebound_run


def _binary(a=1.0, e=0.7):
    """Equal-mass binary (M = 1) at apocentre, centre of mass at rest; its period."""
    ra, va = a * (1 + e), np.sqrt((1 - e) / (a * (1 + e)))
    m = np.array([0.5, 0.5])
    x = np.array([[ra / 2, 0, 0], [-ra / 2, 0, 0]])
    v = np.array([[0, va / 2, 0], [0, -va / 2, 0]])
    return m, x, v, 2 * np.pi * np.sqrt(a**3)


def _rms(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def test_references_close_the_kepler_orbit(measured):
    # the references themselves: unsoftened, ten periods of an e = 0.7 orbit return to the start
    m, x, v, P = _binary()
    for integrator, dt in (("ias15", None), ("whfast", P / 2000)):
        r = rebound_run(m, x, v, 10 * P, integrator=integrator, dt=dt)
        assert r["t"] == 10 * P
        measured(**{f"{integrator}_position": np.abs(r["position"] - x).max(),
                    f"{integrator}_energy": abs(r["energy"] / r["energy0"] - 1)})
        assert np.abs(r["position"] - x).max() < tol("rebound_ref.kepler_closure"), integrator
        assert abs(r["energy"] / r["energy0"] - 1) < tol("rebound_ref.kepler_closure"), integrator


def test_tree_block_steps_on_a_softened_binary_converge_to_ias15_at_second_order(measured):
    m, x, v, P = _binary()
    eps = 0.01
    ref = rebound_run(m, x, v, 2 * P, epsilon=eps)
    errs = []
    for C in (0.2, 0.1, 0.05):
        code = TreeGravity(epsilon=eps, step_factor=C, dt_max=1 / 8)
        code.particles.add_particles(Particles(2, mass=m, position=x, velocity=v))
        code.evolve(2 * P)
        errs.append(np.abs(code.positions - ref["position"]).max())
    measured(step_factor=[0.2, 0.1, 0.05], max_position_error=errs)
    assert errs[-1] < tol("rebound_ref.binary_err_c005")
    assert errs[0] / errs[1] > tol("rebound_ref.order2_ratio") and errs[1] / errs[2] > tol("rebound_ref.order2_ratio")


def test_plummer_scene_block_steps_converge_to_ias15_with_the_tree_opening_cells(measured):
    # the plummer scene's code (theta 0.5, mixed kernel, eps 0.02 there; 0.05 here at N = 256
    # keeps IAS15 quick) against IAS15 to t = 0.5: trajectories have not diverged yet
    p = plummer(256, seed=1)
    eps, t = 0.05, 0.5
    ref = rebound_run(p.mass, p.position, p.velocity, t, epsilon=eps)
    assert abs(ref["energy"] / ref["energy0"] - 1) < tol("rebound_ref.ias15_energy")
    errs = []
    for C in (0.1, 0.05):
        code = TreeGravity(epsilon=eps, theta=0.5, step_factor=C, dt_max=1 / 16)
        code.particles.add_particles(p)
        e0 = code.kinetic() + code.potential()
        # the same softened potential, up to the tree's force error (same law, or it is off by far more)
        assert e0 == pytest.approx(ref["energy0"], rel=tol("tree.rms_theta05_small"))
        code.evolve(t)
        assert code.tree_counters.pn > 0  # N = 256 > group size 128: cells are opened, nodes used
        errs.append(_rms(code.positions, ref["position"]))
        assert abs((code.kinetic() + code.potential()) / e0 - 1) < tol("fast.plummer_energy")
    measured(step_factor=[0.1, 0.05], rms_position_error=errs)
    assert errs[1] < tol("rebound_ref.plummer_rms_c005")
    assert errs[0] / errs[1] > tol("rebound_ref.order2_ratio")


def _centre(cluster):
    """The cluster's centre of mass in kpc."""
    return np.average(cluster.particles.position.to_value(u.kpc), axis=0, weights=cluster.masses)


def test_cluster_in_galaxy_orbit_converges_to_ias15_at_second_order_in_the_bridge_step(measured):
    # reference: the galaxy in IAS15 (same softening 0.3 kpc) with a test particle at the cluster's
    # centre of mass; the cluster's tides (10 pc against 8 kpc) move its centre by far less
    from bridge.scenes import cluster_in_galaxy as scene

    units = scene.GALAXY_UNITS
    km_s = units.length_si / units.time_si / 1e3
    t_end = 50 * u.Myr
    errs, ref = [], None
    for dt in (2.0, 1.0, 0.5):
        system, cluster, galaxy = scene.build(20, 100, "rebound", dt=dt * u.Myr)
        w = cluster.masses
        if ref is None:
            x = np.vstack([galaxy.particles.position.to_value(u.kpc), _centre(cluster)])
            v = np.vstack([galaxy.particles.velocity.to_value(u.km / u.s),
                           np.average(cluster.particles.velocity.to_value(u.km / u.s), axis=0, weights=w)]) / km_s
            t = t_end.to_value(u.s) / units.time_si
            ref = rebound_run(np.append(galaxy.masses, 0.0), x, v, t, epsilon=0.3, n_active=len(galaxy.masses))
        system.evolve_model(t_end)
        errs.append(float(np.linalg.norm(_centre(cluster) - ref["position"][-1])))
    measured(bridge_step_myr=[2.0, 1.0, 0.5], centre_error_kpc=errs)
    assert errs[-1] < tol("rebound_ref.cluster_orbit_kpc")
    assert errs[0] / errs[1] > tol("rebound_ref.order2_ratio") and errs[1] / errs[2] > tol("rebound_ref.order2_ratio")
