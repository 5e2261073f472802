"""Radiative cooling with Townsend's (2009) exact integration, alone and inside SPH.

NumPy reference tests: a single power law against its analytic solution for
any step (dt up to 1e6 t_cool), the default multi-segment table against an
adaptive RK4 integration of the ODE, and bounds (never heats, never below the
floor, never NaN) over 1 K - 1e9 K and n_H = 1e-8 - 1e8 cm^-3. SPH tests: the
cooling box follows the exact solution with an exact ledger, stiff cooling
(t_cool = 1e-6 of the step), energy + radiated conserved with dynamics, and
two extreme cases (gas below 1 K next to 1e8 K gas; a 2^20 step ratio).
"""

import astropy.units as u
import numpy as np
import pytest
from helpers import tol

from codes import ParameterError, UnitError, nbody_units
from codes.hydro import SPH, Cooling, CoolingTable
from codes.ic import lattice

# 1 code length = 100 pc, 1 code mass = 1e5 Msun: a unit-density box has n_H = 2.83 cm^-3,
# 1 code time = 47 Myr, and T = 205 K per code unit of u (mu = 0.59).
CONV = nbody_units(mass=1e5 * u.Msun, length=100 * u.pc)


# ---------------------------------------------------------------- NumPy reference
def exact_power_law(T0, s, alpha, T_top, T_floor):
    """Analytic T(s) of dT/ds = -T_top (T / T_top)^alpha (s = t / t_cool at T_top), stopped at T_floor."""
    th0 = T0 / T_top
    if alpha == 1.0:
        with np.errstate(under="ignore"):
            th = th0 * np.exp(-s)
    else:
        base = th0 ** (1.0 - alpha) - (1.0 - alpha) * s
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            th = np.where(base > 0, np.abs(base) ** (1.0 / (1.0 - alpha)), 0.0)
        if alpha > 1.0:  # base grows: never reaches T = 0
            th = np.abs(base) ** (1.0 / (1.0 - alpha))
    return np.maximum(T_top * th, T_floor)


@pytest.mark.parametrize("alpha", [-1.3, 0.5, 1.0, 2.5])
def test_single_power_law_is_exact_for_any_step(alpha):
    T_floor, T_top = 10.0, 1e9
    table = CoolingTable([T_floor, T_top], [1e-23 * (T_floor / T_top) ** alpha, 1e-23])
    T0 = np.logspace(1.2, 8.9, 40)[:, None]
    t_cool0 = (T0 / T_top) ** (1.0 - alpha)  # in units of t_cool at T_top
    s = t_cool0 * np.logspace(-12, 6, 37)[None, :]  # dt from 1e-12 to 1e6 t_cool
    T = table.evolve(T0, s)
    Tx = exact_power_law(T0, s, alpha, T_top, T_floor)
    assert np.isfinite(T).all()
    assert np.max(np.abs(T / Tx - 1.0)) < tol("cooling.power_law_rel")
    if alpha <= 1:  # 1e6 t_cool reaches the floor (for alpha > 1, T -> 0 takes forever: no floor)
        assert np.all(T[:, -1] == T_floor)


def test_steps_compose_exactly():
    # exactness means cooling over dt1 then dt2 equals cooling over dt1 + dt2
    cool = Cooling(CONV)
    u0 = cool.specific_energy(np.logspace(1.5, 8.8, 60))
    rho = np.full(60, 3.0)
    for dt in (1e-9, 1e-6, 1e-3):
        one = cool(u0, rho, 2 * dt)
        two = cool(cool(u0, rho, dt), rho, dt)
        assert np.max(np.abs(two / one - 1.0)) < tol("cooling.compose_rel")


