"""The Morris & Monaghan (1997) viscosity switch (codes/hydro/sph.py, SPH._viscosity_alpha).

d alpha / dt = -(alpha - alpha_min) / tau + max(-div v, 0) (alpha_max - alpha), tau = h / (l c),
integrated exactly over each particle's own step.
"""

import numpy as np
import pytest
from helpers import tol

from codes.errors import ParameterError
from codes.hydro import SPH
from codes.ic import lattice


def test_alpha_decays_exponentially_in_a_static_lattice(measured):
    # div v = 0 on a lattice at rest: alpha = alpha_min + (alpha_max - alpha_min) exp(-l c t / h) exactly,
    # whatever the steps (the update is the ODE's exact solution over each step)
    p = lattice((12, 12, 12), 1 / 12, u=1.0)
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), viscosity_switch="morris-monaghan", alpha=1.0, alpha_min=0.1,
               viscosity_decay=0.15)
    code.particles.add_particles(p)
    code.evolve_model(0.4)
    c = np.sqrt(5 / 3 * 2 / 3 * 1.0)
    h = code.particles.raw("h")
    want = 0.1 + 0.9 * np.exp(-0.15 * c * 0.4 / h)
    measured(max_abs_error=np.max(np.abs(code._alpha - want)))
    assert 0.3 < want.mean() < 0.8  # the decay is well under way, not finished
    assert np.max(np.abs(code._alpha - want)) < tol("sph.switch_decay_abs")


def test_alpha_rises_where_the_gas_is_compressed_and_only_there(measured):
    # alpha first decays to alpha_min at rest (tau = h / c here); then a kick v_x = -0.3 sin(2 pi x) compresses
    # the gas around x = 0 (div v = -0.6 pi cos 2 pi x) and expands it around x = 1/2: the source
    # max(-div v, 0) (alpha_max - alpha) raises alpha only in the compression (towards its equilibrium
    # (alpha_min / tau + S alpha_max) / (1 / tau + S) ~ 0.24 at the peak)
    p = lattice((12, 12, 12), 1 / 12, u=1.0)
    code = SPH(timestep=0.025, box=(1.0, 1.0, 1.0), viscosity_switch="morris-monaghan", alpha_min=0.1,
               viscosity_decay=1.0, balsara=False)
    code.particles.add_particles(p)
    code.evolve_model(0.5)
    assert np.max(code._alpha) < 0.1 + 0.01
    x = code.particles.raw("position")[:, 0]
    dv = np.zeros((len(x), 3))
    dv[:, 0] = -0.3 * np.sin(2 * np.pi * x)
    code.kick(None, dv)  # everyone synchronised at 0.5: no restart, alpha kept
    code.evolve_model(0.55)
    x = code.particles.raw("position")[:, 0]
    squeezed = np.minimum(x, 1 - x) < 0.08
    expanded = np.abs(x - 0.5) < 0.08
    measured(rise_squeezed_mean=code._alpha[squeezed].mean() - 0.1, rise_expanded_max=code._alpha[expanded].max() - 0.1)
    assert code._alpha[squeezed].mean() > 0.1 + tol("sph.switch_rise_min")
    assert code._alpha[expanded].max() < 0.1 + tol("sph.switch_quiet_max")


def test_alpha_min_above_alpha_is_refused():
    p = lattice((6, 6, 6), 1 / 6, u=1.0)
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), viscosity_switch="morris-monaghan", alpha=0.5, alpha_min=0.8)
    code.particles.add_particles(p)
    with pytest.raises(ParameterError, match="alpha_min = 0.8 exceeds alpha = 0.5"):
        code.evolve_model(0.01)
    with pytest.raises(ParameterError, match="viscosity_switch"):
        SPH(timestep=0.05, viscosity_switch="cullen")
