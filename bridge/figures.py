"""``python -m bridge figures sod|kh``: the Sod and Kelvin-Helmholtz figures of docs/sph.md, with the JSON behind them.

Each runs every SPH variant this build has (bridge/variants.py; the others
are listed as not available), writes ``OUT/figure_NAME.json`` (every number
the figure shows, so it can be redrawn and cited) and ``OUT/figure_NAME.png``
(with the ``plot`` extra), and returns a text summary. The default ``OUT`` is
./reports; the committed figures in docs/results change only with
``--out docs/results``.

* sod: the tube of bridge/scenes/sod.py (n_left = ``SOD_N``, t = 0.2) against
  the exact Riemann solution: density, velocity and pressure profiles, the L1
  errors, the post-shock density plateau against rho*_R, the rms velocity
  noise there and the pressure blip at the contact (binned).
* kh: the McNally et al. (2012) slab (bridge/scenes/kelvin_helmholtz.py,
  n = ``KH_N``) to t = ``KH_T``: the mode amplitude against time with linear
  theory's from the same seed (its growth rate over the fit window and the
  unstable mode's), and the density of one z layer at the end.
"""

from __future__ import annotations

import json
import os

import numpy as np

from .bench.machine import machine_line, pyplot

__all__ = ["FIGURES", "sod_figure", "kh_figure", "sod_measures", "SOD_N", "KH_N", "KH_T"]

SOD_N = 32
KH_N = 64
KH_T = 1.5





def _store(out_dir: str, name: str, fig: dict) -> str:
    """Write the figure's data as OUT_DIR/NAME.json; the path without extension (the .png goes beside it)."""
    os.makedirs(out_dir, exist_ok=True)
    base = os.path.join(out_dir, name)
    with open(base + ".json", "w") as f:
        json.dump(fig, f)
    return base

def sod_measures(x, rho, v, P, h, t, x0, gamma=1.4) -> dict:
    """Plateau, velocity noise and contact blip of a Sod run against the exact solution (Toro 2009, ch. 4).

    With w the distance from the contact to the shock at t: the post-shock plateau is its middle third,
    (x_c + w/3, x_s - w/3) (at n_left = 32, w is ~1.7 kernel supports); the blip is the largest
    |P - p*| / p* of the pressure binned at the left spacing within w/3 of the contact. ``h`` is unused
    beyond the record of the mean kernel support there."""
    from codes.analytic import riemann

    from .scenes.sod import LEFT, RIGHT

    sol = riemann((LEFT[0], LEFT[2], LEFT[1]), (RIGHT[0], RIGHT[2], RIGHT[1]), gamma)
    r_ex, u_ex, p_ex = sol.sample(x, t, x0)
    g = (gamma - 1) / (gamma + 1)
    pr = sol.p_star / RIGHT[1]
    rho_star_r = RIGHT[0] * (pr + g) / (g * pr + 1)  # Toro eq. 4.57
    # shock speed, Toro eq. 4.59 (u_R = 0)
    c_r = np.sqrt(gamma * RIGHT[1] / RIGHT[0])
    s_r = c_r * np.sqrt((gamma + 1) / (2 * gamma) * pr + (gamma - 1) / (2 * gamma))
    x_contact, x_shock = x0 + sol.u_star * t, x0 + s_r * t
    w = x_shock - x_contact
    plateau = (x > x_contact + w / 3) & (x < x_shock - w / 3)
    near = np.abs(x - x_contact) < w / 3
    edges = np.arange(x_contact - w / 3, x_contact + w / 3 + 1e-12, 1.0 / SOD_N)
    b = np.digitize(x[near], edges)
    blip = max(abs(P[near][b == k].mean() / sol.p_star - 1) for k in np.unique(b))
    return {"rho_star_R": float(rho_star_r), "plateau": float(np.mean(rho[plateau]) / rho_star_r - 1),
            "velocity_noise": float(np.sqrt(np.mean((v[plateau] - sol.u_star) ** 2)) / sol.u_star),
            "contact_blip": float(blip), "x_contact": float(x_contact), "x_shock": float(x_shock),
            "plateau_particles": int(plateau.sum()), "kernel_support_plateau": float(2 * np.mean(h[plateau]))}


