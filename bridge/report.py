"""``python -m bridge report SCENE``: error against run time, against exact or independent references.

Two sweeps. ``report sod|sedov|evrard`` (the hydro sweep, ``sweep_hydro``
below): each SPH formulation variant (bridge/variants.py; one this build
cannot run is listed as not available) at each resolution, with the observed
order and floors along the resolution and the Pareto front over all variants;
results go to ``OUT/hydro_SCENE.{json,md,png}``. ``report SCENE --integrators``
(implied for the explosion and the galaxy), the FAST-against-Ind sweep:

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

import functools
import itertools
import json
import os
import statistics
import time

import numpy as np

from codes.errors import ParticleError, TimeError

from .bench.machine import machine_line, pyplot
from .scenes import SCENES

__all__ = ["GRID", "HYDRO", "REFERENCE_SHELLS", "FLOOR_RATIO", "sweep", "analyse", "write", "profile_error",
           "sweep_hydro", "analyse_hydro", "write_hydro", "profile_offsets", "core_offset"]

GRID = {"step_factor": (0.4, 0.2, 0.1, 0.05), "cfl": (0.3, 0.15)}
REFERENCE_SHELLS = 2000
# An error that falls by less than this factor when the step factor halves is at a floor
# set by something else (second order would give 4, first order 2).
FLOOR_RATIO = 1.25
_BINS = np.logspace(np.log10(0.03), np.log10(0.8), 13)


def profile_offsets(position: np.ndarray, rho: np.ndarray, ref) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, mean log10 rho - log10 rho_ref) over log radial bins in 0.03 < r < 0.8 (NaN: empty bin).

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
    out = np.full(len(centre), np.nan)
    out[have] = lr[have] / cnt[have] - ref_lr[have]
    return centre, out


def profile_error(position: np.ndarray, rho: np.ndarray, ref) -> float:
    """Mean over log radial bins (0.03 < r < 0.8) of |mean log10 rho - log10 rho_ref(r)|.

    ``ref``: a Lagrangian1D at the same time; the centre is the gas's centre of mass."""
    d = profile_offsets(position, rho, ref)[1]
    return float(np.mean(np.abs(d[np.isfinite(d)])))


def core_offset(position: np.ndarray, rho: np.ndarray, ref, r_core: float = 0.07) -> float:
    """Mean signed log10 rho - log10 rho_ref over the bins of :func:`profile_offsets` inside r_core."""
    centre, d = profile_offsets(position, rho, ref)
    inside = (_BINS[1:] <= r_core) & np.isfinite(d)
    return float(np.mean(d[inside]))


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
            "machine": machine_line(), "rows": rows}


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
             f"`python -m bridge report {scene}{' --integrators' if scene in HYDRO else ''} --n {report['n']} "
             f"--t-end {report['t_end']} --grid {grid} "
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
    return _write(lines, base, _plot, report)



def _write(lines: list[str], base: str, plot, report: dict) -> str:
    """BASE.md with the table lines, BASE.png drawn by ``plot(report, base)``; the table."""
    table = "\n".join(lines) + "\n"
    with open(base + ".md", "w") as f:
        f.write(table)
    plot(report, base)
    return table

def _plot(report: dict, base: str) -> None:
    """report_SCENE.png: error against wall time, one panel per error, runs with their spread and the fronts."""
    plt = pyplot()
    if plt is None:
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


# ---------------------------------------------------------------- hydro: resolution x formulation
#
# ``python -m bridge report sod|sedov|evrard``: each formulation variant of the SPH
# code (bridge/variants.py; a variant this build cannot run is listed as not
# available and skipped) at each resolution, errors against the exact or
# independent solution and the wall time (median and spread of ``repeats`` runs).


def _sod_run(n_left: int, params: dict, t_end: float) -> dict:
    from .scenes import sod

    code, x0, _ = sod.run_tube(n_left, 1.4, t_end=t_end, **params)
    rho, v, p = sod.l1_errors(code, x0, 1.4, t=t_end)
    return {"N": len(code.particles), "h": 1.0 / n_left, "L1 rho": float(rho), "L1 v": float(v), "L1 P": float(p)}


