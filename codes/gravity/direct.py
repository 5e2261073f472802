"""Exact O(N^2) direct summation: the oracle for every gravity test, and a gravity code.

Two implementations of one formula, the softened Newtonian field

    a_i = sum_{j != i} G m_j (x_j - x_i) f(r_ij),   phi_i = sum_{j != i} G m_j w(r_ij)

with Plummer softening f = (r^2 + eps^2)^(-3/2), w = -(r^2 + eps^2)^(-1/2), or
the GADGET-2 cubic spline (Springel 2005 eq. 4; h = 2.8 eps, Newtonian for
r >= h):

* :func:`direct_field`: the C++ kernel (codes/_native/src/direct_sum.cpp,
  gravity_double.cpp) on the best instruction set the CPU has
  (``codes._native.info()``), OpenMP over targets; ``precision="double"``
  (the default: the oracle, the same bits on every instruction set) or
  ``"mixed"`` (float32 pairs, float64 sums; Plummer only);
* :func:`direct_field_numpy`: its NumPy twin, used by the tests.

:class:`DirectGravity` holds particles and evolves them with a shared-step
kick-drift-kick leapfrog on the integer timeline, so it can be a system in a
Bridge.
"""

from __future__ import annotations

import time as _time

import numpy as np

from .._native import _core
from ..errors import ParameterError, ParticleError, TimeError
from ..interface import Field, Parameter, check_target_time, non_negative, non_negative_int, positive
from ..registry import register
from ..timeline import Timeline
from ..units import LENGTH, TIME
from .base import ParticleGravityCode

__all__ = ["DirectGravity", "direct_field", "direct_field_numpy", "SOFTENINGS"]

SOFTENINGS = ("plummer", "spline")
PRECISIONS = ("double", "mixed")


def _softening_code(softening: str) -> int:
    try:
        return SOFTENINGS.index(softening)
    except ValueError:
        raise ParameterError(f"softening must be one of {list(SOFTENINGS)}, got {softening!r}") from None


def _as_points(a, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ParticleError(f"{name} must have shape (N, 3), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ParticleError(f"{name}: point {int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])} is not finite")
    return arr


def direct_field(targets, sources, masses, eps: float = 0.0, softening: str = "plummer", *, G: float = 1.0,
                 self_index=None, threads: int = 0, simd: bool = True, precision: str = "double") -> Field:
    """Field of point masses ``(sources, masses)`` at ``targets`` by the C++ kernel.

    ``self_index[i]`` is the source index of target i (its own term is left
    out) or -1; None means the targets are not among the sources.
    ``simd=False`` runs the scalar instruction set whatever the CPU has;
    ``precision`` is "double" or "mixed" (spline softening always runs double).
    """
    t = _as_points(targets, "targets")
    s = _as_points(sources, "sources")
    m = np.ascontiguousarray(masses, dtype=np.float64)
    if m.shape != (len(s),):
        raise ParticleError(f"masses must have shape ({len(s)},), got {m.shape}")
    if not (np.isfinite(eps) and eps >= 0):
        raise ParameterError(f"eps must be finite and >= 0, got {eps}")
    si = None
    if self_index is not None:
        si = np.ascontiguousarray(self_index, dtype=np.int64)
        if si.shape != (len(t),):
            raise ParticleError(f"self_index must have shape ({len(t)},), got {si.shape}")
    if precision not in PRECISIONS:
        raise ParameterError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
    p = _core.DirectParams()
    p.G, p.eps, p.threads, p.simd = float(G), float(eps), int(threads), bool(simd)
    p.softening = getattr(_core.DirectSoftening, SOFTENINGS[_softening_code(softening)])
    p.precision = getattr(_core.DirectPrecision, precision)
    acc = np.empty_like(t)
    pot = np.empty(len(t))
    _core.direct_accelerations(p, t, si, s, m, acc, pot)
    return Field(acc, pot)


