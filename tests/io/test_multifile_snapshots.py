"""Multi-file GADGET-4 snapshots (one file per rank, NumFilesPerSnapshot) under mpiexec -n 2 and 3.

The checks themselves are in mpi_snapshot_checks.py: the set reads back bit-identically (ours)
and as one snapshot (pynbody, yt); each rank reads its own file; bad input on one rank changes
no file; mixed or incomplete sets are refused.
"""

from pathlib import Path

import pytest
from helpers import mpiexec, mpirun

CHECKS = Path(__file__).with_name("mpi_snapshot_checks.py")


@pytest.mark.skipif(mpiexec() is None, reason="mpi4py and an mpiexec (pip install -e '.[mpi]') are needed")
@pytest.mark.parametrize("ranks", [2, 3])
def test_a_snapshot_written_by_every_rank_reads_back_as_one(ranks, tmp_path):
    pytest.importorskip("pynbody")
    pytest.importorskip("yt")
    res = mpirun(ranks, CHECKS, tmp_path)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr
