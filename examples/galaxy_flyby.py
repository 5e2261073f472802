"""A disk galaxy under FAST, kicked by a passing satellite through a Bridge (FAST as a System).

The galaxy scene's codes (SPH gas with cooling and supernova-like heating, a
live halo and stars, tree gravity; bridge/scenes/galaxy.py) run under FAST on
their own block steps; a Plummer satellite of 1e9 Msun (DirectGravity) flies
past at 15 kpc. The Bridge (Fujii et al. 2007) kicks each by the other's field
every 2.35 Myr, so FAST evolves between the Bridge's kicks and ends each of
its evolve calls exactly at the Bridge's step ends (two-way coupling).

    python examples/galaxy_flyby.py [--n 2000] [--t-end 50]
"""

import argparse

import astropy.units as u
import numpy as np

from bridge import Bridge
from bridge.scenes import galaxy
from codes.gravity import DirectGravity
from codes.ic import plummer
from codes.units import nbody_units


def main(n=2000, t_end=50 * u.Myr, dt=2.35 * u.Myr):
    units = galaxy.UNITS
    fast, gas, _ = galaxy.build(n, "fast")
    sat_units = nbody_units(mass=1e9 * u.Msun, length=1 * u.kpc)  # the Bridge rescales between the two
    sat = plummer(100, seed=5, converter=sat_units)
    sat.position = sat.position + [15, -40, 0] * u.kpc
    sat.velocity = sat.velocity + [0, 400, 0] * u.km / u.s
    satellite = DirectGravity(sat_units, timestep=dt / 8, epsilon=0.2 * u.kpc)
    satellite.particles.add_particles(sat)

    system = Bridge(timestep=dt, converter=units)
    system.add_system(fast, (satellite,))
    system.add_system(satellite, (fast,))
    p_gal0, p_sat0 = momentum(fast.particles), momentum(satellite.particles)
    for t in np.linspace(0, 1, 6)[1:] * t_end:
        system.evolve_model(t)
        d = np.average(satellite.particles.position.to_value(u.kpc), axis=0, weights=satellite.masses)
        print(f"t = {system.model_time.to(u.Myr):7.2f}   satellite at {np.linalg.norm(d):6.2f} kpc   "
              f"{len(gas.parameters.feedback.events)} heating events in the gas")
    dp_gal = momentum(fast.particles) - p_gal0
    dp_total = dp_gal + momentum(satellite.particles) - p_sat0
    system.stop()
    return {"time": fast.time, "dp_galaxy": dp_gal, "dp_total": dp_total}


def momentum(p):
    """Total momentum of a particle set (Msun km/s)."""
    return np.sum(p.mass[:, None] * p.velocity, axis=0).to(u.Msun * u.km / u.s)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="gas particles of the galaxy scene")
    ap.add_argument("--t-end", type=float, default=50.0, help="end time in Myr")
    a = ap.parse_args()
    out = main(a.n, a.t_end * u.Myr)
    print(f"momentum given to the galaxy {np.linalg.norm(out['dp_galaxy']):.3e}, total momentum change "
          f"{np.linalg.norm(out['dp_total']):.3e} (the tree's force error breaks action = reaction)")
