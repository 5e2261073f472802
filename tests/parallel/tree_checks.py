"""Checks of the distributed tree (codes/parallel/tree.py) on every rank.

Run as ``mpiexec -n N python -m mpi4py tests/parallel/tree_checks.py``. Every
rank builds the same Plummer sphere (seeded), keeps its domain of it
(Decomposition) and compares the LET field at its particles with the serial
oracles it computes itself over all particles: the direct sum and the serial
tree. Prints one JSON line (rank 0: the measured errors and interaction
counts, summed over ranks; errors and LET shares also as the largest over ranks) and "ALL OK".
"""

import json
import tomllib
from pathlib import Path

import numpy as np

from codes.gravity import direct_field
from codes.gravity.octree import TreeField
from codes.ic import plummer
from codes.parallel import Decomposition, let_field, world

_TOL = tomllib.loads(Path(__file__).parents[1].joinpath("tolerances.toml").read_text())["parallel"]
N, EPS = 3000, 0.01


def rel(a, b):
    return np.linalg.norm(a - b, axis=1) / np.linalg.norm(b, axis=1)


def main():
    comm = world()
    r, size = comm.rank, comm.size
    p = plummer(N, seed=5)
    pos_all, m_all = p.raw("position").copy(), p.raw("mass").copy()
    dec = Decomposition(comm)
    dec.bounds(pos_all)
    keys = dec.keys(pos_all)
    dec.balance(keys, np.ones(N))  # every rank holds the whole IC here: equal samples of the same keys
    mine = np.flatnonzero(dec.owner(keys) == r)
    assert 0 < len(mine) < N or size == 1, f"rank {r} holds {len(mine)} of {N} particles"
    x, m = pos_all[mine], m_all[mine]
    out = {"rank": r, "size": size, "local": len(mine)}
    for soft in ("plummer", "spline"):
        # theta -> 0 (every node of more than one particle opened), float64 kernel: the direct sum
        tiny = TreeField(x, m, EPS, theta=1e-6, softening=soft, kernel="double")
        f = let_field(comm, tiny)
        ref = direct_field(x, pos_all, m_all, EPS, soft, self_index=mine)
        err = float(rel(f.acceleration, ref.acceleration).max())
        perr = float(np.max(np.abs(f.potential - ref.potential) / np.abs(ref.potential)))
        assert err < _TOL["let_theta0_rel"] and perr < _TOL["let_theta0_rel"], (soft, err, perr)
        out[f"theta0_{soft}_err"] = max(err, perr)
    # the default kernel at theta 0.5 against the direct oracle, beside the serial tree over all particles
    theta = 0.5
    tree = TreeField(x, m, EPS, theta=theta)
    before = tree.counters.interactions
    stats = {}
    f = let_field(comm, tree, stats=stats)
    inter = tree.counters.interactions - before
    ref = direct_field(x, pos_all, m_all, EPS, "plummer", self_index=mine)
    serial = TreeField(pos_all, m_all, EPS, theta=theta)
    fs = serial.field(mine)
    e_let = rel(f.acceleration, ref.acceleration)
    e_ser = rel(fs.acceleration, ref.acceleration)
    sq = comm.allreduce("check", np.array([np.sum(e_let ** 2), np.sum(e_ser ** 2), inter]))
    rms_let, rms_ser = np.sqrt(sq[0] / N), np.sqrt(sq[1] / N)
    assert rms_let < _TOL["let_rms_theta05"], f"LET rms error {rms_let} at theta {theta}"
    assert rms_let < _TOL["let_vs_serial_rms"] * rms_ser, f"LET rms {rms_let} vs serial {rms_ser}"
    serial_inter = TreeField(pos_all, m_all, EPS, theta=theta)
    serial_inter.field()
    out.update(rms_let=float(rms_let), rms_serial=float(rms_ser), interactions_let=int(sq[2]),
               interactions_serial=int(serial_inter.counters.interactions), let_particles=stats["let_particles"],
               let_nodes=stats["let_nodes"], local_nodes=len(tree.next), serial_nodes=len(serial.next))
    # distributed data: the LET holds part of the other ranks' particles, never all of them (nodes used
    # whole come without their particles; with every target active at this small N nearly every node of
    # the other trees is reached, so the node share is reported, not bounded)
    others = comm.allreduce("check", np.array([len(tree.next)]))[0] - len(tree.next)
    out.update(let_particle_share=stats["let_particles"] / max(N - len(mine), 1),
               let_node_share=stats["let_nodes"] / max(others, 1))
    if size > 1:
        assert len(mine) + stats["let_particles"] < N, f"rank {r} holds all {N} particles with its LET"
    # a subset of targets gets bit for bit the forces of the full evaluation (the same lists per group)
    rng = np.random.default_rng(r)
    sub = np.sort(rng.choice(len(mine), size=max(1, len(mine) // 10), replace=False))
    sub_stats = {}
    fsub = let_field(comm, tree, sub, stats=sub_stats)
    out.update(sub_let_particle_share=sub_stats["let_particles"] / max(N - len(mine), 1),
               sub_let_node_share=sub_stats["let_nodes"] / max(others, 1))
    assert np.array_equal(fsub.acceleration, f.acceleration[sub]), "subset forces differ from the full ones"
    assert np.array_equal(let_field(comm, tree).acceleration, f.acceleration), "the LET field is not deterministic"
    # arbitrary points (field_at), theta -> 0: the direct sum at the points
    pts = rng.uniform(-1, 1, (50, 3))
    fp = let_field(comm, tiny_plummer(x, m), points=pts, points_eps=EPS)
    refp = direct_field(pts, pos_all, m_all, EPS, "plummer")
    assert rel(fp.acceleration, refp.acceleration).max() < _TOL["let_theta0_rel"], "field_at points"
    # nobody active: not one gravity byte
    g0 = comm.report().get("gravity", {"bytes": 0})["bytes"]
    empty = let_field(comm, tree, np.zeros(0, dtype=np.int64))
    assert len(empty.acceleration) == 0
    moved = comm.report().get("gravity", {"bytes": 0})["bytes"] - g0
    assert moved == 0, f"{moved} gravity bytes with no target anywhere"
    # one rank active: its forces do not change with the others idle
    solo = let_field(comm, tree, sub if r == 0 else np.zeros(0, dtype=np.int64))
    if r == 0:
        assert np.array_equal(solo.acceleration, f.acceleration[sub]), "one active rank gets other forces"
    keys = ("theta0_plummer_err", "theta0_spline_err", "let_particle_share", "let_node_share")
    most = comm.allreduce("check", np.array([out[k] for k in keys]), op="max")
    out.update({f"{k}_max_over_ranks": float(v) for k, v in zip(keys, most, strict=True)})
    out["counters"] = comm.report()
    comm.allreduce("check", np.array([1]))
    if r == 0:
        print(json.dumps(out), flush=True)
        print("ALL OK", flush=True)


def tiny_plummer(x, m):
    return TreeField(x, m, EPS, theta=1e-6, kernel="double")


if __name__ == "__main__":
    main()
