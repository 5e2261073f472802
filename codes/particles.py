"""Particle sets: a structure of arrays with declared fields, as AMUSE users expect.

Every field is declared once (:data:`FIELDS`) with dtype, shape per particle,
physical dimension and doc; that one declaration drives validation, unit
conversion, ``repr`` and the docs. Storage is float64 (or int64) numpy arrays in
*code units*; ``p.raw(name)`` hands a code the live array, no copy. Attribute
access is the user layer::

    >>> import astropy.units as u
    >>> from codes import Particles, nbody_units
    >>> conv = nbody_units(mass=1 * u.Msun, length=1 * u.au)
    >>> p = Particles(2, converter=conv)
    >>> p.mass = [1.0, 1e-3] * u.Msun
    >>> p.position = [[0, 0, 0], [1, 0, 0]] * u.au
    >>> p.position[1].to(u.km).round(-3)
    <Quantity [1.49598e+08, 0.00000e+00, 0.00000e+00] km>

Subsets (``p[mask]``, ``p[indices]``, ``p[a:b]``) are views: writing through
them changes the parent, as in AMUSE. ``p1 + p2`` concatenates (a copy).
Channels copy named fields between two sets matched by particle ``id``,
converting units between their converters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParticleError
from .units import (
    DENSITY,
    DIMENSIONLESS,
    LENGTH,
    MASS,
    SPECIFIC_ENERGY,
    SPEED,
    Dim,
    NBodyUnits,
    dim_name,
    from_code,
    scale_between,
    to_code,
)

__all__ = ["FieldSpec", "FIELDS", "declare_field", "check_finite", "Particles", "ParticlesSubset", "Channel"]


@dataclass(frozen=True)
class FieldSpec:
    """Declaration of one particle field."""

    name: str
    dtype: type
    width: int  # 1 for (N,), 3 for (N, 3)
    dim: Dim
    doc: str
    default: float = 0.0
    non_negative: bool = False


FIELDS: dict[str, FieldSpec] = {}


def declare_field(name: str, dtype=np.float64, width: int = 1, dim: Dim = DIMENSIONLESS, doc: str = "",
                  default: float = 0.0, non_negative: bool = False) -> FieldSpec:
    """Declare a particle field once; every particle set can then carry it."""
    if name in FIELDS:
        raise ParticleError(f"particle field {name!r} is already declared")
    spec = FieldSpec(name, np.dtype(dtype).type, width, dim, doc, default, non_negative)
    FIELDS[name] = spec
    return spec


def check_finite(owner: str, **arrays) -> None:
    """Refuse the first non-finite value among the named per-particle arrays, naming field and particle."""
    for field, arr in arrays.items():
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.argwhere(bad)[0][0])
            raise ParticleError(f"{owner}: particle {i} has a non-finite {field}; every {field} must be finite")


declare_field("mass", dim=MASS, doc="particle mass", non_negative=True)
declare_field("position", width=3, dim=LENGTH, doc="position (x, y, z)")
declare_field("velocity", width=3, dim=SPEED, doc="velocity (vx, vy, vz)")
declare_field("id", dtype=np.int64, doc="unique particle key, kept through codes and channels", default=-1)
declare_field("u", dim=SPECIFIC_ENERGY, doc="specific internal energy of gas", non_negative=True)
declare_field("h", dim=LENGTH, doc="SPH smoothing length", non_negative=True)
declare_field("rho", dim=DENSITY, doc="mass density of gas", non_negative=True)
declare_field("eps", dim=LENGTH, doc="gravitational softening length of this particle (tree gravity)",
              non_negative=True)
declare_field("type", dtype=np.int64, doc="particle type (GADGET convention: 0 gas, 1 dark matter, 4 stars)")

CORE_FIELDS = ("mass", "position", "velocity", "id")
_next_key = [1]  # process-wide source of unique particle ids


def _new_ids(n: int) -> np.ndarray:
    start = _next_key[0]
    _next_key[0] += n
    return np.arange(start, start + n, dtype=np.int64)


def _coerce(spec: FieldSpec, value, n: int, converter, where: str) -> np.ndarray:
    """Validate ``value`` for field ``spec`` on ``n`` particles; return code-unit array (a copy)."""
    field = f"{where}.{spec.name}"
    if spec.dtype is np.int64:
        if hasattr(value, "unit"):
            raise ParticleError(f"{field} is an integer field without units; got a Quantity")
        arr = np.asarray(value)
        if arr.dtype.kind not in "iu" and not (arr.dtype.kind == "f" and np.all(arr == np.round(arr))):
            raise ParticleError(f"{field} must hold integers, got dtype {arr.dtype}")
        arr = arr.astype(np.int64)
    else:
        arr = to_code(value, spec.dim, converter, field)
        if arr.dtype.kind == "c":
            raise ParticleError(f"{field} must be real, got complex values")
    shape = (n,) if spec.width == 1 else (n, spec.width)
    try:
        arr = np.broadcast_to(arr, shape)
    except ValueError:
        raise ParticleError(
            f"{field}: got shape {np.shape(arr)}, expected {shape} "
            f"({'one value' if spec.width == 1 else f'{spec.width} components'} per particle)"
        ) from None
    if spec.dtype is np.float64:
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.argwhere(bad)[0][0])
            raise ParticleError(f"{field}: particle {i} has a non-finite value ({arr[i]}); all values must be finite")
    if spec.non_negative and (arr < 0).any():
        i = int(np.argmin(arr if spec.width == 1 else arr.min(axis=1)))
        raise ParticleError(f"{field}: particle {i} is negative ({arr[i]}); {dim_name(spec.dim)} must be >= 0")
    return np.array(arr, dtype=spec.dtype, copy=True)


class _ParticleView:
    """Shared user layer of :class:`Particles` and :class:`ParticlesSubset`."""

    _parent: "Particles"
    _index: np.ndarray | None

    def __len__(self) -> int:
        return self._parent._n if self._index is None else len(self._index)

    @property
    def converter(self) -> NBodyUnits | None:
        return self._parent._converter

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(self._parent._data)

    def raw(self, name: str) -> np.ndarray:
        """Field ``name`` in code units: the live array for a full set, a copy for a subset."""
        arr = self._parent._array(name)
        return arr if self._index is None else arr[self._index]

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        parent = object.__getattribute__(self, "_parent")
        if name not in parent._data:
            raise AttributeError(
                f"particles have no field {name!r}; present: {list(parent._data)}"
                + (f" (declared but absent: use add_field({name!r}))" if name in FIELDS else "")
            )
        spec = FIELDS[name]
        arr = self.raw(name)
        if spec.dtype is np.int64 or spec.dim == DIMENSIONLESS:
            return arr
        return from_code(arr, spec.dim, parent._converter)

    def __setattr__(self, name: str, value) -> None:
        if name.startswith("_"):
            object.__setattr__(self, name, value)
            return
        parent = self._parent
        if name not in parent._data:
            raise ParticleError(
                f"particles have no field {name!r}; present: {list(parent._data)}"
                + (f"; add it first with add_field({name!r})" if name in FIELDS else "")
            )
        if name == "id":
            raise ParticleError("id is the particle key and cannot be overwritten")
        arr = _coerce(FIELDS[name], value, len(self), parent._converter, "particles")
        target = parent._array(name)
        if self._index is None:
            target[...] = arr
        else:
            target[self._index] = arr
        parent._modified(name)

    def __getitem__(self, key) -> "ParticlesSubset":
        n = len(self)
        if isinstance(key, slice):
            idx = np.arange(n)[key]
        else:
            k = np.asarray(key)
            if k.dtype == bool:
                if k.shape != (n,):
                    raise ParticleError(f"boolean mask has shape {k.shape}, expected ({n},)")
                idx = np.flatnonzero(k)
            elif k.dtype.kind in "iu":
                idx = np.atleast_1d(k).astype(np.int64)
                if idx.size and (idx.min() < -n or idx.max() >= n):
                    raise ParticleError(f"particle index out of range for a set of {n}")
                idx = np.where(idx < 0, idx + n, idx)
            else:
                raise ParticleError(f"index particles with a mask, integer indices or a slice, not {k.dtype}")
        base = idx if self._index is None else self._index[idx]
        return ParticlesSubset(self._parent, base)

    def copy(self) -> "Particles":
        """An independent set with the same fields, values, ids and converter."""
        p = Particles(0, converter=self.converter)
        p._data = {k: np.array(self.raw(k), copy=True) for k in self.fields}
        p._n = len(self)
        return p

    def __add__(self, other: "_ParticleView") -> "Particles":
        return Particles.concatenate([self, other])

    def new_channel_to(self, other: "_ParticleView") -> "Channel":
        """A channel that copies fields from this set to ``other`` (AMUSE semantics)."""
        return Channel(self, other)

    def __repr__(self) -> str:
        kind = type(self).__name__
        return f"<{kind} n={len(self)} fields={list(self.fields)} converter={self.converter!r}>"


class Particles(_ParticleView):
    """A set of particles: structure of arrays with declared fields.

    ``Particles(n, converter=None, fields=("u", "h"), mass=..., position=...)``
    makes ``n`` particles with the core fields (mass, position, velocity, id),
    the extra declared ``fields``, and initial values given as Quantities (or
    plain numbers in code units). Values are validated before anything is
    stored.
    """

    def __init__(self, n: int = 0, *, converter: NBodyUnits | None = None, fields=(), **values):
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise ParticleError(f"particle count must be an integer >= 0, got {n!r}")
        if converter is not None and not isinstance(converter, NBodyUnits):
            raise ParticleError("converter must come from codes.units.nbody_units(...)")
        object.__setattr__(self, "_parent", self)
        object.__setattr__(self, "_index", None)
        object.__setattr__(self, "_converter", converter)
        object.__setattr__(self, "_listener", None)
        names = list(CORE_FIELDS) + [f for f in fields if f not in CORE_FIELDS]
        for f in list(names) + list(values):
            if f not in FIELDS:
                raise ParticleError(f"unknown particle field {f!r}; declared fields: {sorted(FIELDS)}")
        names += [f for f in values if f not in names]
        n = int(n)
        staged = {}
        for f in names:
            spec = FIELDS[f]
            if f == "id":
                staged[f] = _coerce(spec, values["id"], n, None, "particles") if "id" in values else _new_ids(n)
            elif f in values:
                staged[f] = _coerce(spec, values[f], n, converter, "particles")
            else:
                staged[f] = np.full((n,) if spec.width == 1 else (n, spec.width), spec.default, dtype=spec.dtype)
        if "id" in values and len(np.unique(staged["id"])) != n:
            raise ParticleError("particles.id: ids must be unique (they are the keys channels match by)")
        object.__setattr__(self, "_data", staged)
        object.__setattr__(self, "_n", n)

    # storage ---------------------------------------------------------------
    def _array(self, name: str) -> np.ndarray:
        return self._data[name]

    def _modified(self, name: str) -> None:
        if self._listener is not None:
            self._listener._particles_modified(name)

    def add_field(self, name: str) -> None:
        """Add a declared field (filled with its default) to this set."""
        if name not in FIELDS:
            raise ParticleError(f"unknown particle field {name!r}; declared fields: {sorted(FIELDS)}")
        if name in self._data:
            return
        spec = FIELDS[name]
        self._data[name] = np.full((self._n,) if spec.width == 1 else (self._n, spec.width), spec.default, dtype=spec.dtype)

    @classmethod
    def concatenate(cls, sets) -> "Particles":
        """One new set holding all of ``sets`` (in code units of the first set's converter)."""
        sets = list(sets)
        if not sets:
            raise ParticleError("concatenate needs at least one particle set")
        for s in sets:
            _require_set(s, "concatenate")
        conv = sets[0].converter
        names = []
        for s in sets:
            names += [f for f in s.fields if f not in names]
        out = cls(0, converter=conv, fields=[f for f in names if f not in CORE_FIELDS])
        data = {}
        for f in names:
            spec = FIELDS[f]
            parts = []
            for s in sets:
                if f in s.fields:
                    parts.append(s.raw(f) * scale_between(s.converter, conv, spec.dim, "concatenate")
                                 if spec.dtype is np.float64 else s.raw(f))
                else:
                    n = len(s)
                    parts.append(np.full((n,) if spec.width == 1 else (n, spec.width), spec.default, dtype=spec.dtype))
            data[f] = np.ascontiguousarray(np.concatenate(parts).astype(spec.dtype))
        ids = data["id"]
        if len(np.unique(ids)) != len(ids):
            raise ParticleError("concatenate: the sets share particle ids; copy() one of them first")
        out._data = data
        out._n = len(ids)
        return out

    def add_particles(self, other: _ParticleView) -> "ParticlesSubset":
        """Append copies of ``other`` (converted to this set's units); returns the new members."""
        _require_set(other, "add_particles")
        if self._listener is not None:
            return self._listener._add_particles(other)
        merged = Particles.concatenate([self, other])
        self._data = merged._data
        old, self._n = self._n, merged._n
        return self[old:]


def _require_set(value, where: str) -> None:
    if not isinstance(value, _ParticleView):
        raise ParticleError(f"{where}: expected a Particles set, got {type(value).__name__}; "
                            "build one with Particles(n, mass=..., position=..., velocity=...)")


class ParticlesSubset(_ParticleView):
    """A view of some particles of a parent set: reads gather, writes scatter."""

    def __init__(self, parent: Particles, index: np.ndarray):
        object.__setattr__(self, "_parent", parent)
        object.__setattr__(self, "_index", np.asarray(index, dtype=np.int64))


class Channel:
    """Copies fields from one particle set to another, matched by ``id``.

    Particles of the target whose id is in the source get the source's values,
    converted between the two sets' unit converters; the rest are untouched.
    """

    def __init__(self, source: _ParticleView, target: _ParticleView):
        self.source, self.target = source, target
        self._map = None

    def _mapping(self):
        sid, tid = self.source.raw("id"), self.target.raw("id")
        if self._map is not None:
            s_idx, t_idx = self._map
            if len(sid) == self._lens[0] and len(tid) == self._lens[1] and np.array_equal(sid[s_idx], tid[t_idx]):
                return self._map
        order = np.argsort(sid, kind="stable")
        pos = np.searchsorted(sid[order], tid)
        pos = np.minimum(pos, max(len(sid) - 1, 0))
        hit = (sid[order][pos] == tid) if len(sid) else np.zeros(len(tid), bool)
        if not hit.any():
            raise ParticleError("channel: the two particle sets have no particle id in common")
        self._map = (order[pos[hit]], np.flatnonzero(hit))
        self._lens = (len(sid), len(tid))
        return self._map

    def copy(self, attributes=None) -> None:
        """Copy ``attributes`` (default: every field both sets have, except id)."""
        names = [f for f in self.source.fields if f in self.target.fields and f != "id"] if attributes is None else list(attributes)
        for f in names:
            if f not in self.source.fields or f not in self.target.fields:
                raise ParticleError(f"channel.copy: field {f!r} is not present in both sets")
            if f == "id":
                raise ParticleError("channel.copy: id is the matching key and is not copied")
        s_idx, t_idx = self._mapping()
        tgt = self.target
        parent = tgt._parent
        t_full = t_idx if tgt._index is None else tgt._index[t_idx]
        for f in names:
            spec = FIELDS[f]
            vals = self.source.raw(f)[s_idx]
            if spec.dtype is np.float64:
                vals = vals * scale_between(self.source.converter, tgt.converter, spec.dim, f"channel.copy({f})")
            parent._array(f)[t_full] = vals
            parent._modified(f)

    def copy_attributes(self, attributes) -> None:
        """AMUSE spelling of :meth:`copy`."""
        self.copy(attributes)
