"""The contract every registered gravity code passes (parametrised over the registry).

Registering a code (codes.registry.register) puts it through this suite.
"""

import astropy.units as u
import numpy as np
import pytest
from helpers import rel_err, tol

import codes
from codes import GravityCode, Particles, nbody_units
from codes.errors import CodeError, ParticleError, StateError, TimeError, UnitError
from codes.gravity import direct_field_numpy

GRAVITY = sorted(codes.available(GravityCode))


def make(name, n=64, seed=5, **params):
    """A code of the registry with a Plummer sphere of n particles (eps = 0.05 unless given)."""
    from codes.ic import plummer

    cls = codes.get(name)
    params.setdefault("epsilon", 0.05)
    declared = [p.name for p in cls.declared_parameters]
    for step in ("timestep", "dt_max"):  # shared-step codes / block-step codes
        if step in declared:
            params.setdefault(step, 1e-3)
    code = cls(**params)
    code.particles.add_particles(plummer(n, seed=seed))
    return code


def snapshot(code):
    return {f: code.particles.raw(f).copy() for f in ("mass", "position", "velocity")} | {"t": code.time}


def unchanged(code, snap):
    return code.time == snap["t"] and all(np.array_equal(code.particles.raw(f), snap[f]) for f in ("mass", "position", "velocity"))


def test_registry_lists_the_gravity_codes():
    assert {"direct", "rebound", "tree"} <= set(GRAVITY)


# Codes that approximate the field, with the N and parameters where the approximation is at work
# and the documented error it must meet there: the tree at N = 2000 (over its group size 128, so
# targets meet nodes, not only particles) and theta = 0.5, against its RMS bound of [tree]
# rms_theta05_small (docs/tree.md). Every other code sums pairs and must match to round-off.
APPROXIMATE = {"tree": {"n": 2000, "theta": 0.5}}


def _rms_rel(a, b):
    a, b = np.asarray(a).reshape(len(a), -1), np.asarray(b).reshape(len(b), -1)
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1) / np.sum(b * b, axis=1))))


@pytest.mark.parametrize("name", GRAVITY)
def test_self_field_matches_direct_oracle_and_conserves_momentum(name):
    params = dict(APPROXIMATE.get(name, {"n": 64}))
    code = make(name, **params)
    x, m = code.positions, code.masses
    f = code.self_field()
    oracle = direct_field_numpy(x, x, m, code.parameters.epsilon, code.parameters.softening, self_index=np.arange(len(m)))
    assert f.acceleration.shape == (len(m), 3) and f.potential.shape == (len(m),)
    net = np.abs((m[:, None] * f.acceleration).sum(axis=0)).max() / np.sum(m * np.linalg.norm(f.acceleration, axis=1))
    sub = code.self_field([3, 0, 7])
    if name in APPROXIMATE:
        assert code.tree_counters.pn > 0  # particle-node interactions: the tree is not direct summation here
        bound = tol("tree.rms_theta05_small")
        assert _rms_rel(f.acceleration, oracle.acceleration) < bound
        assert _rms_rel(f.potential, oracle.potential) < bound
        # a tree's node forces are not pairwise antisymmetric: the net force is bounded by its force error
        assert net < bound
        assert _rms_rel(sub.acceleration, oracle.acceleration[[3, 0, 7]]) < bound
        return
    assert rel_err(f.acceleration, oracle.acceleration) < tol("contract.oracle_rel")
    assert rel_err(f.potential, oracle.potential) < tol("contract.oracle_rel")
    assert net < tol("contract.momentum_rel")
    assert rel_err(sub.acceleration, oracle.acceleration[[3, 0, 7]]) < tol("contract.oracle_rel")


def test_the_tree_is_at_its_documented_error_not_at_round_off(measured):
    # the bound above must be one the tree needs: at theta = 0.5 its error is far above round-off
    # (docs/validation.md quotes the measured RMS), while at N = 64 it degenerates to direct summation
    code = make("tree", **APPROXIMATE["tree"])
    x, m = code.positions, code.masses
    oracle = direct_field_numpy(x, x, m, code.parameters.epsilon, code.parameters.softening, self_index=np.arange(len(m)))
    rms = _rms_rel(code.self_field().acceleration, oracle.acceleration)
    measured(n=len(m), rms_relative_force_error=rms)
    assert rms > 1e3 * tol("contract.oracle_rel")
    small = make("tree", n=64)
    small.self_field()
    assert small.tree_counters.pn == 0


