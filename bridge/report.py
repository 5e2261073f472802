"""``python -m bridge report SCENE``: error against run time for FAST and Ind (a work-precision sweep).

Each accuracy parameter (the gravity step factor C_g, the Courant factor
C_CFL, the opening angle theta) is swept around the scene's defaults with the
others held there, for both integrators; every run reports its energy error
|dE/E| at t_end and its wall time. The table goes to
``docs/results/report_SCENE.md`` (and a log-log plot, one line per integrator
and parameter, to ``report_SCENE.png`` when matplotlib is installed).
"""

from __future__ import annotations

import os
import platform

from .scenes import evrard

__all__ = ["sweep", "write"]

SWEEPS = {"step_factor": (0.2, 0.1, 0.05), "cfl": (0.4, 0.3, 0.15), "theta": (0.8, 0.5, 0.3)}


def sweep(scene: str = "evrard", n: int = 2000, t_end: float = 1.0) -> list[dict]:
    """One run per (integrator, parameter, value); the rows of the work-precision table."""
    rows = []
    for integrator in ("fast", "ind"):
        for name, values in SWEEPS.items():
            for v in values:
                r = evrard.run(scene, n=n, t_end=t_end, outputs=1, integrator=integrator, **{name: v})
                rows.append({"integrator": integrator, "parameter": name, "value": v,
                             "error": abs(r["history"][-1]["dE/E"]), "wall": r["table1"]["total"],
                             "N_int,grav": r["table2"]["N_int,grav"]})
    return rows


def write(rows: list[dict], scene: str, out_dir: str = "docs/results", n: int = 2000, t_end: float = 1.0) -> str:
    """The markdown table (and the plot where matplotlib exists); returns the table."""
    os.makedirs(out_dir, exist_ok=True)
    lines = [f"# Work-precision sweep: {scene}", "",
             f"`python -m bridge report {scene} --n {n} --t-end {t_end}` ({os.cpu_count()} CPUs, "
             f"{platform.machine()}): |dE/E| at t_end against wall time, one parameter varied at a time "
             "around the scene's defaults (C_g 0.1, C_CFL 0.3, theta 0.5).", "",
             "| integrator | parameter | value | abs(dE/E) | wall s | N_int,grav |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['integrator']} | {r['parameter']} | {r['value']} | {r['error']:.2e} | {r['wall']:.2f} | "
              f"{r['N_int,grav']} |" for r in rows]
    table = "\n".join(lines) + "\n"
    with open(os.path.join(out_dir, f"report_{scene}.md"), "w") as f:
        f.write(table)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return table
    fig, ax = plt.subplots(figsize=(6, 4))
    for integrator, style in (("fast", "-o"), ("ind", "--s")):
        for name in SWEEPS:
            pts = sorted((r["wall"], r["error"]) for r in rows if r["integrator"] == integrator and r["parameter"] == name)
            ax.loglog(*zip(*pts, strict=True), style, label=f"{integrator}: {name}")
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("|dE/E| at t_end")
    ax.set_title(f"{scene}: error against run time")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"report_{scene}.png"), dpi=120)
    plt.close(fig)
    return table
