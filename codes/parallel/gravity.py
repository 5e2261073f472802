"""Distributed direct-summation gravity: the oracle of the distributed codes (a systolic ring).

Each rank holds its own particles. The sources travel once around the ring of
ranks (``size - 1`` Sendrecv passes of one rank's block, sizes first), so no
rank ever holds more than its own particles and one other rank's; each pass
adds that block's field at this rank's targets with the compiled direct kernel
(codes.gravity.direct_field). The partial fields are summed in the order of
the blocks' home ranks, so the result does not depend on the ring's timing and
equals the serial sum over the same sources up to summation order (~1e-15).
No bytes move when no rank has a target (one reduction decides).
"""

from __future__ import annotations

import numpy as np

from ..gravity import direct_field
from ..interface import Field
from .comm import Comm

__all__ = ["ring_direct_field"]


def ring_direct_field(comm: Comm, targets: np.ndarray, self_index: np.ndarray | None, pos: np.ndarray,
                      mass: np.ndarray, eps: float, softening: str = "plummer") -> Field:
    """Field of every rank's sources (pos, mass) at this rank's ``targets``.

    ``self_index[i]``: the local index of target i among this rank's sources
    (its self term is skipped), or None when the targets are not sources."""
    active = comm.allreduce("gravity", np.array([len(targets)], dtype=np.int64), op="sum")[0]
    m = len(targets)
    if active == 0:
        return Field(np.zeros((0, 3)), np.zeros(0))
    parts = [None] * comm.size
    block = np.concatenate([pos, mass[:, None]], axis=1)
    home = comm.rank
    for step in range(comm.size):
        if step:
            block = comm.shift("gravity", block)
            home = (home - 1) % comm.size
        idx = self_index if home == comm.rank else None
        if m and len(block):
            parts[home] = direct_field(targets, np.ascontiguousarray(block[:, :3]), np.ascontiguousarray(block[:, 3]),
                                       eps, softening, self_index=idx)
    acc, pot = np.zeros((m, 3)), np.zeros(m)
    for f in parts:  # home-rank order: the same bits however the ring ran
        if f is not None:
            acc += f.acceleration
            pot += f.potential
    return Field(acc, pot)
