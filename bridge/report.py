"""``python -m bridge report SCENE``: error against run time for FAST and Ind, against independent references.

A work-precision diagram: a grid of accuracy settings (the gravity step
factor C_g times the Courant factor C_CFL by default, ``--grid``), each run by
both integrators, each timing repeated (median and spread of ``repeats``
runs), two errors per run at t_end:

* against an independent reference, where the scene has one: for the Evrard
  collapse the 1D spherical Lagrangian solution (codes/reference/lagrangian1d.py,
  ``REFERENCE_SHELLS`` shells, not this code), as the mean |log10 rho_SPH -
  log10 rho_1D| over log radial bins in 0.03 < r < 0.8; the explosion and the
  galaxy have no independent solution, so their only error is
* the energy error |d budget / E| (injected and radiated energy booked).

What the report derives from the numbers: each integrator's Pareto front
(the runs no faster run beats in error), where an error stops falling when
the step factor halves (it changed by less than ``FLOOR_RATIO``: a floor set by
something else, e.g. the resolution, labelled in the table), and whether
FAST's front is beaten by Ind's beyond the timing noise. Results go to
``OUT/report_SCENE.{json,md,png}`` (the plot with matplotlib); the default
``OUT`` is ./reports, so a committed result in docs/results changes only when
asked for with ``--out docs/results``.
"""

from __future__ import annotations

import itertools
import json
import os
import platform
import statistics

import numpy as np

from .bench.machine import cpu_name
from .scenes import SCENES

__all__ = ["GRID", "REFERENCE_SHELLS", "FLOOR_RATIO", "sweep", "analyse", "write", "profile_error"]

GRID = {"step_factor": (0.4, 0.2, 0.1, 0.05), "cfl": (0.3, 0.15)}
REFERENCE_SHELLS = 2000
# An error that falls by less than this factor when the step factor halves is at a floor
# set by something else (second order would give 4, first order 2).
FLOOR_RATIO = 1.25
_BINS = np.logspace(np.log10(0.03), np.log10(0.8), 13)


def profile_error(position: np.ndarray, rho: np.ndarray, ref) -> float:
    """Mean over log radial bins (0.03 < r < 0.8) of |mean log10 rho - log10 rho_ref(r)|.

    ``ref``: a Lagrangian1D at the same time; the centre is the gas's centre of mass."""
    r = np.linalg.norm(position - position.mean(axis=0), axis=1)
    b = np.digitize(r, _BINS) - 1
    ok = (b >= 0) & (b < len(_BINS) - 1)
    lr = np.bincount(b[ok], weights=np.log10(rho[ok]), minlength=len(_BINS) - 1)
    cnt = np.bincount(b[ok], minlength=len(_BINS) - 1)
    centre = np.sqrt(_BINS[1:] * _BINS[:-1])
    prof = ref.profiles()
    ref_lr = np.interp(np.log(centre), np.log(prof["r"]), np.log10(prof["rho"]))
    have = cnt > 0
    return float(np.mean(np.abs(lr[have] / cnt[have] - ref_lr[have])))


def _reference(scene: str, t_end: float):
    """The independent reference of a scene at t_end, or None."""
    if scene != "evrard":
        return None
    from codes.reference import evrard_shells

    return evrard_shells(REFERENCE_SHELLS).evolve(t_end)


def sweep(scene: str = "evrard", n: int = 2000, t_end: float = 0.8, grid: dict | None = None,
          repeats: int = 3) -> dict:
    """Every (integrator, setting) of the grid, ``repeats`` times each: the report's raw numbers."""
    grid = dict(GRID if grid is None else grid)
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    ref = _reference(scene, t_end)
    names = list(grid)
    rows = []
    for integrator in ("fast", "ind"):
        for values in itertools.product(*grid.values()):
            setting = dict(zip(names, values, strict=True))
            walls, res = [], None
            for _ in range(repeats):
                res = SCENES[scene].run(n=n, t_end=t_end, outputs=1, integrator=integrator, keep_state=True,
                                        **setting)
                walls.append(res["table1"]["total"])
            row = {"integrator": integrator, **setting, "energy_error": abs(res["history"][-1]["dE/E"]),
                   "wall": statistics.median(walls), "wall_min": min(walls), "wall_max": max(walls),
                   "gravity_steps": res["table2"]["gravity steps"], "N_int,grav": res["table2"]["N_int,grav"]}
            if ref is not None:
                row["reference_error"] = profile_error(res["state"]["position"], res["state"]["rho"], ref)
            rows.append(row)
    return {"scene": scene, "n": n, "t_end": t_end, "grid": grid, "repeats": repeats,
            "reference": (f"1D Lagrangian solution, {REFERENCE_SHELLS} shells (codes/reference/lagrangian1d.py)"
                          if ref is not None else None),
            "machine": f"{cpu_name()}, {os.cpu_count()} CPUs, {platform.machine()}", "rows": rows}


def _front(rows: list[dict], key: str) -> list[dict]:
    """The Pareto front: runs with a lower error than every faster run."""
    out, best = [], np.inf
    for r in sorted(rows, key=lambda r: (r["wall"], r[key])):
        if r[key] < best:
            out.append(r)
            best = r[key]
    return out


