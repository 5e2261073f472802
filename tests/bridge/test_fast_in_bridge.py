"""FAST is a System: inside a Bridge it behaves as any other code (issue 11, item 4)."""

import astropy.units as u
import numpy as np
from helpers import tol

from bridge import Bridge
from bridge.fast import FAST
from codes.collisionless import Collisionless
from codes.gravity import DirectGravity
from codes.ic import plummer


def _perturber():
    p = DirectGravity(epsilon=0.1, timestep=0.05)
    pert = plummer(20, seed=7, mass=0.3)
    pert.position = pert.position + [3.0, 0, 0] * pert.position.unit
    p.particles.add_particles(pert)
    return p


def test_fast_at_one_global_step_in_a_bridge_reproduces_the_plain_bridge():
    # a Plummer sphere kicked by a perturber (one-way), 10 bridge steps of dt = 0.05: once the
    # sphere is a DirectGravity code with the same leapfrog step, once a FAST system whose every
    # particle takes one gravity step of dt_max = dt (huge step factor); the same KDK, the same forces
    out = []
    for kind in ("direct", "fast"):
        sphere = plummer(200, seed=3)
        if kind == "direct":
            member = DirectGravity(epsilon=0.05, timestep=0.05)
            member.particles.add_particles(sphere)
        else:
            dm = Collisionless()
            dm.particles.add_particles(sphere)
            member = FAST(DirectGravity(epsilon=0.05), [dm], dt_max=0.05, step_factor=1e6)
        system = Bridge(timestep=0.05)
        pert = _perturber()
        system.add_system(member, (pert,))
        system.add_system(pert)
        system.evolve_model(0.5)
        assert member.time == 0.5
        out.append((member.positions.copy(), member.velocities.copy()))
    (x0, v0), (x1, v1) = out
    assert np.abs(x1 - x0).max() < tol("fast.bridge_atol") and np.abs(v1 - v0).max() < tol("fast.bridge_atol")


def test_fast_is_a_field_partner_and_reports_quantities():
    dm = Collisionless()
    dm.particles.add_particles(plummer(200, seed=3))
    f = FAST(DirectGravity(epsilon=0.05), [dm], dt_max=1 / 16)
    pert = _perturber()
    system = Bridge(timestep=0.05)
    system.add_system(pert, (f,))  # the perturber feels FAST's particles
    system.add_system(f, (pert,))
    system.evolve_model(0.3)  # off FAST's 1/16 ladder: FAST still ends exactly there
    assert f.time == 0.3 and isinstance(f.model_time, u.Quantity) and f.model_time.value == 0.3
    pts = pert.positions
    ref = DirectGravity(epsilon=0.05)
    ref.particles.add_particles(dm.particles)
    np.testing.assert_allclose(f.field_at(pts).acceleration, ref.field_at(pts).acceleration,
                               rtol=tol("contract.oracle_rel"))
    assert len(f.particles) == 200 and f.kinetic() > 0 and f.potential() < 0
    assert f.kinetic_energy.value == f.kinetic() and f.potential_energy.value == f.potential()
