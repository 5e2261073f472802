"""Benchmarks (``python -m bridge bench NAME``): each prints a table measured in one run, peers beside ours.

``direct`` (direct.py), ``tree`` (tree.py) and ``sph`` (sph.py) time this
project's kernels, ``comm`` (comm.py, under mpiexec) the MPI latency and bandwidth; peers.py runs other people's codes on the same problems,
each in its own process. The modules import only ``machine`` (the CPU's name)
and ``peers`` from here, never this ``__init__``: no import cycle.
"""

from .comm import bench_comm
from .direct import bench_direct
from .sph import bench_sph
from .tree import bench_tree

BENCHES = {"comm": bench_comm, "direct": bench_direct, "sph": bench_sph, "tree": bench_tree}

__all__ = ["BENCHES", "bench_comm", "bench_direct", "bench_sph", "bench_tree"]
