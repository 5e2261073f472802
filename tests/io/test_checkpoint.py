"""Checkpoints (codes.io.checkpoint) and the run driver (bridge.runner): bit-identical restarts, safe failure.

Every comparison is exact (np.array_equal): a restart must continue the run
bit for bit on the same machine and thread count, so no tolerance applies.
"""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from bridge import Bridge
from bridge.fast import FAST
from bridge.runner import Checkpointing, Interrupted, RunFailed, drive, parse_every
from bridge.scenes import evrard as scene
from bridge.scenes import galaxy
from codes.collisionless import Collisionless
from codes.errors import ParameterError, ParticleError, SnapshotError
from codes.gravity import DirectGravity, ReboundGravity, TreeGravity
from codes.hydro.feedback import SupernovaFeedback
from codes.ic import plummer
from codes.io.checkpoint import read_checkpoint, restore, write_checkpoint

RUN = {"name": "explosion", "n": 300, "t_end": 1.0, "outputs": 2}  # 389 particles, ~0.6 s a run
FIELDS = ("position", "velocity", "u", "h", "rho")
_REFS: dict = {}


def reference(integrator: str, **over) -> dict:
    """The run in one go (no checkpoints), computed once per set-up."""
    kw = {**RUN, "integrator": integrator, **over}
    key = tuple(sorted(kw.items()))
    if key not in _REFS:
        _REFS[key] = scene.run(**kw, keep_state=True)
    return _REFS[key]


def assert_same_run(got: dict, ref: dict) -> None:
    for f in FIELDS:
        assert np.array_equal(got["state"][f], ref["state"][f]), f
    assert got["table2"] == ref["table2"]
    assert [h["dE/E"] for h in got["history"]] == [h["dE/E"] for h in ref["history"]]


def work(counters) -> dict:
    """The counters of work (not of seconds, which no two runs share)."""
    return {k: v for k, v in vars(counters).items() if not k.startswith("seconds")}


def sigterm_at(t_stop: float, sig=signal.SIGTERM, times: int = 1):
    """A progress callback that sends this process ``sig`` (``times`` times) at the output t_stop."""
    def progress(name, integrator, row):
        if row["t"] == t_stop:
            for _ in range(times):
                signal.raise_signal(sig)
    return progress


def digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


@pytest.fixture
def half(tmp_path):
    """A checkpoint of the FAST run at T/2 (written on SIGTERM) and the path."""
    path = tmp_path / "half.h5"
    with pytest.raises(Interrupted) as exc:
        scene.run(**RUN, integrator="fast", progress=sigterm_at(0.5), checkpoint=Checkpointing(path))
    assert exc.value.checkpoint == path and exc.value.time == 0.5
    return path


# ---------------------------------------------------------------- restart
@pytest.mark.parametrize("integrator, sig", [("fast", signal.SIGTERM), ("ind", signal.SIGINT)])
def test_restart_from_half_time_is_bit_identical(tmp_path, integrator, sig):
    path = tmp_path / "ck.h5"
    with pytest.raises(Interrupted, match=f"stopped on {sig.name} at t = 0.5"):
        scene.run(**RUN, integrator=integrator, progress=sigterm_at(0.5, sig), checkpoint=Checkpointing(path))
    assert read_checkpoint(path).time == 0.5
    got = scene.run(**RUN, integrator=integrator, keep_state=True,
                    checkpoint=Checkpointing(tmp_path / "next.h5", restart=path))
    assert_same_run(got, reference(integrator))
    assert read_checkpoint(tmp_path / "next.h5").time == 1.0  # the end of the run, written once more


def test_evolve_split_at_era_ends_is_the_one_call_result():
    """The driver evolves one dt_max at a time: the same bits as one evolve per output."""
    system, gas, _ = scene.build("explosion", 300, "fast")
    for t in (0.5, 1.0):
        system.evolve(t)
        system.energy()
    ref = reference("fast")
    for f in FIELDS:
        assert np.array_equal(gas.particles.raw(f), ref["state"][f]), f


def test_checkpoints_at_every_era_end_change_no_bit(tmp_path):
    """A wall-clock interval shorter than an era: a checkpoint at each of the 16 era ends, same run."""
    lines = []
    got = scene.run(**RUN, integrator="fast", keep_state=True,
                    checkpoint=Checkpointing(tmp_path / "ck.h5", every=parse_every("1e-6s"), log=lines.append))
    assert_same_run(got, reference("fast"))
    written = [line for line in lines if "checkpoint at" in line]
    assert len(written) == 16 and "t = 1 (every 1e-06 s of wall time)" in written[-1]
    assert read_checkpoint(tmp_path / "ck.h5").time == 1.0