def rk4_reference(table, T0, s_end, eps=2e-3):
    """Integrate d lnT/ds = -(T_N / Lambda_N) Lambda(T) / T to s_end by classical RK4 (vectorised).

    Steps of eps in ln T (eps t_cool in time), cut to end just past the next
    node below (Lambda's slope jumps there; RK4 across a kink is only first
    order), and at the floor the gas stops (Lambda = 0 below it).
    """
    lam_ref = table.Lambda[-1] / table.T[-1]
    ln_nodes = np.log(table.T)

    def f(y):
        T = np.exp(y)
        return -table.cooling_function(T) / (T * lam_ref)

    y, s = np.log(T0), np.zeros_like(T0)
    for _ in range(100_000):
        at_floor = y <= ln_nodes[0] + 1e-13
        todo = (s < s_end) & ~at_floor
        if not todo.any():
            return np.where(at_floor, table.T[0], np.exp(y))
        rate = np.where(todo, -f(y), 1.0)
        node = ln_nodes[np.maximum(np.searchsorted(ln_nodes, y, side="left") - 1, 0)]
        h = np.minimum.reduce([s_end - s, eps / rate, (y - node + 1e-10) / rate])
        h = np.where(todo, h, 0.0)
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = np.maximum(y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), ln_nodes[0])
        s = s + h
    raise AssertionError("RK4 reference did not finish")


def test_default_table_matches_an_adaptive_rk4_integration():
    cool = Cooling(CONV)
    table = cool.table
    T0 = np.repeat(np.logspace(1.3, 8.7, 12), 4)
    t_cool = T0 * table.Lambda[-1] / (table.cooling_function(T0) * table.T[-1])  # s-units
    s = t_cool * np.tile([0.01, 0.3, 3.0, 300.0], 12)
    T_ref = rk4_reference(table, T0, s)
    T = table.evolve(T0, s)
    assert np.max(np.abs(T / T_ref - 1.0)) < tol("cooling.rk4_rel")
    assert np.all(T[3::4] < T0[3::4])  # every start really cooled


def test_never_heats_never_below_the_floor_never_nan():
    cool = Cooling(CONV)
    T = np.logspace(0, 9, 91)[:, None, None]
    n_H = np.logspace(-8, 8, 33)[None, :, None]
    dt = np.concatenate([[0.0], np.logspace(-12, 4, 17)])[None, None, :]  # code time (47 Myr)
    rho = n_H / cool.hydrogen_density(1.0)
    u0 = cool.specific_energy(T) * np.ones_like(n_H)
    u1 = cool(u0, rho, dt)
    assert np.isfinite(u1).all()
    assert np.all(u1 <= u0)
    T1 = cool.temperature(u1)
    above = np.broadcast_to(T >= cool.T_floor, u1.shape)
    assert np.all(T1[above] >= cool.T_floor * (1 - 1e-15))
    assert np.array_equal(u1[~above], np.broadcast_to(u0, u1.shape)[~above])  # below the floor: untouched
    assert np.array_equal(u1[..., 0], u0[..., 0])  # dt = 0: untouched
    # dt = 1e4 code times (470 Gyr) at n_H >= 1e-2 cm^-3: everything above the floor lands on it
    dense = n_H[0, :, 0] >= 1e-2
    assert np.allclose(T1[10:, dense, -1], cool.T_floor, rtol=1e-12)


def test_default_table_shape_and_units():
    cool = Cooling(CONV)
    lam = cool.table.cooling_function(np.array([5.0, 1e2, 2e5, 3e7, 1e9]))
    assert lam[0] == 0.0  # below the floor
    assert 1e-28 < lam[1] < 1e-26 and 3e-22 < lam[2] < 1.5e-21 and 1e-23 < lam[3] < 4e-23  # ~factor 2 of SD93/KI02
    assert cool.temperature(cool.specific_energy(1e4 * u.K)) == pytest.approx(1e4, rel=1e-14)
    # t_cool = (3/2) n k T / (n_H^2 Lambda) with n = rho / (mu m_H): at 1e6 K, n_H = 2.83 cm^-3
    n_H = float(cool.hydrogen_density(1.0))
    n = n_H / (cool.X * cool.mu)
    t_s = 1.5 * n * 1.380649e-16 * 1e6 / (n_H**2 * float(cool.table.cooling_function(1e6)))
    assert cool.cooling_time(cool.specific_energy(1e6), 1.0) * CONV.time_si == pytest.approx(t_s, rel=1e-3)


