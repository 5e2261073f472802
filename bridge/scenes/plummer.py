"""A Plummer sphere on the tree code's individual block steps: gravity only, no hydro built.

Henon units (M = G = 1, E = -1/4); the energy error against time and wall
time, and the work (block steps, particle-steps, tree builds and refreshes).
"""

from __future__ import annotations

import time

import numpy as np

from codes.gravity import TreeGravity
from codes.ic import plummer

from .registry import Scene, declared, register

__all__ = ["run", "table", "SCENE", "T_CROSS"]

T_CROSS = 2 * np.sqrt(2)  # Henon units: 2 r_v / sigma with r_v = 1


def run(n: int = 5000, t_end: float = 10 * T_CROSS, outputs: int = 5, eps: float = 0.02, theta: float = 0.5,
        step_factor: float = 0.05, dt_max: float = 1 / 16, progress=lambda *a: None) -> dict:
    """Evolve the sphere; the energy error and wall time at each output, and the work.

    ``progress(scene, "", row)`` is called after each output (row: t, t_end, wall, steps)."""
    code = TreeGravity(epsilon=eps, theta=theta, step_factor=step_factor, dt_max=dt_max)
    code.particles.add_particles(plummer(n, seed=1))
    e0 = code.kinetic() + code.potential()
    rows, t0 = [], time.perf_counter()
    for t in np.linspace(0, t_end, outputs + 1)[1:]:
        code.evolve(float(t))
        rows.append({"t": float(t), "dE/E": (code.kinetic() + code.potential()) / e0 - 1,
                     "wall": time.perf_counter() - t0})
        progress("plummer", "", {"t": float(t), "t_end": t_end, "wall": rows[-1]["wall"], "steps": code.counters.steps})
    c, tc = code.counters, code.tree_counters
    return {"n": n, "rows": rows, "steps": c.steps, "particle_steps": c.particle_steps, "builds": tc.builds,
            "refreshes": tc.refreshes, "levels": np.bincount(code.levels).tolist()}


def table(res: dict) -> str:
    lines = [f"scene plummer: N = {res['n']} on the tree code's block steps (no hydro)",
             f"{'t':>8} {'dE/E':>10} {'wall s':>8}"]
    lines += [f"{r['t']:>8.3f} {r['dE/E']:>10.2e} {r['wall']:>8.2f}" for r in res["rows"]]
    lines.append(f"block steps {res['steps']}, particle-steps {res['particle_steps']}, tree builds {res['builds']}, "
                 f"refreshes {res['refreshes']}, particles per level {res['levels']}")
    return "\n".join(lines)


SCENE = register(Scene(
    name="plummer", what="a Plummer sphere on the tree code's individual block steps (gravity only)",
    codes=("tree",), run=run, table=lambda results: "\n\n".join(map(table, results)),
    parameters=declared(run, ("n", "", "particles"), ("t_end", "Henon time", "end time (10 crossing times)"),
                        ("outputs", "", "outputs (rows of the energy table)"), option=True)))
