"""``python -m bridge bench tree``: the tree-gravity table, peers measured in the same run.

For Plummer spheres (fixed seed) of each N and each opening angle theta:

* ``full``: one evaluation of every particle's acceleration and potential
  (after a build, which is timed on its own), particles/s, RMS and 99th
  percentile of |a - a_direct| / |a_direct| on 1000 random targets (all
  targets below N = 1000) against the direct-summation oracle with the same
  softening;
* ``1%`` / ``0.1%`` active, ``random`` (scattered over the sphere: every
  active particle in its own group, the worst case) or ``clustered`` (the
  particles nearest to one point, as a dense short-step region); ``fresh
  build``: build the tree, then the subset; ``refresh``: the particles moved
  a little (1e-4 of the virial radius), the tree is refreshed (moments and
  bounds, no sort) and the subset evaluated. The last column is the cost
  relative to the full evaluation;
* the same full evaluation in pytreegrav and rebound's tree when they are
  installed (``bridge.bench.peers``), each in its own subprocess (numba's threads
  must not spin beside ours), against the direct oracle with its own
  softening law, and the ratio of their time to ours (build + full).
"""

from __future__ import annotations

import os
import time
from functools import partial

import numpy as np

from codes._native import _core
from codes.gravity import TreeField, direct_field
from codes.ic import plummer

from .machine import cpu_name, kernels_line

__all__ = ["bench_tree"]

EPS = 1e-3  # Plummer softening of the benchmark (code units, virial radius 1)


def _errors(acc, exact) -> tuple[float, float]:
    e = np.linalg.norm(acc - exact, axis=1) / np.linalg.norm(exact, axis=1)
    return float(np.sqrt(np.mean(e**2))), float(np.percentile(e, 99))


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _fresh(make, sub):
    return make().field(sub)


def _refreshed(tree, moved, sub):
    tree.refresh(moved)
    return tree.field(sub)


def _peer_rows(x, m, idx, theta, threads, t_ours, max_rebound_n):
    """Rows for the installed peers (name, seconds, rms, p99, note)."""
    from . import peers  # here, not at the top: `python -m bridge.bench.peers` must not find itself imported

    have = peers.available()
    rows = []
    if have.get("pytreegrav"):
        # pytreegrav softens with the GADGET-2 spline (support 2.8 EPS): its oracle is the direct spline sum
        exact = direct_field(x[idx], x, m, EPS, "spline", self_index=idx).acceleration
        for quad in (True, False):
            acc, _, sec = peers.isolated("pytreegrav_field", x, m, EPS, theta, threads=threads, quadrupole=quad)
            rows.append((f"pytreegrav {have['pytreegrav']} {'quad' if quad else 'mono'}", sec,
                         *_errors(acc[idx], exact), f"{sec / t_ours:.1f}x ours"))
    else:
        rows.append(("pytreegrav", None, None, None, "not installed (pip install pytreegrav)"))
    if have.get("rebound") and len(m) <= max_rebound_n:
        acc, sec = peers.isolated("rebound_tree_field", x, m, EPS, theta)
        exact = direct_field(x[idx], x, m, EPS, self_index=idx).acceleration
        rows.append((f"rebound tree {have['rebound']}", sec, *_errors(acc[idx], exact), f"{sec / t_ours:.1f}x ours"))
    elif have.get("rebound"):
        rows.append(("rebound tree", None, None, None, f"skipped above N = {max_rebound_n:.0e} (serial)"))
    return rows


def bench_tree(sizes=(10_000, 100_000, 1_000_000), thetas=(0.5, 0.7), threads: int = 2,
               max_rebound_n: int = 200_000) -> str:
    """The tree-gravity table (a string)."""
    lines = [
        f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs; threads: {threads}",
        kernels_line(),
        f"Plummer sphere (Henon units, seed 1), Plummer softening eps = {EPS}, quadrupole, group walk",
        "",
        f"{'N':>8} {'theta':>5} {'what':<28} {'seconds':>9} {'particles/s':>12} {'rms err':>9} {'p99 err':>9}  note",
    ]
    rng = np.random.default_rng(0)
    for n in sizes:
        p = plummer(n, seed=1)
        x, m = np.ascontiguousarray(p.raw("position")), np.ascontiguousarray(p.raw("mass"))
        idx = np.sort(rng.choice(n, min(n, 1000), replace=False)).astype(np.int64)
        exact = direct_field(x[idx], x, m, EPS, self_index=idx)
        moved = x + 1e-4 * rng.normal(size=x.shape)
        for theta in thetas:
            make = partial(TreeField, x, m, EPS, theta=theta, threads=threads)
            make()  # warm the allocator and the thread pool
            tf, t_build = _timed(make)
            f, t_full = _timed(tf.field)
            rms, p99 = _errors(f.acceleration[idx], exact.acceleration)
            per = (tf.counters.pp + tf.counters.pn) / n
            lines.append(f"{n:>8} {theta:>5} {'build':<28} {t_build:>9.4f} {n / t_build:>12.3e} {'':>9} {'':>9}")
            lines.append(f"{n:>8} {theta:>5} {'full evaluation':<28} {t_full:>9.4f} {n / t_full:>12.3e} "
                         f"{rms:>9.2e} {p99:>9.2e}  {per:.0f} interactions/particle")
            for frac in (0.01, 0.001):
                k = max(1, int(frac * n))
                scattered = np.sort(rng.choice(n, k, replace=False))
                # clustered: the k particles nearest to a random particle (as a dense, short-step region)
                d2 = np.sum((x - x[rng.integers(n)]) ** 2, axis=1)
                clustered = np.sort(np.argpartition(d2, k - 1)[:k])
                for kind, sub in (("random", scattered), ("clustered", clustered)):
                    _, t_fresh = _timed(partial(_fresh, make, sub))
                    _, t_reuse = _timed(partial(_refreshed, make(), moved, sub))
                    for label, t in ((f"{frac:.1%} {kind}, fresh build", t_fresh),
                                     (f"{frac:.1%} {kind}, refresh", t_reuse)):
                        lines.append(f"{n:>8} {theta:>5} {label:<28} {t:>9.4f} {k / t:>12.3e} {'':>9} {'':>9}  "
                                     f"{t / t_full:.2%} of full")
            for name, sec, prms, pp99, note in _peer_rows(x, m, idx, theta, threads, t_build + t_full,
                                                          max_rebound_n):
                if sec is None:
                    lines.append(f"{n:>8} {theta:>5} {name:<28} {'-':>9} {'':>12} {'':>9} {'':>9}  {note}")
                else:
                    lines.append(f"{n:>8} {theta:>5} {name:<28} {sec:>9.4f} {n / sec:>12.3e} {prms:>9.2e} "
                                 f"{pp99:>9.2e}  {note}")
    lines.append("")
    lines.append("errors: |a - a_direct| / |a_direct| on 1000 random particles against direct summation with each "
                 "code's own softening law; peers' times include their tree build and so does the ratio to ours (build + full).")
    return "\n".join(lines)
