"""The Gresho-Chan vortex (Gresho & Chan 1990; Springel 2010, sec. 8.4) against its exact steady solution.

bridge/scenes/gresho.py: a thin periodic slab (codes.ic.gresho_vortex) on a
lattice, SPH alone, L1 of v_phi over r < 0.5 at t = 0.5 against
codes/analytic/gresho.py. The vortex is an exact equilibrium, so the error is
all the scheme's (noise from the sheared lattice, viscosity); it must fall
with resolution. What would break it: a pressure force or a viscosity that
does not converge (an error set by the neighbour number alone stays put).
"""

import numpy as np
import pytest
from helpers import tol

from bridge.scenes.gresho import l1_velocity, run_vortex
from bridge.variants import VARIANTS, resolve
from codes.analytic import gresho_pressure, gresho_velocity
from codes.ic import gresho_vortex


def test_the_exact_solution_is_in_equilibrium_and_the_ic_is_it(measured):
    # dP/dr = rho v_phi^2 / r, by central differences of the closed forms (rho = 1)
    r = np.linspace(0.01, 0.6, 500)
    dr = 1e-6
    dPdr = (gresho_pressure(r + dr) - gresho_pressure(r - dr)) / (2 * dr)
    kinks = (np.abs(r - 0.2) < 2 * dr) | (np.abs(r - 0.4) < 2 * dr)
    assert np.allclose(dPdr[~kinks], gresho_velocity(r[~kinks]) ** 2 / r[~kinks], rtol=1e-6, atol=1e-8)
    p, box = gresho_vortex(16)
    assert tuple(box) == (1.0, 1.0, 6 / 16)
    l1 = l1_velocity(p.raw("position"), p.raw("velocity"))
    measured(initial_l1_velocity=l1)
    assert l1 < tol("gresho.initial_l1")


def _l1(n, variant="density-energy"):
    params, why = resolve(VARIANTS[variant])
    if params is None:
        pytest.skip(f"{variant}: {why}")
    r = run_vortex(n, 0.5, **params)
    assert abs(r["dE/E"]) < tol("gresho.energy")
    return r["L1 v"]


def test_l1_velocity_error_falls_with_resolution(measured):
    e16, e24 = _l1(16), _l1(24)
    measured(n=[16, 24], l1_v=[e16, e24])
    assert e24 < e16 / tol("gresho.fall_16_24")


@pytest.mark.slow
@pytest.mark.parametrize("variant", [
    "density-energy",
    # measured 2026-12-18 (docs/results/validation.json): L1 0.1173 at n = 24, 0.1063 at n = 48, a fall of 1.10x
    # against the 1.2x this test asks (standard SPH: 0.1130 -> 0.0846); which term stalls it (the pressure-
    # signal conductivity acts on the vortex's pressure gradient) was not isolated
    pytest.param("density-energy+switch+conductivity", marks=pytest.mark.xfail(
        strict=True, reason="switch + conductivity: the Gresho L1 error falls only 1.10x from n = 24 to 48")),
])
def test_l1_velocity_error_falls_to_n48(variant, measured):
    e24, e48 = _l1(24, variant), _l1(48, variant)
    measured(n=[24, 48], l1_v=[e24, e48])
    assert e48 < e24 / tol("gresho.fall_24_48") and e48 < tol("gresho.l1_48")
