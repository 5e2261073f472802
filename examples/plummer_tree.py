"""A Plummer star cluster evolved with the tree code's individual block steps: no hydro, no bridge.

The same cluster in physical units (1e5 Msun, 1 pc) is run with TreeGravity
and, for the error it should have, checked against energy conservation; the
run prints the energy error against wall time and what the tree did.

    python examples/plummer_tree.py [--n 5000] [--crossing-times 2] [--theta 0.6]
"""

import argparse
import time

import astropy.units as u
import numpy as np

from codes import nbody_units
from codes.gravity import TreeGravity
from codes.ic import plummer


def main(n=5000, crossing_times=2.0, theta=0.6):
    conv = nbody_units(mass=1e5 * u.Msun, length=1 * u.pc)
    t_cross = 2 * np.sqrt(2) * conv.time_si * u.s  # Henon units: t_cr = 2 sqrt(2)
    code = TreeGravity(conv, epsilon=0.01 * u.pc, theta=theta, step_factor=0.05, dt_max=t_cross / 32)
    code.particles.add_particles(plummer(n, seed=3, converter=conv))
    e0 = code.kinetic_energy + code.potential_energy
    t0 = time.perf_counter()
    print(f"{'t [Myr]':>8} {'|dE/E|':>9} {'wall [s]':>9}")
    for t in np.linspace(0, crossing_times, 5)[1:] * t_cross:
        code.evolve_model(t)
        e = code.kinetic_energy + code.potential_energy
        err = abs(float((e - e0) / e0))
        print(f"{t.to_value(u.Myr):>8.3f} {err:>9.2e} {time.perf_counter() - t0:>9.2f}")
    c, tc = code.counters, code.tree_counters
    print(f"block steps {c.steps}, particle-steps {c.particle_steps} ({c.particle_steps / (c.steps * n):.0%} of "
          f"shared steps); tree builds {tc.builds}, refreshes {tc.refreshes}, interactions {tc.interactions:.3e}; "
          f"levels in use {np.unique(code.levels).tolist()}")
    code.stop()
    return err


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--crossing-times", type=float, default=2.0)
    ap.add_argument("--theta", type=float, default=0.6)
    a = ap.parse_args()
    main(a.n, a.crossing_times, a.theta)
