"""A scaling model of the distributed FAST runs: wall time from counted work, rounds and bytes (docs/parallel.md).

Inputs, all measured: a one-rank and a two-rank run of ``plummer_fast``
(their ``--json``: Tables 1-2, the communication counters, the LET sizes),
the communication benchmark here (``bench comm``: latency, bandwidth, the
8-byte Allreduce) and the cost of one box of the LET export walk
(:func:`export_cost`, timed in one process). For ``n`` ranks on a network
(latency L, bandwidth B) the wall time of one run is

    T(n) = F(n) + O(n) + X(n) + C(n)

* F, the force walks: the one-rank gravity seconds over n, times the
  growth of the interaction count with n (measured I(2)/I(1), assumed to
  grow by that step per doubling of n: each rank's tree top is coarser);
* O, everything per particle (drifts, kicks, levels): the one-rank rest over n;
* X, building the LETs: every rank walks the union box of every other
  rank (n - 1 walks, at the measured seconds of a far rank's union walk)
  and the group boxes of its near ranks (those whose union walk opens a
  leaf; assumed min(n - 1, 26), a cube's neighbours: Morton domains are
  less compact, so this is optimistic), each holding 1/n of the active
  groups, at the measured seconds per group box;
* C, the network, per gravity evaluation: the small collectives (the
  Allgather of box counts, the Alltoall of LET sizes, and per step the MIN
  of ticks) cost one Allreduce each (here: measured; on a cluster: L ceil(log2 n), recursive
  doubling), the box Allgatherv and the LET Alltoallv one latency per peer
  (n - 1) plus their bytes over B. Box bytes per rank: 56 per box of every
  other rank. LET bytes per rank: the two-rank figure times the ratio of
  domain surfaces ((N/n) / (N/2))^(2/3) (the LET is the near field of the
  domain's surface), plus one node record (176 bytes) from every further
  rank (its far field as a few whole nodes).

Assumed and not measured: perfect balance (the particle-count
decomposition; its cost imbalance is not in the model), no overlap of
communication and work, ranks one per core with the one-rank per-core speed.
For a larger N (:func:`scale`): work per evaluation as N log N, boxes as N,
the same steps and evaluations (the same step criterion on the same sphere).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

__all__ = ["Network", "Workload", "export_cost", "predict", "scale", "workload"]

BOX_BYTES = 56    # lo, hi, eps_max (7 float64): one active group's box
NODE_BYTES = 176  # one LET node row (22 float64: record, moments, three indices)
NEAR = 26         # near ranks of a domain (whose union walk opens leaves): the 26 neighbours of a cube


@dataclass(frozen=True)
class Network:
    name: str
    latency: float        # s per message
    bandwidth: float      # bytes / s
    allreduce: float | None = None  # s per small collective when measured (else latency * ceil(log2 n))

    def small(self, n: int) -> float:
        if n < 2:
            return 0.0
        return self.allreduce if self.allreduce is not None else self.latency * math.ceil(math.log2(n))


@dataclass(frozen=True)
class Workload:
    """A run's counts: N, evaluations and steps, one-rank seconds, the two-rank LET figures."""

    n_particles: int
    evaluations: int
    steps: int
    gravity_1: float          # one-rank gravity seconds (force walks, tree refreshes)
    other_1: float            # one-rank remaining seconds
    interaction_growth: float  # I(2) / I(1)
    boxes_per_eval: float     # active groups of all ranks per evaluation
    let_bytes_2: float        # LET bytes per rank per evaluation on two ranks
    seconds_per_box: float    # the export walk and packing of one group box (a near rank's)
    seconds_per_union: float  # one walk of a far rank's union box and its packing


def workload(run1: dict, run2: dict, seconds_per_box: float, seconds_per_union: float) -> Workload:
    """The model's inputs from a one-rank and a two-rank result of plummer_fast (the same N and settings)."""
    if run1["ranks"] != 1 or run2["ranks"] != 2 or run1["n"] != run2["n"]:
        raise ValueError("workload needs a one-rank and a two-rank run of the same N")
    E = run2["let"]["evaluations"]
    # boxes_walked on two ranks: each rank walks the other's union box and then its group boxes, so it is
    # every active group once plus one union per rank and evaluation
    boxes = run2["let"]["boxes_walked"] / E - 2
    let_bytes = (run2["let"]["nodes"] * NODE_BYTES + run2["let"]["particles"] * 40) / (2 * E)
    return Workload(run1["n"], E, run2["table2"]["gravity steps"], run1["table1"]["gravity"],
                    run1["table1"]["total"] - run1["table1"]["gravity"],
                    run2["table2"]["interactions"] / run1["table2"]["interactions"], boxes, let_bytes,
                    seconds_per_box, seconds_per_union)


