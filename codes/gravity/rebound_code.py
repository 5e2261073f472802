"""rebound (Rein & Liu 2012) as a gravity code and a gravity field: the cross-check.

The code's particle arrays *are* rebound's memory: ``positions``,
``velocities`` and ``masses`` are strided numpy views into the
``struct reb_particle`` array (112 bytes a particle in rebound 5), so reads and
writes, kicks and channel copies touch rebound's data with no copy and no
Python loop. The views are rebuilt whenever rebound reallocates (after
``add_particles``); do not keep a raw view across an add.

Integrators: ias15 (adaptive, default), whfast and leapfrog (fixed step
``timestep``). ``evolve_model(t)`` ends exactly at t (rebound's
``exact_finish_time``; the last step is shortened, and the clock is set to t
exactly after a check that rebound is within round-off of it).

The field (``field_at``, ``self_field``) uses a separate probe simulation with
the evaluation points as test particles, so the integrating simulation and its
integrator state are never touched by a field evaluation. rebound computes
accelerations only; its ``energy()`` leaves softening out of W, so potentials
here are the softened direct sum of :func:`codes.gravity.direct.direct_field`
over rebound's own particle memory.
"""

from __future__ import annotations

import ctypes
import time as _time

import numpy as np
import rebound

from ..errors import ParameterError, ParticleError, TimeError
from ..interface import Field, Parameter, check_target_time, non_negative, positive
from ..particles import Particles
from ..registry import register
from ..units import LENGTH, TIME
from .base import ParticleGravityCode
from .direct import _as_points, direct_field

__all__ = ["ReboundGravity", "particle_views"]

_P = rebound.Particle
_SIZE = ctypes.sizeof(_P)
_OFF = {k: getattr(_P, k).offset for k in ("x", "vx", "ax", "m")}
INTEGRATORS = ("ias15", "whfast", "leapfrog")
# rebound's clock after integrate(t, exact_finish_time=1) is t up to round-off of
# the sum of its steps; more than this relative gap is a contract failure.
_END_TOL = 1e-12


def particle_views(sim: rebound.Simulation) -> dict[str, np.ndarray]:
    """Zero-copy numpy views of rebound's particle array: position, velocity, acceleration (N, 3), mass (N,)."""
    n = sim.N
    if n == 0:
        return {"position": np.empty((0, 3)), "velocity": np.empty((0, 3)),
                "acceleration": np.empty((0, 3)), "mass": np.empty(0)}
    buf = (ctypes.c_char * (n * _SIZE)).from_address(ctypes.addressof(sim._particles.contents))
    vec = {"position": "x", "velocity": "vx", "acceleration": "ax"}
    out = {k: np.ndarray((n, 3), np.float64, buf, _OFF[f], (_SIZE, 8)) for k, f in vec.items()}
    out["mass"] = np.ndarray((n,), np.float64, buf, _OFF["m"], (_SIZE,))
    return out


def _resize(sim: rebound.Simulation, n: int) -> None:
    """Grow rebound's particle array to n (rebound has no bulk add; data is written through views after)."""
    while sim.N < n:
        sim.add(m=0.0)
    if sim.N > n:
        raise ParticleError("rebound particle sets only grow here")