def analyse(report: dict) -> dict:
    """Fronts, floors and the FAST-vs-Ind verdict, added to the report (and returned)."""
    rows = report["rows"]
    keys = ["energy_error"] + (["reference_error"] if report["reference"] else [])
    others = [k for k in report["grid"] if k != "step_factor"]
    for r in rows:
        r["floor"] = []
    for key in keys:
        # along the step factor (the other settings fixed): did the error fall when it halved?
        for integrator in ("fast", "ind"):
            line = sorted((r for r in rows if r["integrator"] == integrator),
                          key=lambda r: ([r[k] for k in others], -r["step_factor"]))
            for a, b in itertools.pairwise(line):
                if [a[k] for k in others] == [b[k] for k in others] and a[key] < FLOOR_RATIO * b[key]:
                    b["floor"].append(key)
        report.setdefault("fronts", {})[key] = {
            i: [rows.index(r) for r in _front([r for r in rows if r["integrator"] == i], key)] for i in ("fast", "ind")}
        # FAST's front is beaten where an Ind run is faster beyond the timing noise and more accurate
        beaten = []
        for j in report["fronts"][key]["fast"]:
            f = rows[j]
            for i in report["fronts"][key]["ind"]:
                g = rows[i]
                if g["wall_max"] < f["wall_min"] and g[key] < f[key] / FLOOR_RATIO:
                    beaten.append(j)
                    break
        report.setdefault("fast_beaten", {})[key] = beaten
    return report


def write(report: dict, out_dir: str = "reports") -> str:
    """report_SCENE.json, .md (returned) and .png (with matplotlib) in ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    scene, rows = report["scene"], report["rows"]
    base = os.path.join(out_dir, f"report_{scene}")
    with open(base + ".json", "w") as f:
        json.dump(report, f, indent=1)
    grid = " ".join(f"{k}={','.join(str(v) for v in vs)}" for k, vs in report["grid"].items())
    ref = report["reference"]
    names = list(report["grid"])
    lines = [f"# Work-precision: {scene}", "",
             f"`python -m bridge report {scene} --n {report['n']} --t-end {report['t_end']} --grid {grid} "
             f"--repeats {report['repeats']}` on {report['machine']}. Wall time: median of {report['repeats']} runs "
             "(min-max). "
             + (f"Reference error: mean abs(dlog10 rho) over log bins 0.03 < r < 0.8 against the {ref}. "
                if ref else "No independent solution exists for this scene: the energy error is the only error. ")
             + f"'floor': the error fell by less than {FLOOR_RATIO}x when the step factor halved (set by "
               "something else, e.g. the resolution). Fronts: * marks a run on its integrator's Pareto front.", ""]
    cols = names + (["reference error"] if ref else []) + ["energy error", "wall s (min-max)", "gravity steps",
                                                            "N_int,grav", "floor"]
    lines += ["| integrator | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    key = "reference_error" if ref else "energy_error"
    front = {j for i in ("fast", "ind") for j in report["fronts"][key][i]}
    for j, r in enumerate(rows):
        cells = [str(r[k]) for k in names] + ([f"{r['reference_error']:.3e}"] if ref else []) + [
            f"{r['energy_error']:.2e}", f"{r['wall']:.2f} ({r['wall_min']:.2f}-{r['wall_max']:.2f})",
            str(r["gravity_steps"]), str(r["N_int,grav"]), ", ".join(k.split("_")[0] for k in r["floor"]) or "-"]
        lines.append(f"| {r['integrator']}{' *' if j in front else ''} | " + " | ".join(cells) + " |")
    for k, beaten in report["fast_beaten"].items():
        lines.append("")
        lines.append(f"{k.replace('_', ' ')}: " + ("FAST's front is not beaten by Ind's beyond the timing spread."
                                                   if not beaten else
                                                   f"FAST's front runs {beaten} are beaten by a faster, more "
                                                   "accurate Ind run."))
    table = "\n".join(lines) + "\n"
    with open(base + ".md", "w") as f:
        f.write(table)
    _plot(report, base)
    return table


def _plot(report: dict, base: str) -> None:
    """report_SCENE.png: error against wall time, one panel per error, runs with their spread and the fronts."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    rows, keys = report["rows"], list(report["fronts"])
    fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 4), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        for integrator, mark in (("fast", "o"), ("ind", "s")):
            pts = [r for r in rows if r["integrator"] == integrator]
            ax.errorbar([r["wall"] for r in pts], [r[key] for r in pts],
                        xerr=[[r["wall"] - r["wall_min"] for r in pts], [r["wall_max"] - r["wall"] for r in pts]],
                        fmt=mark, alpha=0.5, label=f"{integrator} runs (wall min-max)")
            fr = [rows[j] for j in report["fronts"][key][integrator]]
            ax.plot([r["wall"] for r in fr], [r[key] for r in fr], "-" + mark, label=f"{integrator} Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time [s] (median of the repeats)")
        ax.set_ylabel(key.replace("_", " "))
        ax.legend(fontsize=7)
    fig.suptitle(f"{report['scene']}: error against run time, N = {report['n']}, t = {report['t_end']}")
    fig.tight_layout()
    fig.savefig(base + ".png", dpi=110)
    plt.close(fig)
