"""Coupling of codes: the AMUSE-style Bridge and FAST (split gravity/hydro block steps, Saitoh & Makino 2010).

The integer timeline lives in :mod:`codes.timeline` so codes and couplers share it.
"""

from codes.timeline import Timeline

from .bridge import Bridge
from .diagnostics import EnergyReport
from .fast import FAST

__all__ = ["FAST", "Bridge", "EnergyReport", "Timeline"]
