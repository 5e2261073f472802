"""Gravity codes: exact direct summation (the oracle) and rebound (the cross-check)."""

from .direct import DirectGravity, direct_field, direct_field_numpy
from .rebound_code import ReboundGravity

__all__ = ["DirectGravity", "ReboundGravity", "direct_field", "direct_field_numpy"]
