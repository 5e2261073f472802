"""Barnes-Hut tree gravity code with individual block time steps.

The field comes from :class:`~codes.gravity.octree.TreeField` (C++ octree,
monopole + quadrupole, group walk, OpenMP). As a gravity code it evolves its
own particles with the standard individual-time-step kick-drift-kick
(GADGET-2, Springel 2005 sec. 4; ASURA), no hydro involved:

* step criterion dt_i = C sqrt(eps_i / |a_i|) (``step_factor`` C, ASURA's
  TFactorAcc = 0.1), quantised to dt_max / 2^k;
* steps live on an integer timeline per "era" (an interval of at most
  ``dt_max`` ending on a multiple of dt_max or at the requested end time, as
  ASURA's eras): every boundary is an integer tick, the era's end is exact,
  and all particles are synchronised there;
* a step may shrink at any of its boundaries, and grow by one level only
  where the current tick is a multiple of the doubled step (codes/timeline.py);
* each sub-step drifts every particle (x += v dt, with v the half-kicked
  velocity, so inactive particles are exactly at their predicted positions),
  refreshes the tree (no rebuild unless its quality measure says so) and
  computes forces for the active particles only.

Energies are meaningful between ``evolve`` calls, where every particle is
synchronised.
"""

from __future__ import annotations

import time as _time

import numpy as np

from ..errors import ParameterError, ParticleError, TimeError
from ..interface import Field, Parameter, check_target_time, non_negative, non_negative_int, positive
from ..registry import register
from .. import timeline as tl
from ..units import LENGTH, TIME
from .base import ParticleGravityCode
from .octree import KERNELS, SOFTENINGS, TreeCounters, TreeField

__all__ = ["TreeGravity"]


def _positive_int(v) -> str | None:
    return None if isinstance(v, (int, np.integer)) and v >= 1 else "must be an integer >= 1"


def _theta(v) -> str | None:
    return None if 0 < v <= 1.5 else "must be within (0, 1.5] (0.5-0.8 is usual)"


def _at_least_one(v) -> str | None:
    return None if v >= 1 else "must be >= 1"


def _max_level(v) -> str | None:
    return None if isinstance(v, (int, np.integer)) and 1 <= v <= 50 else "must be an integer within 1..50"


