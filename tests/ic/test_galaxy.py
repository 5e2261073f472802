"""Disk galaxy initial condition: profiles, halo distribution function and dispersions, disk
kinematics, virial ratio, equilibrium under tree gravity, units and bad input.

Every component is drawn as n/2 particles and their mirror images, so sample statistics
use n/2 independent draws (``n_eff``).
"""

import itertools

import astropy.units as u
import numpy as np
import pytest
from helpers import tol

from codes.errors import ParameterError, ParticleError, UnitError
from codes.gravity import TreeGravity, direct_field
from codes.ic import galaxy
from codes.ic.galaxy import (
    DISK_CUT,
    GAMMA,
    Q_RADIUS,
    exponential_disk_vc2,
    galaxy_model,
    halo_df,
    hernquist_mass,
    hernquist_sigma_r2,
)


def ks_distance(sample, cdf) -> float:
    """Kolmogorov-Smirnov distance between a sample and a model cumulative distribution."""
    x = np.sort(sample)
    c = cdf(x)
    n = len(x)
    return float(max(np.max(np.arange(1, n + 1) / n - c), np.max(c - np.arange(n) / n)))


def exponential_fraction(x):
    return 1.0 - (1.0 + x) * np.exp(-np.minimum(x, 700.0))


def cylindrical(p):
    x, v = p.raw("position"), p.raw("velocity")
    R = np.hypot(x[:, 0], x[:, 1])
    v_R = (x[:, 0] * v[:, 0] + x[:, 1] * v[:, 1]) / R
    v_phi = (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / R
    return R, x[:, 2], v_R, v_phi, v[:, 2]


def jeans_sigma_r2(r, m):
    """Isotropic spherical Jeans equation, sigma_r^2 = (1/rho) int_r^inf rho G M_tot / r'^2 dr', for the
    Hernquist halo in the halo + spherically averaged disks, by quadrature."""
    out = []
    for r0 in np.atleast_1d(r):
        s = np.geomspace(r0, 1e6 * m.halo_scale, 20001)
        rho = 1.0 / (s * (s + m.halo_scale) ** 3)
        mtot = hernquist_mass(s, m.halo_mass, m.halo_scale) + m.disk_mass * exponential_fraction(s / m.disk_scale)
        if m.gas_mass:
            mtot += m.gas_mass * exponential_fraction(s / m.gas_scale)
        out.append(np.trapezoid(rho * mtot / s**2, s) / rho[0])
    return np.array(out)


@pytest.fixture(scope="module")
def gal():
    return galaxy(20000, 20000, 4000, seed=11)


# --- the analytic parts ------------------------------------------------------------------------


def test_freeman_rotation_curve_peaks_at_2_15_scale_lengths_and_turns_keplerian():
    R = np.linspace(1.5, 3.0, 3001)
    assert R[np.argmax(exponential_disk_vc2(R, 1.0, 1.0))] == pytest.approx(2.15, abs=0.01)  # BT08 fig. 2.17
    # I0(1) K0(1) - I1(1) K1(1) = 0.192871324 (tabulated Bessel values): v_c^2(R = 2 R_d) = 4 pi Sigma_0 R_d y^2 (...)
    assert exponential_disk_vc2(2.0, 1.0, 1.0) == pytest.approx(2.0 * 0.1928713241, rel=tol("galaxy_ic.bessel_rel"))
    far = np.array([200.0, 1000.0])
    assert np.allclose(exponential_disk_vc2(far, 1.0, 1.0) * far, 1.0, rtol=1e-3)


def test_eddington_inversion_reproduces_the_hernquist_distribution_function():
    # Without disks the halo's DF is Hernquist (1990) eq. 17.
    m = galaxy_model(disk_mass=1e-12, gas_mass=0)
    df = halo_df(m)
    M, a = m.halo_mass, m.halo_scale
    keep = df.xi > -12  # below, eq. 17's bracket (~q^5) is lost to cancellation, not the inversion
    q2 = df.e_grid[keep]
    omq2 = 1.0 / (1.0 + np.exp(df.xi[keep]))
    q = np.sqrt(q2)
    vg = np.sqrt(M / a)
    exact = (M / (8 * np.sqrt(2) * np.pi**3 * a**3 * vg**3) * omq2**-2.5
             * (3 * np.arcsin(q) + q * np.sqrt(omq2) * (1 - 2 * q2) * (8 * q2 * q2 - 8 * q2 - 3)))
    assert np.max(np.abs(np.exp(df.log_f[keep]) / exact - 1)) < tol("galaxy_ic.df_rel")


# --- positions ---------------------------------------------------------------------------------


def test_halo_follows_the_truncated_hernquist_mass_profile(gal):
    m = gal.model
    r = np.linalg.norm(gal.halo.raw("position"), axis=1)
    assert r.max() <= m.halo_rmax
    norm = hernquist_mass(m.halo_rmax, m.halo_mass, m.halo_scale)
    d = ks_distance(r, lambda x: hernquist_mass(x, m.halo_mass, m.halo_scale) / norm)
    assert d < tol("galaxy_ic.ks_coefficient") / np.sqrt(len(r) / 2)  # a random sample would pass this
    assert d * len(r) / 2 <= tol("galaxy_ic.quiet_strata")  # quiet sampling: one draw per 2/n of the mass
    assert gal.halo.raw("mass").sum() == pytest.approx(m.halo_mass_sampled, rel=1e-12)


@pytest.mark.parametrize("component", ["stars", "gas"])
def test_disks_follow_exponential_surface_density_and_sech2_vertical_profile(gal, component):
    m = gal.model
    p = getattr(gal, component)
    scale, height = (m.disk_scale, m.disk_height) if component == "stars" else (m.gas_scale, m.gas_height)
    R, z, *_ = cylindrical(p)
    n_eff = len(R) / 2
    crit = tol("galaxy_ic.ks_coefficient") / np.sqrt(n_eff)
    d_R = ks_distance(R, lambda x: exponential_fraction(x / scale) / exponential_fraction(DISK_CUT))
    # sech^2(z / z0): the cumulative fraction of |z| is tanh(|z| / z0)
    d_z = ks_distance(np.abs(z), lambda x: np.tanh(x / height))
    assert d_R < crit and d_z < crit
    # quiet sampling: one draw per 1/n_eff of the mass in R, per 2/n_eff in |z| (z is stratified on both sides)
    assert d_R * n_eff <= tol("galaxy_ic.quiet_strata") and d_z * n_eff <= 2 * tol("galaxy_ic.quiet_strata")
    # binned surface density against Sigma_0 exp(-R / R_d): each bin holds its model count to
    # the one stratum cut by each of its edges
    edges = np.linspace(0.0, 4.0, 9) * scale
    counts = np.histogram(R, edges)[0] / 2  # independent (unmirrored) counts
    expect = n_eff * np.diff(exponential_fraction(edges / scale)) / exponential_fraction(DISK_CUT)
    assert np.all(np.abs(counts - expect) <= 2)


# --- velocities --------------------------------------------------------------------------------


def _halo_dispersion_ratios(p, m, reference):
    x, v = p.raw("position"), p.raw("velocity")
    r = np.linalg.norm(x, axis=1)
    v_r2 = (np.einsum("ij,ij->i", x, v) / r) ** 2
    v_t2 = np.einsum("ij,ij->i", v, v) - v_r2
    edges = np.geomspace(0.1, 5.0, 9) * m.halo_scale
    ratios, aniso, counts = [], [], []
    for lo, hi in itertools.pairwise(edges):
        s = (r > lo) & (r < hi)
        rr = np.geomspace(lo, hi, 64)
        w = rr**2 / (rr * (rr + m.halo_scale) ** 3)  # r^2 rho: the bin's mass weight
        ratios.append(v_r2[s].mean() / (np.sum(w * reference(rr)) / w.sum()))
        aniso.append(v_t2[s].mean() / (2 * v_r2[s].mean()))
        counts.append(s.sum() / 2)
    return np.array(ratios), np.array(aniso), np.array(counts)


def test_halo_without_disks_has_the_hernquist_isotropic_dispersion():
    g = galaxy(20000, 2, 0, seed=3, disk_mass=1e-12, gas_mass=0)
    m = g.model
    ratios, aniso, n = _halo_dispersion_ratios(g.halo, m, lambda r: hernquist_sigma_r2(r, m.halo_mass, m.halo_scale))
    # <v_r^2> of n samples scatters by ~sqrt(2 / n) (sqrt(Var(v_r^2)) ~ sqrt(2) <v_r^2> for near-Gaussian v_r)
    noise = tol("galaxy_ic.poisson_sigmas") * np.sqrt(2.0 / n)
    assert np.all(np.abs(ratios - 1) < noise), ratios
    assert np.all(np.abs(aniso - 1) < noise), aniso


def test_halo_dispersion_solves_the_jeans_equation_in_the_total_potential(gal):
    m = gal.model
    ratios, aniso, n = _halo_dispersion_ratios(gal.halo, m, lambda r: jeans_sigma_r2(r, m))
    noise = tol("galaxy_ic.poisson_sigmas") * np.sqrt(2.0 / n)
    assert np.all(np.abs(ratios - 1) < noise), ratios
    assert np.all(np.abs(aniso - 1) < noise), aniso
    # ... and the disks' mass is felt: inside a the halo is hotter than Hernquist's eq. 10 alone, by
    # more than 4 sigma of the four bins' combined noise
    alone, _, _ = _halo_dispersion_ratios(gal.halo, m, lambda r: hernquist_sigma_r2(r, m.halo_mass, m.halo_scale))
    z_scores = (alone[:4] - 1) / (noise[:4] / tol("galaxy_ic.poisson_sigmas"))
    assert z_scores.sum() / 2 > tol("galaxy_ic.poisson_sigmas"), alone


def test_stellar_disk_kinematics(gal):
    m = gal.model
    R, _, v_R, v_phi, v_z = cylindrical(gal.stars)
    Rt, vc2t, kappa2t = m.rotation_tables(20 * m.disk_scale)
    sigma = m.disk_mass / (2 * np.pi * m.disk_scale**2) * np.exp(-R / m.disk_scale)
    edges = np.array([0.5, 1.0, 1.5, 2.0, 3.0, 4.0]) * m.disk_scale
    for lo, hi in itertools.pairwise(edges):
        s = (R > lo) & (R < hi)
        n = s.sum() / 2
        noise = tol("galaxy_ic.poisson_sigmas") * np.sqrt(2.0 / n)
        # isothermal sheet: sigma_z^2 = pi G Sigma z0
        assert np.mean(v_z[s] ** 2) / np.mean(np.pi * sigma[s] * m.disk_height) == pytest.approx(1, abs=noise)
        # epicyclic ratio sigma_phi^2 / sigma_R^2 = kappa^2 / (4 Omega^2)
        Rm = np.sqrt(lo * hi)
        ratio = np.interp(Rm, Rt, kappa2t) * Rm**2 / (4 * np.interp(Rm, Rt, vc2t))
        assert np.var(v_phi[s]) / np.mean(v_R[s] ** 2) == pytest.approx(ratio, rel=2 * noise)
        # rotation below the circular speed by the asymmetric drift, above half of it
        vc = np.sqrt(np.interp(Rm, Rt, vc2t))
        assert 0.5 * vc < v_phi[s].mean() < vc
    # Toomre Q = sigma_R kappa / (3.36 G Sigma) at 2.43 R_d, measured in a ring +-0.25 R_d
    Rq = Q_RADIUS * m.disk_scale
    s = np.abs(R - Rq) < 0.25 * m.disk_scale
    sigma_q = m.disk_mass / (2 * np.pi * m.disk_scale**2) * np.exp(-Q_RADIUS)
    q = np.sqrt(np.mean(v_R[s] ** 2 * sigma_q / sigma[s])) * np.sqrt(np.interp(Rq, Rt, kappa2t)) / (3.36 * sigma_q)
    assert q == pytest.approx(m.toomre_q, rel=tol("galaxy_ic.poisson_sigmas") * np.sqrt(0.5 / (s.sum() / 2)))


def test_disks_rotate_with_the_radial_force_of_the_particles(gal):
    """v_phi balances the radial force at the particles (direct summation over all particles): gas
    with pressure support, <v_phi^2> = <-R a_R> + (R / rho) dP/dR, (R / rho) dP/dR = -(gamma - 1) u R / R_g;
    stars with the asymmetric drift, <v_phi>^2 = <-R a_R> + <v_R^2> (1 - kappa^2 / (4 Omega^2) - 2 R / R_d)."""
    m = gal.model
    sets = (gal.halo, gal.stars, gal.gas)
    x = np.concatenate([s.raw("position") for s in sets])
    mass = np.concatenate([s.raw("mass") for s in sets])
    Rt, vc2t, kappa2t = m.rotation_tables(20 * m.disk_scale)
    edges = np.array([1.0, 2.0, 3.0, 4.0, 6.0]) * m.disk_scale
    first = {"stars": len(gal.halo), "gas": len(gal.halo) + len(gal.stars)}
    for name in ("gas", "stars"):
        p = getattr(gal, name)
        R, _, v_R, v_phi, _ = cylindrical(p)
        pos = p.raw("position")
        a = direct_field(pos, x, mass, self_index=first[name] + np.arange(len(p))).acceleration
        vc2 = -(pos[:, 0] * a[:, 0] + pos[:, 1] * a[:, 1])
        for lo, hi in itertools.pairwise(edges):
            s = (R > lo) & (R < hi)
            if name == "gas":
                ratio = np.mean(v_phi[s] ** 2) / np.mean(vc2[s] - (GAMMA - 1) * m.gas_u * R[s] / m.gas_scale)
            else:
                Rm = np.sqrt(lo * hi)
                shape = np.interp(Rm, Rt, kappa2t) * Rm**2 / (4 * np.interp(Rm, Rt, vc2t))
                drift = np.mean(v_R[s] ** 2) * (1 - shape - 2 * Rm / m.disk_scale)
                ratio = np.mean(v_phi[s]) ** 2 / (np.mean(vc2[s]) + drift)
            assert ratio == pytest.approx(1, abs=tol("galaxy_ic.force_balance")), (name, lo, hi, ratio)
    assert np.all(gal.gas.raw("velocity")[:, 2] == 0)
    # u = k T / ((gamma - 1) mu m_p) with T = 1e4 K, mu = 1.22: 101.5 (km/s)^2
    assert np.allclose(gal.gas.u.to_value(u.km**2 / u.s**2), 101.49, rtol=1e-3)
    assert np.all(gal.gas.raw("h") > 0) and set(np.unique(gal.gas.raw("type"))) == {0}


def test_hot_gas_rotates_slower_by_its_pressure_gradient():
    # At 3e5 K, (gamma - 1) u R / R_g is 20-60% of v_c^2 beyond R_g (> 10% asserted): the correction is resolved.
    g = galaxy(20000, 4000, 4000, seed=2, gas_temperature=3e5 * u.K)
    m = g.model
    sets = (g.halo, g.stars, g.gas)
    x = np.concatenate([s.raw("position") for s in sets])
    mass = np.concatenate([s.raw("mass") for s in sets])
    pos = g.gas.raw("position")
    a = direct_field(pos, x, mass, self_index=len(g.halo) + len(g.stars) + np.arange(len(pos))).acceleration
    vc2 = -(pos[:, 0] * a[:, 0] + pos[:, 1] * a[:, 1])
    R, _, _, v_phi, _ = cylindrical(g.gas)
    pressure = (GAMMA - 1) * m.gas_u * R / m.gas_scale
    for lo, hi in itertools.pairwise(np.array([1.0, 2.0, 3.0, 4.5]) * m.gas_scale):
        s = (R > lo) & (R < hi)
        assert np.mean(pressure[s]) / np.mean(vc2[s]) > 0.1
        ratio = np.mean(v_phi[s] ** 2) / np.mean(vc2[s] - pressure[s])
        assert ratio == pytest.approx(1, abs=tol("galaxy_ic.force_balance")), (lo, hi, ratio)


# --- global --------------------------------------------------------------------------------------


def test_virial_ratio_of_the_whole_galaxy():
    g = galaxy(12000, 3000, 1000, seed=4)
    m = g.model
    sets = (g.halo, g.stars, g.gas)
    x = np.concatenate([s.raw("position") for s in sets])
    v = np.concatenate([s.raw("velocity") for s in sets])
    mass = np.concatenate([s.raw("mass") for s in sets])
    W = 0.5 * np.dot(mass, direct_field(x, x, mass, 0.0, self_index=np.arange(len(mass))).potential)
    K = 0.5 * np.dot(mass, np.einsum("ij,ij->i", v, v))
    thermal = 3 * (GAMMA - 1) * np.dot(g.gas.raw("mass"), g.gas.raw("u"))
    ratio = (2 * K + thermal) / abs(W)
    # The virial theorem of the halo cut at r_max has the surface term 4 pi r_max^3 rho sigma_r^2
    # (the pressure of the missing outer halo on the cut): 2K + W = S, S / |W| = 1.4%.
    rc = m.halo_rmax
    rho = m.halo_mass * m.halo_scale / (2 * np.pi * rc * (rc + m.halo_scale) ** 3)
    surface = 4 * np.pi * rc**3 * rho * jeans_sigma_r2(rc, m)[0]
    assert ratio == pytest.approx(1 + surface / abs(W), abs=tol("galaxy_ic.virial_abs"))
    assert abs(ratio - 1) < 0.03


def evolve_collisionless(n_halo, n_disk, seed, eps=0.1, periods=2.0, outputs=8):
    """Halo + stars (gas-free model) under TreeGravity with the IC's softening: the largest relative
    change over ``outputs`` snapshots of the halo's and the disk's half-mass radii and of the mean
    rotation in |R - R_d| < R_d / 2, and the relative energy error."""
    g = galaxy(n_halo, n_disk, 0, seed=seed, gas_mass=0, softening=eps)
    m = g.model
    code = TreeGravity(g.converter, epsilon=eps, dt_max=0.5, step_factor=0.3)
    code.particles.add_particles(g.halo)
    code.particles.add_particles(g.stars)

    def measure():
        x, v = code.positions, code.velocities
        d = slice(n_halo, None)
        R = np.hypot(x[d, 0], x[d, 1])
        v_phi = (x[d, 0] * v[d, 1] - x[d, 1] * v[d, 0]) / R
        ring = np.abs(R - m.disk_scale) < 0.5 * m.disk_scale
        return np.array([np.median(np.linalg.norm(x[:n_halo], axis=1)), np.median(R), v_phi[ring].mean()])

    period = 2 * np.pi * m.disk_scale / np.sqrt(m.circular_speed2(m.disk_scale))  # 33.8 = 160 Myr
    start = measure()
    e0 = code.kinetic() + code.potential()
    worst = np.zeros(3)
    for t in np.linspace(periods / outputs, periods, outputs) * period:
        code.evolve(t)
        worst = np.maximum(worst, np.abs(measure() / start - 1))
    return worst, abs((code.kinetic() + code.potential()) / e0 - 1)


def test_collisionless_galaxy_stays_in_equilibrium_under_tree_gravity():
    worst, de = evolve_collisionless(30000, 4000, seed=5)
    assert worst[0] < tol("galaxy_ic.halo_half_mass_drift")
    assert worst[1] < tol("galaxy_ic.disk_half_mass_drift")
    assert worst[2] < tol("galaxy_ic.rotation_drift")
    assert de < 1e-2  # the integration itself is sound (measured 2e-4)


@pytest.mark.slow
def test_collisionless_galaxy_equilibrium_at_higher_resolution():
    worst, de = evolve_collisionless(120000, 16000, seed=5)
    assert worst[0] < tol("galaxy_ic.halo_half_mass_drift_slow")
    assert worst[1] < tol("galaxy_ic.disk_half_mass_drift_slow")
    assert worst[2] < tol("galaxy_ic.rotation_drift_slow")
    assert de < 1e-2


# --- units, reproducibility, bad input -------------------------------------------------------------


def test_physical_units_seed_and_centre_of_mass(gal):
    assert gal.halo.mass.sum().to_value(u.Msun) == pytest.approx(1e11 * (10 / 11) ** 2, rel=1e-9)
    assert gal.stars.mass.sum().to_value(u.Msun) == pytest.approx(5e9 * (1 - 11 * np.exp(-10)), rel=1e-9)
    assert gal.stars.position.unit == u.kpc and gal.stars.velocity.unit == u.km / u.s
    everything = (gal.halo, gal.stars, gal.gas)
    mass = np.concatenate([p.raw("mass") for p in everything])
    for f in ("position", "velocity"):
        first = np.concatenate([p.raw(f) for p in everything]).T @ mass
        assert np.all(np.abs(first) < 1e-12 * mass.sum())
    a, b = galaxy(200, 100, 50, seed=7), galaxy(200, 100, 50, seed=7)
    c = galaxy(200, 100, 50, seed=8)
    assert np.array_equal(a.stars.raw("velocity"), b.stars.raw("velocity"))
    assert not np.array_equal(a.stars.raw("velocity"), c.stars.raw("velocity"))
    # the same galaxy in physical units: a model given in Quantities equals its N-body numbers
    d = galaxy(200, 100, 50, seed=7, disk_scale=2.5, halo_mass=10.0)
    assert np.allclose(a.halo.raw("velocity"), d.halo.raw("velocity"), rtol=1e-12)


@pytest.mark.parametrize("args, model, error, match", [
    ((0, 10, 10), {}, ParticleError, "n_halo must be an integer >= 1"),
    ((10, -1, 10), {}, ParticleError, "n_disk must be an integer >= 1"),
    ((10, 10, 2.5), {}, ParticleError, "n_gas must be an integer >= 0"),
    ((10, 10, 10), {"disk_mass": -1e9 * u.Msun}, ParameterError, "galaxy.disk_mass .* must be finite and > 0"),
    ((10, 10, 10), {"halo_scale": -3 * u.kpc}, ParameterError, "galaxy.halo_scale"),
    ((10, 10, 10), {"gas_height": float("nan")}, ParameterError, "galaxy.gas_height"),
    ((10, 10, 10), {"halo_scale": 1 * u.s}, UnitError, "galaxy.halo_scale: got s .*expected length"),
    ((10, 10, 10), {"gas_temperature": 1 * u.kpc}, UnitError, "galaxy.gas_temperature: expected a temperature"),
    ((10, 10, 10), {"disk_radius": 3 * u.kpc}, ParameterError, "unknown model parameter.*disk_radius"),
    ((10, 10, 0), {}, ParameterError, "give both as 0 for a gas-free galaxy"),
    ((10, 10, 10), {"converter": "kpc"}, ParameterError, "converter must come from codes.nbody_units"),
])
def test_bad_input_names_the_field_and_the_fix(args, model, error, match):
    with pytest.raises(error, match=match):
        galaxy(*args, **model)
