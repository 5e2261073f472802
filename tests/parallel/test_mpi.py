"""codes.parallel under mpiexec with 2 and 3 ranks, and the serial path (issue 13's foundation).

pytest launches ``mpiexec -n N python -m mpi4py tests/parallel/mpi_checks.py``
(OMP_NUM_THREADS=1; ``-m mpi4py`` aborts every rank when one raises). The
checks compare each distributed result with the serial one: migration keeps
every particle once and on its owner, domains are unions of top cells, cost
imbalance <= 1.10 after balancing, the ring direct sum equals the serial sum to
1e-13 and is deterministic, and no gravity bytes move when nobody is active.
More ranks than cores run here, so only counts are meaningful, not times.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CHECKS = Path(__file__).with_name("mpi_checks.py")
TREE_CHECKS = Path(__file__).with_name("tree_checks.py")
FAST_CHECKS = Path(__file__).with_name("fast_checks.py")
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
try:
    import mpi4py  # noqa: F401
except ImportError:
    mpi4py = None
needs_mpi = pytest.mark.skipif(MPIEXEC is None or mpi4py is None,
                               reason="mpi4py and an mpiexec (pip install -e '.[mpi]') are needed")


def _mpirun(n, *args, timeout=300, script=CHECKS):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run([MPIEXEC, "-n", str(n), sys.executable, "-m", "mpi4py", str(script), *args],
                          capture_output=True, text=True, timeout=timeout, env=env)


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_distributed_results_equal_the_serial_ones(ranks):
    res = _mpirun(ranks)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_the_distributed_tree_meets_the_serial_bounds(ranks):
    """LET field vs the serial direct sum (theta -> 0, 1e-13) and vs the serial tree's error at theta 0.5;
    subsets get the full evaluation's bits; no gravity bytes with nobody active; no rank holds every particle."""
    res = _mpirun(ranks, script=TREE_CHECKS)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_fast_under_mpiexec_gives_the_serial_run(ranks):
    """plummer_fast's FAST on 2 and 3 ranks vs the serial run (theta -> 0: round-off; theta 0.5: two trees'
    difference); one MIN reduction per step, three gravity rounds per evaluation (the counters)."""
    res = _mpirun(ranks, script=FAST_CHECKS)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr


@needs_mpi
def test_the_command_line_runs_under_mpiexec_and_rank_0_prints_once(tmp_path):
    out = tmp_path / "run.json"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-m", "mpi4py", "-m", "bridge", "run", "plummer_fast",
                          "--n", "300", "--t-end", "0.125", "--outputs", "1", "--integrator", "both", "--json",
                          str(out)], capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.count("scene plummer_fast") == 1 and "gravity bytes" in res.stdout
    fast, ind = json.loads(out.read_text())
    assert fast["ranks"] == 2 and fast["communication"]["gravity"]["bytes"] > 0
    counts = [{k: (v["messages"], v["bytes"], v["rounds"]) for k, v in r["communication"].items()} for r in (fast, ind)]
    assert counts[0] == counts[1]  # without gas FAST and Ind are the same integrator


@needs_mpi
def test_an_exception_on_one_rank_ends_every_rank_with_that_error():
    res = _mpirun(2, "fail", timeout=60)  # without -m mpi4py rank 0 would wait in the Allreduce forever
    assert res.returncode != 0 and "rank 1 failed on purpose" in res.stderr


@pytest.mark.parametrize("script", [CHECKS, TREE_CHECKS, FAST_CHECKS])
def test_the_serial_path_is_the_same_code_with_one_rank(script):
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr
