"""SPH on ranks' domains (codes/parallel/sph.py DistributedSPH) under mpiexec -n 2 and 3, and the serial path.

The checks are in mpi_sph_checks.py: density, H, accelerations and du/dt equal the serial code's to
1e-12 (an Evrard sphere with a hot centre, first evaluation and block steps with inactive particles); a
periodic blast run with the limiter active on the ranks matches one rank (same levels, step ends,
steps); a rank with too few particles is refused with the rank named; halo traffic is booked under
"sph halos".
"""

from pathlib import Path

import pytest
from helpers import mpiexec, mpirun

CHECKS = Path(__file__).with_name("mpi_sph_checks.py")


@pytest.mark.skipif(mpiexec() is None, reason="mpi4py and an mpiexec (pip install -e '.[mpi]') are needed")
@pytest.mark.parametrize("ranks", [2, 3])
def test_sph_on_the_ranks_domains_equals_the_serial_code(ranks):
    res = mpirun(ranks, CHECKS)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr


def test_one_rank_is_the_serial_code_bit_for_bit():
    res = mpirun(None, CHECKS)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr
