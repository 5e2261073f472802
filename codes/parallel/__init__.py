"""Running under MPI (mpi4py): the communicator with counters, domain decomposition, distributed gravity,
SPH halos and SPH on a rank's domain.

The foundation of the distributed codes (docs/parallel.md): SPMD under
``mpiexec``; with one rank or without mpi4py everything is the serial path.
"""

from .comm import Comm, PhaseCounters, world
from .decompose import BITS, Decomposition, morton_keys, whole_set_domain
from .gravity import ring_direct_field
from .halos import Halo, build_halo
from .sph import DistributedSPH
from .tree import DistributedTreeGravity, let_field

__all__ = ["Comm", "PhaseCounters", "world", "Decomposition", "morton_keys", "whole_set_domain", "BITS", "ring_direct_field", "Halo",
           "build_halo", "DistributedSPH", "DistributedTreeGravity", "let_field"]
