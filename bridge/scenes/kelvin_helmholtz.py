"""The Kelvin-Helmholtz instability of McNally, Lyra & Passy (2012): SPH alone, the mode amplitude against time.

No gravity code is built. The slab is codes.ic.kelvin_helmholtz (density
contrast 2, smoothed interfaces, one seeded mode, periodic); after each output
time the mode amplitude of McNally et al. eqs. 10-13
(codes/analytic/kelvin_helmholtz.py) is measured, and the growth rate is the
least-squares slope of ln M over the linear phase ``FIT``, compared with the
same fit to the linearised initial-value problem (``linear_amplitude``: the
reference M(t), seed transient included) and with the growth rate of the
smoothed profile's unstable mode (``growth_rate``). The tests in
tests/hydro/test_kh.py and the figure (``python -m bridge figures kh``) run
these same functions.
"""

from __future__ import annotations

import time

import numpy as np

from codes.analytic.kelvin_helmholtz import MCNALLY, growth_rate, linear_amplitude, mode_amplitude
from codes.hydro import SPH
from codes.ic.kelvin_helmholtz import kelvin_helmholtz

from .registry import Scene, declared, register

__all__ = ["run_kh", "fit_rate", "reference", "run", "table", "FIT", "DT_OUT"]

DT_OUT = 1 / 16  # output interval (and the code's dt_max, so every output is a tick of its grid)
# the linear phase: after the seed's transient (the advected seed of the two sides cancels near
# t = 0.3-0.45, codes/analytic/kelvin_helmholtz.linear_amplitude), while linear theory's M < 0.1
FIT = (0.5, 1.25)


def run_kh(n: int, t_end: float = 1.0, layers: int = 6, **params) -> dict:
    """The slab of n cells across evolved to t_end: times, mode amplitudes, wall time, particles, final state."""
    p, box = kelvin_helmholtz(n, layers)
    code = SPH(timestep=DT_OUT, box=tuple(box), gamma=MCNALLY["gamma"], **params)
    code.particles.add_particles(p)
    t0 = time.perf_counter()
    code.evolve_model(0.0)
    times = np.arange(0.0, t_end + 0.5 * DT_OUT, DT_OUT)
    amp = []
    for t in times:
        code.evolve_model(float(t))
        x = code.particles.raw("position")
        amp.append(mode_amplitude(x[:, 0], x[:, 1], code.particles.raw("velocity")[:, 1],
                                  code.particles.raw("mass") / code.particles.raw("rho")))
    state = {f: code.particles.raw(f).copy() for f in ("position", "rho")}
    return {"n": n, "N": len(code.particles), "t": times, "M": np.array(amp), "wall": time.perf_counter() - t0,
            "state": state}


def fit_rate(t, M, window=FIT) -> float:
    """The growth rate: least-squares slope of ln M over the times within ``window``."""
    t, M = np.asarray(t), np.asarray(M)
    sel = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
    return float(np.polyfit(t[sel], np.log(M[sel]), 1)[0])


def reference(t) -> np.ndarray:
    """The linear-theory mode amplitude at times t (codes/analytic/kelvin_helmholtz.linear_amplitude)."""
    return linear_amplitude(t)


def run(n: int = 32, t_end: float = FIT[1]) -> dict:
    """One run: the amplitude history against linear theory's, and the growth rates over FIT."""
    res = run_kh(n, t_end)
    res.pop("state")
    ref = reference(res["t"])
    return {"scene": "kh", **res, "M_linear": ref, "rate": fit_rate(res["t"], res["M"]),
            "linear_fit_rate": fit_rate(res["t"], ref), "eigen_rate": growth_rate()}


def table(results) -> str:
    lines = ["scene kh: McNally et al. (2012) Kelvin-Helmholtz slab (SPH only), mode amplitude M (eqs. 10-13)"]
    for r in results:
        lines.append(f"n = {r['n']} (N = {r['N']}), wall {r['wall']:.1f} s: growth rate over t in {FIT} "
                     f"{r['rate']:.3f}, linear theory {r['linear_fit_rate']:.3f} (ratio "
                     f"{r['rate'] / r['linear_fit_rate']:.2f}; unstable mode {r['eigen_rate']:.3f})")
        lines += [f"  t = {t:6.3f}  M = {m:.4e}  linear {ml:.4e}"
                  for t, m, ml in zip(r["t"], r["M"], r["M_linear"], strict=True)]
    return "\n".join(lines)


SCENE = register(Scene(
    name="kh", what="the Kelvin-Helmholtz instability of McNally et al. (2012), SPH alone, mode growth against "
                    "linear theory",
    codes=("sph",), parameters=declared(run, ("n", "", "cells across the unit x (a multiple of 4)"),
                                        ("t_end", "", "end time"), option=True),
    run=lambda n=32, t_end=FIT[1], progress=None: run(n, t_end), table=table))
