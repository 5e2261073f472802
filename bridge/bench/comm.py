"""Communication benchmark (``mpiexec -n 2 python -m mpi4py -m bridge bench comm``): latency and bandwidth here.

Ping-pong between ranks 0 and 1 over message sizes 8 B ... 8 MiB (one-way
time = half the round trip, the fastest of three trials: the least disturbed
by other load), and the 8-byte Allreduce over every rank (the per-step
reduction of FAST). The latency is the 8-byte one-way time, the bandwidth
the slope of a least-squares fit t = latency + bytes / bandwidth over the
messages of 64 KiB and more. These are the inputs of the scaling model
(codes/parallel/model.py, docs/parallel.md) measured here; cluster figures
replace them in the projection.
"""

from __future__ import annotations

import json

import numpy as np

from codes.parallel import world

from .machine import cpu_name

__all__ = ["bench_comm", "measure"]

SIZES = tuple(8 * 4 ** k for k in range(11))  # 8 B ... 8 MiB


def measure(sizes=SIZES, trials: int = 3) -> dict:
    """Collective: the one-way times per size, latency, bandwidth and the Allreduce time (every rank gets it)."""
    comm = world()
    if comm.size < 2:
        raise ValueError("bench comm measures messages between ranks: run it under mpiexec -n 2 (or more)")
    one_way = []
    for s in sizes:
        repeats = int(np.clip(2e8 / max(s, 1) ** 1.0, 10, 2000))
        one_way.append(min(comm.pingpong(s, repeats) for _ in range(trials)))
    t = np.array(one_way)
    big = np.array(sizes) >= 65536
    slope, _ = np.polyfit(np.array(sizes)[big], t[big], 1)
    x = np.array([1.0])
    reduce_s = []
    for _ in range(trials):
        c0 = comm.counters.get("bench", None)
        s0 = 0.0 if c0 is None else c0.seconds
        for _ in range(1000):
            comm.allreduce("bench", x, op="min")
        reduce_s.append((comm.counters["bench"].seconds - s0) / 1000)
    worst = comm.allreduce("bench", np.array([min(reduce_s)]), op="max")[0]
    return {"machine": cpu_name(), "ranks": comm.size, "sizes_bytes": list(sizes), "one_way_seconds": one_way,
            "latency_seconds": one_way[0], "bandwidth_bytes_per_second": float(1 / slope),
            "allreduce8_seconds": float(worst)}


def bench_comm(sizes=SIZES, json_file: str | None = None) -> str:
    """The table (rank 0's; other ranks get ""), and the JSON in ``json_file`` when given."""
    res = measure(sizes)
    if world().rank != 0:
        return ""
    if json_file:
        with open(json_file, "w") as f:
            json.dump(res, f, indent=1)
    lines = [f"bench comm on {res['machine']}, {res['ranks']} ranks (ping-pong rank 0 <-> 1, fastest of 3 trials)",
             f"{'bytes':>10} {'one-way us':>11} {'GB/s':>8}"]
    for s, t in zip(res["sizes_bytes"], res["one_way_seconds"], strict=True):
        lines.append(f"{s:>10d} {t * 1e6:>11.2f} {s / t / 1e9:>8.3f}")
    lines.append(f"latency {res['latency_seconds'] * 1e6:.2f} us, bandwidth {res['bandwidth_bytes_per_second'] / 1e9:.2f} "
                 f"GB/s (fit over >= 64 KiB), Allreduce of 8 bytes {res['allreduce8_seconds'] * 1e6:.2f} us")
    return "\n".join(lines)
