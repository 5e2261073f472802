"""The ceiling between gravity and hydro levels, dt_g <= 2^m dt_h (FAST's max_ratio_level; ASURA's MAX_K_GRAVITY).

Hot gas (u = 2000, far above its binding energy) with a large softening has
hydro steps 2^5-2^7 below its gravity steps, so the ceiling binds for small
m. Stresses: the cap is applied where gravity levels are assigned, from the
hydro levels then current. What would break: a cap ignored (gravity steps
spanning more than 2^m hydro steps), or a cap that changes the physics
rather than only the work (the energy error must not depend on m).
"""

from helpers import tol

from bridge.fast import FAST
from codes.gravity import TreeGravity
from codes.hydro import SPH
from codes.ic import evrard


def run(m):
    gas = SPH(cfl=0.3)
    gas.particles.add_particles(evrard(400, u=2000.0))
    f = FAST(TreeGravity(epsilon=0.3, theta=0.5), [gas], dt_max=1 / 16, step_factor=0.2, max_ratio_level=m)
    e0 = f.energy()["total"]
    gaps = []
    for t in (1 / 32, 1 / 16):
        f.evolve(t)
        gaps.append(int((gas.levels - f.level).max()))
    ratio = gas.counters.particle_steps / f.counters.gravity_particle_steps  # hydro steps per gravity step
    return ratio, max(gaps), f.energy()["total"] / e0 - 1


def test_the_ratio_cap_binds_and_costs_only_work(measured):
    free_ratio, free_gap, free_err = run(10)
    measured(hydro_steps_per_gravity_step_m10=free_ratio, energy_error_m10=free_err)
    assert free_ratio > 4 and free_gap > 2  # uncapped, gravity steps span more than 2^2 hydro steps
    for m in (2, 1):
        ratio, gap, err = run(m)
        measured(**{f"hydro_steps_per_gravity_step_m{m}": ratio, f"energy_error_m{m}": err,
                    f"energy_change_over_uncapped_m{m}": abs(err - free_err) / abs(free_err)})
        assert gap <= m  # at every sync point, no gravity step longer than 2^m hydro steps
        assert ratio <= 2**m  # and on average over the run
        assert abs(err - free_err) < tol("stiff.cap_energy_change") * abs(free_err)
        assert abs(err) < tol("fast.hot_energy")


def test_no_ratio_means_a_gravity_evaluation_at_every_hydro_step(measured):
    ratio, gap, _ = run(0)
    measured(hydro_steps_per_gravity_step_m0=ratio)
    assert gap == 0 and ratio <= 1.0  # (the gravity count also has the start's evaluation)
