"""``python -m bridge report SCENE``: error against run time for FAST and Ind (a work-precision sweep).

Each accuracy parameter (the gravity step factor C_g, the Courant factor
C_CFL, the opening angle theta) is swept around the scene's defaults with the
others held there, for both integrators. Every run reports two errors at
t_end and its wall time:

* against a reference: the same scene integrated by Ind with every accuracy
  parameter tighter than anything swept (``REFERENCE``); the error is the
  rms displacement of the gas particles from the reference, relative to
  their rms radius (particles matched by index: the initial conditions are
  identical);
* the energy error |dE/E| (with the scene's injected and radiated energy
  booked).

The table goes to ``docs/results/report_SCENE.md`` and a log-log plot of the
reference error against wall time, one line per integrator and parameter,
to ``report_SCENE.png`` when matplotlib is installed.
"""

from __future__ import annotations

import functools
import os
import platform

import numpy as np

from .scenes import SCENES

__all__ = ["sweep", "write", "SWEEPS", "REFERENCE", "position_error"]

SWEEPS = {"step_factor": (0.2, 0.1, 0.05), "cfl": (0.4, 0.3, 0.15), "theta": (0.8, 0.5, 0.3)}
REFERENCE = {"step_factor": 0.025, "cfl": 0.075, "theta": 0.2}


def position_error(x, x_ref) -> float:
    """rms |x - x_ref| over particles, relative to the rms distance of x_ref from its centre."""
    d2 = np.sum((np.asarray(x) - x_ref) ** 2, axis=1)
    r2 = np.sum((x_ref - x_ref.mean(axis=0)) ** 2, axis=1)
    return float(np.sqrt(d2.mean() / r2.mean()))


def sweep(scene: str = "evrard", n: int = 2000, t_end: float = 1.0) -> list[dict]:
    """The reference run, then one run per (integrator, parameter, value): the rows of the table."""
    run = functools.partial(SCENES[scene].run, n=n, t_end=t_end, outputs=1, keep_state=True)
    ref = run(integrator="ind", **REFERENCE)
    x_ref = ref["state"]["position"]
    rows = [{"integrator": "reference (ind)", "parameter": "all", "value": "tight", "error": 0.0,
             "dE/E": abs(ref["history"][-1]["dE/E"]), "wall": ref["table1"]["total"],
             "N_int,grav": ref["table2"]["N_int,grav"]}]
    for integrator in ("fast", "ind"):
        for name, values in SWEEPS.items():
            for v in values:
                r = run(integrator=integrator, **{name: v})
                rows.append({"integrator": integrator, "parameter": name, "value": v,
                             "error": position_error(r["state"]["position"], x_ref),
                             "dE/E": abs(r["history"][-1]["dE/E"]), "wall": r["table1"]["total"],
                             "N_int,grav": r["table2"]["N_int,grav"]})
    return rows


def write(rows: list[dict], scene: str, out_dir: str = "docs/results", n: int = 2000, t_end: float = 1.0) -> str:
    """The markdown table (and the plot where matplotlib exists); returns the table."""
    os.makedirs(out_dir, exist_ok=True)
    ref = ", ".join(f"{k} {v}" for k, v in REFERENCE.items())
    lines = [f"# Work-precision sweep: {scene}", "",
             f"`python -m bridge report {scene} --n {n} --t-end {t_end}` ({os.cpu_count()} CPUs, "
             f"{platform.machine()}): errors at t_end against wall time, one parameter varied at a time "
             f"around the scene's defaults. Reference: Ind with {ref}; 'error' is the rms particle "
             "displacement of the gas from it relative to its rms radius.", "",
             "| integrator | parameter | value | error vs reference | abs(dE/E) | wall s | N_int,grav |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['integrator']} | {r['parameter']} | {r['value']} | {r['error']:.2e} | {r['dE/E']:.2e} | "
              f"{r['wall']:.2f} | {r['N_int,grav']} |" for r in rows]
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
    ax.set_ylabel("rms displacement from the reference / rms radius")
    ax.set_title(f"{scene}: error against run time")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"report_{scene}.png"), dpi=120)
    plt.close(fig)
    return table
