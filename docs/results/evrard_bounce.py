"""Where the Evrard energy error at the bounce comes from (issue 14): one knob changed at a time.

Usage: python docs/results/evrard_bounce.py N OUT.json  (N = 10000: about 20 min on the loaded 2-core VM).
Each variant runs the evrard scene (bridge/scenes/evrard.py build: FAST, C_CFL 0.3 (pinned here: the scene's
default was 0.3 when this study was made and is 0.15 since), C_g 0.1, theta 0.5,
eps 0.02, dt_max 1/16) to t = 1.25 and records (E - E0) / |E0| at every 1/16 and the hydro particle-steps.
"""

import json
import sys

import numpy as np

from bridge.bench.machine import cpu_name
from bridge.scenes.evrard import build

VARIANTS = {  # name: (build arguments, SPH parameters, FAST attributes)
    "base": ({}, {}, {}),
    "cfl 0.15": ({"cfl": 0.15}, {}, {}),
    "step_factor 0.05": ({"step_factor": 0.05}, {}, {}),
    "theta 0.3": ({"theta": 0.3}, {}, {}),
    "limiter_levels 1": ({}, {"limiter_levels": 1}, {}),
    "max_ratio_level 0": ({}, {}, {"max_ratio_level": 0}),
    "ind": ({"integrator": "ind"}, {}, {}),
}


def run(n, build_kw, sph, fast):
    system, gas, _ = build("evrard", n, **{"cfl": 0.3, **build_kw})
    for k, v in sph.items():
        setattr(gas.parameters, k, v)
    for k, v in fast.items():
        setattr(system, k, v)
    e0 = system.energy()["total"]
    rows = []
    for t in np.arange(1, 21) / 16:
        system.evolve(float(t))
        rows.append({"t": float(t), "dE/E": (system.energy()["total"] - e0) / abs(e0),
                     "hydro_particle_steps": gas.counters.particle_steps, "max_level": int(gas.levels.max())})
    return rows


def main(n, out):
    res = {"machine": cpu_name(), "n": n, "variants": {}}
    for name, (b, s, f) in VARIANTS.items():
        res["variants"][name] = run(n, b, s, f)
        r = res["variants"][name]
        at = {row["t"]: row for row in r}
        print(f"{name:>18}: dE/E at t = 0.75 {at[0.75]['dE/E']:+.2e}, 1.0 {at[1.0]['dE/E']:+.2e}, "
              f"1.25 {at[1.25]['dE/E']:+.2e}; max {max(abs(x['dE/E']) for x in r):.2e}; "
              f"hydro particle-steps {r[-1]['hydro_particle_steps']}", flush=True)
    with open(out, "w") as fh:
        json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
