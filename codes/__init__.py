"""Solvers behind common interfaces, their particle sets and units.

>>> import codes
>>> sorted(codes.available())
['collisionless', 'direct', 'rebound', 'sph', 'tree']
"""

from . import collisionless, gravity, hydro, ic
from .errors import (
    CodeError,
    ParameterError,
    ParticleError,
    SnapshotError,
    StateError,
    TimeError,
    UnitError,
)
from .interface import Code, Field, GravityCode, GravityField, HydroCode, System
from .particles import Channel, Particles, ParticlesSubset
from .registry import available, get, register
from .units import nbody, nbody_units

__all__ = [
    "Channel",
    "Code",
    "CodeError",
    "Field",
    "GravityCode",
    "GravityField",
    "HydroCode",
    "ParameterError",
    "ParticleError",
    "Particles",
    "ParticlesSubset",
    "SnapshotError",
    "StateError",
    "System",
    "TimeError",
    "UnitError",
    "available",
    "collisionless",
    "get",
    "gravity",
    "hydro",
    "ic",
    "nbody",
    "nbody_units",
    "register",
]
