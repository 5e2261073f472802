"""The scene registry and the command line made from it: --list, options, --set, --n, the progress line."""

import io

import pytest

from bridge.__main__ import main
from bridge.scenes import SCENES, registry
from bridge.scenes.progress import ProgressLine
from bridge.scenes.registry import Parameter, Scene


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _toy(calls: list, gives=None) -> Scene:
    """A registered-looking scene whose run records its arguments (and reports n, or ``gives``)."""

    def run(n, t_end, progress, rate=1.0):
        calls.append({"n": n, "t_end": t_end, "rate": rate})
        progress("toy", "", {"t": t_end, "t_end": t_end, "wall": 0.5, "steps": 3})
        return {"n": n if gives is None else gives}

    return Scene(name="toy", what="a scene of the tests", codes=("direct",), run=run,
                 table=lambda results: f"toy table n = {results[0]['n']}",
                 parameters=(Parameter("n", 7, "", "toy particles", option=True),
                             Parameter("t_end", 2.0, "toy time", "end time", option=True),
                             Parameter("rate", 1.0, "1 / Myr", "toy rate")))


def test_run_list_prints_each_registered_scene_on_one_line(capsys):
    assert main(["run", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(SCENES)
    assert "Evrard (1988) collapse" in lines[list(SCENES).index("evrard")]
    assert lines[list(SCENES).index("galaxy")].endswith("[codes: sph, collisionless, tree]")


def test_a_registered_scene_is_a_choice_with_its_options_help_and_set_names(capsys, monkeypatch):
    calls = []
    monkeypatch.setitem(SCENES, "toy", _toy(calls))
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "toy: toy particles (default 7)" in help_text and "toy: end time [toy time] (default 2)" in help_text
    assert "toy: rate=1 [1 / Myr]: toy rate" in help_text
    assert main(["run", "toy", "--n", "5", "--set", "rate=3"]) == 0
    assert calls == [{"n": 5, "t_end": 2.0, "rate": 3}]  # the declared default for the option not given
    assert "toy table n = 5" in capsys.readouterr().out


def test_set_takes_only_the_scene_s_declared_parameters(capsys):
    for argv, says in [
        (["run", "evrard", "--set", "gamma=1.4"],
         "--set gamma: scene evrard has no such parameter; "
         "choose from ['cfl', 'dt_max', 'eps', 'step_factor', 'theta']"),
        (["run", "galaxy", "--set", "n=100"], "--set n: give it as --n"),
        (["run", "galaxy", "--set", "eps=small"], "--set eps: 'small' is not a number"),
        (["run", "galaxy", "--set", "eps"], "--set wants name=value"),
    ]:
        with pytest.raises(SystemExit):
            main(argv)
        assert says in capsys.readouterr().err, argv


def test_set_value_gets_the_unit_of_a_quantity_default():
    rate = next(p for p in SCENES["galaxy"].settings if p.name == "sn_rate")
    assert rate.parse("2") == "2.0 1 / Myr" and rate.unit == "1 / Myr"
    assert next(p for p in SCENES["galaxy"].settings if p.name == "seed").parse("3") == 3


def test_n_of_a_lattice_scene_is_said_on_stderr_with_the_reason(capsys):
    assert main(["run", "evrard", "--n", "1000", "--t-end", "0.0625", "--outputs", "1"]) == 0
    out, err = capsys.readouterr()
    assert err.splitlines() == ["--n 1000: scene evrard runs with n = 1189: the Evrard sphere is a cubic lattice "
                                "cut to the unit sphere, so only some counts exist"]
    assert "N = 1189 gas particles" in out
    assert main(["run", "sedov", "--n", "1000"]) == 0  # 10^3 exactly: nothing to say
    assert capsys.readouterr().err == ""


def test_a_result_with_another_n_than_asked_is_said(capsys, monkeypatch):
    monkeypatch.setitem(SCENES, "toy", _toy([], gives=8))
    assert main(["run", "toy", "--n", "5"]) == 0
    assert capsys.readouterr().err == "--n 5: scene toy reports n = 8\n"


def test_progress_is_one_rewritten_line_on_a_terminal_and_nothing_elsewhere(monkeypatch, capsys):
    term = _Terminal()
    line = ProgressLine(term)
    line("explosion", "fast", {"t": 1.0, "t_end": 5.0, "wall": 2.0, "steps": 40})
    line("explosion", "fast", {"t": 2.5, "t_end": 5.0, "wall": 6.0, "steps": 90})
    line.close()
    shown = term.getvalue()
    assert shown.count("\r") == 2 and shown.count("\n") == 1 and shown.endswith("\n")
    assert shown.split("\r")[2].split() == ["explosion", "fast:", "t", "=", "2.5", "/", "5", "steps", "90",
                                            "wall", "6.0", "s", "ETA", "6.0", "s"]  # 6 s more at 2.5 per 6 s
    quiet = io.StringIO()
    ProgressLine(quiet)("explosion", "fast", {"t": 1.0, "t_end": 5.0, "wall": 2.0})
    assert quiet.getvalue() == ""
    monkeypatch.setattr("sys.stderr", term)  # the command line's runs write it to stderr
    term.seek(0), term.truncate()
    assert main(["run", "plummer", "--n", "200", "--t-end", "0.25", "--outputs", "2"]) == 0
    assert term.getvalue().startswith("\rplummer: t = 0.125 / 0.25  steps ") and term.getvalue().endswith("\n")


def test_output_times_are_the_times_asked_for():
    assert registry.output_times(1.0, 4).tolist() == [0.25, 0.5, 0.75, 1.0]
    assert registry.output_times(0.123, 3)[-1] == 0.123  # the end to the bit


def test_a_run_ends_exactly_at_its_t_end():
    # the case: --t-end 0.123 once ended at 0.125 (the FAST grid); now at 0.123 to the bit
    res = registry.SCENES["evrard"].run(n=300, t_end=0.123, outputs=2, integrator="fast")
    assert res["t_end"] == 0.123 and [h["t"] for h in res["history"]] == [0.0615, 0.123]


def test_an_option_means_one_type_in_every_scene(monkeypatch):
    monkeypatch.setattr(registry, "SCENES", dict(SCENES))
    clash = Scene(name="clash", what="", codes=(), run=None, table=None,
                  parameters=(Parameter("n", "many", "", "particles", option=True),))
    with pytest.raises(ValueError, match="option --n takes str, but int in scene cluster_in_galaxy; rename one"):
        registry.register(clash)
    with pytest.raises(ValueError, match="'evrard' is registered twice"):
        registry.register(SCENES["evrard"])