def test_custom_table_floor_and_bad_input():
    cool = Cooling(CONV, [1e2, 1e4, 1e8] * u.K, [1e-27, 1e-23, 1e-22], T_floor=300.0)
    assert cool.T_floor == 300.0
    assert cool.table.cooling_function(299.0) == 0.0 and cool.table.cooling_function(301.0) > 0
    with pytest.raises(UnitError, match="converter"):
        Cooling(None)
    with pytest.raises(ParameterError, match="strictly increasing"):
        Cooling(CONV, [1e4, 1e2], [1e-23, 1e-27])
    with pytest.raises(ParameterError, match="> 0"):
        Cooling(CONV, [1e2, 1e4], [0.0, 1e-23])
    with pytest.raises(ParameterError, match="both"):
        Cooling(CONV, [1e2, 1e4])
    with pytest.raises(UnitError, match="erg cm"):
        Cooling(CONV, [1e2, 1e4], [1.0, 2.0] * u.erg)
    with pytest.raises(ParameterError, match="T_floor"):
        Cooling(CONV, T_floor=1.0)
    with pytest.raises(ParameterError, match="mu"):
        Cooling(CONV, mu=-1.0)


# ---------------------------------------------------------------- inside SPH
def cooling_box(n=8, T=1e6, rho=1.0, conv=CONV, **params):
    cool = Cooling(conv)
    p = lattice((n, n, n), 1.0 / n, rho=rho, u=float(cool.specific_energy(T)))
    code = SPH(timestep=params.pop("timestep", 1e-3), box=(1.0, 1.0, 1.0), cooling=cool, **params)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    return code, cool


def test_uniform_box_follows_the_exact_solution_and_the_ledger_is_exact():
    code, cool = cooling_box()
    u0, rho = code.particles.raw("u").copy(), code.particles.raw("rho").copy()
    e0 = code.thermal()
    assert cool.cooling_time(u0[0], rho[0]) < 5e-3  # it really cools: 1e6 K -> ~5000 K
    code.evolve_model(5e-3)
    assert code.counters.steps >= 5 and code.counters.seconds_cooling > 0
    u1 = code.particles.raw("u")
    # a static lattice (du/dt = 0 to round-off): the SPH run of several steps is one exact update
    assert np.max(np.abs(u1 / cool(u0, rho, 5e-3) - 1.0)) < tol("cooling.box_u_rel")
    assert cool.temperature(u1).max() < 1e4
    assert abs(e0 - code.thermal() - code.radiated_energy) < tol("cooling.ledger_rel") * code.radiated_energy
    assert code.kinetic() < 1e-20 * e0


def test_cooling_time_a_millionth_of_the_step_lands_on_the_floor():
    # n_H = 2.8e5 cm^-3 at 1e5 K: t_cool = 0.01 yr against a CFL step of 7.5e4 yr (1.3e-7 of it)
    conv = nbody_units(mass=1e10 * u.Msun, length=100 * u.pc)
    code, cool = cooling_box(T=1e5, conv=conv, timestep=1.0)
    u0, rho = code.particles.raw("u").copy(), code.particles.raw("rho").copy()
    step = code.steps.min()
    assert cool.cooling_time(u0, rho).max() < 1e-6 * step
    e0 = code.thermal()
    code.evolve_model(step)
    u1 = code.particles.raw("u")
    assert np.isfinite(u1).all() and code.synchronised.all()
    assert np.allclose(cool.temperature(u1), cool.T_floor, rtol=1e-12)
    assert abs(e0 - code.thermal() - code.radiated_energy) < tol("cooling.ledger_rel") * code.radiated_energy
    code.evolve_model(10 * step)  # and it goes on, at the floor, on long steps
    assert np.allclose(cool.temperature(code.particles.raw("u")), cool.T_floor, rtol=1e-9)


def test_gas_below_the_floor_runs_bit_for_bit_as_without_cooling():
    runs = []
    for with_cooling in (False, True):
        cool = Cooling(CONV)
        p = lattice((8, 8, 8), 1 / 8, u=1.0, perturb=0.4, seed=3)
        p.u = 0.02 + 0.01 * np.sin(2 * np.pi * p.raw("position")[:, 0])  # 2 K - 6 K: below the 10 K floor
        code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), cooling=cool if with_cooling else None)
        code.particles.add_particles(p)
        code.evolve_model(0.5)
        runs.append({f: code.particles.raw(f).copy() for f in ("position", "velocity", "u", "h", "rho")})
        assert code.radiated_energy == 0.0
    assert all(np.array_equal(runs[0][f], runs[1][f]) for f in runs[0])


