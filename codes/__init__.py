"""Solvers behind common interfaces, their particle sets and units.

>>> import codes
>>> sorted(codes.available())
['collisionless', 'direct', 'rebound', 'sph', 'tree']
"""

from . import collisionless, gravity, hydro, ic
from .errors import CodeError, ParameterError, ParticleError, StateError, TimeError, UnitError
from .interface import Code, Field, GravityCode, GravityField, HydroCode, System
from .particles import Channel, Particles, ParticlesSubset
from .registry import available, get, register
from .units import nbody, nbody_units

__all__ = [
    "collisionless",
    "gravity",
    "hydro",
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
