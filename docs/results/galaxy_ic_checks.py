"""The numbers of docs/galaxy_ic.md (and the unit and reader numbers of docs/io.md), regenerated (issue 15).

    python docs/results/galaxy_ic_checks.py [OUT.json]   (a few CPU-minutes on the 2-core development VM,
                                                          most of it the four tree-gravity runs)

Every number is computed here from codes.ic.galaxy (and, for docs/io.md, astropy, unyt, pynbody
and swiftsimio), the same quantities tests/ic/test_galaxy.py asserts where it asserts them:

* ``model``: derived values of the default model (unit sizes, sampled mass fractions, rotation
  curve, particle-mass ratios, gas energy, the halo's Jeans dispersion against Hernquist eq. 10,
  the gas's hydrostatic height, the n_gas at which h resolves z_g);
* ``ic``: statistics of sampled galaxies (Eddington inversion, KS distances, halo dispersions,
  rotation against the direct-sum force, virial ratio, the particles' v_c^2 against the analytic
  curve, the density-centre noise of an unmirrored halo, SPH's h against the initial guess);
* ``dynamics``: tree-gravity runs of the gas-free galaxy, 30000 + 4000, eps = 0.1 kpc (the
  equilibrium test's setup): 2 rotations at R_d for seeds 5, 6, 7 and, for seed 5, the same galaxy
  without mirror pairs for 100 Myr;
* ``io``: unit tables of astropy, unyt (yt, swiftsimio) and pynbody, SWIFT's kernel gammas and
  swiftsimio's image gammas (docs/io.md).
"""

from __future__ import annotations

import itertools
import json
import sys

import astropy.units as u
import numpy as np

from codes.gravity import TreeGravity, direct_field
from codes.hydro import SPH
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
from codes.ic.lattice import smoothing_guess

KMS = u.km / u.s


def _f(x) -> float:
    return float(np.asarray(x))


def exponential_fraction(x):
    return 1.0 - (1.0 + x) * np.exp(-np.minimum(x, 700.0))


def jeans_sigma_r2(r, m):
    """Isotropic Jeans sigma_r^2 = (1/rho) int_r^inf rho G M_tot / r'^2 dr' of the Hernquist halo in the halo
    plus the spherically averaged disks (the potential the IC's DF is built in), trapezoid quadrature."""
    r = np.atleast_1d(np.asarray(r, dtype=np.float64))
    s = r[:, None] * np.geomspace(1.0, 1e6 * m.halo_scale / r.min(), 20001)[None, :]
    rho = 1.0 / (s * (s + m.halo_scale) ** 3)
    mtot = hernquist_mass(s, m.halo_mass, m.halo_scale) + m.disk_mass * exponential_fraction(s / m.disk_scale)
    if m.gas_mass:
        mtot = mtot + m.gas_mass * exponential_fraction(s / m.gas_scale)
    return np.trapezoid(rho * mtot / s**2, s, axis=1) / rho[:, 0]


