"""Supernova-like feedback: energy injected at the times of a Poisson process (docs/sph.md, "Feedback").

``SupernovaFeedback`` decides *when* and *where*; the SPH code (parameter
``feedback``) applies each event through its ``inject_energy`` path (prompt
response + limiter, Durier & Dalla Vecchia 2012) after the first tick at or
after the event time where some particle's step ends or an ``evolve`` call ends.

* **Times**: waiting times are exponential with mean 1 / rate, drawn from a
  seeded ``numpy.random.Generator``, so event times depend on the seed only,
  never on the step pattern: two integrators see the same events.
* **Place**: one gas particle chosen uniformly among those with
  rho > ``density_threshold`` (predicted densities at the tick; the one with the
  largest hash of its index and the event's uniform number); if none is that
  dense, the densest particle is chosen instead. The choice uses a uniform
  number drawn together with the event's waiting time (two draws per event
  from the same Generator, whatever the candidates), so the choice never shifts
  later event times.
* **Share**: ``n_heated = 1``: all the energy into the chosen particle;
  ``n_heated = "kernel"``: into every particle inside its kernel (r < 2h),
  kernel-weighted, du_j = E W(r_j, 2h) / sum_k m_k W(r_k, 2h).

``state`` is the Generator's ``bit_generator.state`` dict (for checkpoints, with
``last_event_time``); setting it restarts the draws from there.
"""

from __future__ import annotations

import astropy.units as u
import numpy as np

from .. import checks
from ..errors import ParameterError, UnitError
from ..units import DENSITY, ENERGY, TIME, dim_name, to_code
from .kernels import kernel

__all__ = ["EVENT_DTYPE", "SupernovaFeedback"]

EVENT_DTYPE = np.dtype([("time", "f8"), ("t_applied", "f8"), ("index", "i8"), ("id", "i8"), ("energy", "f8")])
"""One record per applied event: event time, tick it was applied at, particle index and id, energy (code units)."""

_RATE = (0, 0, -1)