def test_classic_bridge_restart_is_bit_identical(tmp_path):
    def bridged():
        p = plummer(64, seed=3)
        a, b = (DirectGravity(epsilon=0.05, timestep=1 / 64, threads=1) for _ in range(2))
        a.particles.add_particles(p[:32])
        b.particles.add_particles(p[32:])
        br = Bridge(timestep=1 / 32)
        br.add_system(a, (b,))
        br.add_system(b, (a,))
        return br, a, b

    ref, ra, rb = bridged()
    ref.evolve(0.5)
    ref.evolve(1.0)
    one, _, _ = bridged()
    one.evolve(0.5)
    write_checkpoint(tmp_path / "b.h5", one)
    two, a, b = bridged()
    restore(two, tmp_path / "b.h5")
    two.evolve(1.0)
    for x, y in ((a, ra), (b, rb)):
        assert np.array_equal(x.positions, y.positions) and np.array_equal(x.velocities, y.velocities)
        assert work(x.counters) == work(y.counters) and x.time == y.time == 1.0
    assert two._kick_work == ref._kick_work and two.counters["steps"] == ref.counters["steps"]


def test_new_attributes_ledgers_and_generators_are_captured(tmp_path):
    """A reflected code's new attribute, SPH's declared ledger and a parameter's Generator need no checkpoint change.

    SPH saves its declared state only (codes/hydro/sph_state.py): an attribute
    set on it from outside is not part of a checkpoint.
    """
    def built():
        system, gas, gravity = scene.build("explosion", 300, "fast")
        gas.parameters.feedback = SupernovaFeedback(rate=4.0, energy_per_event=1e-3, seed=7)
        gravity.events = []
        return system, gas, gravity

    system, gas, gravity = built()
    system.evolve(0.25)
    gas.radiated_energy = 0.125
    gas.scratch = [1.0]
    # plain data (one JSON dataset) keeps types and bits; a container held twice stays one object
    events = [(0.1, 3, True, None, "sn", float("inf"), -0.0, 2**70), {"r": [1 / 3]}]
    gravity.events.extend(events)
    shared = [1.0]
    gravity.twice = [shared, shared]
    gravity.inner = [[2.0]]
    gravity.again = gravity.inner[0]  # met after the list that holds it
    gen = gas.parameters.feedback._rng
    gen.random(5)
    write_checkpoint(tmp_path / "g.h5", system)
    expected = gen.random(3)
    again, gas2, gravity2 = built()
    held, held_events = gas2.parameters.feedback._rng, gravity2.events
    restore(again, tmp_path / "g.h5")
    assert gas2.radiated_energy == 0.125 and not hasattr(gas2, "scratch")
    assert gravity2.events is held_events and gravity2.events == events and type(gravity2.events[0]) is tuple
    assert str(gravity2.events[0][6]) == "-0.0"
    assert gravity2.twice[0] is gravity2.twice[1] and gravity2.again is gravity2.inner[0]
    assert gas2.parameters.feedback._rng is held  # restored in place: whoever holds the Generator sees it
    assert np.array_equal(held.random(3), expected)


@pytest.mark.parametrize("integrator", ["fast", "ind"])
def test_galaxy_restart_with_cooling_and_feedback_is_bit_identical(tmp_path, integrator):
    """Cooling ledger, feedback Generator and event list, three systems: all restored bit for bit."""
    ref, gas_ref, _ = galaxy.build(300, integrator)
    ref.evolve(0.5)
    ref.evolve(1.0)
    one, gas_one, _ = galaxy.build(300, integrator)
    one.evolve(0.5)
    write_checkpoint(tmp_path / "g.h5", one)
    n_half = len(gas_one.parameters.feedback.events)
    two, gas, _ = galaxy.build(300, integrator)
    restore(two, tmp_path / "g.h5")
    two.evolve(1.0)
    assert len(gas.parameters.feedback.events) > n_half > 0  # events before and after the restart
    ev, ev_ref = gas.parameters.feedback.events, gas_ref.parameters.feedback.events
    for f in ("time", "t_applied", "index", "energy"):  # ids are process-unique per build, so not compared
        assert np.array_equal(ev[f], ev_ref[f])
    assert gas.radiated_energy == gas_ref.radiated_energy and gas.injected_energy == gas_ref.injected_energy
    for s, r in zip(two.systems, ref.systems, strict=True):
        assert np.array_equal(s.positions, r.positions) and np.array_equal(s.velocities, r.velocities)
    assert np.array_equal(gas.particles.raw("u"), gas_ref.particles.raw("u"))
    assert work(two.counters) == work(ref.counters)


