"""Kernel rates per instruction set, and the mixed kernel's rounding against its truncation error (issue 12).

Usage: python docs/results/kernel_rates.py [OUT.json]   (about 3 min on the 2-core development VM; run it with
nothing else on the machine: the rates are process CPU times of one thread)

For every instruction set this machine can run (``codes._native.info()["usable"]``), in its own process
(``CODES_SIMD`` is read at import), one thread, process CPU time, best of 3:

* tree gravity: one full evaluation (walk + kernels, after the build) of a Plummer sphere, N = 1e5,
  theta 0.7, Plummer eps 1e-3 (bridge/bench/tree.py's problem), with ``kernel="double"`` and ``"mixed"``,
  and the interaction counts;
* direct summation: pairs/s at N = 2e4, ``precision="double"`` and ``"mixed"``.

In this process (the best set): the mixed kernel's change of the field against ``double`` (relative,
every particle: RMS and max) beside the tree's truncation error at theta 0.7 (against direct summation
on 1000 particles), and ``TreeField.refresh`` at N = 1e6 on 2 threads (median of 3; docs/tree.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

N_TREE, THETA, EPS, N_DIRECT = 100_000, 0.7, 1e-3, 20_000


def _cpu_best(fn) -> float:
    from bridge.bench.direct import best_time

    return best_time(fn, 3, time.process_time)


def one_set() -> dict:
    """The rates of the instruction set this process runs (one thread)."""
    from codes._native import info
    from codes.gravity import TreeField, direct_field
    from codes.ic import plummer

    p = plummer(N_TREE, seed=1)
    x, m = np.ascontiguousarray(p.raw("position")), np.ascontiguousarray(p.raw("mass"))
    out = {"isa": info()["isa"]}
    for kernel in ("double", "mixed"):
        tf = TreeField(x, m, EPS, theta=THETA, threads=1, kernel=kernel)
        tf.field()  # warm
        pp, pn = tf.counters.pp, tf.counters.pn
        out[f"tree_{kernel}_s"] = _cpu_best(tf.field)
        out["tree_interactions"], out["tree_pair_fraction"] = pp + pn, pp / (pp + pn)
    q = plummer(N_DIRECT, seed=42)
    xd, md = q.raw("position"), q.raw("mass")
    idx = np.arange(N_DIRECT, dtype=np.int64)
    for precision in ("double", "mixed"):
        t = _cpu_best(lambda: direct_field(xd, xd, md, 0.01, self_index=idx, threads=1, precision=precision))
        out[f"direct_{precision}_pairs_per_s"] = N_DIRECT * (N_DIRECT - 1) / t
    return out


def accuracy_and_refresh() -> dict:
    from codes.gravity import TreeField, direct_field
    from codes.ic import plummer

    p = plummer(N_TREE, seed=1)
    x, m = np.ascontiguousarray(p.raw("position")), np.ascontiguousarray(p.raw("mass"))
    fields = {k: TreeField(x, m, EPS, theta=THETA, threads=2, kernel=k).field().acceleration
              for k in ("double", "mixed")}
    norm = np.linalg.norm(fields["double"], axis=1)
    change = np.linalg.norm(fields["mixed"] - fields["double"], axis=1) / norm
    idx = np.sort(np.random.default_rng(0).choice(N_TREE, 1000, replace=False)).astype(np.int64)
    exact = direct_field(x[idx], x, m, EPS, self_index=idx).acceleration
    trunc = np.linalg.norm(fields["double"][idx] - exact, axis=1) / np.linalg.norm(exact, axis=1)
    big = plummer(1_000_000, seed=1)
    xb, mb = np.ascontiguousarray(big.raw("position")), np.ascontiguousarray(big.raw("mass"))
    tree = TreeField(xb, mb, EPS, theta=0.75, threads=2)
    moved = xb + 1e-4 * np.random.default_rng(1).normal(size=xb.shape)
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        tree.refresh(moved)
        walls.append(time.perf_counter() - t0)
    return {"mixed_change_rms": float(np.sqrt(np.mean(change**2))), "mixed_change_max": float(change.max()),
            "theta_error_rms": float(np.sqrt(np.mean(trunc**2))),
            "refresh_1e6_2threads_s": float(np.median(walls))}


def main(out_file: str) -> dict:
    from bridge.bench.machine import provenance
    from codes._native import info

    env = dict(os.environ, OMP_NUM_THREADS="1")
    sets = {}
    for isa in info()["usable"]:
        res = subprocess.run([sys.executable, __file__, "--one"], env=env | {"CODES_SIMD": isa},
                             capture_output=True, text=True, check=True)
        sets[isa] = json.loads(res.stdout.strip().splitlines()[-1])
    where = provenance()
    where["command"] = "python docs/results/kernel_rates.py " + out_file
    out = {"provenance": where, "problem": {"tree": f"Plummer N = {N_TREE}, theta {THETA}, eps {EPS}",
                                            "direct": f"Plummer N = {N_DIRECT}, eps 0.01"},
           "per_set": sets, **accuracy_and_refresh()}
    with open(out_file, "w") as f:
        json.dump(out, f, indent=1)
    for isa, r in sets.items():
        print(f"{isa:>7}: tree double {r['tree_double_s']:.3f} s, mixed {r['tree_mixed_s']:.3f} s "
              f"({r['tree_interactions']:.3g} interactions, {r['tree_pair_fraction']:.0%} pairs); direct double "
              f"{r['direct_double_pairs_per_s']:.3g}, mixed {r['direct_mixed_pairs_per_s']:.3g} pairs/s")
    print(f"mixed - double: RMS {out['mixed_change_rms']:.2e}, max {out['mixed_change_max']:.2e}; theta error RMS "
          f"{out['theta_error_rms']:.2e}; refresh N = 1e6, 2 threads: {out['refresh_1e6_2threads_s']:.3f} s")
    return out


if __name__ == "__main__":
    if sys.argv[1:] == ["--one"]:
        print(json.dumps(one_set()))
    else:
        main(sys.argv[1] if len(sys.argv) > 1 else "kernel_rates.json")
