"""Examples, the validation notebook and the command line run (discovered by glob)."""

import runpy
from pathlib import Path

import astropy.units as u
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "examples" / "notebooks").glob("*.py"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes_with_its_asserts(path):
    assert NOTEBOOKS, "no notebooks found"
    runpy.run_path(str(path), run_name="__main__")


def _example(name):
    return runpy.run_path(str(ROOT / "examples" / f"{name}.py"), run_name="example")


def test_kepler_example_conserves_energy():
    assert _example("kepler_bridge")["main"](steps_per_orbit=200, orbits=1) < 1e-9


def test_cluster_example_orbits_the_galaxy():
    com = _example("cluster_in_galaxy")["main"](t_end=10 * u.Myr)
    r = np.linalg.norm(com.to_value(u.kpc))
    assert 7.5 < r < 8.5  # a near-circular orbit at 8 kpc for 10 of its ~250 Myr


def test_plummer_tree_example_conserves_energy():
    assert _example("plummer_tree")["main"](n=1000, crossing_times=1.0) < 1e-3


def test_galaxy_under_fast_in_a_bridge_exchanges_momentum_with_the_satellite():
    out = _example("galaxy_flyby")["main"](n=400, t_end=5 * u.Myr)
    from bridge.scenes.galaxy import UNITS

    assert out["time"] == (5 * u.Myr).to_value(u.s) / UNITS.time_si  # FAST ends at the Bridge's end exactly
    dp = np.linalg.norm(out["dp_galaxy"].value)
    assert dp > 0  # the satellite pulls the galaxy
    # two-way coupling: what the galaxy gains the satellite loses, up to the tree's force error
    assert np.linalg.norm(out["dp_total"].value) < 0.2 * dp


def test_every_example_is_tested():
    scripts = {p.stem for p in (ROOT / "examples").glob("*.py")}
    assert scripts == {"kepler_bridge", "cluster_in_galaxy", "plummer_tree", "galaxy_flyby"}


def test_cluster_scene_prints_the_summary_table(capsys):
    from bridge.__main__ import main

    assert main(["run", "cluster_in_galaxy", "--t-end", "5", "--n", "64", "--n-galaxy", "128", "--outputs", "2"]) == 0
    out = capsys.readouterr().out
    # outputs at 2.5 and 5 Myr with dt = 1 Myr: the 2.5 Myr output splits one step, so 6 steps
    assert "cluster_in_galaxy" in out and "|dE/E| galaxy" in out and "bridge steps 6," in out


def test_default_command_prints_fast_and_ind_tables_side_by_side(capsys, monkeypatch):
    import bridge.__main__ as cli

    monkeypatch.setattr(cli, "DEFAULT", dict(cli.DEFAULT, n=400, t_end=0.125, outputs=2))
    assert cli.main([]) == 0
    out = capsys.readouterr().out
    assert "Table 1: wall time" in out and "Table 2: work" in out and "N_int,grav" in out
    assert "fast" in out and "ind" in out


def test_fast_scene_writes_json(tmp_path, capsys):
    import json

    from bridge.__main__ import main

    f = tmp_path / "run.json"
    assert main(["run", "explosion", "--n", "400", "--t-end", "0.0625", "--outputs", "1", "--json", str(f)]) == 0
    res = json.loads(f.read_text())
    assert res[0]["scene"] == "explosion" and res[0]["table2"]["N_int,hydro"] > 0
    assert abs(res[0]["history"][-1]["dE/E"]) < 0.05


def test_gravity_only_and_hydro_only_scenes_report_their_errors(capsys):
    from bridge.__main__ import main

    assert main(["run", "plummer", "--n", "300", "--t-end", "0.5", "--outputs", "1"]) == 0
    assert main(["run", "sod", "--t-end", "0.05"]) == 0
    assert main(["run", "sedov", "--n", "4096"]) == 0
    out = capsys.readouterr().out
    assert "scene plummer" in out and "scene sod" in out and "L1 rho" in out and "scene sedov" in out


def test_report_writes_json_table_and_never_touches_docs_results_unless_asked(tmp_path, capsys, monkeypatch):
    from bridge.__main__ import main

    monkeypatch.chdir(tmp_path)
    assert main(["report", "explosion", "--n", "300", "--t-end", "0.125", "--grid", "step_factor=0.4,0.2",
                 "cfl=0.3", "--repeats", "1"]) == 0
    table = (tmp_path / "reports" / "report_explosion.md").read_text()  # the default: ./reports
    assert table.count("| fast") == 2 and table.count("| ind") == 2 and "No independent solution" in table
    assert not (tmp_path / "docs").exists()


def test_command_line_refuses_bad_arguments(capsys):
    from bridge.__main__ import main

    for argv, says in [(["run", "evrard", "--n", "0"], "--n must be finite and > 0"),
                       (["run", "sedov", "--t-end", "nan"], "--t-end must be finite and > 0"),
                       (["report", "evrard", "--t-end", "inf"], "--t-end must be finite and > 0"),
                       (["run", "sod", "--n", "100"], "scene sod takes --t-end; --n would be ignored"),
                       (["run", "plummer", "--set", "eps=0.1"], "--set would be ignored"),
                       (["run", "galaxy", "--n-galaxy", "10"], "--n-galaxy would be ignored")]:
        with pytest.raises(SystemExit):
            main(argv)
        assert says in capsys.readouterr().err, argv


def test_bench_tree_prints_its_table():
    from bridge.bench import BENCHES

    table = BENCHES["tree"](sizes=(3000,), thetas=(0.7,))
    assert "full evaluation" in table and "0.1% clustered, refresh" in table and "pytreegrav" in table


def test_bench_direct_prints_its_table():
    from bridge.bench import bench_direct

    table = bench_direct(sizes=(1000,), threads=(1,), numpy_targets=50)
    assert "pairs/s" in table and "rebound basic" in table and "flops per pair interaction: 21" in table


def test_readme_coupling_script_runs_and_is_15_lines(capsys):
    text = (ROOT / "README.md").read_text()
    script = text.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(script.strip().splitlines()) == 15
    exec(compile(script, "README.md", "exec"), {})
    assert "cross direct-rebound" in capsys.readouterr().out
