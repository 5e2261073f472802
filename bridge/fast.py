"""FAST: self-gravity split from hydrodynamics, on its own longer per-particle steps.

Saitoh & Makino (2010, PASJ 62, 301); design.md section 3, fast-notes.md
sections 3-5. For one gas particle and one gravity step dt_g = 2^m dt_h the
operator sequence is

    G(dt_g / 2) [U(dt_h / 2) T(dt_h) U(dt_h / 2)]^(2^m) G(dt_g / 2)

with G the gravity kick, U the hydro kick and T the drift; collisionless
particles take G(dt_g / 2) T(dt_g) G(dt_g / 2).

Who does what:

* this class owns the gravity steps: a level k_g per particle (dt_g =
  dt_max / 2^k_g on the shared integer timeline), the start tick of each
  gravity step and the gravity acceleration a_g of its last evaluation;
* the hydro code (:class:`codes.hydro.SPH`) owns the hydro steps and sub-cycles
  inside; its step ceilings are set to the gravity steps, so dt_h <= dt_g and,
  both being on one binary grid, the hydro steps tile every gravity step;
* a :class:`codes.collisionless.Collisionless` system drifts;
* the gravity code (:class:`codes.gravity.TreeGravity`) holds every particle
  of every system as a source and answers ``accelerations(targets,
  positions)`` for the gravity-active particles only, at the positions all
  particles have at that moment (the hydro code's are predicted).

One step of the loop: t_next = the earliest end of a gravity step; every
system is advanced to t_next (the hydro code's own sub-steps happen here);
the gravity-active particles get new accelerations, their closing half kick,
new levels (shrink at any boundary, grow one level on aligned ticks, gas
capped at ``max_ratio_level`` levels above its hydro level) and their opening
half kick; the gas gets its new step ceilings.

``integrator="ind"`` is the ordinary individual time-step method on the same
codes: a gas particle's gravity step is its hydro step (dt = min(dt_g,
dt_h), gravity at every hydro step), collisionless particles as in FAST.

Energies are meaningful only where everything is synchronised: at the ends
of ``evolve`` calls (``energy()``).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np

from codes import checks
from codes.errors import ParameterError, StateError, TimeError
from codes.interface import HydroCode, System, check_target_time
from codes.particles import Particles
from codes.timeline import SNAP
from codes.units import TIME, to_code

__all__ = ["FAST", "FASTCounters", "INTEGRATORS"]

INTEGRATORS = ("fast", "ind")


@dataclass
class FASTCounters:
    """The paper's Table 2 (work) and Table 1 (wall time) of one run."""

    gravity_steps: int = 0            # gravity evaluations (distinct gravity step ends)
    gravity_particle_steps: int = 0   # N_int,grav: gravity-active particles summed
    seconds_gravity: float = 0.0      # force evaluation incl. tree build/refresh
    seconds_hydro: float = 0.0        # the hydro code's evolve calls
    seconds_other: float = 0.0        # kicks, drifts, bookkeeping
    seconds_total: float = 0.0