@register
class ReboundGravity(ParticleGravityCode):
    """rebound as a gravity code (ias15, whfast, leapfrog) and as a field (probe simulation)."""

    name = "rebound"
    declared_parameters = [
        Parameter("epsilon", 0.0, "Plummer softening length (rebound's `softening`)", dim=LENGTH, check=non_negative),
        Parameter("softening", "plummer", "softening law (rebound has Plummer only)", choices=("plummer",)),
        Parameter("integrator", "ias15", "rebound integrator", choices=INTEGRATORS),
        Parameter("timestep", None, "step for whfast/leapfrog; initial step for ias15", dim=TIME, check=positive),
    ]

    def __init__(self, converter=None, **parameters):
        super().__init__(converter, **parameters)
        self.sim = self._new_sim()
        self._probe = self._new_sim()
        self._probe.integrator = "leapfrog"  # no gravity_ignore terms, no integrator state
        self._views = particle_views(self.sim)

    def _new_sim(self) -> rebound.Simulation:
        sim = rebound.Simulation()
        sim.G = 1.0
        sim.gravity = "basic"
        sim.softening = self.parameters.epsilon
        return sim

    # storage: rebound's memory --------------------------------------------------
    def _store(self, merged: Particles) -> None:
        n = len(merged)
        _resize(self.sim, n)
        self._views = v = particle_views(self.sim)
        for f in ("position", "velocity", "mass"):
            v[f][...] = merged.raw(f)
        data = dict(merged._data)
        data.update(position=v["position"], velocity=v["velocity"], mass=v["mass"])
        self.particles._data = data
        self.particles._n = n

    def _particles_modified(self, name: str) -> None:
        self.sim.did_modify_particles = 1

    def _sync_parameters(self) -> None:
        p = self.parameters
        for sim in (self.sim, self._probe):
            sim.softening = p.epsilon
        if self.sim.integrator != p.integrator:
            self.sim.integrator = p.integrator
        if p.timestep is not None:
            self.sim.dt = p.timestep

    # field ----------------------------------------------------------------------
    def _probe_accelerations(self, points: np.ndarray | None, sources: np.ndarray | None = None) -> np.ndarray:
        """Accelerations from rebound's `basic` gravity at points (test particles) or at its own particles.

        ``sources``: positions of the code's particles for this evaluation (default: where they are)."""
        n = self.sim.N
        m = 0 if points is None else len(points)
        probe = self._probe
        _resize_exact(probe, n + m)
        probe.softening = self.parameters.epsilon
        pv = particle_views(probe)
        pv["position"][:n] = self._views["position"] if sources is None else sources
        pv["mass"][:n] = self._views["mass"]
        if m:
            pv["position"][n:] = points
            pv["mass"][n:] = 0.0
        probe.N_active = n
        probe.testparticle_type = 0
        rebound.clibrebound.reb_simulation_update_acceleration(ctypes.byref(probe))
        return np.array(pv["acceleration"][n:] if m else pv["acceleration"][:n])

    def _potentials(self, points, self_index, sources=None) -> np.ndarray:
        src = self._views["position"] if sources is None else sources
        return direct_field(points, src, self._views["mass"], self.parameters.epsilon, "plummer",
                            self_index=self_index).potential

    def field_at(self, points) -> Field:
        self._check_running()
        pts = _as_points(points, f"{self.name}.field_at(points)")
        t0 = _time.perf_counter()
        f = Field(self._probe_accelerations(pts), self._potentials(pts, None))
        self._count(len(pts), t0)
        return f

    def self_field(self, targets=None) -> Field:
        self._check_running()
        n = self.sim.N
        idx = np.arange(n, dtype=np.int64) if targets is None else np.asarray(targets, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ParticleError(f"{self.name}.self_field: target index out of range 0..{n - 1}")
        t0 = _time.perf_counter()
        acc = self._probe_accelerations(None)[idx]
        f = Field(acc, self._potentials(np.ascontiguousarray(self._views["position"][idx]), idx))
        self._count(len(idx), t0)
        return f

    def accelerations(self, targets=None, positions=None) -> Field:
        """Field of all particles at particles ``targets`` (None: all), self term excluded.

        ``positions`` (N, 3), when given, are where every particle is for this
        evaluation (a coupler's predicted positions); rebound's particles are
        not moved. rebound sums over all pairs, so every call costs O(N^2)
        whatever the targets: this is the cross-check, not the fast path.
        """
        if positions is None:
            return self.self_field(targets)
        self._check_running()
        n = self.sim.N
        src = _as_points(positions, f"{self.name}.accelerations(positions)")
        if src.shape != (n, 3):
            raise ParticleError(f"{self.name}.accelerations: positions must have shape ({n}, 3), got {src.shape}")
        idx = np.arange(n, dtype=np.int64) if targets is None else np.asarray(targets, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ParticleError(f"{self.name}.accelerations: target index out of range 0..{n - 1}")
        t0 = _time.perf_counter()
        f = Field(self._probe_accelerations(None, sources=src)[idx],
                  self._potentials(np.ascontiguousarray(src[idx]), idx, sources=src))
        self._count(len(idx), t0)
        return f

    def _count(self, m: int, t0: float) -> None:
        c = self.counters
        c.evaluations += 1
        c.interactions += m * self.sim.N
        c.seconds_force += _time.perf_counter() - t0

    def potential(self) -> float:
        return 0.5 * float(np.dot(self._views["mass"], self.self_field().potential))

    # time -----------------------------------------------------------------------
    def evolve(self, t_end: float) -> None:
        self._check_running()
        t_end = check_target_time(self.name, t_end, self._t)
        if t_end == self._t:
            return
        p = self.parameters
        if p.integrator in ("whfast", "leapfrog") and p.timestep is None:
            raise ParameterError(f"{self.name}: integrator {p.integrator} needs parameters.timestep")
        if self.sim.N == 0:
            raise ParticleError(f"{self.name}: no particles to evolve; add_particles first")
        self._sync_parameters()
        self.sim.t = self._t
        steps0 = self.sim.steps_done
        self.sim.integrate(t_end, exact_finish_time=1)
        self.sim.synchronize()
        if abs(self.sim.t - t_end) > _END_TOL * max(1.0, abs(t_end)):
            raise TimeError(f"{self.name}: rebound stopped at t = {self.sim.t}, not at t_end = {t_end}")
        self.sim.t = t_end
        self._t = t_end
        self.counters.steps += self.sim.steps_done - steps0
        v = self._views
        if not (np.isfinite(v["position"]).all() and np.isfinite(v["velocity"]).all()):
            raise ParticleError(f"{self.name}: rebound produced non-finite positions or velocities by t = {t_end}")


def _resize_exact(sim: rebound.Simulation, n: int) -> None:
    """Make ``sim`` hold exactly n particles (the probe simulation's size follows the query)."""
    if sim.N > n:
        rebound.clibrebound.reb_simulation_remove_all_particles(ctypes.byref(sim))
    _resize(sim, n)
