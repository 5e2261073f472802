"""The declared SPH state (codes/hydro/sph_state.py): complete, and a restart from it loses nothing.

Every comparison is exact (np.array_equal): a restored code must continue
bit for bit on the same machine and thread count.
"""

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from codes.errors import SnapshotError
from codes.hydro import SPH
from codes.hydro.sph_state import DERIVED, SAVED, STATE
from codes.ic import lattice
from codes.io.checkpoint import restore, write_checkpoint

# attributes of the code that are its lifecycle and members, not integrator state
MEMBERS = {"converter", "parameters", "counters", "particles", "_stopped", "_dirty"}
FIELDS = ("position", "velocity", "u", "h", "rho")


# the new terms on: the switch's alpha (saved state) and the conductivity
TERMS = {"viscosity_switch": "morris-monaghan", "conductivity": True}


def box_code(**params):
    """A disordered periodic box on three or more levels, with ceilings and a velocity prediction set."""
    p = lattice((10, 10, 10), 0.1, u=1.0, perturb=0.4, seed=3)
    p.u = 1.0 + 0.5 * np.sin(2 * np.pi * p.raw("position")[:, 0])
    code = SPH(timestep=0.05, box=(1.0, 1.0, 1.0), **params)
    code.particles.add_particles(p)
    return code


def started_box(t=0.1375, **params):
    """box_code evolved to t (mid-step for the longer levels), ceilings and velocity prediction set."""
    code = box_code(**params)
    code.evolve(0.05)
    n = len(code.particles)
    code.set_step_ceiling(np.arange(0, n, 7), 0.01)
    code.set_velocity_prediction(None, np.full((n, 3), 0.3), 0.05)
    code.evolve(t)
    return code


def values(code, fields):
    return {f.name: getattr(code, f.attr) for f in fields}


def assert_fields_equal(a, b, fields):
    for f in fields:
        x, y = getattr(a, f.attr), getattr(b, f.attr)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f.name
        else:
            assert type(x) is type(y) and x == y, f.name


def test_every_attribute_of_a_running_code_is_declared_with_its_dtype_and_shape():
    code = started_box()
    assert not code.synchronised.all()  # mid-step particles: t0, t1, cap all in use
    declared = {f.attr for f in STATE}
    assert set(vars(code)) == declared | MEMBERS
    n, n_nodes = len(code.particles), len(code._tree_begin)
    for f in STATE:
        v = getattr(code, f.attr)
        if f.rows == "code" and f.shape == ():
            assert isinstance(v, f.dtype), f.name
        else:
            rows = {"particle": (n,), "node": (n_nodes,), "code": ()}[f.rows]
            assert v.dtype == f.dtype and v.shape == (*rows, *f.shape), f.name


def test_a_checkpoint_holds_exactly_the_saved_fields(tmp_path):
    code = started_box()
    write_checkpoint(tmp_path / "s.h5", code)
    with h5py.File(tmp_path / "s.h5") as h:
        assert json.loads(h["state"].attrs["__keys__"]) == [*code.checkpoint_members, "state"]
        assert json.loads(h["state/state"].attrs["__keys__"]) == [f.name for f in SAVED]


@pytest.mark.parametrize("params", [{}, TERMS, {"formulation": "disph", **TERMS}],
                         ids=["default", "switch+conductivity", "disph+switch+conductivity"])
def test_restored_code_has_every_field_and_continues_bit_for_bit(tmp_path, params):
    code = started_box(**params)
    if params:
        assert code._alpha.std() > 0.01  # the switch's alpha differs between particles: it is state
    if params.get("formulation") == "disph":
        assert code._gradh.std() > 0.01 and code._q0.std() > 0.01  # DISPH's q and grad-h term: state too
    write_checkpoint(tmp_path / "s.h5", code)
    fresh = box_code(**params)  # built the same way, never evolved
    restore(fresh, tmp_path / "s.h5")
    # saved fields as written; derived ones rebuilt (node boxes are refilled before every walk)
    assert_fields_equal(fresh, code, SAVED + tuple(f for f in DERIVED if f.rows != "node"))
    for f in FIELDS:
        assert np.array_equal(fresh.particles.raw(f), code.particles.raw(f)), f
    assert fresh.time == code.time and not fresh._dirty
    for c in (code, fresh):
        c.inject_energy([5], 2.0)  # prompt response: limiter walks, wake-ups mid-step
        c.evolve(0.3)
    assert_fields_equal(fresh, code, SAVED)
    for f in FIELDS:
        assert np.array_equal(fresh.particles.raw(f), code.particles.raw(f)), f
    work = [{k: v for k, v in c.counters.as_dict().items() if not k.startswith("seconds")} for c in (fresh, code)]
    assert work[0] == work[1] and work[0]["steps"] > 0


def test_a_code_without_state_yet_is_not_checkpointed(tmp_path):
    code = box_code()
    with pytest.raises(SnapshotError, match=r"no integrator state to checkpoint yet .*evolve the code first"):
        write_checkpoint(tmp_path / "s.h5", code)
    assert list(tmp_path.iterdir()) == []


def test_saved_state_of_another_layout_is_refused_naming_the_field():
    code = started_box(0.05)
    good = values(code, SAVED)
    code.check_checkpoint_state(good)
    with pytest.raises(SnapshotError, match=r"missing \['t_ext'\], unknown \['spare'\]"):
        code.check_checkpoint_state({**{k: v for k, v in good.items() if k != "t_ext"}, "spare": 1})
    with pytest.raises(SnapshotError, match=r"'level' is int32 \(1000,\), declared int64 \(1000,\)"):
        code.check_checkpoint_state({**good, "level": good["level"].astype(np.int32)})
    with pytest.raises(SnapshotError, match=r"'x0' is float64 \(999, 3\), declared float64 \(1000, 3\)"):
        code.check_checkpoint_state({**good, "x0": good["x0"][1:]})
    with pytest.raises(SnapshotError, match=r"'T' is float 3.0, declared int"):
        code.check_checkpoint_state({**good, "T": 3.0})
    before = values(code, SAVED)
    with pytest.raises(SnapshotError):
        code.restore_checkpoint_state({**good, "level": good["level"].astype(np.int32)})
    assert all(getattr(code, f.attr) is before[f.name] for f in SAVED)  # nothing replaced


def test_docs_table_lists_every_declared_field_with_its_kind():
    text = (Path(__file__).resolve().parents[2] / "docs" / "sph.md").read_text(encoding="utf-8")
    section = text.split("## State (`codes/hydro/sph_state.py`)")[1].split("\n## ")[0]
    rows = [line.split("|")[1:-1] for line in section.splitlines() if line.startswith("| `")]
    listed = [(cells[0].strip().strip("`"), cells[1].strip(), cells[2].strip().split()[0]) for cells in rows]
    assert listed == [(f.name, f.kind, f.rows) for f in STATE]
