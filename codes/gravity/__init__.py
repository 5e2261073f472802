"""Gravity codes: exact direct summation (the oracle), the Barnes-Hut tree, and rebound (the cross-check)."""

from .direct import DirectGravity, direct_field, direct_field_numpy
from .octree import TreeField
from .rebound_code import ReboundGravity
from .tree import TreeGravity

__all__ = ["DirectGravity", "ReboundGravity", "TreeField", "TreeGravity", "direct_field", "direct_field_numpy"]
