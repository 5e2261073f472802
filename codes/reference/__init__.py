"""Independent reference solvers the validation tests compare the production codes against.

They share no code with codes.hydro or codes.gravity: ``lagrangian1d`` is a 1D
spherical Lagrangian hydro code with self-gravity (the Evrard collapse);
``nbody`` runs rebound's IAS15 and WHFast on the same particles (the
gravity-only scenes). docs/validation.md lists what each one checks.
"""

from .lagrangian1d import Lagrangian1D, evrard_shells
from .nbody import plummer_energy, rebound_run

__all__ = ["Lagrangian1D", "evrard_shells", "plummer_energy", "rebound_run"]
