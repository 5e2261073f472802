"""Named scenes: each builds only the codes it needs, reports its error and run time, and registers itself.

Importing this package imports every scene module, so :data:`SCENES` (from
:mod:`.registry`) holds them all.
"""

from . import cluster_in_galaxy, evrard, galaxy, gresho, kelvin_helmholtz, plummer, plummer_fast, sedov, sod
from .registry import SCENES

__all__ = ["SCENES", "cluster_in_galaxy", "evrard", "galaxy", "gresho", "kelvin_helmholtz", "plummer", "plummer_fast",
           "sedov", "sod"]