def scale(w: Workload, n_particles: int) -> Workload:
    """The same run at another N: work as N log N, boxes and LET surface as stated in the module doc."""
    f = n_particles / w.n_particles
    g = f * math.log(n_particles) / math.log(w.n_particles)
    return Workload(n_particles, w.evaluations, w.steps, w.gravity_1 * g, w.other_1 * f, w.interaction_growth,
                    w.boxes_per_eval * f, w.let_bytes_2 * f ** (2 / 3),
                    *(c * math.log(n_particles) / math.log(w.n_particles) for c in (w.seconds_per_box,
                                                                                   w.seconds_per_union)))


def predict(w: Workload, n: int, net: Network) -> dict:
    """The terms of T(n) in seconds (see the module doc)."""
    growth = 1 + (w.interaction_growth - 1) * math.log2(n) if n > 1 else 1.0
    F = w.gravity_1 * growth / n
    O = w.other_1 / n
    X = (w.seconds_per_box * w.boxes_per_eval * min(n - 1, NEAR) / n + w.seconds_per_union * (n - 1)) \
        * w.evaluations if n > 1 else 0.0
    if n > 1:
        box_bytes = BOX_BYTES * w.boxes_per_eval * (n - 1) / n
        let_bytes = w.let_bytes_2 * (2 / n) ** (2 / 3) + NODE_BYTES * max(n - 2, 0)
        per_eval = (2 * net.small(n) + w.steps / w.evaluations * net.small(n)
                    + 2 * (n - 1) * net.latency + (box_bytes + let_bytes) / net.bandwidth)
        C = per_eval * w.evaluations
    else:
        C = 0.0
    return {"ranks": n, "force": F, "other": O, "let_build": X, "network": C, "total": F + O + X + C}


def export_cost(n_particles: int = 20000, theta: float = 0.5, eps: float = 0.02, repeats: int = 3):
    """(seconds per group box, seconds per far union walk, the far rank's distance) of the LET export.

    One process, one thread, the fastest of ``repeats``: one half of a
    Plummer sphere walked with every group box of the other half (a near
    rank), and with the union box of that half moved away by the first of
    4, 8, 16, ... length units where that union alone is enough (a far rank:
    a few whole nodes)."""
    from ..gravity.octree import TreeField
    from ..ic import plummer
    from .tree import group_boxes, pack_let, union_then_groups

    p = plummer(n_particles, seed=1)
    x, m = p.raw("position"), p.raw("mass")
    a = x[:, 0] < 0
    tb = TreeField(x[~a], m[~a], eps, theta=theta, threads=1)

    def timed(shift):
        ta = TreeField(x[a] - [shift, 0, 0], m[a], eps, theta=theta, threads=1)
        boxes = group_boxes(ta.rec, ta.group_node)
        best, walked = np.inf, 1
        for _ in range(repeats):
            t0 = _time.perf_counter()
            visited, opened, walked = union_then_groups(tb, boxes, True)
            pack_let(tb, visited, opened)
            best = min(best, _time.perf_counter() - t0)
        return best, walked

    near, n_near = timed(0.0)
    shift = 4.0
    while (far := timed(shift))[1] != 1:
        shift *= 2
    return near / n_near, far[0], shift


CLUSTER = Network("cluster (issue 13's figures: ~1-2 us latency, ~10 GB/s)", 1.5e-6, 10e9)
RANKS = (16, 32, 64, 128, 256, 512, 1024)