def _spline_fw(r: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """GADGET-2 spline kernel: f with a = -m r_vec f, and w with phi = m w (Springel 2005 eq. 4)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        rinv = 1.0 / r
        f = rinv**3
        w = -rinv
        if h > 0:
            u = r / h
            inner = u < 0.5
            outer = (u >= 0.5) & (u < 1.0)
            ui, uo = u[inner], u[outer]
            f[inner] = (32.0 / 3.0 + ui**2 * (32.0 * ui - 38.4)) / h**3
            w[inner] = (-2.8 + ui**2 * (16.0 / 3.0 + ui**2 * (6.4 * ui - 9.6))) / h
            f[outer] = (64.0 / 3.0 - 48.0 * uo + 38.4 * uo**2 - 32.0 / 3.0 * uo**3 - 1.0 / 15.0 / uo**3) / h**3
            w[outer] = (1.0 / (15.0 * uo) - 3.2 + uo**2 * (32.0 / 3.0 + uo * (-16.0 + uo * (9.6 - 32.0 / 15.0 * uo)))) / h
    return f, w


def direct_field_numpy(targets, sources, masses, eps: float = 0.0, softening: str = "plummer", *, G: float = 1.0,
                       self_index=None, block: int = 256) -> Field:
    """NumPy twin of :func:`direct_field` (same formula, blocks of targets)."""
    t = _as_points(targets, "targets")
    s = _as_points(sources, "sources")
    m = np.asarray(masses, dtype=np.float64)
    _softening_code(softening)
    acc = np.zeros_like(t)
    pot = np.zeros(len(t))
    for i0 in range(0, len(t), block):
        d = s[None, :, :] - t[i0:i0 + block, None, :]  # (B, N, 3)
        r2 = np.einsum("bnk,bnk->bn", d, d)
        if softening == "plummer":
            with np.errstate(divide="ignore"):
                rinv = 1.0 / np.sqrt(r2 + eps * eps)
            f, w = rinv**3, -rinv
        else:
            f, w = _spline_fw(np.sqrt(r2), 2.8 * eps)
        mf, mw = m * f, m * w
        if self_index is not None:
            rows = np.arange(len(d))
            cols = np.asarray(self_index[i0:i0 + block])
            keep = cols >= 0
            mf[rows[keep], cols[keep]] = 0.0
            mw[rows[keep], cols[keep]] = 0.0
        acc[i0:i0 + block] = G * np.einsum("bn,bnk->bk", mf, d)
        pot[i0:i0 + block] = G * mw.sum(axis=1)
    return Field(acc, pot)


@register
class DirectGravity(ParticleGravityCode):
    """Exact direct-summation gravity code (C++ kernel) with a shared-step leapfrog.

    ``evolve_model(t)`` takes kick-drift-kick steps of ``timestep`` on the
    integer timeline anchored at t = 0 and ends exactly at t (a short last
    step where t is off the grid). Accelerations are cached between steps and
    recomputed only after positions or masses change, so a bridge kick
    (velocities only) costs no force evaluation.
    """

    name = "direct"
    declared_parameters = [
        Parameter("epsilon", 0.0, "softening length", dim=LENGTH, check=non_negative),
        Parameter("softening", "plummer", "softening law: plummer or GADGET-2 spline", choices=SOFTENINGS),
        Parameter("timestep", None, "shared leapfrog step for evolve_model", dim=TIME, check=positive),
        Parameter("threads", 0, "OpenMP threads for the kernel (0: OpenMP's default)", check=non_negative_int),
    ]

    def __init__(self, converter=None, **parameters):
        super().__init__(converter, **parameters)
        self._acc = None

    def _particles_modified(self, name: str) -> None:
        if name in ("mass", "position"):
            self._acc = None

    def _field(self, points, self_index, sources=None) -> Field:
        p = self.parameters
        src = self.positions if sources is None else sources
        t0 = _time.perf_counter()
        f = direct_field(points, src, self.masses, p.epsilon, p.softening, self_index=self_index, threads=p.threads)
        c = self.counters
        c.evaluations += 1
        c.interactions += len(points) * len(self.masses)
        c.seconds_force += _time.perf_counter() - t0
        if not (np.isfinite(f.acceleration).all() and np.isfinite(f.potential).all()):
            bad = int(np.flatnonzero(~np.isfinite(f.acceleration).all(axis=1) | ~np.isfinite(f.potential))[0])
            raise ParticleError(
                f"{self.name}: non-finite field at point {bad}: coincident particles with epsilon = "
                f"{p.epsilon}; set parameters.epsilon > 0 or separate the particles"
            )
        return f

    def field_at(self, points) -> Field:
        self._check_running()
        return self._field(_as_points(points, f"{self.name}.field_at(points)"), None)

    def self_field(self, targets=None) -> Field:
        return self.accelerations(targets)

    def accelerations(self, targets=None, positions=None) -> Field:
        """Field of all particles at particles ``targets`` (None: all), self term excluded.

        ``positions`` (N,3), when given, are where every particle is for this
        evaluation (a coupler's predicted positions); the particles are not moved.
        """
        self._check_running()
        n = len(self.masses)
        idx = np.arange(n, dtype=np.int64) if targets is None else np.asarray(targets, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ParticleError(f"{self.name}.accelerations: target index out of range 0..{n - 1}")
        src = self.positions if positions is None else _as_points(positions, f"{self.name}.accelerations(positions)")
        if src.shape != (n, 3):
            raise ParticleError(f"{self.name}.accelerations: positions must have shape ({n}, 3), got {src.shape}")
        return self._field(src[idx], idx, sources=src)

    def potential(self) -> float:
        return 0.5 * float(np.dot(self.masses, self.self_field().potential))

    def _accelerations(self) -> np.ndarray:
        if self._acc is None:
            self._acc = self.self_field().acceleration
        return self._acc

    def evolve(self, t_end: float) -> None:
        self._check_running()
        t_end = check_target_time(self.name, t_end, self._t)
        if t_end == self._t:
            return
        dt = self.parameters.timestep
        if dt is None:
            raise ParameterError(
                f"{self.name}: parameters.timestep is not set; set it before evolve_model "
                "(e.g. code.parameters.timestep = 0.01 | nbody time)"
            )
        if len(self.masses) == 0:
            raise ParticleError(f"{self.name}: no particles to evolve; add_particles first")
        x, v = self.positions, self.velocities
        everyone = np.arange(len(x), dtype=np.int64)
        t = self._t
        for t_next in Timeline(0.0, dt).boundaries(t, t_end):
            h = t_next - t
            if h <= 0:
                raise TimeError(f"{self.name}: step underflow at t = {t} (step {h})")
            # KDK on copies, committed only once the new forces are finite: a step
            # that fails leaves the particles and the clock as they were.
            v_half = v + 0.5 * h * self._accelerations()
            x_new = x + h * v_half
            a_new = self._field(x_new, everyone, sources=x_new).acceleration
            x[...] = x_new
            v[...] = v_half + 0.5 * h * a_new
            self._acc = a_new
            t = t_next
            self._t = t
            self.counters.steps += 1
