"""The Sedov-Taylor blast (E = 1, rho = 1, gamma = 5/3, periodic box): SPH alone against the similarity solution.

No gravity code is built. Energy goes into the kernel of the central particle
(kernel-weighted, through ``inject_energy``) of a cold lattice; the shock
radius is where the radial density profile, outside its peak, falls half-way
from the peak to the ambient density. The tests in tests/hydro/test_sedov.py
run these same functions.
"""

from __future__ import annotations

import time

import numpy as np

from codes.analytic import sedov
from codes.hydro import SPH, kernel
from codes.ic import lattice

from .registry import Scene, declared, register

__all__ = ["blast", "measure", "peak_density", "run", "table", "SCENE", "BOX"]

BOX = 1.2  # R(0.1) = 0.458 stays inside the half box 0.6


def blast(n, kind="sc", **params):
    """The lattice of n^3 particles with the blast energy injected: (code, centre, initial energy).

    ``params``: further SPH parameters (e.g. a formulation variant, bridge/variants.py)."""
    p = lattice((n, n, n), BOX / n, u=1e-6, kind=kind)
    code = SPH(timestep=0.01, box=(BOX, BOX, BOX), **params)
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


def _profile(code, centre, R):
    """Radii of the particles and the radial density profile (60 bins to 1.3 R): (r, bin centres, profile)."""
    d = code.particles.raw("position") - centre
    d -= BOX * np.round(d / BOX)
    r = np.linalg.norm(d, axis=1)
    rho = code.particles.raw("rho")
    bins = np.linspace(0.0, 1.3 * R, 61)
    idx = np.digitize(r, bins)
    prof = np.array([rho[idx == b].mean() if np.any(idx == b) else 0.0 for b in range(1, len(bins))])
    return r, 0.5 * (bins[1:] + bins[:-1]), prof


def peak_density(code, centre, t, sol) -> float:
    """The peak of the radial density profile at the code's time (exact: (gamma + 1)/(gamma - 1) = 4)."""
    return float(np.max(_profile(code, centre, sol.shock_radius(t))[2]))


def measure(code, centre, e0, t, sol):
    """Evolve to t: (relative shock-radius error, density L1 / rho_post, relative energy error)."""
    code.evolve_model(t)
    rho = code.particles.raw("rho")
    R = sol.shock_radius(t)
    r, rc, prof = _profile(code, centre, R)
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


def run(n: int = 32, times=(0.05, 0.1), progress=lambda *a: None) -> list[dict]:
    """Shock radius, density L1 and energy error against time and wall time, on a lattice of n^3.

    ``progress(scene, "", row)`` is called after each time (row: t, t_end, wall, steps)."""
    sol = sedov(5.0 / 3.0)
    t0 = time.perf_counter()
    code, centre, e0 = blast(n)
    rows = []
    for t in times:
        dr, l1, de = measure(code, centre, e0, t, sol)
        rows.append({"t": t, "N": len(code.particles), "dR/R": dr, "L1 rho": l1, "dE/E": de,
                     "wall": time.perf_counter() - t0})
        progress("sedov", "", {"t": t, "t_end": times[-1], "wall": rows[-1]["wall"], "steps": code.counters.steps})
    return rows


def _run_scene(n: int = 32**3, progress=lambda *a: None) -> dict:
    """The registry's run: ``n`` particles asked for, the lattice of side round(n^(1/3)) given."""
    rows = run(round(n ** (1 / 3)), progress=progress)
    return {"scene": "sedov", "n": rows[0]["N"], "rows": rows}


def table(rows) -> str:
    lines = ["scene sedov: Sedov-Taylor blast in a periodic box (SPH only) against the similarity solution",
             f"{'t':>6} {'N':>8} {'dR/R':>8} {'L1 rho':>8} {'dE/E':>9} {'wall s':>8}"]
    lines += [f"{r['t']:>6} {r['N']:>8} {r['dR/R']:>+8.3f} {r['L1 rho']:>8.3f} {r['dE/E']:>9.2e} {r['wall']:>8.2f}"
              for r in rows]
    return "\n".join(lines)


SCENE = register(Scene(
    name="sedov", what="the Sedov-Taylor blast, SPH alone against the similarity solution", codes=("sph",),
    parameters=declared(_run_scene, ("n", "", "particles"), option=True), run=_run_scene,
    table=lambda results: "\n\n".join(table(r["rows"]) for r in results),
    count=lambda n: round(n ** (1 / 3)) ** 3, count_why="the blast runs on a cubic lattice of side round(n^(1/3))"))
