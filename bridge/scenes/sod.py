"""The Sod shock tube in a 3D periodic box: SPH alone against the exact Riemann solution.

No gravity code is built. The tube is codes.ic.shock_tube (bcc lattices, left
state on [0, 1), right on [1, 2), periodic); errors are L1 norms of density,
velocity and pressure on 0.6 < x < 1.4 at t_end (the waves of the mirrored
interface at x = 0 do not reach there by t = 0.2). The tests in
tests/hydro/test_sod.py run these same functions.
"""

from __future__ import annotations

import time

import numpy as np

from codes.analytic import riemann
from codes.hydro import SPH
from codes.ic import shock_tube

from .registry import Scene, declared, register

__all__ = ["run_tube", "l1_errors", "run", "table", "SCENE", "LEFT", "RIGHT"]

LEFT, RIGHT = (1.0, 1.0, 0.0), (0.125, 0.1, 0.0)  # (rho, P, v)


def run_tube(n_left, gamma, left=LEFT, right=RIGHT, t_end=0.2, cross=12, **params):
    """The tube evolved to t_end: (code, interface position, initial energy)."""
    p, box, x0 = shock_tube(n_left, cross, gamma=gamma, left=left, right=right)
    code = SPH(timestep=0.05, box=tuple(box), gamma=gamma, **params)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    e0 = code.kinetic() + code.thermal()
    code.evolve_model(t_end)
    return code, x0, e0


def l1_errors(code, x0, gamma, left=LEFT, right=RIGHT, t=0.2, lo=0.6, hi=1.4):
    """L1 errors of density, velocity and pressure against the exact solution (Toro ch. 4)."""
    x = code.particles.raw("position")[:, 0]
    sel = (x > lo) & (x < hi)
    rho = code.particles.raw("rho")[sel]
    v = code.particles.raw("velocity")[sel, 0]
    P = (gamma - 1.0) * rho * code.particles.raw("u")[sel]
    sol = riemann((left[0], left[2], left[1]), (right[0], right[2], right[1]), gamma)
    r_, u_, p_ = sol.sample(x[sel], t, x0)
    return np.mean(np.abs(rho - r_)), np.mean(np.abs(v - u_)), np.mean(np.abs(P - p_))


def run(resolutions=(16, 24, 32), gamma: float = 1.4, t_end: float = 0.2) -> list[dict]:
    """Error against run time over resolutions (particles across the left half)."""
    rows = []
    for n in resolutions:
        t0 = time.perf_counter()
        code, x0, e0 = run_tube(n, gamma, t_end=t_end)
        wall = time.perf_counter() - t0
        rho, v, p = l1_errors(code, x0, gamma, t=t_end)
        rows.append({"n_left": n, "N": len(code.particles), "wall": wall, "L1 rho": rho, "L1 v": v, "L1 P": p,
                     "dE/E": (code.kinetic() + code.thermal() - e0) / e0})
    return rows


def table(rows) -> str:
    lines = ["scene sod: 3D periodic Sod tube (SPH only), L1 errors on 0.6 < x < 1.4 against the exact solution",
             f"{'n_left':>6} {'N':>8} {'wall s':>8} {'L1 rho':>9} {'L1 v':>9} {'L1 P':>9} {'dE/E':>10}"]
    for r in rows:
        lines.append(f"{r['n_left']:>6} {r['N']:>8} {r['wall']:>8.2f} {r['L1 rho']:>9.4f} {r['L1 v']:>9.4f} "
                     f"{r['L1 P']:>9.4f} {r['dE/E']:>10.2e}")
    return "\n".join(lines)


def _run_scene(t_end: float, progress=None) -> dict:
    """The registry's run; no progress: each tube is one evolve_model call, with nothing to report inside."""
    return {"scene": "sod", "rows": run(t_end=t_end)}


SCENE = register(Scene(
    name="sod", what="the Sod shock tube in 3D, SPH alone against the exact Riemann solution, three resolutions",
    codes=("sph",), parameters=declared(run, ("t_end", "", "end time (waves stay in 0.6 < x < 1.4 to 0.2)"),
                                        option=True),
    run=_run_scene, table=lambda results: "\n\n".join(table(r["rows"]) for r in results)))