class FAST:
    """Asynchronous split integration of gravity and hydrodynamics (Saitoh & Makino 2010)."""

    def __init__(self, gravity, systems, *, dt_max: float, step_factor: float = 0.1, max_ratio_level: int = 10,
                 integrator: str = "fast", max_level: int = 30):
        if integrator not in INTEGRATORS:
            raise ParameterError(f"integrator must be one of {list(INTEGRATORS)}, got {integrator!r}")
        if not callable(getattr(gravity, "accelerations", None)):
            raise ParameterError(f"gravity must offer accelerations(targets, positions) (e.g. TreeGravity), "
                                 f"got {type(gravity).__name__}")
        if len(gravity.masses):
            raise ParameterError("the gravity code must start empty: FAST gives it every system's particles")
        if isinstance(dt_max, (bool, np.bool_)):
            raise ParameterError(f"dt_max must be one finite number > 0, got {dt_max!r}")
        dt_max = to_code(dt_max, TIME, gravity.converter, "FAST dt_max")
        for name, v in (("dt_max", dt_max), ("step_factor", step_factor)):
            v = np.asarray(v)
            if not (checks.is_real_number(v[()]) and np.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be one finite number > 0, got {v!r}")
        if not (checks.is_integer(max_level) and 1 <= max_level <= 50):
            raise ParameterError(f"max_level must be an integer within 1..50, got {max_level!r}")
        if not (checks.is_integer(max_ratio_level) and 0 <= max_ratio_level <= max_level):
            raise ParameterError(f"max_ratio_level must be an integer within 0..max_level, got {max_ratio_level!r}")
        systems = list(systems)
        if not systems or not all(isinstance(s, System) for s in systems):
            raise ParameterError("systems must be a non-empty list of codes (HydroCode or Collisionless)")
        for c in [gravity, *systems]:
            if getattr(c, "_stopped", False):
                raise StateError(f"FAST: {c.name} is stopped; give FAST running codes")
        convs = {None if c.converter is None else (c.converter.mass_si, c.converter.length_si, c.converter.time_si)
                 for c in [gravity, *systems]}
        if len(convs) != 1:
            raise ParameterError("the gravity code and every system must share one converter (or all have none): "
                                 "FAST exchanges positions, masses and kicks as float64 code units")
        t0 = {s.time for s in systems}
        if len(t0) != 1:
            raise TimeError(f"all systems must start at one model time, got {sorted(t0)}")
        self.gravity = gravity
        self.systems = systems
        self.dt_max = float(dt_max)
        self.step_factor = float(step_factor)
        self.max_ratio_level = int(max_ratio_level)
        self.integrator = integrator
        self.max_level = int(max_level)
        self.tick = self.dt_max / 2**self.max_level
        self._t = t0.pop()
        self._T = 0  # ticks since the origin
        self._origin = self._t
        self.counters = FASTCounters()
        # the hydro codes run on FAST's grid: one binary hierarchy for both kinds of step
        for s in systems:
            if isinstance(s, HydroCode):
                s.parameters.timestep = self.dt_max
                s.parameters.max_level = self.max_level
        sizes = [len(s.masses) for s in systems]
        self._slices = [slice(a, a + n) for a, n in zip(np.cumsum([0] + sizes[:-1]), sizes, strict=True)]
        self.n = int(sum(sizes))
        self._gas = np.concatenate([np.full(n, isinstance(s, HydroCode)) for s, n in zip(systems, sizes, strict=True)])
        src = Particles(self.n, converter=gravity.converter, mass=np.concatenate([s.masses for s in systems]),
                        position=self._positions())
        gravity.particles.add_particles(src)
        self._acc = None  # gravity accelerations at model_time (all synchronised between calls)
        self.level = np.zeros(self.n, dtype=np.int64)
        self._start_tick = np.zeros(self.n, dtype=np.int64)

    # ---------------------------------------------------------------- arrays
    def _positions(self) -> np.ndarray:
        return np.concatenate([s.positions for s in self.systems])

    def _kick(self, idx: np.ndarray, dv: np.ndarray) -> None:
        for s, sl in zip(self.systems, self._slices, strict=True):
            sel = (idx >= sl.start) & (idx < sl.stop)
            if sel.any():
                s.kick(idx[sel] - sl.start, dv[sel])

    def _hydro_levels(self, idx: np.ndarray) -> np.ndarray:
        """Current hydro level of the gas particles ``idx`` (global indices)."""
        out = np.empty(len(idx), dtype=np.int64)
        for s, sl in zip(self.systems, self._slices, strict=True):
            if isinstance(s, HydroCode):
                sel = (idx >= sl.start) & (idx < sl.stop)
                out[sel] = s.levels[idx[sel] - sl.start]
        return out

    def _set_ceilings(self, idx: np.ndarray, level: np.ndarray) -> None:
        for s, sl in zip(self.systems, self._slices, strict=True):
            if isinstance(s, HydroCode):
                sel = (idx >= sl.start) & (idx < sl.stop)
                if sel.any():
                    s.set_step_ceiling(idx[sel] - sl.start, self.dt_max / 2.0 ** level[sel])

    def _eps(self, idx) -> np.ndarray | float:
        g = self.gravity
        if "eps" in g.particles.fields:
            return g.particles.raw("eps")[idx]
        return float(g.parameters.epsilon)

    def _desired(self, acc: np.ndarray, idx: np.ndarray, t: float) -> np.ndarray:
        """Gravity level k with dt_max / 2^k <= C sqrt(eps / |a|) (ASURA's TFactorAcc criterion)."""
        amag = np.sqrt(np.einsum("ij,ij->i", acc, acc))
        with np.errstate(divide="ignore"):
            dt = self.step_factor * np.sqrt(self._eps(idx) / amag)
        k = np.maximum(np.ceil(np.log2(np.maximum(self.dt_max / dt, 1.0)) - SNAP), 0).astype(np.int64)
        if k.size and k.max() > self.max_level:
            j = int(np.argmax(k))
            raise TimeError(f"FAST: gravity step underflow at t = {t}: particle {int(idx[j])} needs dt = "
                            f"{dt[j]:.3e} < dt_max / 2**max_level; raise max_level or the softening")
        return k

    def _gravity(self, idx: np.ndarray) -> np.ndarray:
        t0 = _time.perf_counter()
        acc = self.gravity.accelerations(idx, positions=self._positions()).acceleration
        self.counters.seconds_gravity += _time.perf_counter() - t0
        self.counters.gravity_steps += 1
        self.counters.gravity_particle_steps += len(idx)
        return acc

    def _new_levels(self, idx, acc, old, now, hydro_levels) -> np.ndarray:
        """New gravity levels of ``idx`` at tick ``now`` (old: their levels, None at an era start).

        hydro_levels: the current hydro level of each of ``idx`` (ignored for collisionless).
        """
        want = self._desired(acc, idx, self._origin + now * self.tick)
        if old is None:
            new = want
        else:
            length = (1 << (self.max_level - old)).astype(np.int64)
            aligned = (now % (2 * length)) == 0
            new = np.where(want > old, want, old)
            new = np.where((want < old) & aligned, old - 1, new)
        gas = self._gas[idx]
        if gas.any() and hydro_levels is not None:
            # dt_g <= 2**max_ratio_level dt_h (ASURA's MAX_K_GRAVITY)
            new[gas] = np.maximum(new[gas], hydro_levels[gas] - self.max_ratio_level)
        return new

    def _assign(self, idx: np.ndarray, acc: np.ndarray, old, now: int, stop: int) -> np.ndarray:
        """New gravity levels of ``idx`` (synchronised at tick ``now``), with the gas's hydro ceilings set.

        FAST: the gravity rules, capped at max_ratio_level above the hydro level;
        the hydro ceiling is the gravity step. Ind: the hydro ceiling is the
        gravity criterion's step itself and the gravity step of gas is the
        hydro step the code then takes (dt = min(dt_g, dt_h)).
        """
        gas = self._gas[idx]
        if self.integrator == "ind":
            new = self._fit(self._new_levels(idx, acc, old, now, None), now, stop)
            if gas.any():
                # Not the gravity growth rule on top of the hydro code's own: the two
                # one-level-per-aligned-tick rules, a step apart, lock a particle at its
                # deepest level forever. The ceiling is the criterion's own level; it
                # governs the hydro step chosen where the current one ends (FAST assigns
                # again there, after the hydro code has chosen), so it is fitted to start
                # there and end by `stop`.
                g = idx[gas]
                want = self._desired(acc[gas], g, self._origin + now * self.tick)
                nxt = now + np.left_shift(np.int64(1), self.max_level - self._hydro_levels(g))
                inside = nxt < stop
                want[inside] = self._fit(want[inside], nxt[inside], stop)
                self._set_ceilings(g, want)
                new[gas] = self._hydro_levels(g)
        else:
            kh = np.zeros(len(idx), dtype=np.int64)
            if gas.any():
                kh[gas] = self._hydro_levels(idx[gas])
            new = self._fit(self._new_levels(idx, acc, old, now, kh), now, stop)
            if gas.any():
                self._set_ceilings(idx[gas], new[gas])
        if gas.any():
            self._predict_with(idx[gas], acc[gas], now, new[gas])
        return new

    def _predict_with(self, gas_idx, acc, now: int, level) -> None:
        """Tell the hydro code the gravity acceleration of each gas particle's new gravity step.

        It evaluates its velocity-dependent terms with v + a_g (t - t_mid), t_mid
        the midpoint of the gravity step: the unsplit velocity (design.md's
        pitfall 3, the forgotten gravity half kick in the predictors).
        """
        t_mid = self._origin + (now + 0.5 * np.left_shift(np.int64(1), self.max_level - level)) * self.tick
        for s, sl in zip(self.systems, self._slices, strict=True):
            if isinstance(s, HydroCode):
                sel = (gas_idx >= sl.start) & (gas_idx < sl.stop)
                if sel.any():
                    s.set_velocity_prediction(gas_idx[sel] - sl.start, acc[sel], t_mid[sel])

    # ---------------------------------------------------------------- run
    @property
    def model_time(self) -> float:
        return self._t

    @property
    def time(self) -> float:
        return self._t

    def _fit(self, level: np.ndarray, start: int, stop: int) -> np.ndarray:
        """Deepen levels until each step starting at tick ``start`` is aligned and ends by ``stop``."""
        K = self.max_level
        level = level.copy()
        while True:
            length = np.left_shift(np.int64(1), K - level)
            bad = ((start % length) != 0) | (start + length > stop)
            if not bad.any():
                return level
            level[bad] += 1

    def _begin_era(self, stop: int) -> None:
        """All particles synchronised at the current tick: levels, ceilings, opening kicks."""
        idx = np.arange(self.n, dtype=np.int64)
        if self._acc is None:
            self._acc = self._gravity(idx)
        self.level = self._assign(idx, self._acc, None, self._T, stop)
        self._start_tick = np.full(self.n, self._T, dtype=np.int64)
        self._kick(idx, 0.5 * (self.dt_max / 2.0 ** self.level)[:, None] * self._acc)

    def evolve(self, t_end: float) -> None:
        """Advance every system to exactly ``t_end``, where every particle is synchronised.

        ``t_end`` must lie on the timeline: the start time plus a multiple of
        dt_max / 2**max_level (choose dt_max so that output times are multiples
        of it, or of dt_max / 2**k for a small k). Ending elsewhere would force
        every particle through steps of a tick or less, and the hydro code's
        one-level-at-a-time growth rule would keep its steps tiny long after.
        """
        t_end = check_target_time("FAST", t_end, self._t)
        T_f = (t_end - self._origin) / self.tick
        if T_f > 2**62:
            raise TimeError(f"FAST: t_end = {t_end} is too far on this timeline (dt_max / 2**max_level ticks)")
        T_end = int(round(T_f))
        if abs(T_f - T_end) > 1e-6 + 1e-12 * T_f:  # the round-off of t / tick grows with T_f
            raise TimeError(f"FAST: t_end = {t_end} is not on the timeline (the start time plus multiples of "
                            f"dt_max / 2**max_level = {self.tick:.6e}); choose output times that are multiples "
                            "of dt_max")
        if T_end == self._T:
            return
        t_wall = _time.perf_counter()
        top = 1 << self.max_level  # ticks per era
        while self._T < T_end:
            # an era ends on a multiple of dt_max or at t_end: every particle is synchronised there
            stop = min((self._T // top + 1) * top, T_end)
            self._begin_era(stop)
            self._era(stop)
        c = self.counters
        c.seconds_total += _time.perf_counter() - t_wall
        c.seconds_other = c.seconds_total - c.seconds_gravity - c.seconds_hydro

    def _era(self, stop: int) -> None:
        """Gravity steps from the current tick to ``stop``; no opening kicks at ``stop``."""
        K = self.max_level
        while True:
            ends = self._start_tick + np.left_shift(np.int64(1), K - self.level)
            T_next = int(ends.min())
            t_next = self._origin + T_next * self.tick
            t0 = _time.perf_counter()
            for s in self.systems:
                if isinstance(s, HydroCode):
                    s.evolve(t_next)
            self.counters.seconds_hydro += _time.perf_counter() - t0
            for s in self.systems:
                if not isinstance(s, HydroCode):
                    s.evolve(t_next)
            self._T, self._t = T_next, t_next
            active = np.flatnonzero(ends == T_next)
            acc = self._gravity(active)
            old = self.level[active]
            self._kick(active, 0.5 * (self.dt_max / 2.0 ** old)[:, None] * acc)  # closing half kick
            self._acc[active] = acc
            if T_next == stop:
                return  # every step ended here (no step crosses an era end)
            new = self._assign(active, acc, old, T_next, stop)
            self.level[active] = new
            self._start_tick[active] = T_next
            self._kick(active, 0.5 * (self.dt_max / 2.0 ** new)[:, None] * acc)  # opening half kick

    # ---------------------------------------------------------------- diagnostics
    def energy(self) -> dict:
        """Kinetic, thermal, potential (W), injected and radiated energy at model_time (all synchronised).

        ``budget`` = total - injected + radiated is what the integration conserves
        (heating adds, cooling removes energy through the hydro code's ledgers)."""
        idx = None
        pot = self.gravity.accelerations(idx, positions=self._positions()).potential
        m = np.concatenate([s.masses for s in self.systems])
        kinetic = sum(s.kinetic() for s in self.systems)
        thermal = sum(s.thermal() for s in self.systems if isinstance(s, HydroCode))
        injected = sum(getattr(s, "injected_energy", 0.0) for s in self.systems)
        radiated = sum(getattr(s, "radiated_energy", 0.0) for s in self.systems)
        W = 0.5 * float(np.dot(m, pot))
        total = kinetic + thermal + W
        return {"kinetic": kinetic, "thermal": thermal, "potential": W, "injected": injected, "radiated": radiated,
                "total": total, "budget": total - injected + radiated}
