"""SPH smoothing kernels in 3D: NumPy reference of the C++ kernels (codes/_native/src/sph.cpp).

Every kernel is written with its support radius ``H`` (= 2h, the convention of
this package for all kernels, so "within 2h" means "inside the kernel"):

    W(r, H) = sigma / H^3 * w(r / H),   w(q) = 0 for q >= 1,

with the shapes and 3D normalisations of Dehnen & Aly (2012, MNRAS 425, 1068,
Table 1):

==============  ===============================  ==============  =================
name            w(q)                             sigma (3D)      default neighbours
==============  ===============================  ==============  =================
``cubic``       M4 spline: 1 - 6q^2 + 6q^3       8 / pi          58
                (q < 1/2), 2 (1 - q)^3
``wendland_c2`` (1 - q)^4 (1 + 4q)               21 / (2 pi)     100
``wendland_c4`` (1 - q)^6 (1 + 6q + 35/3 q^2)    495 / (32 pi)   200
==============  ===============================  ==============  =================

The neighbour numbers are (4 pi / 3) H^3 n: 58 for the cubic spline is
h = 1.2 (m / rho)^(1/3); 100 and 200 for the Wendland kernels are in the ranges
Dehnen & Aly recommend (their sec. 5), where those kernels are free of the
pairing instability.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["KERNELS", "DEFAULT_NEIGHBOURS", "kernel_code", "sigma", "w_shape", "kernel", "kernel_native"]

KERNELS = ("cubic", "wendland_c2", "wendland_c4")
DEFAULT_NEIGHBOURS = {"cubic": 58.0, "wendland_c2": 100.0, "wendland_c4": 200.0}
_SIGMA = {"cubic": 8.0 / np.pi, "wendland_c2": 21.0 / (2.0 * np.pi), "wendland_c4": 495.0 / (32.0 * np.pi)}


def kernel_code(name: str) -> int:
    """The integer the C++ side uses for kernel ``name``."""
    try:
        return KERNELS.index(name)
    except ValueError:
        raise ParameterError(f"kernel must be one of {list(KERNELS)}, got {name!r}") from None


def sigma(name: str) -> float:
    """3D normalisation of W = sigma / H^3 w(r/H)."""
    kernel_code(name)
    return _SIGMA[name]


def w_shape(name: str, q) -> tuple[np.ndarray, np.ndarray]:
    """w(q) and dw/dq (zero for q >= 1)."""
    kernel_code(name)
    q = np.asarray(q, dtype=np.float64)
    inside = q < 1.0
    qq = np.where(inside, q, 0.0)
    t = 1.0 - qq
    if name == "cubic":
        lo = qq < 0.5
        w = np.where(lo, 1.0 - 6.0 * qq**2 + 6.0 * qq**3, 2.0 * t**3)
        dw = np.where(lo, -12.0 * qq + 18.0 * qq**2, -6.0 * t**2)
    elif name == "wendland_c2":
        w = t**4 * (1.0 + 4.0 * qq)
        dw = -20.0 * qq * t**3
    else:
        w = t**6 * (1.0 + 6.0 * qq + 35.0 / 3.0 * qq**2)
        dw = -56.0 / 3.0 * qq * t**5 * (1.0 + 5.0 * qq)
    return np.where(inside, w, 0.0), np.where(inside, dw, 0.0)


def kernel(name: str, r, H) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """W(r, H), dW/dr and dW/dH (broadcasting r against H)."""
    r, H = np.broadcast_arrays(np.asarray(r, dtype=np.float64), np.asarray(H, dtype=np.float64))
    q = r / H
    w, dw = w_shape(name, q)
    s = sigma(name)
    return s * w / H**3, s * dw / H**4, -s * (3.0 * w + q * dw) / H**4


def kernel_native(name: str, r, H: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same three values from the C++ kernel (for the agreement tests)."""
    from .._native import _core

    r = np.ascontiguousarray(r, dtype=np.float64)
    w, dwdr, dwdH = np.empty_like(r), np.empty_like(r), np.empty_like(r)
    _core.sph_kernel_eval(kernel_code(name), r, float(H), w, dwdr, dwdH)
    return w, dwdr, dwdH
