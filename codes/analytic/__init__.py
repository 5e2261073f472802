"""Exact solutions the hydro tests (and scenes) compare against."""

from .gresho import gresho_pressure, gresho_velocity
from .kelvin_helmholtz import growth_rate, mcnally_profile, mode_amplitude
from .riemann import RiemannSolution, riemann
from .sedov import SedovSolution, sedov

__all__ = ["riemann", "RiemannSolution", "sedov", "SedovSolution", "gresho_velocity", "gresho_pressure",
           "growth_rate", "mcnally_profile", "mode_amplitude"]