def disordered_cooling_box(cfl):
    # the disordered box of test_energy.py, with cooling: n_H = 6.6e-3 cm^-3, T = 2.4e5 - 7.2e5 K,
    # t_cool ~ 2 code times, so ~30% of the thermal energy is radiated by t = 0.3
    conv = nbody_units(length=1 * u.kpc, speed=100 * u.km / u.s)
    p = lattice((12, 12, 12), 1 / 12, rho=3e-5, u=1.0, perturb=0.4, seed=3)
    p.u = 1.0 + 0.5 * np.sin(2 * np.pi * p.raw("position")[:, 0])
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), cooling=Cooling(conv), cfl=cfl)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    e0 = code.kinetic() + code.thermal()
    code.evolve_model(0.3)
    assert code.synchronised.all() and len(np.unique(code.levels)) >= 2
    assert code.radiated_energy > 0.25 * e0  # cooling mattered
    return (code.kinetic() + code.thermal() + code.radiated_energy - e0) / e0


def test_energy_plus_radiated_is_conserved_with_dynamics_and_converges():
    err_03 = disordered_cooling_box(0.3)
    assert abs(err_03) < tol("cooling.energy_box")
    assert abs(disordered_cooling_box(0.15)) < tol("cooling.energy_cfl_ratio") * abs(err_03)


# ---------------------------------------------------------------- extreme cases
def test_gas_below_1K_next_to_1e8K_gas_runs_stably():
    # a periodic slab: x < 1 at 1e8 K, 1 <= x < 4 at 0.5 K (below the floor: it does not cool),
    # same density, pressure contrast 2e8; the hot slab drives a strong shock into the cold gas
    cool = Cooling(CONV)
    p = lattice((32, 8, 8), 1 / 8, u=1.0)
    hot = p.raw("position")[:, 0] < 1.0
    p.u = np.where(hot, cool.specific_energy(1e8), cool.specific_energy(0.5))
    code = SPH(timestep=1.0, box=(4.0, 1.0, 1.0), cooling=cool)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    assert code.levels.max() - code.levels.min() >= 12  # steps of the two phases 2^13 apart
    e0 = code.kinetic() + code.thermal()
    code.evolve_model(2e-3)  # 33 hot steps: the shock is ~2h into the cold gas
    u1 = code.particles.raw("u")
    assert np.isfinite(u1).all() and np.isfinite(code.particles.raw("velocity")).all() and u1.min() > 0
    assert cool.temperature(u1).min() < 1.0  # the far cold gas is still below 1 K
    assert cool.temperature(u1[~hot]).max() > 1e6  # shocked
    assert code.radiated_energy > 0.01 * e0
    err = (code.kinetic() + code.thermal() + code.radiated_energy - e0) / e0
    assert abs(err) < tol("cooling.two_phase_energy")


def test_step_ratio_of_2_to_the_20_in_one_run():
    # one particle at u = 1 in gas at u = 1e-14 (sound speeds 1e7 apart), in a periodic tube
    # 8 long: its kernel runs at level 22, the limiter grades the rings around it, and gas
    # beyond them stays on level 0 (dt_max = 1e5)
    p = lattice((64, 8, 8), 1 / 8, u=1e-14)
    c = int(np.argmin(np.linalg.norm(p.raw("position") - [4.0, 0.5, 0.5], axis=1)))
    u0 = p.raw("u").copy()
    u0[c] = 1.0
    p.u = u0
    code = SPH(timestep=1e5, box=(8.0, 1.0, 1.0), max_level=30)
    code.particles.add_particles(p)
    code.evolve_model(0.0)
    e0 = code.kinetic() + code.thermal()
    dt_short = 1e5 / 2**22
    assert code.steps.min() == dt_short and code.steps.max() == 1e5
    code.evolve_model(40 * dt_short)  # 40 shortest steps, on the tick grid (no forced sync)
    lv = code.levels
    assert lv.max() - lv.min() >= 20
    assert code.counters.steps >= 25 and np.isfinite(code.particles.raw("u")).all()
    assert code.kinetic() > 0.1 * e0  # the blast moved gas
    assert abs(code.kinetic() + code.thermal() - e0) / e0 < tol("cooling.step_ratio_energy")
