"""Hydro codes: SPH (block time steps, limiter, prompt response), its kernels, EOS, source terms
(cooling, feedback) and NumPy twins."""

from .cooling import Cooling, CoolingTable
from .density import density_numpy, disph_numpy, force_numpy, limiter_numpy
from .eos import IdealGas, Isothermal
from .feedback import SupernovaFeedback
from .kernels import DEFAULT_NEIGHBOURS, KERNELS, kernel, kernel_native
from .sph import SPH, SPHCounters

__all__ = [
    "SPH",
    "SPHCounters",
    "KERNELS",
    "DEFAULT_NEIGHBOURS",
    "kernel",
    "kernel_native",
    "IdealGas",
    "Isothermal",
    "density_numpy",
    "disph_numpy",
    "force_numpy",
    "limiter_numpy",
    "Cooling",
    "CoolingTable",
    "SupernovaFeedback",
]
