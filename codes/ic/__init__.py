"""Initial conditions (N-body units unless a converter is given)."""

from .evrard import evrard
from .glass import glass
from .lattice import lattice, shock_tube, smoothing_guess
from .plummer import plummer, plummer_potential

__all__ = ["evrard", "plummer", "plummer_potential", "lattice", "shock_tube", "smoothing_guess", "glass"]
