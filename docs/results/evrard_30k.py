"""The Evrard collapse through t = 3 with FAST and Ind: energy history, Tables 1-2, profiles at t = 0.8.

    python docs/results/evrard_30k.py [N] [OUT.json]     (N = 30000 gives 31 103 particles)

Results are in docs/results/evrard.md (about 10 minutes on the 2-core VM).
"""

import json
import sys
import time

from bridge.bench.machine import provenance
from bridge.scenes import evrard as sc


def main(n: int = 30000, out_file: str = "evrard_30k.json") -> dict:
    out = {}
    for integ in ("fast", "ind"):
        system, gas, _ = sc.build("evrard", n, integ, dt_max=0.05)  # 0.8 and 3 lie on the timeline
        e0, hist, t0 = system.energy()["total"], [], time.perf_counter()
        for t in (0.4, 0.8, 1.2, 1.6, 2.0, 2.5, 3.0):
            system.evolve(t)
            hist.append((t, system.energy()["total"] / e0 - 1, time.perf_counter() - t0))
            if t == 0.8:
                prof = sc.profiles(gas)
                out[integ + "_prof"] = {k: [float(v) for v in prof[k]] for k in prof}
                out[integ + "_rs"] = sc.shock_radius(prof)
            print(integ, hist[-1], flush=True)
        c = system.counters
        out[integ] = {"hist": hist, "grav_psteps": c.gravity_particle_steps, "hydro_psteps": gas.counters.particle_steps,
                      "wall": c.seconds_total, "gravity_s": c.seconds_gravity, "hydro_s": c.seconds_hydro,
                      "n": len(gas.particles)}
    out["provenance"] = provenance(sys.argv[1:]) | {"command": " ".join(["python", *sys.argv])}
    with open(out_file, "w") as f:
        json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30000, sys.argv[2] if len(sys.argv) > 2 else "evrard_30k.json")
