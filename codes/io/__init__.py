"""Snapshot files: the GADGET-4/AREPO HDF5 layout that pynbody, yt and h5py scripts read (docs/io.md).

>>> from codes.io import read_snapshot, write_snapshot
"""

from .gadget_hdf5 import (
    FILE_UNITS,
    LAYOUT_VERSION,
    PARTICLE_TYPES,
    Snapshot,
    read_snapshot,
    write_snapshot,
)

__all__ = ["FILE_UNITS", "LAYOUT_VERSION", "PARTICLE_TYPES", "Snapshot", "read_snapshot", "write_snapshot"]
