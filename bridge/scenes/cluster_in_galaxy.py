"""A star cluster orbiting inside a live galaxy: the foundation's Bridge demo.

The cluster (a Plummer sphere, DirectGravity, its own units of 1e5 Msun and
10 pc) is kicked by the galaxy's field; the galaxy (a Plummer sphere of
1e11 Msun, scale 5 kpc, in rebound or DirectGravity, units of 1e10 Msun and
1 kpc) evolves on its own and does not feel the cluster (one-way coupling:
the cluster is 1e-6 of the galaxy's mass). Gravity only: no hydro code is
built. The report gives the cluster's orbit, the change of its internal
energy (kinetic energy about its centre of mass plus self-potential: only the
galaxy's tides change it, which are weak 8 kpc out for a 10 pc cluster), the
galaxy's energy error (it feels nothing but itself, so that is the
integrator's error alone) and the wall time.
"""

from __future__ import annotations

import time

import astropy.units as u
import numpy as np

from codes import Particles, nbody_units
from codes.gravity import DirectGravity, ReboundGravity
from codes.ic import plummer

from ..bridge import Bridge
from .registry import Scene, declared, register

__all__ = ["build", "run", "table", "SCENE", "make_cluster", "make_galaxy", "circular_speed", "internal_energy",
           "GALAXY_UNITS", "CLUSTER_UNITS"]

GALAXY_UNITS = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)
CLUSTER_UNITS = nbody_units(mass=1e5 * u.Msun, length=10 * u.pc)
GALAXY_MASS = 1e11 * u.Msun
GALAXY_SCALE = 5 * u.kpc  # Plummer scale radius
ORBIT_RADIUS = 8 * u.kpc


def make_galaxy(n: int, seed: int = 1) -> Particles:
    """A Plummer galaxy of GALAXY_MASS and scale radius GALAXY_SCALE."""
    from codes.ic.plummer import PLUMMER_A

    # Henon-unit sphere read through a converter that makes its scale radius GALAXY_SCALE
    return plummer(n, seed=seed, converter=nbody_units(mass=GALAXY_MASS, length=GALAXY_SCALE / PLUMMER_A))


def circular_speed(r: u.Quantity) -> u.Quantity:
    """Circular speed in the analytic Plummer galaxy."""
    import astropy.constants as const

    return np.sqrt(const.G * GALAXY_MASS * r**2 / (r**2 + GALAXY_SCALE**2) ** 1.5).to(u.km / u.s)


def make_cluster(n: int, seed: int = 2) -> Particles:
    """A Plummer cluster of 1e5 Msun (virial radius 10 pc) on a circular orbit at ORBIT_RADIUS."""
    p = plummer(n, seed=seed, converter=CLUSTER_UNITS)
    p.position = p.position + [1, 0, 0] * ORBIT_RADIUS
    p.velocity = p.velocity + [0, 1, 0] * circular_speed(ORBIT_RADIUS)
    return p


def build(n_cluster: int = 500, n_galaxy: int = 1000, galaxy_code: str = "rebound", dt=1 * u.Myr):
    """The codes and the bridge of the scene, ready to evolve."""
    galaxy = (ReboundGravity(GALAXY_UNITS, integrator="leapfrog", timestep=dt, epsilon=0.3 * u.kpc)
              if galaxy_code == "rebound" else DirectGravity(GALAXY_UNITS, timestep=dt, epsilon=0.3 * u.kpc))
    galaxy.particles.add_particles(make_galaxy(n_galaxy))
    cluster = DirectGravity(CLUSTER_UNITS, timestep=dt / 16, epsilon=0.5 * u.pc)
    cluster.particles.add_particles(make_cluster(n_cluster))
    system = Bridge(timestep=dt, converter=GALAXY_UNITS)
    system.add_system(cluster, (galaxy,))  # the cluster feels the galaxy
    system.add_system(galaxy)  # the galaxy evolves alone (one-way coupling)
    return system, cluster, galaxy


