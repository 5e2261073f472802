"""Initial conditions (N-body units unless a converter is given)."""

from .evrard import evrard
from .galaxy import Galaxy, GalaxyModel, galaxy
from .glass import glass
from .gresho import gresho_vortex
from .kelvin_helmholtz import kelvin_helmholtz
from .lattice import lattice, shock_tube, smoothing_guess
from .plummer import plummer, plummer_potential
from .polytrope import lane_emden, polytrope

__all__ = [
    "Galaxy",
    "GalaxyModel",
    "evrard",
    "galaxy",
    "glass",
    "gresho_vortex",
    "kelvin_helmholtz",
    "lane_emden",
    "lattice",
    "plummer",
    "plummer_potential",
    "polytrope",
    "shock_tube",
    "smoothing_guess",
]
