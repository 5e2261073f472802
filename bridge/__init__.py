"""Coupling of codes: the AMUSE-style Bridge (and, with the FAST issue, FAST).

The integer timeline lives in :mod:`codes.timeline` so codes and couplers share it.
"""

from codes.timeline import Timeline

from .bridge import Bridge
from .diagnostics import EnergyReport

__all__ = ["Bridge", "EnergyReport", "Timeline"]
