"""Sedov-Taylor blast (E = 1, rho = 1, gamma = 5/3, periodic box) against the similarity solution.

Energy goes into the kernel of the central particle (kernel-weighted) of a
cold lattice; the shock radius is where the radial density profile, outside
its peak, falls half-way from the peak to the ambient density.
The default suite runs a 24^3 lattice (coarse: R(0.05) ~ 3h); the N >= 1e5
version with the issue's bounds is marked slow.
"""

import numpy as np
import pytest
from helpers import tol

from codes.analytic import sedov
from codes.hydro import SPH, kernel
from codes.ic import lattice

BOX = 1.2  # R(0.1) = 0.458 stays inside the half box 0.6


def blast(n, kind="sc"):
    p = lattice((n, n, n), BOX / n, u=1e-6, kind=kind)
    code = SPH(timestep=0.01, box=(BOX, BOX, BOX))
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    x = code.particles.raw("position")
    c = int(np.argmin(np.linalg.norm(x - BOX / 2, axis=1)))
    centre = x[c].copy()
    H = 2.0 * code.particles.raw("h")[c]
    r = np.linalg.norm(x - centre, axis=1)
    group = np.flatnonzero(r < H)
    w = kernel("cubic", r[group], H)[0]
    m = code.particles.raw("mass")[group]
    e0 = code.kinetic() + code.thermal()
    code.inject_energy(group, w / np.sum(m * w))
    return code, centre, e0


def measure(code, centre, e0, t, sol):
    code.evolve_model(t)
    d = code.particles.raw("position") - centre
    d -= BOX * np.round(d / BOX)
    r = np.linalg.norm(d, axis=1)
    rho = code.particles.raw("rho")
    R = sol.shock_radius(t)
    bins = np.linspace(0.0, 1.3 * R, 61)
    idx = np.digitize(r, bins)
    prof = np.array([rho[idx == b].mean() if np.any(idx == b) else 0.0 for b in range(1, len(bins))])
    rc = 0.5 * (bins[1:] + bins[:-1])
    k = int(np.argmax(prof))
    # the shock: where the smoothed front falls to half-way between its peak and the
    # ambient density (SPH spreads the jump over ~2h, so its peak lags the shock)
    half = 0.5 * (prof[k] + 1.0)
    j = k + int(np.argmax(prof[k:] < half))
    r_shock = np.interp(half, [prof[j], prof[j - 1]], [rc[j], rc[j - 1]])
    inside = r < 1.2 * R
    rho_post = 4.0  # (gamma + 1) / (gamma - 1)
    l1 = np.mean(np.abs(rho[inside] - sol.profile(r[inside], t)[0])) / rho_post
    e = code.kinetic() + code.thermal()
    return (r_shock - R) / R, l1, abs(e - e0 - code.injected_energy) / code.injected_energy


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
