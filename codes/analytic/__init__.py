"""Exact solutions the hydro tests (and scenes) compare against."""

from .riemann import RiemannSolution, riemann
from .sedov import SedovSolution, sedov

__all__ = ["riemann", "RiemannSolution", "sedov", "SedovSolution"]
