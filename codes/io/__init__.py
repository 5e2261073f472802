"""Snapshot files: the GADGET-4/AREPO HDF5 layout that pynbody, yt and h5py scripts read, and a SWIFT-layout
export that swiftsimio loads (docs/io.md);
checkpoints: the complete state of a run, for bit-identical restarts (docs/checkpoints.md).

>>> from codes.io import read_snapshot, write_snapshot, write_swift_snapshot, write_checkpoint, read_checkpoint, restore
"""

from .checkpoint import Checkpoint, read_checkpoint, restore, write_checkpoint
from .gadget_hdf5 import (
    FILE_UNITS,
    LAYOUT_VERSION,
    PARTICLE_TYPES,
    Snapshot,
    read_snapshot,
    write_snapshot,
)
from .swift_hdf5 import write_swift_snapshot

__all__ = ["FILE_UNITS", "LAYOUT_VERSION", "PARTICLE_TYPES", "Checkpoint", "Snapshot", "read_checkpoint",
           "read_snapshot", "restore", "write_checkpoint", "write_snapshot", "write_swift_snapshot"]
