"""Initial conditions (N-body units unless a converter is given)."""

from .plummer import plummer, plummer_potential

__all__ = ["plummer", "plummer_potential"]
