"""Every stored result in docs/results belongs to a command (docs/results/regenerate.py) that names its machine."""

import json
import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
_REGEN = runpy.run_path(str(RESULTS / "regenerate.py"))
JOBS, LEGACY = _REGEN["JOBS"], _REGEN["LEGACY"]


def test_every_stored_result_is_the_output_of_a_job_and_every_output_is_stored():
    stored = {p.name for p in RESULTS.iterdir() if p.suffix in (".json", ".png")}
    made = {o for job in JOBS.values() for o in job.outputs}
    assert stored - made - set(LEGACY) == set(), "results no job makes (add a job to regenerate.py or remove them)"
    missing = {o for o in made if not (RESULTS / o).exists()}
    assert missing == set(), "jobs whose output is not stored: run `python docs/results/regenerate.py NAME`"


def test_every_job_output_is_quoted_by_its_page_and_names_its_command_and_machine():
    for name, job in JOBS.items():
        page = (ROOT / job.page).read_text()
        if not job.outputs:
            assert job.command() in page.replace("`", ""), f"{job.page} does not show the command of {name}"
        for out in job.outputs:
            assert out in page, f"{job.page} does not cite {out} ({name})"
            if not out.endswith(".json"):
                continue
            data = json.loads((RESULTS / out).read_text())
            runs = data if isinstance(data, list) else [data]
            for run in runs:
                where = run.get("provenance") or {"machine": run.get("machine")}
                assert where["machine"] or "2-core" in page, f"{out}: neither it nor {job.page} names the machine"
                if "command" in where and job.argv[:2] == ("-m", "bridge"):
                    assert where["command"] == "python -m bridge " + " ".join(job.argv[2:]), (name, where)


def test_every_legacy_result_is_quoted_with_the_commit_it_was_measured_at():
    pages = {p.name: p.read_text() for p in (ROOT / "docs").rglob("*.md")} | {"README.md": (ROOT / "README.md").read_text()}
    for name, commit in LEGACY.items():
        assert (RESULTS / name).exists(), f"{name} is listed as legacy but not stored: remove it from LEGACY"
        quoting = [p for p, text in pages.items() if name in text]
        assert quoting, f"no page quotes {name}: remove it"
        for p in quoting:
            assert f"commit {commit}" in pages[p], f"{p} quotes {name} without naming the commit it was measured at"


def test_run_json_stores_the_command_machine_kernels_and_commit(tmp_path, monkeypatch):
    from bridge.__main__ import main

    monkeypatch.chdir(tmp_path)
    argv = ["run", "evrard", "--n", "300", "--t-end", "0.0625", "--json", "out.json"]
    assert main(argv) == 0
    (run,) = json.loads((tmp_path / "out.json").read_text())
    where = run["provenance"]
    assert where["command"] == "python -m bridge " + " ".join(argv)
    assert where["machine"] and where["kernels"] in ("scalar", "avx2", "avx512", "neon") and where["threads"] >= 1
    assert set(where) == {"command", "machine", "kernels", "threads", "commit", "load_average", "date"}


def _run_measured(tmp_path, body: str):
    import os
    import subprocess
    import sys

    (tmp_path / "test_probe.py").write_text(body)
    out = tmp_path / "measured.json"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")]))
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "measured_values", "-p", "no:cacheprovider",
                          "--rootdir", str(tmp_path), "--measured", str(out), str(tmp_path / "test_probe.py")],
                         cwd=tmp_path, env=env, capture_output=True, text=True)
    return res, out


def test_measured_values_are_stored_by_test_id_and_a_failed_run_stores_nothing(tmp_path):
    # the mechanism behind docs/results/validation.json (tests/measured_values.py)
    res, out = _run_measured(tmp_path, "def test_a(measured):\n    measured(x=0.123456789, n=[1, 2], ok=True)\n")
    assert res.returncode == 0, res.stdout + res.stderr
    data = json.loads(out.read_text())
    assert data["measured"] == {"test_probe.py::test_a": {"x": 0.1234568, "n": [1, 2], "ok": True}}
    assert data["provenance"]["machine"] and "--measured" in data["provenance"]["command"]
    (tmp_path / "failing").mkdir()
    res, out = _run_measured(tmp_path / "failing", "def test_a(measured):\n    measured(x=1.0)\n    assert False\n")
    assert res.returncode == 1 and not out.exists()