# ---------------------------------------------------------------- killed writers, signals
KILLED_WRITER = textwrap.dedent("""
    import os, signal, sys
    import h5py
    import bridge.runner as runner
    from bridge.scenes import evrard
    real_write, real_create = runner.write_checkpoint, h5py.Group.create_dataset
    writes = [0]
    def create_then_die(self, *a, **k):
        create_then_die.n += 1
        if create_then_die.n == 20:  # midway through the second checkpoint's datasets
            os.kill(os.getpid(), signal.SIGKILL)
        return real_create(self, *a, **k)
    create_then_die.n = 0
    def write(*a, **k):
        writes[0] += 1
        if writes[0] == 2:
            h5py.Group.create_dataset = create_then_die
        return real_write(*a, **k)
    runner.write_checkpoint = write
    evrard.run({run}, integrator="fast",
               checkpoint=runner.Checkpointing(sys.argv[1], every=runner.parse_every("sim:0.25")))
""")


def test_killed_while_writing_leaves_the_last_checkpoint_and_restart_is_exact(tmp_path):
    path = tmp_path / "ck.h5"
    code = KILLED_WRITER.format(run=", ".join(f"{k}={v!r}" for k, v in RUN.items()))
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert read_checkpoint(path).time == 0.25  # the first checkpoint, complete; the second never replaced it
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # the killed writer's temporary
    got = scene.run(**RUN, integrator="fast", keep_state=True,
                    checkpoint=Checkpointing(tmp_path / "next.h5", restart=path))
    assert_same_run(got, reference("fast"))