def sod_figure(out_dir: str = "reports", n_left: int = SOD_N) -> str:
    """figure_sod.{json,png}: each available variant's tube against the exact solution."""
    from codes.analytic import riemann

    from .scenes import sod
    from .variants import available

    t, gamma = 0.2, 1.4
    runs, missing = {}, {}
    for name, (params, why) in available().items():
        if params is None:
            missing[name] = why
            continue
        code, x0, _ = sod.run_tube(n_left, gamma, t_end=t, **params)
        x = code.particles.raw("position")[:, 0]
        rho, u = code.particles.raw("rho"), code.particles.raw("u")
        v, P = code.particles.raw("velocity")[:, 0], (gamma - 1) * rho * u
        sel = (x > 0.5) & (x < 1.5)
        l1 = sod.l1_errors(code, x0, gamma, t=t)
        runs[name] = {"params": params, "N": len(code.particles),
                      "L1": {"rho": l1[0], "v": l1[1], "P": l1[2]},
                      **sod_measures(x[sel], rho[sel], v[sel], P[sel], code.particles.raw("h")[sel], t, x0, gamma),
                      "x": np.round(x[sel], 5).tolist(), "rho": np.round(rho[sel], 5).tolist(),
                      "v": np.round(v[sel], 5).tolist(), "P": np.round(P[sel], 5).tolist()}
    xs = np.linspace(0.5, 1.5, 1001)
    sol = riemann((sod.LEFT[0], sod.LEFT[2], sod.LEFT[1]), (sod.RIGHT[0], sod.RIGHT[2], sod.RIGHT[1]), gamma)
    ex = sol.sample(xs, t, 1.0)
    fig = {"figure": "sod", "command": f"python -m bridge figures sod (n_left = {n_left}, t = {t}, gamma = {gamma})",
           "machine": machine_line(), "unavailable": missing, "exact": {"x": xs.tolist(), "rho": ex[0].tolist(),
                                                                     "v": ex[1].tolist(), "P": ex[2].tolist()},
           "runs": runs}
    base = _store(out_dir, "figure_sod", fig)
    plt = pyplot()
    if plt is not None:
        f, axes = plt.subplots(1, 3, figsize=(14, 4))
        for ax, q in zip(axes, ("rho", "v", "P"), strict=True):
            ax.plot(xs, fig["exact"][q], "k-", lw=1, label="exact (Toro ch. 4)")
            for name, r in runs.items():
                ax.plot(r["x"], r[q], ".", ms=1.5, alpha=0.5, label=f"{name} (L1 {r['L1'][q]:.3f})")
            ax.set_xlabel("x")
            ax.set_ylabel(q)
            ax.legend(fontsize=7, markerscale=4)
        f.suptitle(f"Sod tube, t = {t}, n_left = {n_left}; not available in this build: {', '.join(missing) or 'none'}",
                   fontsize=9)
        f.tight_layout()
        f.savefig(base + ".png", dpi=110)
        plt.close(f)
    lines = [f"figure_sod -> {base}.json/.png (n_left = {n_left}, t = {t})"]
    for name, r in runs.items():
        lines.append(f"{name}: N = {r['N']}, L1 rho {r['L1']['rho']:.4f} v {r['L1']['v']:.4f} P {r['L1']['P']:.4f}; "
                     f"plateau {r['plateau']:+.3%} of rho*_R = {r['rho_star_R']:.4f}, velocity noise "
                     f"{r['velocity_noise']:.2%} rms, contact blip {r['contact_blip']:.2%}")
    lines += [f"{name}: {why}" for name, why in missing.items()]
    return "\n".join(lines)


