"""The paper's Tables 1 and 2 and the energy error, one column per run (Saitoh & Makino 2010)."""

from __future__ import annotations

__all__ = ["tables"]


def tables(results: list[dict]) -> str:
    """Tables 1 (wall time) and 2 (work) and the energy error against time, e.g. FAST beside Ind."""
    r0 = results[0]
    head = f"{'':<22}" + "".join(f"{r['integrator']:>14}" for r in results)
    what = r0.get("what", f"N = {r0['n']} gas particles")
    lines = [f"scene {r0['scene']}: {what}, t_end = {r0['t_end']}",
             "", "Table 1: wall time [s]", head]
    for k in r0["table1"]:
        lines.append(f"{k:<22}" + "".join(f"{r['table1'][k]:>14.3f}" for r in results))
    lines += ["", "Table 2: work", head]
    for k in r0["table2"]:
        lines.append(f"{k:<22}" + "".join(f"{r['table2'][k]:>14d}" for r in results))
    lines += ["", "energy error (E - E0 - injected + radiated) / |E0| against time", f"{'t':<22}" + head[22:]]
    for i, h in enumerate(r0["history"]):
        lines.append(f"{h['t']:<22.4f}" + "".join(f"{r['history'][i]['dE/E']:>14.2e}" for r in results))
    return "\n".join(lines)
