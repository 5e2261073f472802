"""Artificial conductivity (Price 2008) in codes/_native/src/sph.cpp (twin: codes.hydro.force_numpy).

du_i/dt += sum_j m_j alpha_u v_u (u_i - u_j) Fbar_ij / rho_bar_ij, with v_u = sqrt(|P_i - P_j| / rho_bar)
(Price 2008) or |v_ij . r_hat| (Wadsley et al. 2008). The Sod contact is in test_sod.py.
"""

import numpy as np
import pytest

from codes.errors import ParameterError
from codes.hydro import SPH
from codes.ic import lattice


def static_dudt(**params):
    """du/dt of gas at rest, uniform density, u = 1 + 0.5 sin(2 pi x) (a pressure gradient)."""
    p = lattice((10, 10, 10), 0.1, u=1.0)
    p.u = 1.0 + 0.5 * np.sin(2 * np.pi * p.raw("position")[:, 0])
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), **params)
    code.particles.add_particles(p)
    code._ensure_state()
    return code._dudt.copy(), code._mass, code._u0


def test_velocity_signal_is_off_in_gas_at_rest_and_the_pressure_signal_is_not(measured):
    off, m, u = static_dudt()
    assert np.all(off == 0.0)  # at rest: no PdV work, no viscosity
    vel, _, _ = static_dudt(conductivity=True, conductivity_signal="velocity")
    assert np.all(vel == 0.0)  # v_ij = 0: no conduction in any static (e.g. hydrostatic) state
    prs, _, _ = static_dudt(conductivity=True, conductivity_signal="pressure")
    assert np.abs(prs).max() > 0.1
    # a diffusion: hot gas loses, cold gains, and the total is conserved to round-off
    measured(correlation_with_u=np.corrcoef(prs, u - u.mean())[0, 1],
             total_over_sum_abs=abs(np.dot(m, prs)) / np.dot(m, np.abs(prs)))
    assert np.corrcoef(prs, u - u.mean())[0, 1] < -0.9
    assert abs(np.dot(m, prs)) < 1e-13 * np.dot(m, np.abs(prs))


def test_conductivity_coefficient_is_checked():
    for bad in (-1.0, np.nan, "yes"):
        with pytest.raises(ParameterError, match="conductivity"):
            SPH(timestep=0.05, conductivity=bad)
    with pytest.raises(ParameterError, match="conductivity_signal"):
        SPH(timestep=0.05, conductivity_signal="sound")
    assert SPH(timestep=0.05, conductivity=0.5)._alpha_u == 0.5
    assert SPH(timestep=0.05, conductivity=True)._alpha_u == 1.0
