"""SPH as a system in the Bridge: a gas ball on a circular orbit around a point mass.

The bridge kicks every gas particle at each of its steps, so every particle
must be synchronised there: the SPH steps are capped by a ceiling equal to the
bridge step (what FAST does with the gravity steps).
"""

import numpy as np

from bridge import Bridge
from codes import Particles
from codes.gravity import DirectGravity
from codes.hydro import SPH
from codes.ic import lattice


def test_gas_ball_orbits_a_point_mass_through_the_bridge():
    star = DirectGravity(timestep=0.01, threads=1)  # 512 targets x 1 source: one thread
    star.particles.add_particles(Particles(1, mass=[1.0], position=[[0.0, 0.0, 0.0]], velocity=[[0.0, 0.0, 0.0]]))
    ball = lattice((8, 8, 8), 0.05 / 8, rho=1e-3 / 0.05**3, u=1e-6)
    ball.position = ball.raw("position") - 0.025 + [1.0, 0.0, 0.0]
    ball.velocity = np.broadcast_to([0.0, 1.0, 0.0], (len(ball), 3))
    gas = SPH(timestep=0.08)
    gas.particles.add_particles(ball)
    gas.set_step_ceiling(None, 0.01)
    b = Bridge(timestep=0.01)
    b.add_system(star)
    b.add_system(gas, partners=[star])
    t_end = np.pi / 2  # a quarter of the circular orbit (G M = 1, r = 1)
    b.evolve_model(t_end)
    assert gas.time == t_end and gas.synchronised.all()
    m = gas.particles.raw("mass")
    com = (m[:, None] * gas.particles.raw("position")).sum(0) / m.sum()
    assert np.linalg.norm(com - [0.0, 1.0, 0.0]) < 2e-3  # second-order bridge, dt = 0.01
    assert gas.counters.steps >= 157
