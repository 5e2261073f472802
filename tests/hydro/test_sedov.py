"""Sedov-Taylor blast (E = 1, rho = 1, gamma = 5/3, periodic box) against the similarity solution.

Energy goes into the kernel of the central particle (kernel-weighted) of a
cold lattice; the shock radius is where the radial density profile, outside
its peak, falls half-way from the peak to the ambient density.
The set-up and the measure are the `sedov` scene's (bridge/scenes/sedov.py).
The default suite runs a 24^3 lattice (coarse: R(0.05) ~ 3h); the N >= 1e5
version with the issue's bounds is marked slow.
"""

import pytest
from helpers import tol

from bridge.scenes.sedov import blast, measure
from codes.analytic import sedov


def test_sedov_small():
    sol = sedov(5.0 / 3.0)
    code, centre, e0 = blast(24)
    for t in (0.05, 0.1):
        dr, l1, de = measure(code, centre, e0, t, sol)
        assert abs(dr) < tol("sph.sedov_radius_small")
        assert de < tol("sph.sedov_energy")
    assert code.levels.max() - code.levels.min() >= 2  # block steps at work


@pytest.mark.slow
def test_sedov_1e5():
    sol = sedov(5.0 / 3.0)
    code, centre, e0 = blast(48)  # 110592 particles
    for t in (0.05, 0.1):
        dr, l1, de = measure(code, centre, e0, t, sol)
        print(f"sedov N = {len(code.particles)}, t = {t}: radius error {dr:+.4f}, rho L1 / rho_post {l1:.4f}, "
              f"energy error {de:.2e}, {code.counters.particle_steps} particle-steps")
        assert abs(dr) < tol("sph.sedov_radius")
        assert l1 < tol("sph.sedov_rho_l1")
        assert de < tol("sph.sedov_energy")
