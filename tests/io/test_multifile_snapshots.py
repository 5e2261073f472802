"""Multi-file GADGET-4 snapshots (one file per rank, NumFilesPerSnapshot) under mpiexec -n 2 and 3.

The checks themselves are in mpi_snapshot_checks.py: the set reads back bit-identically (ours)
and as one snapshot (pynbody, yt); each rank reads its own file; bad input on one rank changes
no file; mixed or incomplete sets are refused.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CHECKS = Path(__file__).with_name("mpi_snapshot_checks.py")
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
try:
    import mpi4py  # noqa: F401
except ImportError:
    mpi4py = None


@pytest.mark.skipif(MPIEXEC is None or mpi4py is None, reason="mpi4py and an mpiexec (pip install -e '.[mpi]')")
@pytest.mark.parametrize("ranks", [2, 3])
def test_a_snapshot_written_by_every_rank_reads_back_as_one(ranks, tmp_path):
    pytest.importorskip("pynbody")
    pytest.importorskip("yt")
    res = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, "-m", "mpi4py", str(CHECKS), str(tmp_path)],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr
