"""Solvers behind common interfaces, their particle sets and units.

>>> import codes
>>> sorted(codes.available())
['direct', 'rebound', 'tree']
"""

from . import gravity, ic
from .errors import CodeError, ParameterError, ParticleError, StateError, TimeError, UnitError
from .interface import Code, Field, GravityCode, GravityField, HydroCode, System
from .particles import Channel, Particles, ParticlesSubset
from .registry import available, get, register
from .units import nbody, nbody_units

__all__ = [
    "gravity",
    "ic",
    "Code",
    "Field",
    "GravityCode",
    "GravityField",
    "HydroCode",
    "System",
    "Particles",
    "ParticlesSubset",
    "Channel",
    "available",
    "get",
    "register",
    "nbody",
    "nbody_units",
    "CodeError",
    "ParameterError",
    "ParticleError",
    "StateError",
    "TimeError",
    "UnitError",
]
