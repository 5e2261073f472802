"""Validation of array arguments at the code-unit entry points (kick, inject_energy, ...).

Bridges call these methods every step, so the checks are O(M) NumPy passes
over the M particles addressed; they turn malformed input into a
:class:`codes.errors.CodeError` naming the argument before anything changes.
"""

from __future__ import annotations

import astropy.units as u
import numpy as np

from .errors import ParameterError, ParticleError

__all__ = ["converter", "indices", "is_integer", "is_real_number", "numbers", "real_array", "real_scalar", "seed"]


def _as_array(where: str, name: str, value, error: type) -> np.ndarray:
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged lists, unconvertible objects
        raise error(f"{where}: {name} cannot be read as an array ({exc})") from None


def indices(where: str, idx, n: int, unique: bool = False) -> np.ndarray | None:
    """``idx`` as int64 positions into a set of ``n`` (None stays None: all particles)."""
    if idx is None:
        return None
    a = _as_array(where, "indices", idx, ParticleError)
    if a.size == 0 and a.ndim == 1 and a.dtype.kind in "biuf":  # [] is float64 to NumPy
        return np.empty(0, dtype=np.int64)
    if a.dtype.kind not in "iu" or a.ndim != 1:
        raise ParticleError(f"{where}: indices must be a 1-d integer array, got {a.dtype} with shape {a.shape}")
    a = a.astype(np.int64, copy=False)
    if a.size and (a.min() < 0 or a.max() >= n):
        raise ParticleError(f"{where}: index out of range 0..{n - 1} (got {int(a.min())}..{int(a.max())})")
    if unique and len(np.unique(a)) != len(a):
        raise ParticleError(f"{where}: indices must be unique")
    return a


def real_array(where: str, name: str, value, shape: tuple, broadcast: bool = False, allow_inf: bool = False,
               error: type = ParticleError) -> np.ndarray:
    """``value`` as a finite (or, with ``allow_inf``, non-NaN) float64 array of ``shape``
    (or broadcast to it when ``broadcast``). Values are code units: Quantities are refused."""
    if isinstance(value, u.Quantity):
        raise error(f"{where}: {name} is a Quantity ({value.unit}); this entry point takes code units")
    a = _as_array(where, name, value, error)
    if a.dtype.kind not in "biuf":
        raise error(f"{where}: {name} must be real numbers, got {a.dtype}")
    a = a.astype(np.float64, copy=False)
    if broadcast:
        try:
            a = np.broadcast_to(a, shape)
        except ValueError:
            raise error(f"{where}: {name} has shape {a.shape}, which does not broadcast to {shape}") from None
    elif a.shape != shape:
        raise error(f"{where}: {name} has shape {a.shape}, expected {shape}")
    if np.isnan(a).any() if allow_inf else not np.isfinite(a).all():
        raise error(f"{where}: {name} must be {'a number (not NaN)' if allow_inf else 'finite'}")
    return a


def numbers(where: str, name: str, value, error: type = ParameterError) -> np.ndarray:
    """``value`` (a number or an array of them, no units) as float64; text, objects and complex are refused."""
    a = _as_array(where, name, value, error)
    if a.dtype.kind not in "biuf":
        raise error(f"{where}: {name} must be real numbers, got {type(value).__name__} {value!r:.60}")
    return a.astype(np.float64, copy=False)


def is_integer(value) -> bool:
    """A Python or NumPy integer (bools are not)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real_number(value) -> bool:
    """One real number: a Python or NumPy int or float, or a 0-d array of one (bools, text and
    Quantities are not)."""
    if isinstance(value, (bool, np.bool_)) or isinstance(value, u.Quantity):
        return False
    if isinstance(value, (int, float, np.integer, np.floating)):
        return True
    return isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf"


def real_scalar(where: str, name: str, value, error: type = ParameterError) -> float:
    """``value`` as one finite float (bools and text are refused)."""
    if not is_real_number(value):
        raise error(f"{where}: {name} must be one real number, got {type(value).__name__} {value!r:.60}")
    if not np.isfinite(value):
        raise error(f"{where}: {name} must be finite, got {value}")
    return float(value)


def converter(where: str, value, error: type = ParameterError):
    """``value`` if it is None or a :class:`codes.units.NBodyUnits`."""
    from .units import NBodyUnits

    if value is not None and not isinstance(value, NBodyUnits):
        raise error(f"{where}: converter must come from codes.units.nbody_units(...), got {type(value).__name__}")
    return value


def seed(where: str, value, error: type = ParameterError):
    """A seed for numpy.random.default_rng: None or an integer >= 0."""
    if value is not None and not (is_integer(value) and value >= 0):
        raise error(f"{where}: seed must be an integer >= 0 (or None), got {value!r}")
    return value
