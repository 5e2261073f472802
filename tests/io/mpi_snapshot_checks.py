"""Multi-file GADGET-4 snapshots under mpiexec (run by tests/io/test_multifile_snapshots.py).

    mpiexec -n N python -m mpi4py tests/io/mpi_snapshot_checks.py DIR

Every rank writes its slice of one particle set; the set of files must read back as that
particle set (ours bit-identical in code units; pynbody and yt as one snapshot), each rank
must read back its own slice, one rank's bad input must leave every old file in place,
and a set mixed from two writes or missing a file must be refused.
"""

import hashlib
import shutil
import sys
from pathlib import Path

import astropy.units as u
import numpy as np

from codes.errors import SnapshotError
from codes.io import read_snapshot, write_snapshot
from codes.parallel import world
from codes.particles import Particles
from codes.units import nbody_units

CONV = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)


def _sets(n_gas=301, n_dm=203):
    rng = np.random.default_rng(7)
    gas = Particles(n_gas, converter=CONV, fields=("mass", "position", "velocity", "u", "rho", "h", "id"),
                    mass=rng.uniform(1, 2, n_gas) * 1e-5, position=rng.normal(size=(n_gas, 3)),
                    velocity=rng.normal(size=(n_gas, 3)), u=rng.uniform(1, 2, n_gas), rho=rng.uniform(1, 2, n_gas),
                    h=rng.uniform(0.1, 0.2, n_gas), id=np.arange(n_gas))
    dm = Particles(n_dm, converter=CONV, fields=("mass", "position", "velocity", "id"), mass=np.full(n_dm, 1e-4),
                   position=rng.normal(size=(n_dm, 3)) * 5, velocity=rng.normal(size=(n_dm, 3)),
                   id=np.arange(n_gas, n_gas + n_dm))
    return gas, dm


def _mine(p, comm, ranks):
    """This rank's contiguous slice of p, split over the first ``ranks`` ranks (others get none)."""
    if comm.rank >= ranks:
        return p[np.arange(0, dtype=np.int64)]
    return p[np.array_split(np.arange(len(p)), ranks)[comm.rank]]


def _digest(files):
    return [hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files]


def main(d: Path) -> None:
    comm = world()
    n = comm.size
    gas, dm = _sets()
    mine = {0: _mine(gas, comm, n), 1: _mine(dm, comm, max(1, n - 1))}  # the last rank holds no dark matter
    base = d / "snap_000.hdf5"
    out = write_snapshot(base, mine, 0.25, units="code", comm=comm, metadata={"scene": "checks"})
    assert out == d / f"snap_000.{comm.rank}.hdf5", out
    files = [d / f"snap_000.{k}.hdf5" for k in range(n)]

    # each rank reads its own file back bit-identically
    own = read_snapshot(base, comm=comm)
    for t, p in mine.items():
        if len(p):
            assert np.array_equal(own[t].raw("position"), p.raw("position")) and np.array_equal(own[t].raw("id"), p.raw("id"))
        else:
            assert t not in own.particles or len(own[t]) == 0
    comm.allreduce("sync", np.zeros(1))

    if comm.rank == 0:
        for name in (base, d / "snap_000", files[-1]):  # the base name, without suffix, or any member: the whole set
            snap = read_snapshot(name)
            for t, p in ((0, gas), (1, dm)):
                for f in ("position", "velocity", "mass", "id"):
                    assert np.array_equal(snap[t].raw(f), p.raw(f)), (name, t, f)
            assert np.array_equal(snap[0].raw("u"), gas.raw("u")) and snap.code_time == 0.25
            assert snap.metadata == {"scene": "checks"}
        try:
            read_snapshot(base, comm=type("C", (), {"size": n + 1, "rank": 0})())
            raise AssertionError("a set read with the wrong number of ranks must be refused")
        except SnapshotError as exc:
            assert f"has {n} files" in str(exc), exc

    # the same set in GADGET units, for pynbody and yt
    write_snapshot(d / "gad_000.hdf5", mine, 0.25, comm=comm)
    comm.allreduce("sync", np.zeros(1))
    if comm.rank == 0:
        _check_foreign_readers(d, gas, dm)

    # bad input on one rank: every rank raises, no file changes, no temporary file is left
    before = _digest(files)
    bad = mine if comm.rank < n - 1 else {0: dm[:5]}  # "gas" without u, rho and h on the last rank
    try:
        write_snapshot(base, bad, 0.5, units="code", comm=comm)
        raise AssertionError("bad input on one rank must raise on every rank")
    except SnapshotError as exc:
        assert ("PartType0" in str(exc)) if comm.rank == n - 1 else f"rank {n - 1} failed" in str(exc), exc
    comm.allreduce("sync", np.zeros(1))
    assert _digest(files) == before
    assert not [p.name for p in d.iterdir() if p.name.endswith(".tmp")]

    # a set mixed from two writes, and a set missing a file, are refused
    write_snapshot(d / "other.hdf5", mine, 0.5, units="code", comm=comm)
    comm.allreduce("sync", np.zeros(1))
    if comm.rank == 0:
        shutil.copy(d / f"other.{n - 1}.hdf5", d / f"mixed.{n - 1}.hdf5")
        for k in range(n - 1):
            shutil.copy(files[k], d / f"mixed.{k}.hdf5")
        try:
            read_snapshot(d / "mixed")
            raise AssertionError("a mixed set must be refused")
        except SnapshotError as exc:
            assert "another write" in str(exc), exc
        (d / f"mixed.{n - 1}.hdf5").unlink()
        try:
            read_snapshot(d / "mixed")
            raise AssertionError("a set missing a file must be refused")
        except SnapshotError as exc:
            assert "is missing" in str(exc), exc
    comm.allreduce("sync", np.zeros(1))
    if comm.rank == 0:
        print("ALL OK", flush=True)


def _check_foreign_readers(d: Path, gas, dm) -> None:
    """pynbody (given the base name) and yt (given file 0) see one snapshot with every particle."""
    import pynbody

    s = pynbody.load(str(d / "gad_000"))
    assert len(s.gas) == len(gas) and len(s.dm) == len(dm), (len(s.gas), len(s.dm))
    order = np.argsort(s.gas["iord"])
    assert np.allclose(np.asarray(s.gas["pos"].in_units("kpc"))[order], gas.raw("position"), rtol=1e-14, atol=0)
    import yt

    ds = yt.load(str(d / "gad_000.0.hdf5"))
    ad = ds.all_data()
    ids = ad["PartType1", "ParticleIDs"].d.astype(np.int64)
    assert len(ids) == len(dm) and len(ad["PartType0", "ParticleIDs"]) == len(gas)
    pos = ad["PartType1", "Coordinates"].to("kpc").d[np.argsort(ids)]
    assert np.allclose(pos, dm.raw("position"), rtol=1e-14, atol=0)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
