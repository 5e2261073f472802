"""The galaxy scene under FAST and Ind: cooling, stochastic heating, dark-matter-dominated gravity."""

import numpy as np
from helpers import tol

from bridge.scenes import galaxy


def test_galaxy_keeps_hot_and_cold_gas_conserves_its_budget_and_fast_saves_gravity_steps():
    res = {i: galaxy.run(n=3000, t_end=1.0, outputs=2, integrator=i, keep_state=True) for i in ("fast", "ind")}
    for r in res.values():
        last = r["history"][-1]
        assert np.isfinite(r["state"]["position"]).all()
        assert last["hot"] > 0 and last["cold"] > tol("galaxy.cold_fraction")  # both phases at once
        assert last["T_max"] > 1e7 and last["T_min"] < 1e4
        assert last["radiated"] > 0 and last["injected"] > 0
        assert abs(last["dE/E"]) < tol("galaxy.energy")
    f, i = res["fast"], res["ind"]
    # the same events (Poisson times from the seed) and the same hydro work ...
    assert f["history"][-1]["injected"] == i["history"][-1]["injected"]
    assert abs(f["table2"]["N_int,hydro"] / i["table2"]["N_int,hydro"] - 1) < tol("galaxy.hydro_work")
    # ... for far fewer gravity evaluations: the hot gas's gravity is not evaluated at each of its hydro steps
    assert f["table2"]["gravity steps"] * tol("galaxy.gravity_gain") < i["table2"]["gravity steps"]
    assert f["table2"]["N_int,grav"] < i["table2"]["N_int,grav"]
    # FAST's energy error no worse than 1.5x Ind's (the bound), with a floor for round-off-level errors
    assert abs(f["history"][-1]["dE/E"]) <= 1.5 * abs(i["history"][-1]["dE/E"]) + 1e-5