def _sedov_run(n: int, params: dict, t_end: float) -> dict:
    from codes.analytic import sedov as similarity

    from .scenes import sedov

    sol = similarity(5.0 / 3.0)
    code, centre, e0 = sedov.blast(n, **params)
    dr, l1, _ = sedov.measure(code, centre, e0, t_end, sol)
    peak = sedov.peak_density(code, centre, t_end, sol)
    return {"N": len(code.particles), "h": sedov.BOX / n, "shock radius": float(abs(dr)),
            "peak density": abs(1.0 - peak / 4.0), "L1 rho": float(l1), "peak": peak}


@functools.lru_cache(maxsize=4)
def _evrard_reference(t_end: float):
    return _reference("evrard", t_end)


def _evrard_run(n: int, params: dict, t_end: float) -> dict:
    from .scenes import evrard

    system, gas, _ = evrard.build("evrard", n, "fast", sph=params)
    system.evolve(t_end)
    ref = _evrard_reference(t_end)
    return {"N": len(gas.particles), "h": len(gas.particles) ** (-1 / 3),
            "profile": profile_error(gas.positions, gas.particles.raw("rho"), ref)}


HYDRO = {
    "sod": {"run": _sod_run, "resolutions": (16, 24, 32), "t_end": 0.2, "errors": ("L1 rho", "L1 v", "L1 P"),
            "resolution": "n_left (particles across the left unit length)",
            "reference": "exact Riemann solution (codes/analytic/riemann.py), L1 on 0.6 < x < 1.4"},
    "sedov": {"run": _sedov_run, "resolutions": (16, 24, 32), "t_end": 0.1,
              "errors": ("shock radius", "peak density", "L1 rho"), "resolution": "n (lattice of n^3)",
              "reference": "Sedov-Taylor similarity solution (codes/analytic/sedov.py): |dR/R|, |1 - rho_peak/4|, "
                           "density L1 / 4 inside 1.2 R"},
    "evrard": {"run": _evrard_run, "resolutions": (1000, 2000, 4000), "t_end": 0.8, "errors": ("profile",),
               "resolution": "n (particles asked for)",
               "reference": f"1D Lagrangian solution, {REFERENCE_SHELLS} shells (codes/reference/lagrangian1d.py): "
                            "mean abs(dlog10 rho) over log bins 0.03 < r < 0.8"},
}
"""The hydro report's scenes: run(resolution, SPH parameters, t_end) -> N, the particle spacing h (sod: the
left state's along the tube, whose cross-section is fixed; sedov: the lattice's; evrard: N^(-1/3)) and the
errors; the default resolutions and the error keys."""


def sweep_hydro(scene: str, resolutions=None, variants=None, t_end: float | None = None, repeats: int = 3,
                code_class=None) -> dict:
    """Each available variant at each resolution, ``repeats`` timings each: the hydro report's raw numbers."""
    from .variants import VARIANTS, available

    if scene not in HYDRO:
        raise ValueError(f"no hydro report for {scene!r}; choose from {list(HYDRO)}")
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    case = HYDRO[scene]
    resolutions = tuple(case["resolutions"] if resolutions is None else resolutions)
    t_end = case["t_end"] if t_end is None else t_end
    rows, unavailable = [], {}
    for name, (params, why) in available(variants, code_class).items():
        if params is None:
            unavailable[name] = why
            continue
        for res in resolutions:
            walls, out = [], None
            try:
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    out = case["run"](res, params, t_end)
                    walls.append(time.perf_counter() - t0)
            except (ParticleError, TimeError) as err:  # a variant this scene breaks (DISPH in the Sedov blast)
                unavailable[name] = f"stopped at resolution {res} with \"{err}\", so its larger runs were left out"
                break
            rows.append({"variant": name, "resolution": res, **out, "wall": statistics.median(walls),
                         "wall_min": min(walls), "wall_max": max(walls)})
    return {"scene": scene, "kind": "hydro", "t_end": t_end, "resolutions": list(resolutions), "repeats": repeats,
            "variants": {n: VARIANTS[n] for n in (VARIANTS if variants is None else variants)},
            "unavailable": unavailable, "errors": list(case["errors"]), "reference": case["reference"],
            "resolution": case["resolution"], "machine": machine_line(),
            "rows": rows}


