"""The AMUSE-style Bridge: global-step kick-drift-kick coupling of independent codes.

For systems A, B, ... with partner sets, one bridge step of length dt is
(Fujii et al. 2007, PASJ 59, 1095, eq. 13; AMUSE ``bridge.py``)

    K(dt/2)  E_A(dt) E_B(dt) ...  K(dt/2)

where K kicks every system by the field of its partners at the current
positions and E_s evolves system s alone with its own integrator, ending
exactly at the step's end. The closing kick of one step and the opening kick
of the next act at the same positions, so they are fused into one field
evaluation and one kick. Step ends come from the integer timeline
(:class:`codes.timeline.Timeline`): ``origin + k dt``, then the requested end
exactly.

A Bridge is itself a :class:`System` (it can be kicked and evolved) and a
:class:`GravityField` (the sum of its members' fields), so bridges nest.
Systems may use different unit converters; the bridge works in its own code
units (``converter``, default: the first system's) and rescales at the
boundary by scalar factors.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import astropy.units as u
import numpy as np

from codes import checks
from codes.errors import ParameterError, ParticleError, StateError, TimeError, UnitError
from codes.interface import Code, CouplerEnergies, Field, GravityField, System, check_target_time, model_target_time
from codes.timeline import Timeline
from codes.units import (
    ACCELERATION,
    ENERGY,
    LENGTH,
    MASS,
    SPECIFIC_ENERGY,
    SPEED,
    TIME,
    NBodyUnits,
    from_code,
    scale_between,
    to_code,
)

from .diagnostics import EnergyReport

__all__ = ["Bridge"]

# Two systems' clocks agree when they differ by less than this fraction of
# max(1, |t|): conversion between converters costs a few ulps, no more.
_CLOCK_TOL = 1e-12


@dataclass
class _Member:
    system: System
    partners: tuple
    label: str
    L: float  # length: system code units -> bridge code units
    V: float  # speed
    T: float  # time
    A: float  # acceleration
    E: float  # energy
    M: float  # mass
    P: float  # potential (specific energy)
    partner_scales: tuple = ()  # (L, A, P) of each partner, computed once at add_system


def _is_physical(value) -> bool:
    return isinstance(value, u.Quantity) and value.unit.is_equivalent(u.s)


class Bridge(CouplerEnergies, System, GravityField):
    """Couple systems by kicks from their partners' fields on one global step.

    >>> b = Bridge(timestep=0.01)                       # doctest: +SKIP
    >>> b.add_system(cluster, (galaxy,))                # cluster feels the galaxy
    >>> b.add_system(galaxy)                            # galaxy evolves on its own
    >>> b.evolve_model(1.0)
    """

    name = "bridge"

    def __init__(self, timestep=None, converter: NBodyUnits | None = None):
        if converter is not None and not isinstance(converter, NBodyUnits):
            raise UnitError("Bridge: converter must come from codes.units.nbody_units(...)")
        self.converter = converter
        self._members: list[_Member] = []
        self._t = 0.0
        self._dt = None
        self._origin = 0.0
        self._kick_work: dict[str, float] = {}
        self._dt_pending = None
        self.counters = {"steps": 0, "field_evaluations": 0, "seconds_kick": 0.0, "seconds_evolve": 0.0}
        if timestep is not None:
            self.timestep = timestep

    # configuration --------------------------------------------------------------
    @property
    def timestep(self):
        if self._dt is None:
            return self._dt_pending
        return from_code(self._dt, TIME, self.converter)

    @timestep.setter
    def timestep(self, value) -> None:
        if self.converter is None and not self._members and _is_physical(value):
            self._dt_pending = value  # converted once the first system brings its converter
            return
        dt = to_code(value, TIME, self.converter, "Bridge.timestep")
        if dt.shape != () or not np.isfinite(dt) or dt <= 0:
            raise ParameterError(f"Bridge.timestep must be one finite time > 0, got {value!r}")
        self._dt = float(dt)
        self._dt_pending = None
        self._origin = self._t

    def add_system(self, system: System, partners=(), do_sync: bool = True) -> None:
        """Add ``system``, kicked by the fields of ``partners`` (each a GravityField).

        One-way coupling: list B as a partner of A only. Two-way: list each as
        the other's partner. ``do_sync`` is accepted for AMUSE compatibility;
        every system here is synchronised at each bridge step.
        """
        if not isinstance(system, System):
            raise TypeError(f"Bridge.add_system: {type(system).__name__} is not a codes.interface.System")
        if system is self or any(m.system is system for m in self._members):
            raise ValueError(f"Bridge.add_system: {self._label(system)} is already in this bridge")
        partners = tuple(partners)
        for p in partners:
            if not isinstance(p, GravityField):
                raise TypeError(f"Bridge.add_system: partner {type(p).__name__} is not a codes.interface.GravityField")
            if p is system:
                raise ValueError("Bridge.add_system: a system is not its own partner (its self-gravity is its own)")
        first = not self._members
        converter = system.converter if (first and self.converter is None) else self.converter
        # every check runs against the would-be state; nothing is assigned until all pass
        saved = self.converter
        self.converter = converter
        try:
            member = self._member(system, partners)
            t_sys = system.time * member.T
            if not first and abs(t_sys - self._t) > _CLOCK_TOL * max(1.0, abs(self._t)):
                raise TimeError(f"Bridge.add_system: {member.label} is at t = {t_sys}, the bridge at t = {self._t}")
            member.partner_scales = tuple(  # the partners' units must be convertible too
                (sc[0], sc[3], sc[6]) for sc in (self._scales(p.converter, f"partner of {member.label}") for p in partners))
            dt = None
            if self._dt_pending is not None:
                dt = to_code(self._dt_pending, TIME, converter, "Bridge.timestep")
        except Exception:
            self.converter = saved
            raise
        if first:
            self._t = self._origin = t_sys
        self._members.append(member)
        self._kick_work[member.label] = 0.0
        if dt is not None:
            self.timestep = float(dt)

    def _scales(self, conv, what):
        def s(dim):
            return scale_between(conv, self.converter, dim, f"Bridge ({what})")
        return s(LENGTH), s(SPEED), s(TIME), s(ACCELERATION), s(ENERGY), s(MASS), s(SPECIFIC_ENERGY)

    def _label(self, system) -> str:
        base = getattr(system, "name", type(system).__name__)
        taken = {m.label for m in self._members}
        label, k = base, 1
        while label in taken:
            k += 1
            label = f"{base}{k}"
        return label

    def _member(self, system, partners) -> _Member:
        return _Member(system, partners, self._label(system), *self._scales(system.converter, type(system).__name__))

    @property
    def systems(self) -> list[System]:
        return [m.system for m in self._members]

    # coupling ------------------------------------------------------------------
    def _partner_field(self, partner, scales, points_bridge: np.ndarray) -> np.ndarray:
        L, A, _ = scales
        f = partner.field_at(np.ascontiguousarray(points_bridge / L) if L != 1.0 else points_bridge)
        self.counters["field_evaluations"] += 1
        return f.acceleration * A if A != 1.0 else f.acceleration

    def _accelerations(self) -> list[np.ndarray | None]:
        """Acceleration on each member from its partners, in bridge units, at current positions."""
        out = []
        for m in self._members:
            if not m.partners:
                out.append(None)
                continue
            pts = m.system.positions * m.L if m.L != 1.0 else np.ascontiguousarray(m.system.positions)
            acc = np.zeros((len(pts), 3))
            for p, sc in zip(m.partners, m.partner_scales):
                acc += self._partner_field(p, sc, pts)
            if not np.isfinite(acc).all():
                i = int(np.flatnonzero(~np.isfinite(acc).all(axis=1))[0])
                raise ParticleError(f"Bridge: non-finite coupling acceleration on {m.label} particle {i} at t = {self._t}")
            out.append(acc)
        return out

    def _kick(self, accs, dt: float) -> None:
        t0 = _time.perf_counter()
        for m, acc in zip(self._members, accs):
            if acc is None:
                continue
            dv = acc * (dt / m.V)
            v = m.system.velocities
            mass = m.system.masses
            self._kick_work[m.label] += m.E * float(np.dot(mass, np.einsum("ij,ij->i", v, dv) + 0.5 * np.einsum("ij,ij->i", dv, dv)))
            m.system.kick(None, dv)
        self.counters["seconds_kick"] += _time.perf_counter() - t0

    # System ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._t

    @property
    def model_time(self):
        return from_code(self._t, TIME, self.converter)

    def evolve_model(self, t_end) -> None:
        """Advance every system to exactly ``t_end`` (Quantity, or a number in bridge code units)."""
        self.evolve(model_target_time("Bridge", t_end, self.converter, self._t))

    def evolve(self, t_end: float) -> None:
        t_end = check_target_time("Bridge", t_end, self._t)
        if not self._members:
            raise StateError("Bridge.evolve_model: add_system first")
        if self._dt is None:
            raise ParameterError("Bridge.timestep is not set; set bridge.timestep before evolve_model")
        ends = Timeline(self._origin, self._dt).boundaries(self._t, t_end)
        if not ends:
            return
        accs = self._accelerations()
        pending = 0.5 * (ends[0] - self._t)
        for k, t_next in enumerate(ends):
            self._kick(accs, pending)
            t0 = _time.perf_counter()
            for m in self._members:
                m.system.evolve(t_next / m.T if m.T != 1.0 else t_next)
                t_sys = m.system.time * m.T
                if abs(t_sys - t_next) > _CLOCK_TOL * max(1.0, abs(t_next)):
                    raise TimeError(f"Bridge: {m.label} stopped at t = {t_sys}, not at the step end {t_next}")
            self.counters["seconds_evolve"] += _time.perf_counter() - t0
            h = t_next - self._t
            self._t = t_next
            self.counters["steps"] += 1
            accs = self._accelerations()
            pending = 0.5 * h + (0.5 * (ends[k + 1] - t_next) if k + 1 < len(ends) else 0.0)
        self._kick(accs, pending)

    @property
    def positions(self) -> np.ndarray:
        return np.concatenate([m.system.positions * m.L for m in self._members]) if self._members else np.empty((0, 3))

    @property
    def velocities(self) -> np.ndarray:
        return np.concatenate([m.system.velocities * m.V for m in self._members]) if self._members else np.empty((0, 3))

    @property
    def masses(self) -> np.ndarray:
        return np.concatenate([m.system.masses * m.M for m in self._members]) if self._members else np.empty(0)

    def kick(self, indices, dv) -> None:
        """Kick member particles; ``indices`` count through the members in the order added."""
        sizes = [len(m.system.masses) for m in self._members]
        n = sum(sizes)
        indices = checks.indices("Bridge.kick", indices, n, unique=True)
        m = n if indices is None else len(indices)
        dv = checks.real_array("Bridge.kick", "dv", dv, (m, 3))
        full = dv if indices is None else np.zeros((n, 3))
        if indices is not None:
            full[indices] = dv
        start = 0
        for m, k in zip(self._members, sizes):
            m.system.kick(None, full[start:start + k] / m.V)
            start += k

    def kinetic(self) -> float:
        return sum(m.system.kinetic() * m.E for m in self._members)

    def potential(self) -> float:
        """Self potentials of the members plus their cross terms (what an outer bridge sees)."""
        rep = self.energy()
        return sum(rep.potential.values()) + sum(rep.cross.values())

    # GravityField --------------------------------------------------------------------
    def field_at(self, points) -> Field:
        pts = np.ascontiguousarray(points, dtype=np.float64)
        acc = np.zeros_like(pts)
        pot = np.zeros(len(pts))
        for m in self._members:
            if isinstance(m.system, GravityField):
                f = m.system.field_at(pts / m.L if m.L != 1.0 else pts)
                acc += f.acceleration * m.A
                pot += f.potential * m.P
        return Field(acc, pot)

    # diagnostics -----------------------------------------------------------------------
    def energy(self) -> EnergyReport:
        """The energy ledger at the current (synchronised) time, bridge code units."""
        rep = EnergyReport(time=self._t, kick_work=dict(self._kick_work))
        for m in self._members:
            rep.kinetic[m.label] = m.system.kinetic() * m.E
            rep.potential[m.label] = m.system.potential() * m.E
        done = set()
        for m in self._members:
            for p, (L, _, P) in zip(m.partners, m.partner_scales):
                other = next((o for o in self._members if o.system is p), None)
                key = (m.label, other.label if other else getattr(p, "name", type(p).__name__) + "(external)")
                if other is not None and (other.label, m.label) in done:
                    continue  # a two-way pair is one interaction energy
                pts = m.system.positions * m.L
                phi = p.field_at(np.ascontiguousarray(pts / L)).potential * P
                rep.cross[key] = float(np.dot(m.system.masses * m.M, phi))
                done.add(key)
        return rep

    def stop(self) -> None:
        """Stop every member system (AMUSE's bridge.stop())."""
        for m in self._members:
            if isinstance(m.system, (Code, Bridge)):
                m.system.stop()
