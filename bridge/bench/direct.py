"""``python -m bridge bench direct``: pair interactions per second of the C++ direct-summation kernel on
a Plummer sphere, N = 1e4 and 3e4, 1 and 2 threads, next to NumPy direct
summation (the package's twin) and rebound's ``basic`` gravity measured in the
same run, and GFLOP/s (``_core.direct_flops_per_pair`` flops per softened
interaction) against this machine's double-precision FMA peak, which the
benchmark measures itself (``_core.fma_flops``).
"""

from __future__ import annotations

import ctypes
import os
import time

import numpy as np

from codes._native import _core
from codes.gravity import direct_field, direct_field_numpy
from codes.ic import plummer

from .machine import cpu_name, kernels_line

__all__ = ["bench_direct", "best_time", "measure_peak"]


def best_time(fn, repeats: int, clock=time.perf_counter) -> float:
    """The shortest of ``repeats`` timings of ``fn()`` on ``clock`` (wall time unless told)."""
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def measure_peak(threads: int) -> float:
    """Double-precision FLOP/s of independent FMA chains on ``threads`` threads (best of 3)."""
    iters = 20_000_000
    if _core.fma_flops(1000, threads)[1] == 0:  # warm up; width 0: no FMA unit known
        return float("nan")
    t = best_time(lambda: _core.fma_flops(iters, threads), 3)
    return _core.fma_flops(iters, threads)[0] / t


def _rebound_pairs_per_s(x, m, eps) -> float:
    import rebound

    from codes.gravity.rebound_code import _resize, particle_views

    sim = rebound.Simulation()
    sim.G, sim.softening, sim.gravity = 1.0, eps, "basic"
    _resize(sim, len(m))
    v = particle_views(sim)
    v["position"][...] = x
    v["mass"][...] = m
    t = best_time(lambda: rebound.clibrebound.reb_simulation_update_acceleration(ctypes.byref(sim)), 2)
    return len(m) * (len(m) - 1) / t


def bench_direct(sizes=(10_000, 30_000), threads=(1, 2), numpy_targets: int = 200) -> str:
    """The direct-summation table (a string)."""
    fpp = _core.direct_flops_per_pair
    peaks = {t: measure_peak(t) for t in threads}
    lines = [
        f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs; OpenMP: {_core.openmp}",
        kernels_line(),
        f"flops per pair interaction: {fpp} (Plummer-softened acceleration + potential, every operation once)",
        "measured FMA peak: " + ", ".join(f"{t} thread(s) {peaks[t] / 1e9:.1f} GFLOP/s" for t in threads),
        "",
        f"{'N':>7} {'code':<22} {'threads':>7} {'pairs/s':>10} {'GFLOP/s':>8} {'% peak':>7} {'vs numpy':>9} {'vs rebound':>10}",
    ]
    for n in sizes:
        p = plummer(n, seed=42)
        x, m = p.raw("position"), p.raw("mass")
        idx = np.arange(n, dtype=np.int64)
        eps = 0.01
        tgt = np.ascontiguousarray(x[:numpy_targets])
        t_np = best_time(lambda: direct_field_numpy(tgt, x, m, eps, self_index=idx[:numpy_targets]), 2)
        r_np = numpy_targets * n / t_np
        r_rb = _rebound_pairs_per_s(x, m, eps)
        rows = []
        for th in threads:
            t = best_time(lambda: direct_field(x, x, m, eps, self_index=idx, threads=th), 3)
            rows.append(("direct C++", th, n * n / t))
            t = best_time(lambda: direct_field(x, x, m, eps, self_index=idx, threads=th, precision="mixed"), 3)
            rows.append(("direct C++ mixed", th, n * n / t))
        rows += [("numpy (twin)", 1, r_np), ("rebound basic", 1, r_rb)]
        for name, th, rate in rows:
            gf = rate * fpp / 1e9
            pct = 100 * rate * fpp / peaks.get(th, np.nan)
            lines.append(f"{n:>7} {name:<22} {th:>7} {rate:>10.3e} {gf:>8.2f} {pct:>6.1f}% {rate / r_np:>8.1f}x {rate / r_rb:>9.2f}x")
        r1 = next(r for nm, th, r in rows if nm == "direct C++" and th == 1)
        for nm, th, r in rows:
            if nm == "direct C++" and th > 1:
                lines.append(f"{n:>7} {'  scaling 1 -> ' + str(th) + ' threads':<22} {'':>7} {r / r1:>9.2f}x")
    lines.append("")
    lines.append("numpy is timed on the first 200 targets against all N sources; rebound's basic gravity on all "
                 "N(N-1) pairs, serial (the wheel's build).")
    return "\n".join(lines)

