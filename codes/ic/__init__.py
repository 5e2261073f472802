"""Initial conditions (N-body units unless a converter is given)."""

from .evrard import evrard
from .galaxy import Galaxy, GalaxyModel, galaxy
from .glass import glass
from .lattice import lattice, shock_tube, smoothing_guess
from .plummer import plummer, plummer_potential

__all__ = [
    "Galaxy",
    "GalaxyModel",
    "evrard",
    "galaxy",
    "glass",
    "lattice",
    "plummer",
    "plummer_potential",
    "shock_tube",
    "smoothing_guess",
]
