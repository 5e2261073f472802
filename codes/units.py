"""Units at the boundary: N-body units (G = 1) and their converter to physical units.

Inside every code, quantities are plain float64 arrays in *code units*: N-body
units with G = 1 (Henon 1971; AMUSE's ``nbody_system``). A dimension is a triple
of exponents (mass, length, time). Users hand in and read out astropy
Quantities; the converter maps code units to physical ones and back. Nothing
inside a step touches astropy.

Three irreducible astropy units stand for the N-body base units, so a scene
that never needs physical units can still say what a number means::

    >>> from codes.units import nbody
    >>> (2.0 * nbody.length / nbody.time).unit
    Unit("nbody_length / nbody_time")
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import astropy.constants as const
import astropy.units as u
import numpy as np

from .errors import UnitError

__all__ = [
    "Dim",
    "MASS",
    "LENGTH",
    "TIME",
    "SPEED",
    "ACCELERATION",
    "ENERGY",
    "SPECIFIC_ENERGY",
    "DENSITY",
    "DIMENSIONLESS",
    "NBodyUnits",
    "nbody",
    "nbody_units",
    "to_code",
    "from_code",
]

Dim = tuple[int, int, int]
"""Exponents of (mass, length, time)."""

MASS: Dim = (1, 0, 0)
LENGTH: Dim = (0, 1, 0)
TIME: Dim = (0, 0, 1)
SPEED: Dim = (0, 1, -1)
ACCELERATION: Dim = (0, 1, -2)
ENERGY: Dim = (1, 2, -2)
SPECIFIC_ENERGY: Dim = (0, 2, -2)
DENSITY: Dim = (1, -3, 0)
DIMENSIONLESS: Dim = (0, 0, 0)

_nb_mass = u.def_unit("nbody_mass", doc="N-body mass unit (G = 1)")
_nb_length = u.def_unit("nbody_length", doc="N-body length unit (G = 1)")
_nb_time = u.def_unit("nbody_time", doc="N-body time unit (G = 1)")
nbody = SimpleNamespace(
    mass=_nb_mass,
    length=_nb_length,
    time=_nb_time,
    speed=_nb_length / _nb_time,
    acceleration=_nb_length / _nb_time**2,
    energy=_nb_mass * _nb_length**2 / _nb_time**2,
    specific_energy=_nb_length**2 / _nb_time**2,
    density=_nb_mass / _nb_length**3,
)
"""The N-body base units as astropy units (``nbody.mass``, ``nbody.length``, ...)."""

_NB_BASES = (_nb_mass, _nb_length, _nb_time)
_SI_BASES = (u.kg, u.m, u.s)
_DIM_NAMES = {
    MASS: "mass",
    LENGTH: "length",
    TIME: "time",
    SPEED: "speed",
    ACCELERATION: "acceleration",
    ENERGY: "energy",
    SPECIFIC_ENERGY: "specific energy",
    DENSITY: "mass density",
    DIMENSIONLESS: "dimensionless",
}


def dim_name(dim: Dim) -> str:
    """Human name of a dimension, e.g. ``speed`` or ``mass^1 length^-2``."""
    if dim in _DIM_NAMES:
        return _DIM_NAMES[dim]
    return " ".join(f"{n}^{e}" for n, e in zip(("mass", "length", "time"), dim) if e)


def nbody_unit(dim: Dim) -> u.UnitBase:
    """The N-body unit of a dimension."""
    return _nb_mass ** dim[0] * _nb_length ** dim[1] * _nb_time ** dim[2]


def _decompose(unit: u.UnitBase, field: str, dim: Dim) -> tuple[str, float, Dim]:
    """Split a unit into ('nbody'|'si', scale, dimension); refuse mixtures."""
    for kind, bases in (("nbody", _NB_BASES), ("si", _SI_BASES)):
        try:
            d = unit.decompose(bases=bases)
        except u.UnitsError:
            continue
        powers = dict(zip(d.bases, d.powers))
        got = tuple(int(round(float(powers.get(b, 0)))) for b in bases)
        return kind, float(d.scale), got
    raise UnitError(
        f"{field}: unit {unit} is neither physical (SI-convertible) nor N-body; expected {dim_name(dim)}"
    )


@dataclass(frozen=True)
class NBodyUnits:
    """Converter between N-body units (G = 1) and physical units.

    Made by :func:`nbody_units` from any two of mass, length, time, speed. The
    attributes hold the physical size of one code unit in SI, plus the units a
    user reads results in (``display``).
    """

    mass_si: float
    length_si: float
    time_si: float
    display: tuple[u.UnitBase, u.UnitBase, u.UnitBase, u.UnitBase]

    def scale_si(self, dim: Dim) -> float:
        """SI value of one code unit of dimension ``dim``."""
        return self.mass_si ** dim[0] * self.length_si ** dim[1] * self.time_si ** dim[2]

    def display_unit(self, dim: Dim) -> u.UnitBase:
        """The unit results of dimension ``dim`` are shown in (from the units the user gave)."""
        mass, length, time, speed = self.display
        if dim == SPEED:
            return speed
        if dim == SPECIFIC_ENERGY:
            return speed**2
        return mass ** dim[0] * length ** dim[1] * time ** dim[2]

    def __repr__(self) -> str:
        m, l, t, _ = self.display
        return (
            f"nbody_units(mass={(self.mass_si * u.kg).to(m):.6g}, "
            f"length={(self.length_si * u.m).to(l):.6g}, time={(self.time_si * u.s).to(t):.6g})"
        )

    @property
    def G(self) -> u.Quantity:
        """G in these units is 1 by construction; this returns the SI value used."""
        return self.length_si**3 / (self.mass_si * self.time_si**2) * u.m**3 / (u.kg * u.s**2)


def _positive_scalar(q, name: str, dim: Dim) -> tuple[float, u.UnitBase]:
    if not isinstance(q, u.Quantity):
        raise UnitError(f"nbody_units: {name} must be an astropy Quantity with units of {dim_name(dim)}")
    kind, scale, got = _decompose(q.unit, name, dim)
    if kind != "si" or got != dim:
        raise UnitError(f"nbody_units: {name} has unit {q.unit}; expected a physical {dim_name(dim)}")
    value = float(np.asarray(q.value)) * scale
    if not np.isfinite(value) or value <= 0:
        raise UnitError(f"nbody_units: {name} must be finite and positive, got {q}")
    return value, q.unit


def nbody_units(*, mass=None, length=None, time=None, speed=None) -> NBodyUnits:
    """Converter for N-body units with G = 1 from any two of mass, length, time, speed.

    >>> import astropy.units as u
    >>> conv = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)
    >>> round(float((conv.time_si * u.s).to(u.Myr).value), 3)
    4.714
    """
    given = {k: v for k, v in dict(mass=mass, length=length, time=time, speed=speed).items() if v is not None}
    if len(given) != 2:
        raise UnitError(
            f"nbody_units needs exactly two of mass, length, time, speed; got {sorted(given) or 'none'}"
        )
    dims = {"mass": MASS, "length": LENGTH, "time": TIME, "speed": SPEED}
    vals, units = {}, {}
    for k, q in given.items():
        vals[k], units[k] = _positive_scalar(q, k, dims[k])
    G = const.G.si.value
    M, L, T = vals.get("mass"), vals.get("length"), vals.get("time")
    V = vals.get("speed")
    # G M T^2 = L^3 and V = L / T close the system.
    if M is not None and L is not None:
        T = np.sqrt(L**3 / (G * M))
    elif M is not None and T is not None:
        L = np.cbrt(G * M * T**2)
    elif M is not None and V is not None:
        L = G * M / V**2
        T = L / V
    elif L is not None and T is not None:
        M = L**3 / (G * T**2)
    elif L is not None and V is not None:
        T = L / V
        M = L**3 / (G * T**2)
    else:  # time and speed
        L = V * T
        M = L**3 / (G * T**2)
    display = (
        units.get("mass", u.Msun),
        units.get("length", u.kpc if L > 1e15 else u.au),
        units.get("time", u.Myr if T > 3.15e10 else u.yr),
        units.get("speed", u.km / u.s),
    )
    return NBodyUnits(float(M), float(L), float(T), display)


def to_code(value, dim: Dim, converter: NBodyUnits | None, field: str) -> np.ndarray:
    """Float64 array in code units from a Quantity (physical or N-body) or a plain number.

    Plain numbers and arrays are taken as code (N-body) units already. A physical
    Quantity needs a converter; a Quantity of the wrong dimension is refused with
    a :class:`UnitError` naming the field.
    """
    if isinstance(value, u.Quantity):
        if value.dtype.kind == "c":  # numpy would drop the imaginary part with only a warning
            raise UnitError(f"{field}: got complex numbers; give real values")
        kind, scale, got = _decompose(value.unit, field, dim)
        if got != dim:
            raise UnitError(
                f"{field}: got {value.unit} ({dim_name(got)}); expected {dim_name(dim)}"
            )
        arr = np.asarray(value.value, dtype=np.float64) * scale
        if kind == "si":
            if converter is None:
                raise UnitError(
                    f"{field}: got physical units ({value.unit}) but no unit converter is set; "
                    "pass converter=nbody_units(...) or give the value in N-body units"
                )
            arr = arr / converter.scale_si(dim)
        return arr
    try:
        probe = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged lists, lists of Quantities
        raise UnitError(f"{field}: cannot read {type(value).__name__} as numbers ({exc})") from exc
    if probe.dtype.kind == "c":  # numpy would drop the imaginary part with only a warning
        raise UnitError(f"{field}: got complex numbers; give real values")
    if probe.dtype.kind in "USV":
        raise UnitError(f"{field}: got text {value!r}; give numbers (or a Quantity)")
    try:
        return np.asarray(probe, dtype=np.float64)
    except (TypeError, ValueError) as exc:  # objects
        raise UnitError(f"{field}: cannot read {type(value).__name__} as numbers ({exc})") from exc


def from_code(arr, dim: Dim, converter: NBodyUnits | None) -> u.Quantity:
    """Read-only Quantity from a code-unit array: N-body units without a converter (a
    zero-copy view), the converter's display units with one (a copy).

    Read-only either way, so ``p.position[0] = ...`` fails loudly instead of
    writing past validation (view) or into a temporary (copy): assign the whole
    field, ``p.position = new``, which validates and notifies the owning code."""
    arr = np.asarray(arr)
    if converter is None:
        q = u.Quantity(arr.view(), nbody_unit(dim), copy=False)
    else:
        unit = converter.display_unit(dim)
        factor = converter.scale_si(dim) / unit.si.scale if dim != DIMENSIONLESS else 1.0
        q = u.Quantity(arr * factor, unit)
    q.flags.writeable = False
    return q


def scale_between(src: NBodyUnits | None, dst: NBodyUnits | None, dim: Dim, what: str = "") -> float:
    """Factor that takes code units of ``src`` to code units of ``dst``."""
    if src is dst or dim == DIMENSIONLESS:
        return 1.0
    if src is None or dst is None:
        raise UnitError(
            f"{what or 'coupling'}: one side is in plain N-body units and the other has a physical "
            "converter; give both the same kind of units (converter=nbody_units(...))"
        )
    return src.scale_si(dim) / dst.scale_si(dim)
