"""SPH benchmark (``python -m bridge bench sph``): cost of density + force steps, full and partial.

For N = 1e4, 1e5, 1e6 (a simple-cubic lattice perturbed by 10% of the spacing,
fixed seed, periodic unit box, u = 1, cubic spline, 58 neighbours) it times:

* one full step: every particle active (density with the h iteration, forces,
  limiter, predictor, tree refresh), best of ``repeats``; particle-updates/s =
  N / (seconds in density + force);
* steps with 1% and 0.1% of N active (random, fixed seed), and their cost
  relative to the full step, with the O(N) part (predictor + node boxes +
  h_max + the NumPy bookkeeping) measured separately;
* PySPH's equivalent scheme in the same run where ``bridge.bench.peers`` offers it;
* the cost of the optional terms: full steps with ``viscosity_switch`` and
  ``conductivity`` on against the defaults, alternated in the same run, as the
  ratio of seconds per particle-update (each repeat's ratio: the spread).
"""

from __future__ import annotations

import os
import time

import numpy as np

from codes.hydro import SPH
from codes.ic import lattice

from .machine import cpu_name, kernels_line

__all__ = ["bench_sph"]


# the optional terms whose cost the bench compares with the defaults
TERMS = {"viscosity_switch": "morris-monaghan", "conductivity": True}


def _setup(n_side: int, threads: int, seed: int, **params) -> SPH:
    p = lattice((n_side,) * 3, 1.0 / n_side, u=1.0, perturb=0.1, seed=seed)
    code = SPH(timestep=0.01, box=(1.0, 1.0, 1.0), threads=threads, **params)
    code.particles.add_particles(p)
    code.evolve_model(0.0)  # first density + force of everybody
    return code


def _timed_step(code: SPH, act: np.ndarray) -> dict:
    """One density + force step of ``act`` at model_time (dt = 0: the state does not move)."""
    c = code.counters
    before = c.as_dict()
    t0 = time.perf_counter()
    code._advance(code._T, act)
    wall = time.perf_counter() - t0
    after = c.as_dict()
    d = {k: after[k] - before[k] for k in ("seconds_density", "seconds_force", "seconds_tree", "seconds_predict",
                                              "seconds_limiter", "interactions")}
    d["wall"] = wall
    return d


def _best(code, act, repeats):
    runs = [_timed_step(code, act) for _ in range(repeats)]
    return min(runs, key=lambda r: r["wall"])


def _pysph_line(n_side: int, seed: int, ours: dict) -> str:
    """PySPH's GasDScheme density + force on the same lattice, 2 threads, next to ours (own process)."""
    from . import peers  # here, not at the top: `python -m bridge.bench.peers` must not find itself imported

    if not peers.available().get("pysph"):
        return "PySPH: not installed here; no PySPH comparison in this run (target instead: >= 1e6 updates/s on 2 threads)"
    seconds, ngb = peers.isolated("pysph_density_force_step", n_side=n_side, jitter=0.1, threads=2, seed=seed)
    mine = ours.get((n_side, 2))
    ratio = f", this code {seconds / mine:.2f}x faster" if mine else ""
    return (f"PySPH GasDScheme, N = {n_side ** 3}, 2 threads: {seconds:.3f} s per density + force evaluation "
            f"({n_side ** 3 / seconds:.3e} updates/s, {ngb:.1f} neighbours){ratio}")


def _terms_line(n_side: int, threads: int, seed: int, repeats: int = 5) -> str:
    """Full steps with TERMS on over the defaults, alternated (same lattice, same thread count)."""
    codes = {"default": _setup(n_side, threads, seed), "terms": _setup(n_side, threads, seed, **TERMS)}
    everyone = np.arange(n_side**3, dtype=np.int64)
    kernel, wall = [], []
    for _ in range(repeats):
        r = {k: _timed_step(c, everyone) for k, c in codes.items()}
        kernel.append((r["terms"]["seconds_density"] + r["terms"]["seconds_force"])
                      / (r["default"]["seconds_density"] + r["default"]["seconds_force"]))
        wall.append(r["terms"]["wall"] / r["default"]["wall"])
    spread = lambda v: f"median {np.median(v):.3f} (min {min(v):.3f}, max {max(v):.3f})"  # noqa: E731
    return (f"switch + conductivity ({', '.join(f'{k}={v!r}' for k, v in TERMS.items())}) over the defaults, "
            f"N = {n_side ** 3}, {threads} thread(s), {repeats} alternated full steps: density + force s per "
            f"update {spread(kernel)}; step wall {spread(wall)}")


def bench_sph(sides=(22, 46, 100), threads=(1, 2), seed: int = 7, repeats: int = 3) -> str:
    """The SPH table (a string)."""
    lines = [
        f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs; periodic unit box, perturbed sc lattice "
        f"(10% of the spacing, seed {seed}), cubic spline, 58 neighbours, u = 1",
        kernels_line(),
        "",
        f"{'N':>8} {'thr':>3} {'full step s':>11} {'dens s':>7} {'force s':>7} {'lim s':>6} {'O(N) s':>7} "
        f"{'updates/s':>10} {'1% s':>8} {'1%/full':>7} {'0.1% s':>8} {'0.1%/full':>9} {'0.1% O(N) s':>11}",
    ]
    rng = np.random.default_rng(seed)
    ours = {}  # (side, threads) -> seconds in density + force of the full step
    for side in sides:
        n = side**3
        for th in threads:
            code = _setup(side, th, seed)
            everyone = np.arange(n, dtype=np.int64)
            full = _best(code, everyone, repeats if n <= 200_000 else 1)
            ours[(side, th)] = full["seconds_density"] + full["seconds_force"]
            rate = n / ours[(side, th)]
            frac = {}
            for f in (0.01, 0.001):
                act = np.sort(rng.choice(n, max(1, int(f * n)), replace=False)).astype(np.int64)
                frac[f] = _best(code, act, repeats)
            o_n_all = frac[0.001]["wall"] - frac[0.001]["seconds_density"] - frac[0.001]["seconds_force"] - \
                frac[0.001]["seconds_limiter"]
            lines.append(
                f"{n:>8} {th:>3} {full['wall']:>11.4f} {full['seconds_density']:>7.3f} {full['seconds_force']:>7.3f} "
                f"{full['seconds_limiter']:>6.3f} {full['seconds_predict'] + full['seconds_tree']:>7.3f} {rate:>10.3e} "
                f"{frac[0.01]['wall']:>8.4f} {frac[0.01]['wall'] / full['wall']:>7.2%} {frac[0.001]['wall']:>8.4f} "
                f"{frac[0.001]['wall'] / full['wall']:>9.2%} {o_n_all:>11.4f}"
            )
            del code
    lines += [
        "",
        "full step: wall time of one step with every particle active (density + h iteration, force, limiter,",
        "predictor, node boxes and h_max); updates/s = N / (density + force seconds). O(N) s: predictor + tree",
        "refresh inside the full step. x%/full: wall time of a step with x% of N active over the full step;",
        "0.1% O(N) s: the part of that step not in density, force or limiter (predictor, node boxes, h_max, NumPy).",
        _pysph_line(sides[min(1, len(sides) - 1)], seed, ours),
        *(_terms_line(sides[min(1, len(sides) - 1)], th, seed) for th in threads),
    ]
    return "\n".join(lines)
