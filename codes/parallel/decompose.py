"""Domain decomposition: space-filling-curve keys, cost-weighted splitters on top-cell boundaries, migration.

GADGET-4's scheme (Springel et al. 2021, sec. 6) in its simplest form:

* every particle gets a Morton key (21 bits per axis) in the global bounding
  box (one Allreduce of the box);
* the key range is cut into ``size`` contiguous pieces of equal *cost* (the
  work each particle cost in its last step: gravity interactions plus SPH
  neighbour pairs), found from a cost-weighted sample of every rank's keys
  (one Allgatherv of the samples);
* each cut is moved to the nearest boundary of a top-level cell (level
  ``top_level`` of the octree, 8**top_level cells), so a domain is a union of
  top cells and the distributed tree has the same cells as the serial one;
* particles move to their owner with one Alltoallv per array (counts first);
* :meth:`Decomposition.imbalance` (max over mean of the ranks' costs) says when
  to decompose again (``rebalance_above``).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .comm import Comm

__all__ = ["BITS", "morton_keys", "Decomposition", "whole_set_domain"]

BITS = 21  # per axis: 63-bit keys


def _spread(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between each of the 21 low bits of v (uint64)."""
    v = v & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def morton_keys(pos: np.ndarray, lo: np.ndarray, size: float) -> np.ndarray:
    """Morton (Z-order) keys of positions in the cube [lo, lo + size): x in the lowest bit of each triple."""
    scale = (1 << BITS) / size
    q = np.clip(((pos - lo) * scale).astype(np.int64), 0, (1 << BITS) - 1).astype(np.uint64)
    return _spread(q[:, 0]) | (_spread(q[:, 1]) << np.uint64(1)) | (_spread(q[:, 2]) << np.uint64(2))


class Decomposition:
    """Who owns which particles: contiguous Morton-key ranges of equal cost, cut on top-cell boundaries."""

    def __init__(self, comm: Comm, top_level: int = 10, samples_per_rank: int = 256, rebalance_above: float = 1.1):
        if not 1 <= top_level <= BITS:
            raise ValueError(f"top_level must be within 1..{BITS}, got {top_level}")
        self.comm = comm
        self.top_level = int(top_level)
        self.samples = int(samples_per_rank)
        self.rebalance_above = float(rebalance_above)
        self.splitters = np.zeros(0, dtype=np.uint64)  # size - 1 cuts: rank r owns [cut[r-1], cut[r])
        self.lo = np.zeros(3)
        self.box = 1.0

    def bounds(self, pos: np.ndarray) -> None:
        """The global bounding cube of all ranks' positions (one Allreduce)."""
        big = np.finfo(np.float64).max
        lo = pos.min(axis=0) if len(pos) else np.full(3, big)
        hi = pos.max(axis=0) if len(pos) else np.full(3, -big)
        both = self.comm.allreduce("decomposition", np.concatenate([lo, -hi]), op="min")
        lo, hi = both[:3], -both[3:]
        if not np.all(np.isfinite(lo)) or np.any(hi < lo):
            raise ValueError("decomposition: no particles on any rank")
        size = float(np.max(hi - lo))
        size = size * (1 + 1e-12) if size > 0 else 1.0
        self.lo, self.box = lo - 1e-12 * size, size * (1 + 2e-12)

    def keys(self, pos: np.ndarray) -> np.ndarray:
        return morton_keys(pos, self.lo, self.box)

    def balance(self, keys: np.ndarray, cost: np.ndarray) -> None:
        """New splitters from a cost-weighted sample of every rank's keys (one round of Allgatherv)."""
        order = np.argsort(keys, kind="stable")
        k = keys[order]
        cum = np.cumsum(np.asarray(cost, dtype=np.float64)[order])
        total = float(cum[-1]) if len(cum) else 0.0
        m = min(self.samples, len(k))
        # m samples at equal steps of this rank's cumulative cost, each standing for total / m of it
        at = np.minimum(np.searchsorted(cum, (np.arange(m) + 0.5) * total / m), len(k) - 1) if total > 0 else \
            np.linspace(0, len(k) - 1, m).astype(np.int64)
        skeys, _ = self.comm.allgatherv("decomposition", k[at])
        sw, _ = self.comm.allgatherv("decomposition", np.full(m, total / m if m else 0.0))
        if self.comm.size == 1 or not len(skeys):
            self.splitters = np.zeros(max(self.comm.size - 1, 0), dtype=np.uint64)
            return
        o = np.argsort(skeys, kind="stable")
        skeys, cw = skeys[o], np.cumsum(sw[o])
        j = np.minimum(np.searchsorted(cw, np.arange(1, self.comm.size) * cw[-1] / self.comm.size), len(skeys) - 1)
        cell = np.uint64(1) << np.uint64(3 * (BITS - self.top_level))
        cuts = (skeys[j] + cell // np.uint64(2)) // cell * cell  # the nearest top-cell boundary
        self.splitters = np.maximum.accumulate(cuts)

    def owner(self, keys: np.ndarray) -> np.ndarray:
        """The rank that owns each key."""
        return np.searchsorted(self.splitters, keys, side="right").astype(np.int64)

    def migrate(self, owner: np.ndarray, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Send every particle to its owner: one Alltoallv per array, rows arriving in source-rank order."""
        order = np.argsort(owner, kind="stable")
        counts = np.bincount(owner, minlength=self.comm.size).astype(np.int64)
        return {name: self.comm.alltoallv("migration", a[order], counts)[0] for name, a in arrays.items()}

    def imbalance(self, cost: np.ndarray) -> float:
        """max over ranks of the rank's total cost, over the mean (1 is perfect)."""
        mine = np.array([float(np.sum(cost))])
        mx = self.comm.allreduce("decomposition", mine, op="max")[0]
        total = self.comm.allreduce("decomposition", mine, op="sum")[0]
        return float(mx / (total / self.comm.size)) if total > 0 else 1.0


def whole_set_domain(comm: Comm, pos: np.ndarray, what: str) -> np.ndarray:
    """Indices of the particles this rank owns when every rank holds the whole (same) set ``pos``.

    Equal particle counts cut on top-cell boundaries (the same samples on every rank, so the same
    splitters); a rank left with no particle is refused on every rank, ``what`` naming the set."""
    dec = Decomposition(comm)
    dec.bounds(pos)
    keys = dec.keys(pos)
    dec.balance(keys, np.ones(len(pos)))
    mine = np.flatnonzero(dec.owner(keys) == comm.rank)
    counts = comm.allgather("decomposition", np.array([len(mine)], dtype=np.int64))
    if counts.min() == 0:
        raise ParameterError(f"{what}: the domains of {len(pos)} particles on {comm.size} ranks leave rank "
                             f"{int(np.argmin(counts))} empty (top cells hold too many); use fewer ranks")
    return mine
