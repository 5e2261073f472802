"""Gravity-only references by rebound itself (Rein & Liu 2012; IAS15: Rein & Spiegel 2015; WHFast: Rein & Tamayo 2015).

Drives ``rebound.Simulation`` directly, not through codes.gravity's adapter,
so a test that compares a code with it compares two independent integrators
of the same equations: Plummer softening ``sim.softening`` (the law
codes.gravity calls "plummer"), G = 1. IAS15 is the 15th-order adaptive
integrator accurate to machine precision over many orbits; WHFast is the
Wisdom-Holman map, exact for a two-body orbit up to round-off.
``n_active`` makes the particles after the first ``n_active`` test
particles (they feel the others and pull on nothing; no energies then).
"""

from __future__ import annotations

import numpy as np
import rebound

from ..errors import ParameterError

__all__ = ["rebound_run", "plummer_energy"]


def plummer_energy(masses, positions, velocities, epsilon: float) -> float:
    """K + W with W = -sum_(i<j) m_i m_j / sqrt(r_ij^2 + eps^2), by NumPy pair sums (O(N^2) memory).

    Computed here rather than by ``sim.energy()``, whose potential omits the
    softening (measured: its "energy" of a softened IAS15 run drifts by 0.6%
    while this one is conserved to 1e-12).
    """
    m, x, v = (np.asarray(a, dtype=np.float64) for a in (masses, positions, velocities))
    d = x[:, None, :] - x[None, :, :]
    r = np.sqrt(np.einsum("ijk,ijk->ij", d, d) + epsilon * epsilon)
    iu = np.triu_indices(len(m), 1)
    return 0.5 * float(np.sum(m * np.einsum("ij,ij->i", v, v))) - float(np.sum(m[iu[0]] * m[iu[1]] / r[iu]))


def rebound_run(masses, positions, velocities, t_end: float, *, epsilon: float = 0.0, integrator: str = "ias15",
                dt: float | None = None, n_active: int | None = None) -> dict:
    """Evolve the particles to ``t_end`` (exactly); positions, velocities, start and end energies."""
    m = np.ascontiguousarray(masses, dtype=np.float64)
    x = np.ascontiguousarray(positions, dtype=np.float64)
    v = np.ascontiguousarray(velocities, dtype=np.float64)
    n = len(m)
    if x.shape != (n, 3) or v.shape != (n, 3):
        raise ParameterError("rebound_run: positions and velocities must be (N, 3) with N = len(masses)")
    if integrator not in ("ias15", "whfast"):
        raise ParameterError(f"rebound_run: integrator must be 'ias15' or 'whfast', got {integrator!r}")
    if integrator == "whfast" and dt is None:
        raise ParameterError("rebound_run: WHFast needs a fixed step dt")
    sim = rebound.Simulation()
    sim.G = 1.0
    sim.integrator = integrator
    sim.softening = float(epsilon)
    if dt is not None:
        sim.dt = float(dt)
    for _ in range(n):  # placeholders, filled at once below
        sim.add(m=0.0)
    sim.set_serialized_particle_data(m=m, xyz=x, vxvyvz=v)
    if n_active is not None:
        sim.N_active = int(n_active)
        sim.testparticle_type = 0
    e0 = plummer_energy(m, x, v, epsilon) if n_active is None else None
    sim.integrate(float(t_end), exact_finish_time=1)
    sim.synchronize()
    x1, v1 = np.empty_like(x), np.empty_like(v)
    sim.serialize_particle_data(xyz=x1, vxvyvz=v1)
    e1 = plummer_energy(m, x1, v1, epsilon) if n_active is None else None
    return {"position": x1, "velocity": v1, "energy0": e0, "energy": e1, "t": sim.t, "steps": sim.steps_done}
