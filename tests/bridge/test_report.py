"""The work-precision report (bridge/report.py): its numbers, fronts, floors and verdict."""

import pytest
from helpers import tol

from bridge.report import analyse, sweep


def _row(integrator, sf, err, wall, spread=0.05):
    return {"integrator": integrator, "step_factor": sf, "cfl": 0.3, "energy_error": err, "wall": wall,
            "wall_min": wall * (1 - spread), "wall_max": wall * (1 + spread)}


def test_floors_fronts_and_the_verdict_follow_the_numbers():
    rows = [_row("fast", 0.4, 1e-3, 1.0), _row("fast", 0.2, 2.5e-4, 2.0), _row("fast", 0.1, 2.6e-4, 4.0),
            _row("ind", 0.4, 1e-3, 1.2), _row("ind", 0.2, 2.5e-4, 2.4), _row("ind", 0.1, 0.9e-4, 4.8)]
    rep = analyse({"grid": {"step_factor": (0.4, 0.2, 0.1), "cfl": (0.3,)}, "reference": None, "rows": rows})
    assert [r["floor"] for r in rows] == [[], [], ["energy_error"], [], [], []]  # 2.5e-4 -> 2.6e-4: a floor
    assert rep["fronts"]["energy_error"] == {"fast": [0, 1], "ind": [3, 4, 5]}
    assert rep["fast_beaten"]["energy_error"] == []
    # an Ind run faster beyond the spread and clearly more accurate beats FAST's front
    rows[3].update(wall=0.5, wall_min=0.49, wall_max=0.51, energy_error=1e-4)
    rep = analyse({"grid": {"step_factor": (0.4, 0.2, 0.1), "cfl": (0.3,)}, "reference": None, "rows": rows})
    assert rep["fast_beaten"]["energy_error"] == [0, 1]


@pytest.mark.parametrize("scene", ["explosion"])
def test_a_real_sweep_converges_in_the_step_factor_and_fast_is_not_beaten(scene):
    rep = analyse(sweep(scene, n=300, t_end=0.25, grid={"step_factor": (0.4, 0.2), "cfl": (0.3,)}, repeats=3))
    for integrator in ("fast", "ind"):
        coarse, fine = (r for r in rep["rows"] if r["integrator"] == integrator)
        assert coarse["energy_error"] > tol("report.first_halving_gain") * fine["energy_error"]
        assert fine["gravity_steps"] > coarse["gravity_steps"]
        assert coarse["wall_min"] <= coarse["wall"] <= coarse["wall_max"]
    assert rep["fast_beaten"]["energy_error"] == []
