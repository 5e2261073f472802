"""The protocols every code satisfies, the typed exceptions, and code parameters.

Two layers, one object (docs/architecture.md):

* the **user layer** speaks astropy Quantities and AMUSE names:
  ``particles``, ``model_time``, ``evolve_model(t_end)``, ``kinetic_energy``,
  ``potential_energy``, ``get_gravity_at_point(eps, x, y, z)``,
  ``get_potential_at_point(eps, x, y, z)``, ``parameters``, ``stop()``;
* the **array layer** speaks float64 arrays in the code's own code units and is
  what the bridge and FAST call: ``time``, ``evolve(t_end)``, ``positions``,
  ``velocities``, ``masses``, ``kick(indices, dv)``, ``field_at(points)``,
  ``self_field(targets)``, ``kinetic()``, ``potential()``.

:class:`Code` implements the user layer once on top of the array layer, so a
backend writes only the array layer. The bridge checks conformance with
``isinstance`` against the abstract classes when a system is added (no silent
duck typing).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

import numpy as np

from . import checks
from .errors import CodeError, ParameterError, ParticleError, StateError, TimeError, UnitError
from .units import (
    ACCELERATION,
    ENERGY,
    LENGTH,
    SPECIFIC_ENERGY,
    TIME,
    NBodyUnits,
    dim_name,
    from_code,
    to_code,
)

__all__ = [
    "CodeError",
    "UnitError",
    "ParameterError",
    "ParticleError",
    "TimeError",
    "StateError",
    "Field",
    "Parameter",
    "Parameters",
    "System",
    "GravityField",
    "Code",
    "GravityCode",
    "HydroCode",
    "BlockStepGravity",
    "BlockStepHydro",
    "check_target_time",
    "model_target_time",
    "CouplerEnergies",
]


class Field(NamedTuple):
    """Gravitational field at a set of points, in code units."""

    acceleration: np.ndarray  # (M, 3)
    potential: np.ndarray  # (M,)


# --------------------------------------------------------------------------- parameters


@dataclass
class Parameter:
    """One declared parameter: name, physical dimension (None for pure numbers or
    choices), default, doc and a check that returns an error text or None."""

    name: str
    default: Any
    doc: str
    dim: tuple[int, int, int] | None = None
    check: Callable[[Any], str | None] | None = None
    choices: tuple[str, ...] | None = None


class Parameters:
    """Named, documented, validated parameters of one code (AMUSE's ``code.parameters``).

    Values with a dimension are stored in code units; set them as Quantities
    (converted with the code's converter) or as plain numbers in code units.
    A wrong name, dimension or range raises before anything changes.
    """

    def __init__(self, owner: str, declared: list[Parameter], converter, values: dict):
        object.__setattr__(self, "_owner", owner)
        object.__setattr__(self, "_decl", {p.name: p for p in declared})
        object.__setattr__(self, "_converter", converter)
        object.__setattr__(self, "_values", {})
        unknown = set(values) - set(self._decl)
        if unknown:
            raise ParameterError(
                f"{owner}: unknown parameter(s) {sorted(unknown)}; known: {sorted(self._decl)}"
            )
        staged = {}
        for p in declared:
            staged[p.name] = self._coerce(p, values.get(p.name, p.default))
        self._values.update(staged)

    def _coerce(self, p: Parameter, value):
        if value is None:
            if p.default is not None:
                raise ParameterError(f"{self._owner}.parameters.{p.name} cannot be None (default {p.default!r})")
            return None
        if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
            value = value.item()  # a 0-d array is its number
        if p.choices is not None:
            if value not in p.choices:
                raise ParameterError(
                    f"{self._owner}.parameters.{p.name} = {value!r}: choose one of {list(p.choices)}"
                )
        elif p.dim is not None:
            arr = to_code(value, p.dim, self._converter, f"{self._owner}.parameters.{p.name}")
            if arr.shape != ():
                raise ParameterError(f"{self._owner}.parameters.{p.name} must be a scalar {dim_name(p.dim)}")
            value = float(arr)
            if not np.isfinite(value):
                raise ParameterError(f"{self._owner}.parameters.{p.name} must be finite, got {value}")
        elif isinstance(p.default, float) and not (checks.is_real_number(value) and np.isfinite(value)):
            raise ParameterError(f"{self._owner}.parameters.{p.name} = {value!r}: must be a finite real number")
        elif type(p.default) is int and isinstance(value, (bool, np.bool_)):
            raise ParameterError(f"{self._owner}.parameters.{p.name} = {value!r}: must be an integer, not a bool")
        if p.check is not None:
            err = p.check(value)
            if err:
                raise ParameterError(f"{self._owner}.parameters.{p.name} = {value!r}: {err}")
        return value

    def __getattr__(self, name):
        try:
            return self._values[name]
        except KeyError:
            raise ParameterError(
                f"{self._owner} has no parameter {name!r}; known: {sorted(self._decl)}"
            ) from None

    def __setattr__(self, name, value):
        if name not in self._decl:
            raise ParameterError(f"{self._owner} has no parameter {name!r}; known: {sorted(self._decl)}")
        self._values[name] = self._coerce(self._decl[name], value)

    def quantity(self, name):
        """The parameter as a Quantity in user units."""

        p = self._decl[name]
        v = self._values[name]
        return v if (p.dim is None or v is None) else from_code(v, p.dim, self._converter)

    def declared(self) -> list[Parameter]:
        return list(self._decl.values())

    def __iter__(self):
        return iter(self._values.items())

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={self.quantity(k)!r}" for k in self._values)
        return f"<{self._owner} parameters: {body}>"


def positive(v) -> str | None:
    return None if v > 0 else "must be > 0"


def non_negative(v) -> str | None:
    return None if v >= 0 else "must be >= 0"


def non_negative_int(v) -> str | None:
    return None if isinstance(v, (int, np.integer)) and v >= 0 else "must be an integer >= 0"


# --------------------------------------------------------------------------- protocols


class System(abc.ABC):
    """Something the bridge can kick and evolve (array layer, code units)."""

    converter = None

    @property
    @abc.abstractmethod
    def time(self) -> float:
        """Current model time in code units."""

    @abc.abstractmethod
    def evolve(self, t_end: float) -> None:
        """Advance to exactly ``t_end`` (code units); afterwards ``time == t_end``."""

    @property
    @abc.abstractmethod
    def positions(self) -> np.ndarray:
        """(N, 3) positions in code units (a live view where the code allows it)."""

    @property
    @abc.abstractmethod
    def velocities(self) -> np.ndarray:
        """(N, 3) velocities in code units."""

    @property
    @abc.abstractmethod
    def masses(self) -> np.ndarray:
        """(N,) masses in code units."""

    @abc.abstractmethod
    def kick(self, indices: np.ndarray | None, dv: np.ndarray) -> None:
        """Add ``dv`` (M, 3) to the velocities of ``indices`` (None: all particles)."""

    @abc.abstractmethod
    def kinetic(self) -> float:
        """Kinetic energy in code units."""

    def potential(self) -> float:
        """Self-gravity potential energy in code units; 0 for a system without self-gravity.

        Gravity codes must override this (it is abstract on :class:`GravityCode`)."""
        return 0.0


class GravityField(abc.ABC):
    """A source of gravity the bridge can evaluate at any points (array layer)."""

    converter = None

    @abc.abstractmethod
    def field_at(self, points: np.ndarray) -> Field:
        """Acceleration and potential of all of this code's particles at ``points`` (M, 3)."""


@dataclass
class _Counters:
    evaluations: int = 0
    interactions: int = 0
    steps: int = 0
    particle_steps: int = 0
    seconds_force: float = 0.0


class Code(abc.ABC):
    """Shared user layer of every code: parameters, lifecycle, Quantity I/O."""

    name: str = "code"
    declared_parameters: list[Parameter] = []

    def __init__(self, converter=None, **parameters):
        if converter is not None and not isinstance(converter, NBodyUnits):
            raise UnitError(
                f"{self.name}: converter must come from codes.units.nbody_units(...), got {type(converter).__name__}"
            )
        self.converter = converter
        self.parameters = Parameters(self.name, self.declared_parameters, converter, parameters)
        self.counters = _Counters()
        self._stopped = False

    # lifecycle ------------------------------------------------------------
    @property
    def stopped(self) -> bool:
        """True once :meth:`stop` was called (every later call raises StateError)."""
        return self._stopped

    def _check_running(self):
        if self._stopped:
            raise StateError(f"{self.name} was stopped; make a new code to continue")

    def stop(self) -> None:
        """Release the code's resources; every later call raises StateError."""
        self._stopped = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    # user layer ----------------------------------------------------------
    @property
    def model_time(self):

        return from_code(self.time, TIME, self.converter)

    def evolve_model(self, t_end) -> None:
        """Advance to exactly ``t_end`` (Quantity, or a number in code units)."""

        self._check_running()
        self.evolve(model_target_time(self.name, t_end, self.converter, self.time))

    @property
    def kinetic_energy(self):

        return from_code(self.kinetic(), ENERGY, self.converter)


# A requested time this close to model_time is model_time after a unit round
# trip (to_code(from_code(t)) may move it an ulp or two), not a request to move.
_ROUNDTRIP_REL = 1e-12


def check_target_time(name: str, t, now: float, snap: bool = False) -> float:
    """The time to evolve to: a finite real number of code units, not before ``now``.

    Every ``evolve`` (the code-unit entry point that bridges call, on exact tick
    grids) starts with this, so a NaN, a string or a Quantity is refused before
    a code is touched (rebound would spin forever on NaN). With ``snap``
    (``evolve_model``, after a unit conversion) round-trip noise snaps to ``now``;
    without it a step of one tick, however short, is a step.
    """
    if not checks.is_real_number(t):
        raise TimeError(f"{name}: t_end must be a real number in code units, got {type(t).__name__} {t!r} "
                        "(pass Quantities to evolve_model)")
    t = float(t)
    if not np.isfinite(t):
        raise TimeError(f"{name}: t_end must be finite, got {t}")
    if snap and abs(t - now) <= _ROUNDTRIP_REL * max(1.0, abs(now)):
        return now
    if t < now:
        raise TimeError(f"{name}: t_end = {t} is earlier than model_time = {now}; codes do not run backwards")
    return t


def model_target_time(name: str, t_end, converter, now: float) -> float:
    """``evolve_model``'s t_end (a Quantity, or a number in code units) as a checked code-unit time."""
    t = to_code(t_end, TIME, converter, f"{name}.evolve_model(t_end)")
    if t.shape != ():
        raise TimeError(f"{name}.evolve_model: t_end must be one time, got shape {t.shape}")
    return check_target_time(name, float(t), now, snap=True)


class GravityCode(Code, System, GravityField):
    """A self-gravitating particle code: a system and a field (docs/architecture.md)."""

    @abc.abstractmethod
    def potential(self) -> float:
        """Self-gravity potential energy W of the code's particles, code units."""

    @abc.abstractmethod
    def self_field(self, targets: np.ndarray | None = None) -> Field:
        """Field at the code's own particles ``targets`` (indices; None: all), self term excluded."""

    @property
    def potential_energy(self):

        return from_code(self.potential(), ENERGY, self.converter)

    def _points_from_user(self, eps, x, y, z):

        cols = [to_code(c, LENGTH, self.converter, f"{self.name}.get_gravity_at_point({n})")
                for c, n in ((x, "x"), (y, "y"), (z, "z"))]
        pts = np.ascontiguousarray(np.stack(np.broadcast_arrays(*[np.atleast_1d(c) for c in cols]), axis=1))
        if not np.isfinite(pts).all():
            raise ParticleError(f"{self.name}.get_gravity_at_point: x, y, z must be finite")
        if eps is not None:
            e = to_code(eps, LENGTH, self.converter, f"{self.name}.get_gravity_at_point(eps)")
            if not np.allclose(e, self.parameters.epsilon, rtol=_ROUNDTRIP_REL, atol=0.0):
                raise ParameterError(
                    f"{self.name}.get_gravity_at_point(eps): this code softens every interaction with its "
                    f"parameter epsilon = {self.parameters.epsilon} (code units); per-point eps differs. "
                    "Set code.parameters.epsilon instead, or pass eps=None"
                )
        return pts

    def get_gravity_at_point(self, eps, x, y, z):
        """AMUSE form: (ax, ay, az) Quantities at points (x, y, z)."""

        self._check_running()
        acc = self.field_at(self._points_from_user(eps, x, y, z)).acceleration
        return tuple(from_code(np.ascontiguousarray(acc[:, k]), ACCELERATION, self.converter) for k in range(3))

    def get_potential_at_point(self, eps, x, y, z):
        """AMUSE form: potential (a Quantity) at points (x, y, z)."""

        self._check_running()
        return from_code(self.field_at(self._points_from_user(eps, x, y, z)).potential, SPECIFIC_ENERGY, self.converter)


class HydroCode(Code, System):
    """A gas code run by FAST as the inner integrator (filled in by the SPH issue).

    Beyond :class:`System`: ``thermal()`` energy, ``kick(indices, dv)`` only on
    particles synchronised at ``time`` (else :class:`StateError`), predicted
    positions of all particles, per-particle step ceilings and
    ``inject_energy(indices, du)``.
    """

    @abc.abstractmethod
    def thermal(self) -> float:
        """Thermal energy sum m u in code units."""

    @abc.abstractmethod
    def inject_energy(self, indices: np.ndarray, du: np.ndarray) -> None:
        """Add specific energy ``du`` to ``indices`` with the limiter and prompt response."""

    @property
    def thermal_energy(self):

        return from_code(self.thermal(), ENERGY, self.converter)


class CouplerEnergies:
    """The user layer's energies of a coupler (Bridge, FAST) from its array layer's kinetic() and potential()."""

    converter = None

    @property
    def kinetic_energy(self):
        return from_code(self.kinetic(), ENERGY, self.converter)

    @property
    def potential_energy(self):
        return from_code(self.potential(), ENERGY, self.converter)


# --------------------------------------------------------------------------- coupling protocols
# What a code must offer to be driven by FAST (bridge/fast.py), which uses
# nothing else of it. Both sit on the integer timeline of codes/timeline.py.


class BlockStepGravity(GravityCode):
    """A gravity code FAST can drive: the field of all its sources at a subset of targets.

    FAST hands it every particle of every system once (:meth:`add_sources`)
    and then asks, at each gravity step end, for the accelerations of the
    gravity-active particles only, with all sources at the positions they
    have at that moment (the hydro code's predicted, mid-step ones included).
    Work counters: ``counters.evaluations``, ``counters.interactions``,
    ``counters.seconds_force`` (cumulative).
    """

    @abc.abstractmethod
    def accelerations(self, targets: np.ndarray | None = None, positions: np.ndarray | None = None) -> Field:
        """Field of all sources at sources ``targets`` (None: all), self term excluded.

        ``positions`` (N, 3): where every source is for this evaluation (the
        stored particles are not moved); None: the stored positions."""

    @abc.abstractmethod
    def softening(self, targets: np.ndarray) -> np.ndarray | float:
        """Softening length of each of ``targets`` (or one number for all): the step criterion's eps."""

    def add_sources(self, mass: np.ndarray, position: np.ndarray) -> None:
        """Add point sources (code units); FAST calls it once, on an empty code."""
        from .particles import Particles

        self.particles.add_particles(Particles(len(mass), converter=self.converter, mass=mass, position=position))

    def move_sources(self, position: np.ndarray) -> None:
        """Put every source at ``position`` (N, 3) (code units), e.g. before :meth:`field_at` at a sync time."""
        self.particles.raw("position")[...] = position
        self._particles_modified("position")


class BlockStepHydro(HydroCode):
    """A hydro code FAST can drive as its inner integrator: individual block steps on FAST's timeline.

    The hydro code owns its hydro steps (levels, the CFL and limiter rules)
    and sub-cycles inside ``evolve(t)`` with no gravity term (the drift and
    hydro-kick phases); FAST owns the gravity kicks, which ``kick`` applies
    only to particles whose step starts at ``time`` (else StateError).
    Ledgers ``injected_energy`` and ``radiated_energy`` (code units) book the
    energy sources add and cooling removes.
    """

    injected_energy: float = 0.0
    radiated_energy: float = 0.0

    @abc.abstractmethod
    def adopt_timeline(self, origin: float, dt_max: float, max_level: int) -> None:
        """From ``time`` on, step boundaries are ``origin + k dt_max / 2**max_level`` (the coupler's ladder).

        Allowed before the start, or when every particle is synchronised at
        ``time == origin``; each particle keeps its level."""

    @property
    @abc.abstractmethod
    def levels(self) -> np.ndarray:
        """Hydro level of each particle (step dt_max / 2**level); a copy."""

    @property
    @abc.abstractmethod
    def synchronised(self) -> np.ndarray:
        """True where a particle's step starts at ``time`` (it may be kicked)."""

    @abc.abstractmethod
    def set_step_ceiling(self, indices: np.ndarray, dt: np.ndarray) -> None:
        """Longest hydro step allowed for ``indices`` from now on (code units; np.inf: none).

        A synchronised particle takes it at once, one mid-step is woken at
        the next tick the ceiling allows (codes.timeline.wake_tick)."""

    @abc.abstractmethod
    def set_velocity_prediction(self, indices: np.ndarray, acc: np.ndarray, t_ref: np.ndarray) -> None:
        """An outside acceleration used only to predict velocities: terms see v + acc (t - t_ref)."""

    @abc.abstractmethod
    def predicted_positions(self) -> np.ndarray:
        """A copy of every particle's position at ``time`` (mid-step ones predicted)."""