@register
class TreeGravity(ParticleGravityCode):
    """Octree gravity (monopole + quadrupole, group walk) with individual block time steps.

    Softening: the ``epsilon`` parameter, or per particle when the particles
    carry an ``eps`` field (pairs use max(eps_i, eps_j)).
    """

    name = "tree"
    declared_parameters = [
        Parameter("epsilon", 0.0, "softening length (when particles carry no eps field)", dim=LENGTH,
                  check=non_negative),
        Parameter("softening", "plummer", "softening law: plummer or GADGET-2 spline", choices=SOFTENINGS),
        Parameter("theta", 0.7, "opening angle: a node of size l is used whole beyond l/theta + offset",
                  check=_theta),
        Parameter("quadrupole", True, "add quadrupole moments to the nodes' monopoles", choices=(True, False)),
        Parameter("leaf_size", 8, "most particles in a tree leaf", check=_positive_int),
        Parameter("group_size", 128, "most targets sharing one interaction list (Barnes 1990)", check=_positive_int),
        Parameter("rebuild_growth", 1.3, "rebuild when the summed node size grew by this factor since the build",
                  check=_at_least_one),
        Parameter("step_factor", 0.1, "C in dt = C sqrt(eps / |a|)", check=positive),
        Parameter("dt_max", None, "longest block step (an era); evolve needs it", dim=TIME, check=positive),
        Parameter("max_level", 30, "deepest block level: steps down to dt_max / 2**max_level", check=_max_level),
        Parameter("kernel", "mixed", "interaction kernel (the precision mode): mixed (float32 far-node terms, "
                  "~1e-7 change of the force), double (float64, the same bits on every instruction set), "
                  "scalar (double on the scalar set)", choices=KERNELS),
        Parameter("threads", 0, "OpenMP threads (0: OpenMP's default)", check=non_negative_int),
    ]

    def __init__(self, converter=None, **parameters):
        super().__init__(converter, **parameters)
        self._tree: TreeField | None = None
        self._tree_key = None
        self._positions_dirty = True
        self._acc = None          # accelerations at the particles' positions ...
        self._acc_key = None      # ... under these settings
        self.levels = np.empty(0, dtype=np.int64)
        self._tree_counters = TreeCounters()

    # caches -------------------------------------------------------------------
    def _particles_modified(self, name: str) -> None:
        if name in ("mass", "eps"):
            self._tree = None
        if name in ("mass", "eps", "position"):
            self._positions_dirty = True
            self._acc = None

    def _eps(self) -> np.ndarray | float:
        if "eps" in self.particles.fields:
            return self.particles.raw("eps")
        return float(self.parameters.epsilon)

    def softening(self, targets) -> np.ndarray | float:
        """Each target's softening (the particles' ``eps`` field where there is one, else ``epsilon``)."""
        eps = self._eps()
        return eps if np.isscalar(eps) else eps[targets]

    def _settings(self):
        p = self.parameters
        return (p.theta, p.softening, p.quadrupole, p.leaf_size, p.group_size, p.rebuild_growth, p.threads,
                p.epsilon, p.kernel)

    def tree(self, positions=None) -> TreeField:
        """The tree at ``positions`` (default: the particles'), built, refreshed or reused as needed."""
        self._check_running()
        if len(self.masses) == 0:
            raise ParticleError(f"{self.name}: no particles; add_particles before asking for the field")
        x = self.positions if positions is None else positions
        key = self._settings()
        if self._tree is None or self._tree_key != key or self._tree.n != len(self.masses):
            p = self.parameters
            self._tree = TreeField(x, self.masses, self._eps(), theta=p.theta, softening=p.softening,
                                   quadrupole=p.quadrupole, leaf_size=p.leaf_size, group_size=p.group_size,
                                   rebuild_growth=p.rebuild_growth, threads=p.threads, kernel=p.kernel,
                                   counters=self._tree_counters)
            self._tree_key = key
        elif positions is not None or self._positions_dirty:
            self._tree.refresh(x)
        self._positions_dirty = positions is not None
        return self._tree

    @property
    def tree_counters(self) -> TreeCounters:
        """Builds, refreshes, interactions and seconds of this code's trees, cumulative."""
        return self._tree_counters

    # field ------------------------------------------------------------------
    def field_at(self, points) -> Field:
        t = self.tree()
        t0 = _time.perf_counter()
        f = t.field_at(points, self.parameters.epsilon)
        self._count(t0)
        return f

    def self_field(self, targets=None) -> Field:
        return self.accelerations(targets)

    def _checked_positions(self, positions):
        """``positions`` of every source as a contiguous (N, 3) float64 array, or None; else a clear error."""
        if positions is None:
            return None
        positions = np.ascontiguousarray(positions, dtype=np.float64)
        if positions.shape != (len(self.masses), 3):
            raise ParticleError(f"{self.name}.accelerations: positions must have shape "
                                f"({len(self.masses)}, 3), got {positions.shape}")
        return positions

    def accelerations(self, targets=None, positions=None) -> Field:
        """Field of all particles at particles ``targets`` (None: all), self term excluded.

        ``positions`` (N,3), when given, are where every particle is for this
        evaluation (e.g. a bridge's predicted positions); the particles
        themselves are not moved. The tree is refreshed, not rebuilt, unless
        its quality measure asks for a rebuild.
        """
        positions = self._checked_positions(positions)
        t = self.tree(positions)
        t0 = _time.perf_counter()
        f = t.field(targets)
        self._count(t0)
        if targets is None and positions is None:
            self._acc, self._acc_key = f.acceleration, self._settings()
        return f

    def _count(self, t0: float) -> None:
        c = self.counters
        c.evaluations += 1
        c.interactions = self._tree_counters.interactions
        c.seconds_force += _time.perf_counter() - t0

    def potential(self) -> float:
        return 0.5 * float(np.dot(self.masses, self.self_field().potential))

    # block-step integrator -----------------------------------------------------
    def _desired_levels(self, acc: np.ndarray, eps, era: float, idx, t: float) -> np.ndarray:
        """Level k with era / 2^k <= C sqrt(eps / |a|), clipped at 0; step underflow raises."""
        p = self.parameters
        amag = np.sqrt(np.einsum("ij,ij->i", acc, acc))
        e = eps if np.isscalar(eps) else eps[idx]
        with np.errstate(divide="ignore"):
            dt = p.step_factor * np.sqrt(e / amag)
        k = tl.level_for(dt, era)
        if k.size and k.max() > p.max_level:
            j = int(np.argmax(k))
            i = j if idx is None else int(np.asarray(idx)[j])
            raise TimeError(
                f"{self.name}: step underflow at t = {t}: particle {i} needs dt = {dt[j]:.3e} "
                f"< dt_max / 2**max_level = {era / 2 ** p.max_level:.3e}; raise max_level or epsilon")
        return k

    def evolve(self, t_end: float) -> None:
        self._check_running()
        t_end = check_target_time(self.name, t_end, self._t)
        if t_end == self._t:
            return
        p = self.parameters
        if p.dt_max is None:
            raise ParameterError(f"{self.name}: parameters.dt_max is not set; set it before evolve_model "
                                 "(the longest block step, e.g. 1/64 of a dynamical time)")
        if len(self.masses) == 0:
            raise ParticleError(f"{self.name}: no particles to evolve; add_particles first")
        eps = self._eps()
        if np.min(eps) <= 0:
            raise ParameterError(f"{self.name}: block steps dt = C sqrt(eps/|a|) need softening > 0; "
                                 "set parameters.epsilon (or the particles' eps)")
        # Eras end on multiples of dt_max (from t = 0) or at t_end. The call is
        # atomic: an error in any era puts back the state of the call's start.
        saved = (self.positions.copy(), self.velocities.copy(), self._acc, self._acc_key, self.levels, self._t)
        try:
            for t1 in tl.Timeline(0.0, p.dt_max).boundaries(self._t, t_end):
                self._era(t1, eps)
        except Exception:
            x, v, self._acc, self._acc_key, self.levels, self._t = saved
            self.positions[...] = x
            self.velocities[...] = v
            self._positions_dirty = True
            raise

    def _era(self, t1: float, eps) -> None:
        """Advance every particle from self._t to t1 on block steps; all synchronised at t1."""
        p = self.parameters
        era = t1 - self._t
        if era <= 0:
            return
        K = p.max_level
        top = 1 << K
        tick = era / top
        x, v, n = self.positions, self.velocities, len(self.masses)
        # Work on copies so that a failure mid-era leaves the particles untouched.
        x, v = x.copy(), v.copy()
        if self._acc is None or self._acc_key != self._settings():
            self.accelerations()
        acc = self._acc.copy()
        level = self._desired_levels(acc, eps, era, None, self._t)
        start = np.zeros(n, dtype=np.int64)
        length = tl.level_ticks(level, K)
        v += 0.5 * (length * tick)[:, None] * acc
        now = 0
        steps = particle_steps = 0
        while now < top:
            t_next = int(np.min(start + length))
            x += ((t_next - now) * tick) * v
            now = t_next
            active = np.flatnonzero(start + length == now)
            # every particle is at its drifted position x: refresh the tree there
            f = self.accelerations(active, positions=x).acceleration
            v[active] += 0.5 * (length[active] * tick)[:, None] * f
            acc[active] = f
            steps += 1
            particle_steps += len(active)
            if now == top:
                break
            want = self._desired_levels(f, eps, era, active, self._t + now * tick)
            new = tl.next_level(level[active], want, now, K)
            level[active] = new
            length[active] = tl.level_ticks(new, K)
            start[active] = now
            v[active] += 0.5 * (length[active] * tick)[:, None] * f
        if not (np.isfinite(x).all() and np.isfinite(v).all()):
            raise ParticleError(f"{self.name}: non-finite positions or velocities at t = {t1}")
        self.positions[...] = x
        self.velocities[...] = v
        self._acc, self._acc_key = acc, self._settings()
        self._positions_dirty = False  # the tree was last refreshed at x
        self.levels = level
        self._t = t1
        c = self.counters
        c.steps += steps
        c.particle_steps += particle_steps