def _mix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mix, uniform output bits."""
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _scalar(value, dim, converter, name, *, allow_zero=False):
    if isinstance(value, u.Quantity) and dim == DENSITY and value.unit.physical_type == "number density":
        raise UnitError(f"SupernovaFeedback: {name} = {value} is a number density; give a mass density, e.g. "
                        "n_H * astropy.constants.m_p / X (X ~ 0.7), in g / cm^3 or Msun / pc^3")
    v = to_code(value, dim, converter, f"SupernovaFeedback.{name}")
    if v.shape != () or not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ParameterError(f"SupernovaFeedback: {name} must be a finite scalar {dim_name(dim)} "
                             f"{'>= 0' if allow_zero else '> 0'}, got {value}")
    return float(v)


class SupernovaFeedback:
    """Poisson-timed energy injection into dense gas (see module doc).

    ``rate`` (events per time), ``energy_per_event`` (energy) and
    ``density_threshold`` (mass density) are Quantities converted with
    ``converter`` or plain numbers in code units. ``seed``: an integer.
    Events start at ``start_time`` (code units).
    """

    def __init__(self, rate, energy_per_event, density_threshold=0.0, n_heated=1, seed: int = 0, *,
                 converter=None, start_time: float = 0.0):
        checks.converter("SupernovaFeedback", converter)
        rate = _scalar(rate, _RATE, converter, "rate")
        energy = _scalar(energy_per_event, ENERGY, converter, "energy_per_event")
        threshold = _scalar(density_threshold, DENSITY, converter, "density_threshold", allow_zero=True)
        if not (n_heated == 1 or n_heated == "kernel"):
            raise ParameterError(f"SupernovaFeedback: n_heated = {n_heated!r}; use 1 (the chosen particle) or "
                                 "'kernel' (kernel-weighted over its neighbours)")
        if seed is None:
            raise ParameterError("SupernovaFeedback: seed must be an integer >= 0 (runs must be reproducible)")
        checks.seed("SupernovaFeedback", seed)
        t0 = _scalar(start_time, TIME, converter, "start_time", allow_zero=True)
        self.converter = converter
        self.rate, self.energy_per_event, self.density_threshold = rate, energy, threshold
        self.n_heated = n_heated
        self._rng = np.random.default_rng(int(seed))
        self._t_last = t0
        self._pending = None  # (time, uniform) of the next event, drawn lazily
        self._pending_state = None  # the generator state before that draw
        self._events: list[tuple] = []

    # ---------------------------------------------------------------- state
    @property
    def state(self) -> dict:
        """The Generator's bit_generator.state before the next event's draws."""
        return self._pending_state if self._pending is not None else self._rng.bit_generator.state

    @state.setter
    def state(self, value: dict) -> None:
        self._rng.bit_generator.state = value
        self._pending = None

    @property
    def last_event_time(self) -> float:
        """Time of the last applied event (or the start time): the next waiting time counts from here."""
        return self._t_last

    @last_event_time.setter
    def last_event_time(self, t: float) -> None:
        t = float(t)
        if not np.isfinite(t):
            raise ParameterError(f"SupernovaFeedback.last_event_time must be finite, got {t}")
        self._t_last = t
        if self._pending is not None:  # the same draws, counted from the new origin
            self.state = self._pending_state

    @property
    def events(self) -> np.ndarray:
        """Applied events, a structured array of EVENT_DTYPE (a copy)."""
        return np.array(self._events, dtype=EVENT_DTYPE)

    # ---------------------------------------------------------------- events
    def _draw(self):
        if self._pending is None:
            self._pending_state = self._rng.bit_generator.state
            wait = self._rng.exponential(1.0 / self.rate)
            self._pending = (self._t_last + wait, self._rng.random())
        return self._pending

    def next_time(self) -> float:
        """Time of the next event (not yet applied)."""
        return self._draw()[0]

    def choose(self, rho: np.ndarray) -> int:
        """The particle (index into ``rho``) of the next event: uniform among rho > threshold, else the densest.

        The candidate with the largest key hash(index, event draw) wins: uniform
        over the candidates, and a particle crossing the threshold changes the
        choice only if it is the winner (an index into the candidate list would
        shift with every change of the set, so runs that differ by round-off
        would heat different particles)."""
        cand = np.flatnonzero(rho > self.density_threshold)
        if cand.size == 0:
            return int(np.argmax(rho))
        return int(cand[np.argmax(self.keys(cand))])

    def keys(self, index: np.ndarray) -> np.ndarray:
        """The next event's key hash(index, event draw) of candidates ``index`` (the largest wins; a distributed
        code compares them over ranks, codes/parallel/sph.py)."""
        salt = np.uint64(int(self._draw()[1] * 2.0**53))
        return _mix64(np.asarray(index).astype(np.uint64) ^ salt)

    def share(self, c: int, position, mass, h, box, kernel_name: str):
        """(indices, du) that carry the event's energy for chosen particle ``c``."""
        if self.n_heated == 1:
            return np.array([c], dtype=np.int64), np.array([self.energy_per_event / mass[c]])
        d = position - position[c]
        if box is not None:
            L = np.asarray(box, dtype=np.float64)
            d -= L * np.round(d / L)  # minimum image
        r = np.sqrt(np.einsum("ij,ij->i", d, d))
        H = 2.0 * h[c]
        idx = np.flatnonzero(r < H)
        w = kernel(kernel_name, r[idx], H)[0]
        return idx, self.energy_per_event * w / np.dot(mass[idx], w)

    def record(self, t_applied: float, index: int, pid: int) -> None:
        """Book the pending event as applied (its draws are consumed)."""
        te, _ = self._draw()
        self._events.append((te, t_applied, index, pid, self.energy_per_event))
        self._t_last = te
        self._pending = None

    def __repr__(self) -> str:
        return (f"SupernovaFeedback(rate={self.rate:.6g}, energy_per_event={self.energy_per_event:.6g}, "
                f"density_threshold={self.density_threshold:.6g}, n_heated={self.n_heated!r}, "
                f"{len(self._events)} events)")
