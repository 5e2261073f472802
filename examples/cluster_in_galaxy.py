"""A Plummer star cluster (DirectGravity) orbiting inside a live galaxy (rebound or DirectGravity).

Each code has its own units (the cluster in 1e5 Msun and 10 pc, the galaxy in
1e10 Msun and 1 kpc); the bridge rescales at the boundary. The cluster feels
the galaxy; the galaxy does not feel the cluster (one-way coupling).

    python examples/cluster_in_galaxy.py [--galaxy-code rebound|direct] [--t-end 100]
"""

import argparse

import astropy.units as u
import numpy as np

from bridge import Bridge
from bridge.scenes.cluster_in_galaxy import CLUSTER_UNITS, GALAXY_UNITS, make_cluster, make_galaxy
from codes.gravity import DirectGravity, ReboundGravity


def main(galaxy_code="rebound", t_end=100 * u.Myr, dt=1 * u.Myr):
    Galaxy = ReboundGravity if galaxy_code == "rebound" else DirectGravity
    galaxy = Galaxy(GALAXY_UNITS, timestep=dt, epsilon=0.3 * u.kpc)
    if galaxy_code == "rebound":
        galaxy.parameters.integrator = "leapfrog"
    galaxy.particles.add_particles(make_galaxy(1000))
    cluster = DirectGravity(CLUSTER_UNITS, timestep=dt / 16, epsilon=0.5 * u.pc)
    cluster.particles.add_particles(make_cluster(500))

    system = Bridge(timestep=dt, converter=GALAXY_UNITS)
    system.add_system(cluster, (galaxy,))
    system.add_system(galaxy)
    for t in np.linspace(0, 1, 6)[1:] * t_end:
        system.evolve_model(t)
        com = np.average(cluster.particles.position, axis=0, weights=cluster.masses)
        print(f"t = {system.model_time.to(u.Myr):7.2f}   cluster centre at {com.to(u.kpc).round(3)}")
    system.stop()
    return com


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--galaxy-code", choices=["rebound", "direct"], default="rebound")
    ap.add_argument("--t-end", type=float, default=100.0, help="Myr")
    a = ap.parse_args()
    main(a.galaxy_code, a.t_end * u.Myr)