def run(t_end, n_cluster: int, n_galaxy: int, galaxy_code: str, outputs: int, progress=lambda *a: None) -> list[dict]:
    """Evolve the scene; one row per output time with orbit, energy errors and wall time.

    ``progress(scene, "", row)`` is called after each output (row: t, t_end, wall in Myr and s, Bridge steps)."""
    system, cluster, galaxy = build(n_cluster, n_galaxy, galaxy_code)
    e_cl0, e_gal0 = internal_energy(cluster), galaxy.kinetic() + galaxy.potential()
    rows, t0 = [], time.perf_counter()
    for t in np.linspace(0, 1, outputs + 1)[1:] * t_end:
        system.evolve_model(t)
        com = np.average(cluster.particles.position.to_value(u.kpc), axis=0, weights=cluster.masses)
        e_cl, e_gal = internal_energy(cluster), galaxy.kinetic() + galaxy.potential()
        rows.append({
            "t_Myr": float(system.model_time.to_value(u.Myr)),
            "r_orbit_kpc": float(np.linalg.norm(com)),
            "dE_cluster": abs(e_cl / e_cl0 - 1),
            "dE_galaxy": abs(e_gal / e_gal0 - 1),
            "wall_s": time.perf_counter() - t0,
        })
        progress("cluster_in_galaxy", "", {"t": rows[-1]["t_Myr"], "t_end": float(t_end.to_value(u.Myr)),
                                           "wall": rows[-1]["wall_s"], "steps": system.counters["steps"]})
    rows[-1]["counters"] = dict(system.counters, cluster_steps=cluster.counters.steps,
                                galaxy_steps=galaxy.counters.steps)
    system.stop()
    return rows


def internal_energy(code) -> float:
    """Kinetic energy about the centre of mass plus self-potential, code units."""
    m, v = code.masses, code.velocities
    dv = v - np.average(v, axis=0, weights=m)
    return 0.5 * float(np.sum(m * np.einsum("ij,ij->i", dv, dv))) + code.potential()


def table(rows: list[dict]) -> str:
    head = f"{'t [Myr]':>9} {'r_orbit [kpc]':>14} {'|dE/E| cl. int.':>15} {'|dE/E| galaxy':>14} {'wall [s]':>9}"
    lines = [head] + [
        f"{r['t_Myr']:9.2f} {r['r_orbit_kpc']:14.4f} {r['dE_cluster']:15.3e} {r['dE_galaxy']:14.3e} {r['wall_s']:9.2f}"
        for r in rows
    ]
    c = rows[-1].get("counters")
    if c:
        lines.append(f"bridge steps {c['steps']}, field evaluations {c['field_evaluations']}, cluster steps "
                     f"{c['cluster_steps']}, galaxy steps {c['galaxy_steps']}; seconds in kicks "
                     f"{c['seconds_kick']:.2f}, in code evolves {c['seconds_evolve']:.2f}")
    lines.append("cluster internal energy changes by the galaxy's tides (the same at 4x smaller steps); "
                 "the galaxy feels only itself, so its |dE/E| is integration error")
    return "\n".join(lines)


def _run_scene(n: int = 500, t_end: float = 50.0, outputs: int = 5, n_galaxy: int = 1000,
               galaxy_code: str = "rebound", progress=lambda *a: None) -> dict:
    """The registry's run: t_end in Myr, n cluster particles."""
    rows = run(t_end * u.Myr, n, n_galaxy, galaxy_code, outputs, progress)
    return {"scene": "cluster_in_galaxy", "n": n, "n_galaxy": n_galaxy, "galaxy_code": galaxy_code, "rows": rows}


def _scene_table(results: list[dict]) -> str:
    return "\n\n".join(
        f"scene cluster_in_galaxy: Plummer cluster (N = {r['n']}, DirectGravity) in a live Plummer galaxy "
        f"(N = {r['n_galaxy']}, {r['galaxy_code']}), Bridge dt = 1 Myr, one-way coupling\n" + table(r["rows"])
        for r in results)


SCENE = register(Scene(
    name="cluster_in_galaxy", what="a star cluster orbiting in a live galaxy, coupled by the Bridge (gravity only)",
    codes=("direct", "rebound"), run=_run_scene, table=_scene_table,
    parameters=declared(_run_scene, ("n", "", "cluster particles"), ("t_end", "Myr", "end time"),
                        ("outputs", "", "outputs (rows of the table)"), ("n_galaxy", "", "galaxy particles"),
                        ("galaxy_code", "", "the galaxy's gravity code", "rebound", "direct"), option=True)))
