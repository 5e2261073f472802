"""Sod star region with the optional SPH terms (docs/sph.md, "Viscosity switch" and "Conductivity").

Usage: python docs/results/sph_terms.py OUT.json  (prints a markdown table; about 3 min on the 2-core VM).
The measures are tests/hydro/test_sod.py's star_region_errors (plateau, velocity noise, contact blip)
and the scene's L1 errors (bridge/scenes/sod.py), gamma = 1.4, t = 0.2.
"""

import json
import sys
import time
from pathlib import Path

for _d in ("tests", "tests/hydro"):  # the measures live with the tests that bound them
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / _d))

from test_sod import star_region_errors  # noqa: E402

from bridge.bench.machine import cpu_name  # noqa: E402
from bridge.scenes.sod import l1_errors, run_tube  # noqa: E402

CASES = [
    (24, {}), (24, {"conductivity": True}), (24, {"conductivity": True, "conductivity_signal": "velocity"}),
    (24, {"viscosity_switch": "morris-monaghan"}), (24, {"viscosity_switch": "morris-monaghan", "conductivity": True}),
    (48, {}), (48, {"conductivity": True}), (48, {"viscosity_switch": "morris-monaghan", "conductivity": True}),
]


def main(out):
    rows = []
    for n, params in CASES:
        t0 = time.perf_counter()
        code, x0, e0 = run_tube(n, 1.4, **params)
        plateau, noise, blip = star_region_errors(code, x0)
        l1 = l1_errors(code, x0, 1.4)
        rows.append({"n_left": n, "params": params, "plateau": plateau, "v_noise": noise, "blip": blip,
                     "L1 rho": l1[0], "L1 v": l1[1], "L1 P": l1[2],
                     "dE/E": (code.kinetic() + code.thermal() - e0) / e0,
                     "particle_steps": code.counters.particle_steps, "wall": time.perf_counter() - t0})
    print(f"machine: {cpu_name()}\n")
    print("| n_left | terms | plateau | v noise | contact blip | L1 rho | L1 v | L1 P | dE/E |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        terms = ", ".join(f"{k}={v}" for k, v in r["params"].items()) or "defaults"
        print(f"| {r['n_left']} | {terms} | {r['plateau']:+.2%} | {r['v_noise']:.2%} | {r['blip']:.2%} | "
              f"{r['L1 rho']:.4f} | {r['L1 v']:.4f} | {r['L1 P']:.4f} | {r['dE/E']:.1e} |")
    Path(out).write_text(json.dumps({"machine": cpu_name(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main(sys.argv[1])