def test_cli_sigterm_writes_a_checkpoint_exits_75_and_restart_finishes(tmp_path):
    path, out = tmp_path / "ck.h5", tmp_path / "out.json"
    args = ["--n", "300", "--t-end", "2", "--outputs", "2"]
    proc = subprocess.Popen([sys.executable, "-m", "bridge", "run", "explosion", *args, "--checkpoint", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    line = proc.stderr.readline()  # the lattice sphere's count first, then the run's start
    assert "--n 300: scene explosion runs with n = 389" in line, line
    line = proc.stderr.readline()  # printed once the signal handlers are in place
    assert "running from t = 0" in line, line
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 75, err
    assert "stopped on SIGTERM" in err and str(path) in err
    t_stop = read_checkpoint(path).time
    assert 0 < t_stop < 2 and (t_stop * 16).is_integer()  # an era end (dt_max = 1/16): synchronised
    done = subprocess.run([sys.executable, "-m", "bridge", "run", "explosion", "--restart", str(path),
                           "--json", str(out)], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    got = json.loads(out.read_text())[0]
    ref = reference("fast", t_end=2.0)
    assert got["table2"] == ref["table2"]
    assert [h["dE/E"] for h in got["history"]] == [h["dE/E"] for h in ref["history"]]


def test_a_second_signal_stops_at_once_and_names_the_last_checkpoint(tmp_path):
    path = tmp_path / "ck.h5"
    with pytest.raises(Interrupted, match="stopped at once on a second SIGTERM after t = 0.5; last good checkpoint: "
                       f"{path} at t = 0.25") as exc:
        scene.run(**RUN, integrator="fast", progress=sigterm_at(0.5, times=2),
                  checkpoint=Checkpointing(path, every=parse_every("sim:0.25")))
    assert exc.value.checkpoint == path and read_checkpoint(path).time == 0.25


# ---------------------------------------------------------------- failing safely
def test_a_failed_step_names_particle_quantity_time_and_last_checkpoint(tmp_path):
    path = tmp_path / "ck.h5"
    system, gas, _ = scene.build("explosion", 300, "fast")
    written = {}

    def poison(line):  # right after the checkpoint at t = 0.25: a particle's du/dt sends its u below 0
        if "checkpoint at" in line:
            written["digest"] = digest(path)
            gas._dudt[5] = -1e6

    with pytest.raises(RunFailed) as exc:
        drive(system, "explosion", [0.5, 1.0], args={"n": 300},
              checkpoint=Checkpointing(path, every=parse_every("sim:0.25"), log=poison))
    msg = str(exc.value)
    assert "particle 5" in msg and "u = " in msg and "t = 0.25" in msg and str(path) in msg, msg
    assert exc.value.checkpoint == path and exc.value.time == 0.25
    assert digest(path) == written["digest"]  # nothing written after the failure
    assert read_checkpoint(path).time == 0.25


def test_cli_exit_code_70_on_a_failed_step(tmp_path, monkeypatch, capsys):
    from bridge.__main__ import main

    real = FAST.evolve

    def evolve(self, t_end):  # a step past t = 0.4 goes bad the way SPH reports it
        if t_end > 0.4:
            raise ParticleError(f"sph: particle 7 went bad at t = {t_end}: u = -1.0")
        real(self, t_end)

    monkeypatch.setattr(FAST, "evolve", evolve)
    path = tmp_path / "ck.h5"
    rc = main(["run", "explosion", "--n", "300", "--t-end", "1", "--checkpoint", str(path),
               "--checkpoint-every", "sim:0.2"])
    err = capsys.readouterr().err
    assert rc == 70
    # outputs at 0.2, 0.4, ...; the era after the output at 0.4 ends at 0.4 + dt_max = 0.4625
    assert "particle 7 went bad at t = 0.4625: u = -1.0" in err and f"{path} at t = 0.4 (left as it was)" in err
    assert read_checkpoint(path).time == 0.4


# ---------------------------------------------------------------- bad checkpoints
def snapshot_of(system, gas):
    return [gas.particles.raw(f).copy() for f in FIELDS] + [system.level.copy(), system.time]


def assert_unchanged(before, system, gas):
    for a, b in zip(before, snapshot_of(system, gas)):
        assert np.array_equal(a, b)


def test_truncated_file_is_refused(half, tmp_path):
    cut = tmp_path / "cut.h5"
    data = half.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(SnapshotError, match="cut.h5.*truncated or corrupt"):
        read_checkpoint(cut)
    system, gas, _ = scene.build("explosion", 300, "fast")
    before = snapshot_of(system, gas)
    with pytest.raises(SnapshotError):
        scene.run(**RUN, integrator="fast", checkpoint=Checkpointing(tmp_path / "x.h5", restart=cut))
    with pytest.raises(SnapshotError):
        restore(system, cut)
    assert_unchanged(before, system, gas)


def test_changed_bytes_fail_the_checksum(half):
    with h5py.File(half, "r+") as f:
        f["state/systems/0/state/u0"][3] += 1.0
    with pytest.raises(SnapshotError, match="checksum"):
        read_checkpoint(half)


def test_other_layout_version_is_refused(half):
    with h5py.File(half, "r+") as f:
        f.attrs["layout_version"] = 1
    with pytest.raises(SnapshotError, match="half.h5.*layout version 1.*reads layout version 2"):
        read_checkpoint(half)


def test_wrong_scene_or_structure_is_refused_and_changes_nothing(half, tmp_path):
    with pytest.raises(SnapshotError, match="scene 'explosion', not 'evrard'"):
        scene.run("evrard", n=300, t_end=1.0, outputs=2, checkpoint=Checkpointing(tmp_path / "x.h5", restart=half))
    with pytest.raises(SnapshotError, match=r"written with \{'n': 300\}, this run has \{'n': 400\}"):
        scene.run(**{**RUN, "n": 400}, checkpoint=Checkpointing(tmp_path / "x.h5", restart=half))
    # the same coupler around another gravity code, or with one more system: refused at the place that differs
    gas = scene.build("explosion", 300, "fast")[1]
    other = FAST(DirectGravity(epsilon=0.02), [gas], dt_max=1 / 16)
    before = snapshot_of(other, gas)
    with pytest.raises(SnapshotError, match="/state/gravity: a TreeGravity in the checkpoint, a DirectGravity"):
        restore(other, half)
    assert_unchanged(before, other, gas)
    gas = scene.build("explosion", 300, "fast")[1]
    dm = Collisionless()
    dm.particles.add_particles(plummer(16, seed=2))
    more = FAST(TreeGravity(epsilon=0.02, theta=0.5), [gas, dm], dt_max=1 / 16)
    with pytest.raises(SnapshotError, match="/state/systems/1: the rebuilt scene has a Collisionless here"):
        restore(more, half)
    with pytest.raises(SnapshotError, match="holds a bridge.fast:FAST run, not a bridge.bridge:Bridge"):
        restore(Bridge(timestep=0.1), half)


def test_uncapturable_state_is_refused_before_any_file_is_touched(tmp_path):
    a, b = DirectGravity(epsilon=0.05, timestep=0.01), ReboundGravity(integrator="leapfrog", timestep=0.01)
    p = plummer(8, seed=1)
    a.particles.add_particles(p[:4])
    b.particles.add_particles(p[4:])
    br = Bridge(timestep=0.01)
    br.add_system(a, (b,))
    br.add_system(b, (a,))
    with pytest.raises(SnapshotError, match=r"/state/_members/0/partners/0/sim, a rebound.simulation.Simulation"):
        write_checkpoint(tmp_path / "r.h5", br)
    assert list(tmp_path.iterdir()) == []


def test_checkpoint_every_syntax():
    assert parse_every("30s").value == 30 and parse_every("10m").value == 600 and parse_every("1h").value == 3600
    assert parse_every("sim:0.5") == parse_every(" sim:5e-1 ") and parse_every("sim:0.5").kind == "sim"
    for bad in ("", "10", "5x", "sim:", "sim:-1", "0s", "sim:inf"):
        with pytest.raises(ParameterError, match="--checkpoint-every"):
            parse_every(bad)
