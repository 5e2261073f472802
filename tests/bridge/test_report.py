"""The work-precision report (bridge/report.py): its numbers, fronts, floors and verdict."""

import pytest
from helpers import tol

from bridge.report import analyse, analyse_hydro, sweep, sweep_hydro, write_hydro
from bridge.variants import BUILD_WITHOUT, TIME_DEPENDENT, VARIANTS, available
from codes.interface import Parameter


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


def test_the_evrard_reference_error_is_labelled_a_resolution_floor_at_small_n():
    # N = 300 against the 1D solution: the profile error (~0.04 dex) is set by the SPH resolution,
    # not by the step; halving C_g must not move it, and the report must say so
    rep = analyse(sweep("evrard", n=300, t_end=0.25, grid={"step_factor": (0.4, 0.2), "cfl": (0.3,)}, repeats=1))
    assert rep["reference"].startswith("1D Lagrangian")
    for integrator in ("fast", "ind"):
        coarse, fine = (r for r in rep["rows"] if r["integrator"] == integrator)
        assert 0.005 < coarse["reference_error"] < 0.2  # a real comparison: neither zero nor garbage
        assert "reference_error" in fine["floor"]
        assert coarse["energy_error"] > tol("report.first_halving_gain") * fine["energy_error"]


# ---------------------------------------------------------------- hydro: resolution x formulation


class _FutureSPH:
    """An SPH class as issue 14 will declare it: the variant parameters with their choices."""

    declared_parameters = [Parameter("formulation", "density-energy", "", choices=("density-energy", "disph")),
                           Parameter("viscosity_switch", "none", "", choices=("none", "cullen-dehnen")),
                           Parameter("conductivity", False, "")]


def test_a_variant_needs_only_the_parameters_it_changes_and_says_why_it_is_missing():
    from codes.hydro import SPH

    declared = {p.name for p in SPH.declared_parameters}
    choices = {p.name: p.choices for p in SPH.declared_parameters if p.choices}
    out = available(code_class=SPH)
    # today's formulation runs whether or not this build declares the new parameters ...
    params, why = out["density-energy"]
    assert why == "" and set(params) <= declared
    # ... and one that asks for an undeclared parameter is named as not available
    for name, (params, why) in out.items():
        asked = {k for k, v in VARIANTS[name].items() if v != BUILD_WITHOUT[k]}
        unchosen = {k for k in asked & set(choices) if VARIANTS[name][k] != TIME_DEPENDENT
                    and VARIANTS[name][k] not in choices[k]}
        if asked - declared or unchosen:
            assert params is None and why.startswith("not available in this build")
            assert any(f"{k!r}" in why or f"SPH.{k}" in why for k in (asked - declared) | unchosen)
        else:
            assert params is not None
    future = available(code_class=_FutureSPH)
    assert future["disph+switch"] == ({"formulation": "disph", "viscosity_switch": "cullen-dehnen",
                                       "conductivity": False}, "")
    assert future["density-energy+switch+conductivity"][0]["conductivity"] is True


def _hrow(variant, h, err, wall):
    return {"variant": variant, "resolution": round(1 / h), "N": round(1 / h) ** 3, "h": h, "L1 rho": err,
            "wall": wall, "wall_min": wall, "wall_max": wall}


def test_orders_floors_and_front_follow_the_numbers():
    rows = [_hrow("a", 1 / 16, 0.04, 1.0), _hrow("a", 1 / 32, 0.02, 8.0), _hrow("a", 1 / 64, 0.019, 64.0),
            _hrow("b", 1 / 16, 0.01, 2.0), _hrow("b", 1 / 32, 0.0025, 16.0)]
    rep = analyse_hydro({"errors": ["L1 rho"], "rows": rows})
    assert rows[1]["order"]["L1 rho"] == pytest.approx(1.0) and rows[4]["order"]["L1 rho"] == pytest.approx(2.0)
    assert [r["floor"] for r in rows] == [[], [], ["L1 rho"], [], []]  # 0.02 -> 0.019: a floor
    assert rep["fronts"]["L1 rho"] == [0, 3, 4]  # the runs no faster run beats


def test_the_sod_report_errors_fall_with_resolution_and_missing_variants_are_listed(tmp_path):
    rep = analyse_hydro(sweep_hydro("sod", (12, 24), ["density-energy", "disph"], repeats=1))
    ran = {r["variant"] for r in rep["rows"]}
    assert "density-energy" in ran and ran | set(rep["unavailable"]) == {"density-energy", "disph"}
    for name in ran:
        coarse, fine = sorted((r for r in rep["rows"] if r["variant"] == name), key=lambda r: r["resolution"])
        for key in ("L1 rho", "L1 v", "L1 P"):
            assert coarse[key] > tol("report.sod_fall") * fine[key], (name, key)
            assert fine["order"][key] > 0 and key not in fine["floor"]
        assert fine["L1 rho"] < tol("sph.sod_l1_rho")  # the absolute bound of tests/hydro/test_sod.py at 24
    table = write_hydro(rep, str(tmp_path))
    assert table.count("| density-energy") == 2
    for name, why in rep["unavailable"].items():
        assert f"{name}: {why}; not run." in table
    assert (tmp_path / "hydro_sod.json").exists()


def test_the_sedov_report_peak_density_rises_toward_4_with_resolution():
    rep = analyse_hydro(sweep_hydro("sedov", (12, 16), ["density-energy"], repeats=1))
    coarse, fine = rep["rows"]
    assert 1.0 < coarse["peak"] < fine["peak"] < 4.0
    assert fine["peak density"] < coarse["peak density"]