def cylindrical(p):
    x, v = p.raw("position"), p.raw("velocity")
    R = np.hypot(x[:, 0], x[:, 1])
    return R, x[:, 2], (x[:, 0] * v[:, 0] + x[:, 1] * v[:, 1]) / R, (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / R, v[:, 2]


def ks_distance(sample, cdf) -> float:
    x = np.sort(sample)
    c = cdf(x)
    n = len(x)
    return float(max(np.max(np.arange(1, n + 1) / n - c), np.max(c - np.arange(n) / n)))


def shrinking_sphere_centre(x, shrink=0.975, n_min=1000):
    """Density centre by shrinking spheres (Power et al. 2003): the centre of mass of the particles within a
    sphere shrunk by 2.5% per step about the previous centre, until n_min particles remain (equal masses)."""
    c = x.mean(axis=0)
    radius = np.linalg.norm(x - c, axis=1).max()
    while True:
        inside = np.linalg.norm(x - c, axis=1) < radius
        if inside.sum() < n_min:
            return c
        c = x[inside].mean(axis=0)
        radius *= shrink


# --- the default model -------------------------------------------------------------------------


def model_numbers() -> dict:
    g = galaxy(200, 100, 100, seed=1)  # only for the model and converter
    m, conv = g.model, g.converter
    free = galaxy_model(gas_mass=0)
    kpc = conv.length_si / (1 * u.kpc).si.value
    speed = conv.length_si / conv.time_si / 1e3  # km/s per code unit
    out = {"speed_unit_km_s": speed, "time_unit_myr": conv.time_si / (1 * u.Myr).si.value,
           "length_unit_kpc": kpc, "mass_unit_msun": conv.mass_si / (1 * u.Msun).si.value,
           "halo_sampled_fraction": m.halo_mass_sampled / m.halo_mass,
           "disk_mass_beyond_cut": 1.0 - m.disk_mass_sampled / m.disk_mass}
    for name, mod in (("with_gas", m), ("gas_free", free)):
        Rd = mod.disk_scale
        vc2 = _f(mod.circular_speed2(Rd))
        halo = _f(hernquist_mass(Rd, mod.halo_mass, mod.halo_scale)) / Rd
        R = np.geomspace(0.1, 50.0, 20001) * Rd / 2.5
        v = np.sqrt(mod.circular_speed2(R))
        out[name] = {"vc_at_Rd_km_s": np.sqrt(vc2) * speed, "halo_share_of_vc2_at_Rd": halo / vc2,
                     "vc_peak_km_s": _f(v.max()) * speed, "R_peak_kpc": _f(R[np.argmax(v)]),
                     "rotation_period_at_Rd_code": 2 * np.pi * Rd / np.sqrt(vc2),
                     "rotation_period_at_Rd_myr": 2 * np.pi * Rd / np.sqrt(vc2) * out["time_unit_myr"]}
    out["n_halo_per_n_disk_for_equal_masses"] = m.halo_mass_sampled / m.disk_mass_sampled
    out["m_dark_over_m_star_30000_4000"] = (m.halo_mass_sampled / 30000) / (m.disk_mass_sampled / 4000)
    out["gas_u_km2_s2"] = m.gas_u * speed**2
    # sigma_R / v_c of the stars near the centre (the IC's sigma_R^2 ~ Sigma, Q at 2.43 R_d)
    Rt, vc2t, kappa2t = m.rotation_tables(20 * m.disk_scale)
    sigma0 = m.disk_mass / (2 * np.pi * m.disk_scale**2)
    sR2_q = (3.36 * m.toomre_q * sigma0 * np.exp(-Q_RADIUS)) ** 2 / np.interp(Q_RADIUS * m.disk_scale, Rt, kappa2t)
    x = np.array([0.1, 0.2, 0.3, 0.5, 1.0])
    sR = np.sqrt(sR2_q * np.exp(Q_RADIUS - x))
    out["sigma_R_over_vc"] = dict(zip([f"{v}_Rd" for v in x], (sR / np.sqrt(np.interp(x * m.disk_scale, Rt, vc2t))).tolist()))
    # the halo's Jeans dispersion in the total (halo + spherical disks) potential against eq. 10 alone
    r = np.geomspace(0.01, 1.0, 41)
    hot = jeans_sigma_r2(r, m) / hernquist_sigma_r2(r, m.halo_mass, m.halo_scale) - 1
    out["halo_sigma2_excess_over_eq10_inside_1kpc_max"] = _f(hot.max())
    out["halo_sigma2_excess_over_eq10_at_1kpc"] = _f(hot[-1])
    # isothermal gas (c^2 = (gamma - 1) u) in the stellar sech^2 sheet's field at R_d,
    # Phi = 2 pi G Sigma z_0 ln cosh(z / z_0): rho_g ~ cosh(z / z_0)^(-2 pi G Sigma z_0 / c^2); the
    # sech^2(z / z_g) layer with the same half-mass height has z_g = z_half / artanh(1/2)
    c2 = (GAMMA - 1) * m.gas_u
    Sigma_Rd = sigma0 * np.exp(-1.0)
    k = 2 * np.pi * Sigma_Rd * m.disk_height / c2
    z = np.linspace(0.0, 3.0 * m.disk_height, 300001)
    cum = np.cumsum(np.cosh(z / m.disk_height) ** -k)
    z_half = _f(z[np.searchsorted(cum / cum[-1], 0.5)])
    out["gas_hydrostatic_sech2_height_at_Rd_kpc"] = z_half / np.arctanh(0.5) * kpc
    out["gas_hydrostatic_exponent"] = k
    # n_gas at which the initial guess h = z_g in the midplane at R_g (58 neighbours)
    rho_g = m.gas_mass / (2 * np.pi * m.gas_scale**2) * np.exp(-1.0) / (2 * m.gas_height)
    m_res = (2 * m.gas_height) ** 3 * 4 * np.pi * rho_g / (3 * m.n_neighbours)
    assert np.isclose(smoothing_guess(m_res, rho_g, m.n_neighbours), m.gas_height)
    out["n_gas_for_h_equal_zg_at_Rg"] = m.gas_mass_sampled / m_res
    out["m_gas_for_h_equal_zg_code"] = m_res
    out["m_gas_for_h_equal_zg_msun"] = m_res * out["mass_unit_msun"]
    return out


# --- statistics of sampled galaxies ---------------------------------------------------------------


def eddington_error() -> float:
    m = galaxy_model(disk_mass=1e-12, gas_mass=0)
    df = halo_df(m)
    M, a = m.halo_mass, m.halo_scale
    keep = df.xi > -12
    q2 = df.e_grid[keep]
    omq2 = 1.0 / (1.0 + np.exp(df.xi[keep]))
    q = np.sqrt(q2)
    vg = np.sqrt(M / a)
    exact = (M / (8 * np.sqrt(2) * np.pi**3 * a**3 * vg**3) * omq2**-2.5
             * (3 * np.arcsin(q) + q * np.sqrt(omq2) * (1 - 2 * q2) * (8 * q2 * q2 - 8 * q2 - 3)))
    return _f(np.max(np.abs(np.exp(df.log_f[keep]) / exact - 1)))


def halo_ratios(p, m, reference):
    x, v = p.raw("position"), p.raw("velocity")
    r = np.linalg.norm(x, axis=1)
    v_r2 = (np.einsum("ij,ij->i", x, v) / r) ** 2
    edges = np.geomspace(0.1, 5.0, 9) * m.halo_scale
    ratios, counts = [], []
    for lo, hi in itertools.pairwise(edges):
        s = (r > lo) & (r < hi)
        rr = np.geomspace(lo, hi, 64)
        w = rr**2 / (rr * (rr + m.halo_scale) ** 3)
        ratios.append(v_r2[s].mean() / (np.sum(w * reference(rr)) / w.sum()))
        counts.append(s.sum() / 2)
    return np.array(ratios), 4.0 * np.sqrt(2.0 / np.array(counts))


def rotation_balance(g, names=("gas", "stars")) -> dict:
    m = g.model
    sets = (g.halo, g.stars, g.gas)
    x = np.concatenate([s.raw("position") for s in sets])
    mass = np.concatenate([s.raw("mass") for s in sets])
    Rt, vc2t, kappa2t = m.rotation_tables(20 * m.disk_scale)
    first = {"stars": len(g.halo), "gas": len(g.halo) + len(g.stars)}
    out = {}
    for name in names:
        p = getattr(g, name)
        R, _, v_R, v_phi, _ = cylindrical(p)
        pos = p.raw("position")
        a = direct_field(pos, x, mass, self_index=first[name] + np.arange(len(p))).acceleration
        vc2 = -(pos[:, 0] * a[:, 0] + pos[:, 1] * a[:, 1])
        scale = m.gas_scale if name == "gas" and m.gas_u > 1e-2 else m.disk_scale  # hot gas: bins in R_g
        edges = (np.array([1.0, 2.0, 3.0, 4.5]) * m.gas_scale if scale == m.gas_scale
                 else np.array([1.0, 2.0, 3.0, 4.0, 6.0]) * m.disk_scale)
        ratios, pressure_share = [], []
        for lo, hi in itertools.pairwise(edges):
            s = (R > lo) & (R < hi)
            if name == "gas":
                pressure = (GAMMA - 1) * m.gas_u * R[s] / m.gas_scale
                ratios.append(np.mean(v_phi[s] ** 2) / np.mean(vc2[s] - pressure))
                pressure_share.append(np.mean(pressure) / np.mean(vc2[s]))
            else:
                Rm = np.sqrt(lo * hi)
                shape = np.interp(Rm, Rt, kappa2t) * Rm**2 / (4 * np.interp(Rm, Rt, vc2t))
                drift = np.mean(v_R[s] ** 2) * (1 - shape - 2 * Rm / m.disk_scale)
                ratios.append(np.mean(v_phi[s]) ** 2 / (np.mean(vc2[s]) + drift))
        out[name] = {"bins_kpc": edges.tolist(), "ratios": ratios, "max_abs_deviation": _f(np.max(np.abs(np.array(ratios) - 1)))}
        if name == "gas":
            out[name]["pressure_share_of_vc2"] = pressure_share
    return out


def virial(seed: int) -> dict:
    g = galaxy(12000, 3000, 1000, seed=seed)
    m = g.model
    sets = (g.halo, g.stars, g.gas)
    x = np.concatenate([s.raw("position") for s in sets])
    v = np.concatenate([s.raw("velocity") for s in sets])
    mass = np.concatenate([s.raw("mass") for s in sets])
    W = 0.5 * np.dot(mass, direct_field(x, x, mass, 0.0, self_index=np.arange(len(mass))).potential)
    K = 0.5 * np.dot(mass, np.einsum("ij,ij->i", v, v))
    thermal = 3 * (GAMMA - 1) * np.dot(g.gas.raw("mass"), g.gas.raw("u"))
    rc = m.halo_rmax
    rho = m.halo_mass * m.halo_scale / (2 * np.pi * rc * (rc + m.halo_scale) ** 3)
    surface = 4 * np.pi * rc**3 * rho * _f(jeans_sigma_r2(rc, m)[0])
    return {"seed": seed, "ratio": (2 * K + thermal) / abs(W), "surface_over_W": surface / abs(W)}


def analytic_over_particle_vc2(seed=1, eps=0.1) -> dict:
    """The analytic midplane v_c^2 over the particles' -R a_R (direct summation, softened by eps) at the
    stars of galaxy(30000, 4000, 4000, softening=eps), per radial bin: mean over mean, minus 1."""
    g = galaxy(30000, 4000, 4000, seed=seed, softening=eps)
    m = g.model
    sets = (g.halo, g.stars, g.gas)
    x = np.concatenate([s.raw("position") for s in sets])
    mass = np.concatenate([s.raw("mass") for s in sets])
    pos = g.stars.raw("position")
    a = direct_field(pos, x, mass, eps, self_index=len(g.halo) + np.arange(len(pos))).acceleration
    vc2 = -(pos[:, 0] * a[:, 0] + pos[:, 1] * a[:, 1])
    R = np.hypot(pos[:, 0], pos[:, 1])
    analytic = m.circular_speed2(R)
    edges = np.array([0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0])
    over = [(lo, hi, _f(analytic[s].mean() / vc2[s].mean() - 1))
            for lo, hi in itertools.pairwise(edges) for s in [(R > lo * m.disk_scale) & (R < hi * m.disk_scale)]]
    return {"seed": seed, "eps_kpc": eps, "bins_Rd": [[lo, hi] for lo, hi, _ in over],
            "analytic_over_particles_minus_1": [o for *_, o in over]}


def halo_centre_noise(n=10000, seeds=range(1, 9)) -> dict:
    """Density-centre offset of n independent halo draws (no mirror images): the first half of the halo
    of galaxy(2n, ...), whose quiet radii are then n strata, as a sample of n without mirroring has."""
    offsets = []
    for seed in seeds:
        g = galaxy(2 * n, 2, 0, seed=seed, gas_mass=0)
        x = g.halo.raw("position")[:n]
        offsets.append(_f(np.linalg.norm(shrinking_sphere_centre(x))))
    return {"n": n, "seeds": list(seeds), "method": "shrinking spheres, 2.5% per step, down to 1000 particles",
            "offset_kpc": offsets, "median_kpc": _f(np.median(offsets))}


def sph_h_over_guess(n_gas=4000, seed=1) -> dict:
    g = galaxy(30000, 4000, n_gas, seed=seed)
    guess = g.gas.raw("h").copy()
    code = SPH(g.converter, timestep=0.01)
    code.particles.add_particles(g.gas)
    code.evolve(0.0)  # the smoothing-length iteration at the start
    ratio = code.particles.raw("h") / guess
    return {"n_gas": n_gas, "seed": seed, "median": _f(np.median(ratio)),
            "quartiles": np.percentile(ratio, [25, 75]).tolist()}


def ic_numbers() -> dict:
    gal = galaxy(20000, 20000, 4000, seed=11)  # tests/ic/test_galaxy.py's fixture
    m = gal.model
    r = np.linalg.norm(gal.halo.raw("position"), axis=1)
    norm = hernquist_mass(m.halo_rmax, m.halo_mass, m.halo_scale)
    R, z, *_ = cylindrical(gal.stars)
    n_eff = len(r) / 2
    ks = {"halo_r": ks_distance(r, lambda x: hernquist_mass(x, m.halo_mass, m.halo_scale) / norm) * n_eff,
          "disk_R": ks_distance(R, lambda x: exponential_fraction(x / m.disk_scale) / exponential_fraction(DISK_CUT))
          * len(R) / 2,
          "disk_abs_z": ks_distance(np.abs(z), lambda x: np.tanh(x / m.disk_height)) * len(R) / 2,
          "n_eff": n_eff, "critical_1pct_times_n_eff": 1.63 * np.sqrt(n_eff)}
    jeans, noise = halo_ratios(gal.halo, m, lambda rr: jeans_sigma_r2(rr, m))
    alone, _ = halo_ratios(gal.halo, m, lambda rr: hernquist_sigma_r2(rr, m.halo_mass, m.halo_scale))
    hot = galaxy(20000, 4000, 4000, seed=2, gas_temperature=3e5 * u.K)
    vir = [virial(s) for s in range(1, 7)]
    return {"eddington_max_rel_error": eddington_error(),
            "ks_D_times_n_eff": ks,
            "halo_vr2_over_jeans_total": jeans.tolist(), "halo_vr2_noise_4sigma": noise.tolist(),
            "halo_vr2_over_eq10_alone": alone.tolist(),
            "rotation_balance": rotation_balance(gal),
            "rotation_balance_hot_gas_3e5K": rotation_balance(hot, ("gas",))["gas"],
            "virial": vir, "virial_range": [min(v["ratio"] for v in vir), max(v["ratio"] for v in vir)],
            "virial_predicted": float(np.mean([1 + v["surface_over_W"] for v in vir])),
            "analytic_vc2_overestimate": analytic_over_particle_vc2(),
            "unmirrored_halo_centre": halo_centre_noise(),
            "sph_h_over_initial_guess": sph_h_over_guess()}


# --- dynamics under tree gravity -------------------------------------------------------------------


def evolve(n_halo, n_disk, seed, *, mirrored=True, eps=0.1, periods=2.0, outputs=8, watch_myr=(20, 40, 60, 80, 100)):
    """Halo + stars (gas-free) under TreeGravity with the IC's softening, as the equilibrium test runs them.

    Returns the largest relative change over the ``outputs`` snapshots (evenly spaced over ``periods``
    rotations at R_d) of the halo's and disk's half-mass radii and of the mean rotation in
    |R - R_d| < R_d / 2 (the test's measure), and at ``watch_myr`` the disk's centre-of-mass height
    above the halo's density centre and the stars' median |z| (from that centre) inside 4 kpc, whole
    and per 1-kpc ring, over its start. ``mirrored=False``: the first halves of galaxy(2 n_halo,
    2 n_disk) (the independent draws) with doubled masses, i.e. the same IC without mirror pairs.
    """
    if mirrored:
        g = galaxy(n_halo, n_disk, 0, seed=seed, gas_mass=0, softening=eps)
        halo, stars = g.halo, g.stars
    else:
        g = galaxy(2 * n_halo, 2 * n_disk, 0, seed=seed, gas_mass=0, softening=eps)
        halo, stars = g.halo[:n_halo].copy(), g.stars[:n_disk].copy()
        mass = np.concatenate([halo.raw("mass"), stars.raw("mass")])
        for f in ("position", "velocity"):  # the whole system's centre-of-mass frame
            mean = mass @ np.concatenate([halo.raw(f), stars.raw(f)]) / mass.sum()
            for p in (halo, stars):
                p.raw(f)[:] -= mean
        for p in (halo, stars):
            p.raw("mass")[:] *= 2.0
    m = g.model
    code = TreeGravity(g.converter, epsilon=eps, dt_max=0.5, step_factor=0.3)
    code.particles.add_particles(halo)
    code.particles.add_particles(stars)
    d = slice(n_halo, None)

    def drift_measure():
        x, v = code.positions, code.velocities
        R = np.hypot(x[d, 0], x[d, 1])
        v_phi = (x[d, 0] * v[d, 1] - x[d, 1] * v[d, 0]) / R
        ring = np.abs(R - m.disk_scale) < 0.5 * m.disk_scale
        return np.array([np.median(np.linalg.norm(x[:n_halo], axis=1)), np.median(R), v_phi[ring].mean()])

    def height_measure():
        x = code.positions
        c = shrinking_sphere_centre(x[:n_halo])
        s = x[d] - c
        R = np.hypot(s[:, 0], s[:, 1])
        rings = [np.median(np.abs(s[(R >= lo) & (R < lo + 1.0), 2])) for lo in range(4)]
        return _f(x[d, 2].mean() - c[2]), np.array([np.median(np.abs(s[R < 4.0, 2])), *rings])

    period = 2 * np.pi * m.disk_scale / np.sqrt(_f(m.circular_speed2(m.disk_scale)))
    myr = g.converter.time_si / (1 * u.Myr).si.value
    marks = sorted({("drift", t) for t in np.linspace(periods / outputs, periods, outputs) * period}
                   | {("height", w / myr) for w in watch_myr}, key=lambda k: k[1])
    start, (z_c0, h0) = drift_measure(), height_measure()
    e0 = code.kinetic() + code.potential()
    worst, dz, grow = np.zeros(3), [], []
    for kind, t in marks:
        code.evolve(t)
        if kind == "drift":
            worst = np.maximum(worst, np.abs(drift_measure() / start - 1))
        else:
            z_c, h = height_measure()
            dz.append(z_c)
            grow.append((h / h0).tolist())
        if not mirrored and t >= watch_myr[-1] / myr:
            break
    out = {"n_halo": n_halo, "n_disk": n_disk, "seed": seed, "mirrored": mirrored, "eps_kpc": eps,
           "watch_myr": list(watch_myr), "disk_centre_height_start_kpc": z_c0, "disk_centre_height_kpc": dz,
           "disk_centre_height_max_abs_kpc": _f(np.max(np.abs(dz))),
           "median_abs_z_over_start": {"inside_4kpc_and_rings_0-1-2-3-4_kpc": grow},
           "median_abs_z_growth_max": _f(np.max(np.array(grow)) - 1),
           "median_abs_z_inside_4kpc_start_kpc": _f(h0[0])}
    if mirrored:
        out |= {"periods": periods, "period_code": period, "outputs": outputs,
                "halo_half_mass_drift": _f(worst[0]), "disk_half_mass_drift": _f(worst[1]),
                "rotation_drift": _f(worst[2]),
                "energy_error": _f(abs((code.kinetic() + code.potential()) / e0 - 1))}
    return out


def dynamics_numbers() -> dict:
    runs = [evolve(30000, 4000, seed) for seed in (5, 6, 7)]
    return {"equilibrium": runs, "unmirrored_seed5": evolve(30000, 4000, 5, mirrored=False),
            "not_run": "the 120000 + 16000 run of the slow test (pytest -m slow): its bound is quoted instead"}


# --- docs/io.md: unit tables and kernel gammas ----------------------------------------------------


def io_numbers() -> dict:
    import pynbody
    import swiftsimio
    import unyt
    import yt
    from swiftsimio.visualisation.projection_backends.kernels import kernel_gamma as projection_gamma
    from swiftsimio.visualisation.slice_backends.sph import kernel_gamma as slice_gamma

    from codes.io.swift_hdf5 import KERNEL_GAMMA

    def table(unit_astropy, name_unyt, name_pynbody):
        return {"astropy": (1 * unit_astropy).cgs.value,
                "unyt": float(unyt.unyt_quantity(1.0, name_unyt).in_cgs().v),
                "pynbody": float(pynbody.units.Unit(name_pynbody).in_units("g" if name_unyt == "Msun" else
                                                                            "cm" if name_unyt == "kpc" else "s"))}

    msun_g, kpc_cm, gyr_s = table(u.Msun, "Msun", "Msol"), table(u.kpc, "kpc", "kpc"), table(u.Gyr, "Gyr", "Gyr")

    def spread(d):
        v = np.array(list(d.values()))
        return _f((v.max() - v.min()) / v.min())

    gadget_time_gyr = (1 * u.kpc / (u.km / u.s)).to_value(u.Gyr)
    cubic = KERNEL_GAMMA["cubic"]
    return {"versions": {"swiftsimio": swiftsimio.__version__, "yt": yt.__version__, "pynbody": pynbody.__version__,
                         "unyt": unyt.__version__},
            "msun_g": msun_g, "kpc_cm": kpc_cm, "gyr_s": gyr_s,
            "relative_spread": {"msun": spread(msun_g), "kpc": spread(kpc_cm), "gyr": spread(gyr_s)},
            "unyt_msun_over_astropy_minus_1": msun_g["unyt"] / msun_g["astropy"] - 1,
            "gadget_time_unit_gyr": gadget_time_gyr,
            "gadget_time_unit_5_figures_rel_offset": float(f"{gadget_time_gyr:.5g}") / gadget_time_gyr - 1,
            "kernel_gamma": dict(KERNEL_GAMMA),
            "h_swift_over_h": {k: 2.0 / v for k, v in KERNEL_GAMMA.items()},
            "swiftsimio_image_gamma": {"slice_and_volume": float(slice_gamma), "projection": float(projection_gamma)},
            # swiftsimio smooths over gamma_image * h_SWIFT = gamma_image * 2h / gamma_cubic; our support H = 2h
            "cubic_gas_image_support_over_H": {"slice_and_volume": float(slice_gamma) / cubic,
                                               "projection": float(projection_gamma) / cubic}}


def main(out_file: str) -> dict:
    from bridge.bench.machine import provenance

    where = provenance()
    where["command"] = "python docs/results/galaxy_ic_checks.py " + out_file
    out = {"provenance": where, "model": model_numbers(), "io": io_numbers()}
    print(json.dumps(out["model"], indent=1), flush=True)
    out["ic"] = ic_numbers()
    print(json.dumps(out["ic"], indent=1), flush=True)
    out["dynamics"] = dynamics_numbers()
    with open(out_file, "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps(out["dynamics"], indent=1))
    return out


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "galaxy_ic_checks.json")