@pytest.mark.parametrize("name", GRAVITY)
def test_field_at_points_and_amuse_forms_agree(name):
    conv = nbody_units(mass=1e5 * u.Msun, length=1 * u.pc)
    code = codes.get(name)(converter=conv, epsilon=0.01 * u.pc)
    from codes.ic import plummer

    code.particles.add_particles(plummer(50, seed=2, converter=conv))
    pts = np.array([[0.3, 0.1, -0.2], [2.0, 0.0, 0.0]])
    f = code.field_at(pts)
    ax, ay, az = code.get_gravity_at_point(None, pts[:, 0] * u.pc, pts[:, 1] * u.pc, pts[:, 2] * u.pc)
    acc_unit = conv.length_si / conv.time_si**2 * u.m / u.s**2
    assert np.allclose(ax.to_value(acc_unit), f.acceleration[:, 0], rtol=1e-12)
    phi = code.get_potential_at_point(None, pts[:, 0] * u.pc, pts[:, 1] * u.pc, pts[:, 2] * u.pc)
    assert phi.unit.physical_type == "specific energy" or phi.unit.is_equivalent(u.km**2 / u.s**2)
    with pytest.raises(UnitError, match="x"):
        code.get_gravity_at_point(None, pts[:, 0] * u.s, pts[:, 1] * u.pc, pts[:, 2] * u.pc)


@pytest.mark.parametrize("name", GRAVITY)
def test_zero_kick_changes_nothing(name):
    code = make(name)
    code.evolve_model(0.01)
    snap = snapshot(code)
    code.kick(None, np.zeros((len(code.masses), 3)))
    assert unchanged(code, snap)
    code.evolve_model(0.02)
    ref = make(name)
    ref.evolve_model(0.01)
    ref.evolve_model(0.02)
    assert np.array_equal(ref.positions, code.positions)


@pytest.mark.parametrize("name", GRAVITY)
@pytest.mark.parametrize("t", [0.0123, 1.0 / 3.0, 0.05])
def test_evolve_model_ends_exactly_at_the_requested_time(name, t):
    code = make(name)
    code.evolve_model(t)
    assert code.time == t
    assert code.model_time.value == t


@pytest.mark.parametrize("name", GRAVITY)
def test_energy_is_conserved_over_a_short_run(name):
    code = make(name, n=32)
    e0 = code.kinetic() + code.potential()
    code.evolve_model(0.1)
    assert abs((code.kinetic() + code.potential()) / e0 - 1) < tol("contract.short_run_energy")


@pytest.mark.parametrize("name", GRAVITY)
def test_stop_ends_the_lifecycle(name):
    code = make(name)
    code.stop()
    with pytest.raises(StateError):
        code.evolve_model(1.0)
    with pytest.raises(StateError):
        code.field_at(np.zeros((1, 3)))


def _poke(field, i, value):
    """Corrupt one raw value (raw arrays bypass validation, as a careless script might)."""
    def corrupt(p):
        p.raw(field).reshape(len(p), -1)[i] = value
    return corrupt


BAD_PARTICLES = [
    ("position", _poke("position", 0, np.nan), "non-finite position"),
    ("velocity", _poke("velocity", 1, np.inf), "non-finite velocity"),
    ("mass zero", _poke("mass", 2, 0.0), "mass > 0"),
    ("mass negative", _poke("mass", 2, -1.0), "mass > 0"),
]


@pytest.mark.parametrize("name", GRAVITY)
@pytest.mark.parametrize("label,corrupt,match", BAD_PARTICLES, ids=[b[0] for b in BAD_PARTICLES])
def test_bad_particles_are_refused_before_any_change(name, label, corrupt, match):
    code = make(name)
    snap = snapshot(code)
    bad = Particles(4, mass=np.ones(4), position=np.eye(4, 3))
    corrupt(bad)
    with pytest.raises(ParticleError, match=match):
        code.particles.add_particles(bad)
    assert len(code.particles) == len(snap["mass"]) and unchanged(code, snap)


@pytest.mark.parametrize("name", GRAVITY)
def test_bad_writes_and_times_are_refused_before_any_change(name):
    code = make(name)
    code.evolve_model(0.01)
    snap = snapshot(code)
    n = len(code.masses)
    with pytest.raises(ParticleError, match=r"position.*shape"):
        code.particles.position = np.zeros((n, 2))
    with pytest.raises(ParticleError, match="position.*non-finite"):
        code.particles.position = np.full((n, 3), np.nan)
    with pytest.raises(ParticleError, match=r"mass.*shape"):
        code.particles.mass = np.ones(n + 1)
    with pytest.raises(UnitError, match="velocity"):
        code.particles.velocity = np.zeros((n, 3)) * u.kg
    with pytest.raises(TimeError, match="earlier than model_time"):
        code.evolve_model(0.005)
    with pytest.raises(TimeError, match="finite"):
        code.evolve_model(np.nan)
    with pytest.raises(ParticleError, match="dv"):
        code.kick(None, np.zeros((n, 2)))
    with pytest.raises(CodeError, match="epsilon"):
        code.parameters.epsilon = -1.0
    assert unchanged(code, snap)