def kh_figure(out_dir: str = "reports", n: int = KH_N, t_end: float = KH_T) -> str:
    """figure_kh.{json,png}: each available variant's mode amplitude against time, and its density at t_end."""
    from codes.analytic.kelvin_helmholtz import growth_rate

    from .scenes.kelvin_helmholtz import DT_OUT, FIT, fit_rate, reference, run_kh
    from .variants import available

    sigma = growth_rate()
    t_ref = np.arange(0.0, t_end + 0.5 * DT_OUT, DT_OUT)
    m_ref = reference(t_ref)
    runs, missing = {}, {}
    for name, (params, why) in available().items():
        if params is None:
            missing[name] = why
            continue
        r = run_kh(n, t_end, **params)
        x, rho = r["state"]["position"], r["state"]["rho"]
        layer = x[:, 2] < 1.0 / n  # the particles of the first cell layer in z
        window = (r["t"] >= FIT[0] - 1e-12) & (r["t"] <= FIT[1] + 1e-12)
        runs[name] = {"params": params, "N": r["N"], "wall": r["wall"], "t": r["t"].tolist(), "M": r["M"].tolist(),
                      "rate": fit_rate(r["t"], r["M"]),
                      "M_over_linear_end_of_fit": float(r["M"][window][-1] / m_ref[window][-1]),
                      "map": {"x": np.round(x[layer, 0], 4).tolist(), "y": np.round(x[layer, 1], 4).tolist(),
                              "rho": np.round(rho[layer], 4).tolist()}}
    fig = {"figure": "kh", "command": f"python -m bridge figures kh (n = {n}, t_end = {t_end})",
           "machine": machine_line(), "eigen_rate": sigma, "linear": {"t": t_ref.tolist(), "M": m_ref.tolist(),
                                                                   "rate": fit_rate(t_ref, m_ref)},
           "fit_window": list(FIT), "unavailable": missing, "runs": runs}
    base = _store(out_dir, "figure_kh", fig)
    plt = pyplot()
    if plt is not None:
        f, axes = plt.subplots(1, 1 + len(runs), figsize=(5 * (1 + len(runs)), 4.2), squeeze=False)
        ax = axes[0][0]
        ax.semilogy(t_ref, m_ref, "k-", lw=1.2, label=f"linear theory (rate {fig['linear']['rate']:.2f} over the "
                    f"window; mode {sigma:.2f})")
        for name, r in runs.items():
            ax.semilogy(r["t"], r["M"], "o-", ms=3, label=f"{name}: rate {r['rate']:.2f}")
        ax.axvspan(*FIT, color="0.9")
        ax.set_xlabel("t")
        ax.set_ylabel("mode amplitude M (McNally et al. 2012 eqs. 10-13)")
        ax.legend(fontsize=7)
        for ax, (name, r) in zip(axes[0][1:], runs.items(), strict=True):
            m = r["map"]
            sc = ax.scatter(m["x"], m["y"], c=m["rho"], s=2, cmap="viridis", vmin=0.9, vmax=2.1)
            ax.set_aspect("equal")
            ax.set_title(f"{name}, t = {t_end}", fontsize=9)
            f.colorbar(sc, ax=ax, label="density")
        f.suptitle(f"Kelvin-Helmholtz, n = {n} (N = {next(iter(runs.values()))['N'] if runs else 0}); not available "
                   f"in this build: {', '.join(missing) or 'none'}", fontsize=9)
        f.tight_layout()
        f.savefig(base + ".png", dpi=110)
        plt.close(f)
    lines = [f"figure_kh -> {base}.json/.png (n = {n}, t_end = {t_end}); linear theory: rate "
             f"{fig['linear']['rate']:.4f} over t in {FIT} (unstable mode {sigma:.4f})"]
    for name, r in runs.items():
        lines.append(f"{name}: N = {r['N']}, growth rate over t in {FIT}: {r['rate']:.3f} "
                     f"({r['rate'] / fig['linear']['rate']:.2f} of linear theory's); M / M_linear at t = {FIT[1]}: "
                     f"{r['M_over_linear_end_of_fit']:.3f}")
    lines += [f"{name}: {why}" for name, why in missing.items()]
    return "\n".join(lines)


FIGURES = {"sod": sod_figure, "kh": kh_figure}