def analyse_hydro(report: dict) -> dict:
    """Observed orders and floors along the resolution per variant, and the Pareto front of each error.

    The order between successive resolutions is p = ln(e_1/e_2) / ln(h_1/h_2) (h: the row's particle
    spacing); an error whose fall per halving of h, 2^p, is below FLOOR_RATIO is at a floor (labelled)."""
    rows = report["rows"]
    for r in rows:
        r["order"], r["floor"] = {}, []
    for name in {r["variant"] for r in rows}:
        line = sorted((r for r in rows if r["variant"] == name), key=lambda r: -r["h"])
        for a, b in itertools.pairwise(line):
            for key in report["errors"]:
                p = float(np.log(a[key] / b[key]) / np.log(a["h"] / b["h"]))
                b["order"][key] = p
                if 2.0**p < FLOOR_RATIO:
                    b["floor"].append(key)
    report["fronts"] = {key: [rows.index(r) for r in _front(rows, key)] for key in report["errors"]}
    return report


def write_hydro(report: dict, out_dir: str = "reports") -> str:
    """hydro_SCENE.json, .md (returned) and .png (with matplotlib) in ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    scene, rows, keys = report["scene"], report["rows"], report["errors"]
    base = os.path.join(out_dir, f"hydro_{scene}")
    with open(base + ".json", "w") as f:
        json.dump(report, f, indent=1)
    variants = ",".join(report["variants"])
    lines = [f"# Error against run time: {scene}, by SPH formulation", "",
             f"`python -m bridge report {scene} --resolutions {','.join(str(v) for v in report['resolutions'])} "
             f"--variants {variants} --t-end {report['t_end']} --repeats {report['repeats']}` on "
             f"{report['machine']}. Errors at t = {report['t_end']} against the {report['reference']}; resolution: "
             f"{report['resolution']}. Wall time: median of {report['repeats']} runs (min-max). 'order': observed "
             f"order against the previous resolution (in the particle spacing h); 'floor': the error fell by less than "
             f"{FLOOR_RATIO}x per halving of h. * marks a run on the Pareto front of the first error (no faster run "
             "of any variant has a lower error): the runs to pick from.", ""]
    cols = ["variant", "resolution", "N"] + keys + ["wall s (min-max)", "order", "floor"]
    lines += ["| " + " | ".join(cols) + " |", "|---" * len(cols) + "|"]
    front = set(report["fronts"][keys[0]])
    for j, r in enumerate(rows):
        order = ", ".join(f"{k} {r['order'][k]:.2f}" for k in keys if k in r["order"]) or "-"
        cells = [r["variant"] + (" *" if j in front else ""), str(r["resolution"]), str(r["N"])] + \
            [f"{r[k]:.3e}" for k in keys] + [f"{r['wall']:.2f} ({r['wall_min']:.2f}-{r['wall_max']:.2f})", order,
                                            ", ".join(r["floor"]) or "-"]
        lines.append("| " + " | ".join(cells) + " |")
    for name, why in report["unavailable"].items():
        lines.append("")
        lines.append(f"{name}: {why}; not run.")
    return _write(lines, base, _plot_hydro, report)


def _plot_hydro(report: dict, base: str) -> None:
    """hydro_SCENE.png: each error against wall time, one line per variant through its resolutions."""
    plt = pyplot()
    if plt is None:
        return
    rows, keys = report["rows"], report["errors"]
    fig, axes = plt.subplots(1, len(keys), figsize=(5 * len(keys), 4), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        for name in report["variants"]:
            pts = sorted((r for r in rows if r["variant"] == name), key=lambda r: r["N"])
            if not pts:
                continue
            ax.errorbar([r["wall"] for r in pts], [r[key] for r in pts],
                        xerr=[[r["wall"] - r["wall_min"] for r in pts], [r["wall_max"] - r["wall"] for r in pts]],
                        fmt="-o", label=name)
            for r in pts:
                ax.annotate(str(r["resolution"]), (r["wall"], r[key]), fontsize=7, xytext=(3, 3),
                            textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time [s] (median of the repeats)")
        ax.set_ylabel(key)
        ax.legend(fontsize=7)
    missing = ", ".join(report["unavailable"]) or "none"
    fig.suptitle(f"{report['scene']}: error against run time by formulation (labels: resolution; "
                 f"not available in this build: {missing})", fontsize=9)
    fig.tight_layout()
    fig.savefig(base + ".png", dpi=110)
    plt.close(fig)
