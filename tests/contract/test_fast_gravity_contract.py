"""Every BlockStepGravity drives FAST to the same answer (issue 11, item 3).

FAST uses only what codes.interface.BlockStepGravity declares (add_sources,
accelerations(targets, positions), softening, the work counters), so the
three gravity codes are interchangeable under it. The scene: an Evrard gas
sphere and a Plummer dark-matter sphere (N = 1000 in all, so the tree opens
cells: its particle-node interaction count is checked), FAST to t = 0.25.
"""

import numpy as np
import pytest
from helpers import tol

from bridge.fast import FAST
from codes.collisionless import Collisionless
from codes.gravity import DirectGravity, ReboundGravity, TreeGravity
from codes.hydro import SPH
from codes.ic import evrard, plummer
from codes.interface import BlockStepGravity


def _scene(gravity, integrator):
    gas = SPH(cfl=0.3)
    gas.particles.add_particles(evrard(500))
    dm = Collisionless()
    dm.particles.add_particles(plummer(500, seed=2))
    f = FAST(gravity, [gas, dm], dt_max=1 / 16, integrator=integrator)
    f.evolve(0.25)
    return f, np.concatenate([gas.positions, dm.positions])


def _rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_tree_direct_and_rebound_give_fast_the_same_answer(integrator):
    codes = {"direct": DirectGravity(epsilon=0.02), "rebound": ReboundGravity(epsilon=0.02),
             "tree": TreeGravity(epsilon=0.02, theta=0.5), "tree03": TreeGravity(epsilon=0.02, theta=0.3)}
    assert all(isinstance(g, BlockStepGravity) for g in codes.values())
    runs = {k: _scene(g, integrator) for k, g in codes.items()}
    x = {k: r[1] for k, r in runs.items()}
    assert _rms(x["rebound"], x["direct"]) < tol("fast_contract.direct_rebound_rms")
    d05, d03 = _rms(x["tree"], x["direct"]), _rms(x["tree03"], x["direct"])
    assert d05 < tol("fast_contract.tree_rms_theta05")
    assert d03 * tol("fast_contract.tree_theta_gain") < d05
    assert codes["tree"].tree_counters.pn > 0  # the tree opened cells: not direct summation in disguise
    # the work counters: one evaluation per gravity step, in every code
    steps = {k: r[0].counters.gravity_steps for k, r in runs.items()}
    assert len(set(steps.values())) == 1
    assert all(g.counters.evaluations >= steps["direct"] for g in codes.values())
