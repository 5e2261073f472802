"""A star and a planet in two different codes, coupled by a Bridge.

The star lives in DirectGravity, the planet in rebound; neither code knows the
other exists. The bridge kicks each with the other's field (two-way coupling),
so the pair follows a Kepler orbit with second-order accuracy in the bridge step.

    python examples/kepler_bridge.py [--steps-per-orbit 1000] [--orbits 3]
"""

import argparse

import astropy.units as u
import numpy as np

from bridge import Bridge
from codes import Particles, nbody_units
from codes.gravity import DirectGravity, ReboundGravity


def main(steps_per_orbit=1000, orbits=3):
    conv = nbody_units(mass=1 * u.Msun, length=1 * u.au)
    period = 2 * np.pi * np.sqrt((1 * u.au) ** 3 / (1.001 * conv.G * u.Msun)).to(u.yr)
    dt = period / steps_per_orbit
    star, planet = DirectGravity(conv, timestep=dt), ReboundGravity(conv, integrator="leapfrog", timestep=dt)
    star.particles.add_particles(Particles(1, converter=conv, mass=[1.0] * u.Msun))
    v = np.sqrt(1.001 * conv.G * u.Msun / u.au).to(u.km / u.s)
    planet.particles.add_particles(Particles(1, converter=conv, mass=[1e-3] * u.Msun,
                                             position=[[1, 0, 0]] * u.au, velocity=[[0, 1, 0]] * v))
    system = Bridge(timestep=dt)
    system.add_system(star, (planet,))
    system.add_system(planet, (star,))
    e0 = system.energy().total
    for k in range(1, orbits + 1):
        system.evolve_model(k * period)
        sep = (planet.particles.position - star.particles.position)[0]
        e = system.energy().total
        print(f"t = {system.model_time.to(u.yr):8.4f}  separation = {sep.to(u.au).round(6)}  |dE/E| = {abs(e / e0 - 1):.2e}")
    return abs(e / e0 - 1)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps-per-orbit", type=int, default=1000)
    ap.add_argument("--orbits", type=int, default=3)
    a = ap.parse_args()
    main(a.steps_per_orbit, a.orbits)