def galaxy_workload(run: dict, plummer: Workload, plummer_active_per_eval: float) -> Workload:
    """A galaxy-scene run on one rank (its --json) as a workload: its gravity steps, seconds and active
    particle-steps; LET boxes and bytes per active particle taken from the plummer_fast two-rank run.
    SPH halos are not modelled: the hydro seconds count as perfectly parallel work."""
    S = run["table2"]["gravity steps"]
    active = run["table2"]["N_int,grav"] / S
    boxes = plummer.boxes_per_eval * active / plummer_active_per_eval
    return Workload(run["n_total"], S, S, run["table1"]["gravity"], run["table1"]["total"] - run["table1"]["gravity"],
                    plummer.interaction_growth, boxes, plummer.let_bytes_2 * boxes / plummer.boxes_per_eval,
                    plummer.seconds_per_box, plummer.seconds_per_union)


def project(bench: dict, run1: dict, run2: dict, galaxy: list[dict] | None = None,
            seconds_per_box: tuple[float, float] | None = None) -> dict:
    """The model's check against the runs here (n = 1, 2) and its projections (JSON-ready)."""
    cost = export_cost(run1["n"], run1["parameters"]["theta"], run1["parameters"]["eps"]) \
        if seconds_per_box is None else seconds_per_box
    w = workload(run1, run2, *cost[:2])
    here = Network(f"here ({bench['machine']}, bench comm)", bench["latency_seconds"],
                   bench["bandwidth_bytes_per_second"], bench["allreduce8_seconds"])
    check = []
    for run in (run1, run2):
        m = predict(w, run["ranks"], here)
        check.append({**m, "measured_total": run["table1"]["total"], "model_over_measured": m["total"]
                      / run["table1"]["total"]})
    out = {"inputs": {"workload": w.__dict__, "far_union_distance": cost[2] if len(cost) > 2 else None,
                      "here": here.__dict__, "cluster": CLUSTER.__dict__},
           "check_here": check, "plummer_fast": {}}
    for N in (w.n_particles, 10 ** 6, 10 ** 7):
        ws = scale(w, N)
        base = predict(ws, 1, CLUSTER)["total"]
        out["plummer_fast"][str(N)] = [{**predict(ws, n, CLUSTER), "speedup": base / predict(ws, n, CLUSTER)["total"]}
                                       for n in RANKS]
    if galaxy:
        active = run2["table2"]["N_int,grav"] / run2["table2"]["gravity steps"]
        runs = {r["integrator"]: r for r in galaxy}
        out["galaxy_fast_over_ind"] = {}
        for N in (runs["fast"]["n_total"], 10 ** 6, 10 ** 7):
            ws = {i: scale(galaxy_workload(runs[i], w, active), N) for i in ("fast", "ind")}
            rows = []
            for n in (1,) + RANKS:
                f, i = predict(ws["fast"], n, CLUSTER), predict(ws["ind"], n, CLUSTER)
                rows.append({"ranks": n, "fast": f["total"], "ind": i["total"], "fast_over_ind": f["total"] / i["total"],
                             "network_fast_over_ind": f["network"] / i["network"] if i["network"] else None})
            out["galaxy_fast_over_ind"][str(N)] = rows
    return out


def main(argv=None) -> int:
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m codes.parallel.model", description=__doc__.splitlines()[0])
    ap.add_argument("bench", help="bench comm --json output")
    ap.add_argument("run1", help="plummer_fast --json on one rank")
    ap.add_argument("run2", help="plummer_fast --json on two ranks (same N)")
    ap.add_argument("--galaxy", default=None, help="galaxy --integrator both --json on one rank (optional)")
    ap.add_argument("--out", required=True, help="the model's JSON")
    a = ap.parse_args(argv)
    load = (lambda p: json.load(open(p)))
    galaxy = None
    if a.galaxy:
        galaxy = load(a.galaxy)
        for r in galaxy:
            r["n_total"] = _galaxy_total(r)
    res = project(load(a.bench), load(a.run1)[0], load(a.run2)[0], galaxy)
    with open(a.out, "w") as f:
        json.dump(res, f, indent=1)
    for c in res["check_here"]:
        print(f"n = {c['ranks']}: model {c['total']:.2f} s, measured {c['measured_total']:.2f} s, "
              f"ratio {c['model_over_measured']:.2f}")
    return 0


def _galaxy_total(run: dict) -> int:
    """Every particle of a galaxy-scene result (gas, dark matter and stars, from its 'what' line)."""
    import re

    return sum(int(v) for v in re.findall(r"(\d+)", run["what"].split(";")[0]))


if __name__ == "__main__":
    raise SystemExit(main())
