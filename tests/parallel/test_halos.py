"""SPH halos (codes/parallel/halos.py) under mpiexec -n 2 and 3, and the serial path.

The checks are in mpi_halo_checks.py: every needed neighbour of a local target is local or a
ghost; density, the SPH force and the limiter's wake-ups from local + ghost particles equal the
serial NumPy twins to round-off, in open and periodic boxes; no ghost rows move without targets.
"""

from pathlib import Path

import pytest
from helpers import mpiexec, mpirun

CHECKS = Path(__file__).with_name("mpi_halo_checks.py")


@pytest.mark.skipif(mpiexec() is None, reason="mpi4py and an mpiexec (pip install -e '.[mpi]') are needed")
@pytest.mark.parametrize("ranks", [2, 3])
def test_sph_loops_over_local_and_ghost_particles_equal_the_serial_ones(ranks):
    res = mpirun(ranks, CHECKS)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr


def test_the_halo_of_one_rank_is_empty_and_its_loops_are_the_serial_ones():
    res = mpirun(None, CHECKS)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr
