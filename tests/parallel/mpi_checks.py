"""Checks of codes.parallel on every rank: run as ``mpiexec -n N python -m mpi4py tests/parallel/mpi_checks.py``.

Every rank builds the same global particle set (seeded), keeps an arbitrary
share of it, and checks the distributed result against the serial one it can
compute itself. Prints one JSON line per rank (its counters) and "ALL OK".
"""

import json
import sys

import numpy as np

from codes.gravity import direct_field
from codes.ic import plummer
from codes.parallel import BITS, Decomposition, ring_direct_field, world

TOL_DIRECT = 1e-13  # the bound: distributed direct sum vs serial, relative


def main():
    comm = world()
    r, size = comm.rank, comm.size
    # --- collectives
    s = comm.allreduce("reductions", np.array([r + 1.0]), op="sum")[0]
    assert s == size * (size + 1) / 2, s
    assert comm.allreduce("reductions", np.array([10 - r], dtype=np.int64), op="min")[0] == 10 - (size - 1)
    # --- the deterministic mode adds in rank order: (1 + 1e16) - 1e16 = 0 in float64; reversed it would be 1
    from codes.parallel import Comm

    det = Comm(comm._c, deterministic=True)
    parts = [1.0, 1e16, -1e16] + [0.0] * max(0, size - 3)
    mine = np.array([parts[r] if r < 3 else 0.0, 2.0 ** -r])
    got = det.allreduce("reductions", mine)
    want = np.zeros(2)
    for k in range(size):
        want += np.array([parts[k] if k < 3 else 0.0, 2.0 ** -k])
    assert np.array_equal(got, want), (got, want)
    assert size < 3 or (parts[2] + parts[1]) + parts[0] != want[0]  # the data do depend on the order
    assert np.array_equal(det.allreduce("reductions", mine, op="min"), comm.allreduce("reductions", mine, op="min"))
    # --- decomposition of a Plummer sphere with a skewed cost
    n = 8000
    p = plummer(n, seed=11)
    pos_all = p.raw("position").copy()
    cost_all = 1.0 + 20.0 * (np.linalg.norm(pos_all, axis=1) < 0.5)  # the core costs 21x
    mine = np.flatnonzero(np.arange(n) % size == r)  # an arbitrary start: interleaved
    dec = Decomposition(comm)
    dec.bounds(pos_all[mine])
    keys = dec.keys(pos_all[mine])
    dec.balance(keys, cost_all[mine])
    cell = np.uint64(1) << np.uint64(3 * (BITS - dec.top_level))
    assert np.all(dec.splitters % cell == 0), "a domain is not a union of top cells"
    got = dec.migrate(dec.owner(keys), {"id": mine.astype(np.int64), "pos": pos_all[mine], "cost": cost_all[mine]})
    assert np.all(dec.owner(dec.keys(got["pos"])) == r), "a particle sits on a rank that does not own it"
    ids, _ = comm.allgatherv("check", got["id"])
    assert np.array_equal(np.sort(ids), np.arange(n)), "particles lost or duplicated in migration"
    imb = dec.imbalance(got["cost"])
    assert imb <= 1.10, f"cost imbalance {imb} after balancing"
    assert len(got["id"]) < n or size == 1, "a rank holds every particle"
    # --- distributed direct gravity against the serial sum over all particles
    local_pos, local_m = got["pos"], np.full(len(got["id"]), 1.0 / n)
    f = ring_direct_field(comm, local_pos, np.arange(len(local_pos)), local_pos, local_m, 0.01)
    ref = direct_field(local_pos, pos_all, np.full(n, 1.0 / n), 0.01, "plummer", self_index=got["id"])
    err = np.max(np.linalg.norm(f.acceleration - ref.acceleration, axis=1) / np.linalg.norm(ref.acceleration, axis=1))
    assert err < TOL_DIRECT, f"ring direct sum vs serial: {err}"
    again = ring_direct_field(comm, local_pos, np.arange(len(local_pos)), local_pos, local_m, 0.01)
    assert np.array_equal(again.acceleration, f.acceleration), "the ring is not deterministic"
    # --- nobody active: no gravity bytes beyond the one reduction that decides it
    before = comm.report().get("gravity", {"bytes": 0})["bytes"]
    ring_direct_field(comm, np.zeros((0, 3)), None, local_pos, local_m, 0.01)
    moved = comm.report().get("gravity", {"bytes": 0})["bytes"] - before
    assert moved == 8 * (size - 1), f"{moved} gravity bytes moved with no target anywhere"
    print(json.dumps({"rank": r, "size": size, "imbalance": imb, "direct_err": err,
                      "counters": comm.report()}), flush=True)
    comm.allreduce("check", np.array([1]))
    if r == 0:
        print("ALL OK", flush=True)


def fail_on_rank_one():
    comm = world()
    if comm.rank == 1:
        raise RuntimeError("rank 1 failed on purpose")
    comm.allreduce("check", np.array([1.0]))  # the others wait here: -m mpi4py must abort them


if __name__ == "__main__":
    fail_on_rank_one() if sys.argv[1:] == ["fail"] else main()
