"""Fuzz the public API with malformed input: every case must raise a documented error.

A seeded generator (``numpy.random.default_rng(FUZZ_SEED)``) draws malformed
inputs of many kinds (shapes, dtypes, NaN/inf, negative values, wrong or missing
units, out-of-range parameters, bad times, bad indices) and feeds each to one
public entry point: particle sets, ``add_particles`` into every registered code,
code parameters, ``evolve``/``evolve_model``, kicks and energy injection, the
FAST constructor, cooling and feedback, the initial conditions and the snapshot
writer/reader. Each case is its own test and asserts

(a) the exception is a :class:`codes.errors.CodeError` (the documented types:
    UnitError, ParameterError, ParticleError, TimeError, StateError,
    SnapshotError), never a bare TypeError/IndexError/numpy error or a crash;
(b) the message names the offending field or parameter;
(c) nothing changed: the target's particles, parameters and clock (or the
    inputs handed to a constructor, or the file on disk) compare equal before
    and after the call.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import sys
from typing import Any, Callable

import astropy.units as u
import numpy as np
import pytest

import codes
from codes import nbody, nbody_units
from codes.errors import CodeError
from codes.interface import GravityCode
from codes.particles import FIELDS, Particles
from helpers import tol

FUZZ_SEED = 20261212
CONV = nbody_units(mass=1 * u.Msun, length=1 * u.au)
OTHER_CONV = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)


# --------------------------------------------------------------------------- fixtures of state


def _points(n, rng, scale=1.0):
    return rng.uniform(-scale, scale, (n, 3))


def star_set(n=6, converter=None, seed=1):
    rng = np.random.default_rng(seed)
    return Particles(n, converter=converter, mass=np.full(n, 1.0 / n), position=_points(n, rng),
                     velocity=0.1 * _points(n, rng))


def gas_set(converter=None):
    p = codes.ic.lattice((4, 4, 4), 0.25, perturb=0.1)
    if converter is None:
        return p
    q = Particles(len(p), converter=converter, fields=("u", "h", "rho"))
    for f in ("mass", "position", "velocity", "u", "h", "rho"):
        q.raw(f)[...] = p.raw(f)
    return q


def make_code(name, converter=None, with_particles=True):
    cls = codes.get(name)
    kw = {}
    if name == "tree":
        kw = dict(epsilon=0.05, dt_max=1 / 16)
    elif name in ("direct", "rebound"):
        kw = dict(epsilon=0.05, timestep=1 / 64)
    elif name == "sph":
        kw = dict(timestep=1 / 64, n_neighbours=20)
    code = cls(converter, **kw)
    if with_particles:
        code.particles.add_particles(gas_set(converter) if name == "sph" else star_set(converter=converter))
    return code


CODE_NAMES = sorted(codes.available())


# --------------------------------------------------------------------------- state snapshots


def state_of(obj) -> Any:
    """A deep, comparable copy of everything a failed call must leave alone."""
    if isinstance(obj, (list, tuple)):
        return [state_of(o) for o in obj]
    if isinstance(obj, dict):
        return {k: state_of(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.copy()
    if isinstance(obj, codes.particles._ParticleView):
        return {"n": len(obj), "converter": obj.converter,
                **{f: np.array(obj.raw(f), copy=True) for f in obj.fields}}
    if isinstance(obj, codes.Code):
        s = {"particles": state_of(obj.particles), "time": obj.time, "stopped": obj._stopped,
             "parameters": dict(list(obj.parameters))}
        for attr in ("_ceiling", "injected_energy", "_dirty", "_level", "_t1", "_u0", "_v0", "_a_ext", "_t_ext",
                     "levels" if isinstance(obj, codes.gravity.TreeGravity) else "_none"):
            if hasattr(obj, attr):
                s[attr] = state_of(getattr(obj, attr))
        return s
    if hasattr(obj, "systems") and hasattr(obj, "gravity"):  # FAST
        return {"systems": state_of(obj.systems), "gravity": state_of(obj.gravity), "t": obj._t,
                "level": obj.level.copy()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return state_of(dataclasses.asdict(obj))
    return obj


def same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return a is b or a == b


# --------------------------------------------------------------------------- cases


@dataclasses.dataclass
class Case:
    id: str
    make: Callable[[Any], Any]  # tmp_path -> target (the state that must not change)
    act: Callable[[Any], Any]  # target -> the malformed call
    names: tuple[str, ...]  # each must appear in the message


CASES: list[Case] = []
_rng = np.random.default_rng(FUZZ_SEED)


def case(cid, make, act, *names):
    CASES.append(Case(f"{len(CASES):03d}-{cid}", make, act, tuple(names)))


def pick(seq):
    return seq[int(_rng.integers(len(seq)))]


FLOAT_FIELDS = [f for f, s in FIELDS.items() if s.dtype is np.float64]
NON_NEGATIVE = [f for f in FLOAT_FIELDS if FIELDS[f].non_negative]
WRONG_UNITS = [u.kg, u.m, u.s, u.km / u.s, u.J, u.g / u.cm**3, u.K, u.one, nbody.time, nbody.mass, nbody.length]
PHYSICAL = {codes.units.MASS: u.Msun, codes.units.LENGTH: u.au, codes.units.SPEED: u.km / u.s,
            codes.units.SPECIFIC_ENERGY: (u.km / u.s) ** 2, codes.units.DENSITY: u.g / u.cm**3}


def malformed_field_value(field: str, n: int, converter, kind: str):
    """A value for particle field ``field`` on ``n`` particles that must be refused, of malformation ``kind``."""
    spec = FIELDS[field]
    shape = (n,) if spec.width == 1 else (n, spec.width)
    good = np.ones(shape)
    if kind == "shape":
        bad_shapes = [(n + 1,), (n - 1, spec.width), (n, spec.width + 1), (2, n, 3), (n + 2, 3), (0,)]
        s = pick([s for s in bad_shapes if s != shape and s != (1,) and np.prod(s) != 0 or s == (0,)])
        return np.ones(s)
    if kind == "string":
        return np.full(shape, "abc")
    if kind == "object":
        return np.array([object()] * n, dtype=object)
    if kind == "complex":
        return good + 1j
    if kind == "nan":
        v = good.copy()
        v.flat[int(_rng.integers(v.size))] = pick([np.nan, np.inf, -np.inf])
        return v
    if kind == "negative":
        v = good.copy()
        v.flat[int(_rng.integers(v.size))] = -float(_rng.uniform(0.1, 10))
        return v
    if kind == "wrong_unit":
        own = codes.units.nbody_unit(spec.dim)
        unit = pick([w for w in WRONG_UNITS if not w.is_equivalent(own) and not w.is_equivalent(PHYSICAL.get(spec.dim, u.one))])
        return good * unit
    if kind == "no_converter":  # physical units on a set without a converter
        return good * PHYSICAL[spec.dim]
    if kind == "none":
        return None
    if kind == "dict":
        return {"value": 1.0}
    raise AssertionError(kind)


FIELD_KINDS = ["shape", "string", "object", "complex", "nan", "negative", "wrong_unit", "no_converter", "none", "dict"]


def field_kind_ok(field, kind, converter):
    if kind == "negative" and field not in NON_NEGATIVE:
        return False
    if kind == "no_converter" and converter is not None:
        return False
    if kind == "object" and FIELDS[field].width != 1:
        return True
    return True


# A. Particles(...) construction --------------------------------------------------------------
for bad_n in (-1, 2.5, "3", None, np.float64(4.0), [3]):
    case(f"particles-n-{bad_n!r}", lambda tmp: None, lambda _, n=bad_n: Particles(n), "particle count")
case("particles-converter-str", lambda tmp: None, lambda _: Particles(3, converter="au"), "converter")
case("particles-unknown-field", lambda tmp: None, lambda _: Particles(3, fields=("temperature",)), "temperature")
case("particles-unknown-value", lambda tmp: None, lambda _: Particles(3, colour=np.ones(3)), "colour")
case("particles-dup-ids", lambda tmp: None, lambda _: Particles(3, id=[1, 1, 2]), "id")
case("particles-float-ids", lambda tmp: None, lambda _: Particles(3, id=[1.5, 2, 3]), "id")
case("particles-quantity-ids", lambda tmp: None, lambda _: Particles(3, id=[1, 2, 3] * u.kg), "id")
case("particles-string-type", lambda tmp: None, lambda _: Particles(3, fields=("type",), type=["gas"] * 3), "type")


def draw_field_case(n_lo, n_hi):
    """A random (field, converter, malformation, n, value) for the particle-field cases."""
    field = pick(FLOAT_FIELDS)
    conv = pick([None, CONV])
    kind = pick([k for k in FIELD_KINDS if field_kind_ok(field, k, conv)])
    n = int(_rng.integers(n_lo, n_hi))
    return field, conv, kind, n, malformed_field_value(field, n, conv, kind)


for i in range(34):
    field, conv, kind, n, value = draw_field_case(1, 6)
    extra = tuple(f for f in (field,) if f not in codes.particles.CORE_FIELDS)
    case(f"particles-init-{field}-{kind}", lambda tmp: None,
         lambda _, n=n, c=conv, f=field, v=value, e=extra: Particles(n, converter=c, fields=e, **{f: v}), field)

# B. field assignment on an existing set ------------------------------------------------------
for i in range(56):
    field, conv, kind, n, value = draw_field_case(2, 8)
    through_subset = bool(_rng.integers(2)) and kind != "shape"

    def make(tmp, n=n, c=conv):
        return gas_set(c)[:n].copy()

    if through_subset:
        def act(p, f=field, v=value, n=n):
            p[np.arange(n)].__setattr__(f, v)
    else:
        def act(p, f=field, v=value):
            setattr(p, f, v)
    case(f"assign-{field}-{kind}{'-subset' if through_subset else ''}", make, act, field)
case("assign-id", lambda tmp: star_set(), lambda p: setattr(p, "id", np.arange(6)), "id")
case("assign-undeclared", lambda tmp: star_set(), lambda p: setattr(p, "temperature", np.ones(6)), "temperature")
case("assign-absent-declared", lambda tmp: star_set(), lambda p: setattr(p, "u", np.ones(6)), "u")
case("add-field-unknown", lambda tmp: star_set(), lambda p: p.add_field("colour"), "colour")

# C. indexing a set -------------------------------------------------------------------------
for key, name in [(np.array([0.5, 1.5]), "float64"), (np.array([0, 99]), "out of range"),
                  (np.array([-7]), "out of range"), (np.ones(5, bool), "mask"), ("mass", "index"),
                  (np.array([[True] * 6] * 2), "mask")]:
    case(f"index-{name.replace(' ', '_')}", lambda tmp: star_set(), lambda p, k=key: p[k], name)
case("concatenate-empty", lambda tmp: None, lambda _: Particles.concatenate([]), "concatenate")
case("concatenate-shared-ids", lambda tmp: star_set(), lambda p: p + p, "ids")
case("concatenate-mixed-units", lambda tmp: [star_set(), star_set(converter=CONV, seed=2)],
     lambda ps: ps[0] + ps[1], "converter")
case("channel-absent-field", lambda tmp: [star_set(), star_set(seed=3)],
     lambda ps: ps[0].new_channel_to(ps[1]).copy(["u"]), "u")
case("channel-no-common-id", lambda tmp: [star_set(), star_set(seed=3)],
     lambda ps: ps[0].new_channel_to(ps[1]).copy(["mass"]), "id")

# D. add_particles into every registered code ---------------------------------------------------
ADD_KINDS = ["nan-position", "inf-velocity", "zero-mass", "negative-mass", "physical-into-nbody",
             "nbody-into-physical", "not-a-set", "array"]
for name in CODE_NAMES:
    for kind in ADD_KINDS + (["zero-h", "negative-u", "same-position"] if name == "sph" else []):
        conv = CONV if kind == "nbody-into-physical" else None

        def other(kind=kind, name=name):
            p = gas_set() if name == "sph" else star_set(seed=7)
            if kind == "nan-position":
                p.raw("position")[2, 1] = np.nan
            elif kind == "inf-velocity":
                p.raw("velocity")[1, 0] = np.inf
            elif kind == "zero-mass":
                p.raw("mass")[3] = 0.0
            elif kind == "negative-mass":
                p.raw("mass")[0] = -1.0
            elif kind == "physical-into-nbody":
                p = gas_set(CONV) if name == "sph" else star_set(converter=CONV, seed=7)
            elif kind == "not-a-set":
                return {"mass": [1.0]}
            elif kind == "array":
                return np.ones((4, 7))
            elif kind == "zero-h":
                p.raw("h")[5] = 0.0
            elif kind == "negative-u":
                p.raw("u")[4] = -1.0
            elif kind == "same-position":
                p.raw("position")[...] = 0.5
            return p
        field = {"nan-position": "position", "inf-velocity": "velocity", "zero-mass": "mass",
                 "negative-mass": "mass", "physical-into-nbody": "converter", "nbody-into-physical": "converter",
                 "not-a-set": "Particles", "array": "Particles", "zero-h": "h", "negative-u": "u",
                 "same-position": "position"}[kind]
        case(f"add-{name}-{kind}", lambda tmp, n=name, c=conv: make_code(n, c),
             lambda code, o=other: code.particles.add_particles(o()), field)

# E. code parameters ----------------------------------------------------------------------------


def bad_parameter_values(p):
    """Malformed values for declared parameter ``p`` (by its kind)."""
    if p.choices is not None:
        return [("unknown-choice", "nonsense"), ("int-choice", 7), ("list-choice", ["plummer"])]
    if p.dim is not None:
        own = codes.units.nbody_unit(p.dim)
        wrong = pick([w for w in WRONG_UNITS if not w.is_equivalent(own)
                      and not w.is_equivalent(PHYSICAL.get(p.dim, u.s if p.dim == codes.units.TIME else u.one))])
        out = [("nan", np.nan), ("inf", np.inf), ("string", "0.1"), ("wrong-unit", 0.1 * wrong),
               ("array", np.array([0.1, 0.2])), ("complex", 0.1 + 1j), ("physical-no-converter", 0.1 * u.s)]
        if p.check is not None:
            out.append(("negative", -float(_rng.uniform(0.01, 5))))
        return out
    return None


PARAM_BAD = {  # dimensionless parameters: values their check must refuse
    ("tree", "theta"): [0.0, -0.5, 2.0, np.nan, "0.7"],
    ("tree", "leaf_size"): [0, 2.5, -3, "8"],
    ("tree", "group_size"): [0, 1.5],
    ("tree", "rebuild_growth"): [0.5, np.nan],
    ("tree", "step_factor"): [0.0, -1.0, np.nan],
    ("tree", "max_level"): [0, 51, 10.0],
    ("tree", "threads"): [-1, 1.5],
    ("direct", "threads"): [-2, 0.5, "4"],
    ("sph", "cfl"): [0.0, -0.3, np.nan, "0.3", np.inf],
    ("sph", "max_level"): [0, 61, 3.5],
    ("sph", "gamma"): [1.0, 0.5, np.nan],
    ("sph", "alpha"): [-1.0, np.nan],
    ("sph", "h_tolerance"): [0.0, -1e-6],
    ("sph", "max_neighbours"): [1, 2.5],
    ("sph", "n_neighbours"): [1.0, -5, np.nan],
    ("sph", "balsara"): [1, "yes"],
    ("sph", "limiter"): [0],
    ("sph", "limiter_levels"): [0, 11],
    ("sph", "prompt_response_rings"): [0, 4],
    ("sph", "energy_factor"): [0.0, -1.0],
    ("sph", "box"): [[1.0, 1.0], [1.0, -1.0, 1.0], [np.nan, 1, 1], "box"],
    ("sph", "threads"): [-1],
    ("sph", "cooling"): ["cooling", 1.0],
    ("sph", "feedback"): [object()],
}
for name in CODE_NAMES:
    cls = codes.get(name)
    for p in cls.declared_parameters:
        vals = bad_parameter_values(p)
        if vals is None:
            vals = [(f"{v!r}"[:12], v) for v in PARAM_BAD.get((name, p.name), [])]
        for label, v in vals:
            via_init = bool(_rng.integers(4) == 0)
            if via_init:
                case(f"param-{name}-{p.name}-{label}-init", lambda tmp: None,
                     lambda _, c=cls, k=p.name, v=v: c(**{k: v}), p.name)
            else:
                case(f"param-{name}-{p.name}-{label}", lambda tmp, n=name: make_code(n),
                     lambda code, k=p.name, v=v: setattr(code.parameters, k, v), p.name)
    case(f"param-{name}-unknown-set", lambda tmp, n=name: make_code(n),
         lambda code: setattr(code.parameters, "opening_angle", 0.5), "opening_angle")
    case(f"param-{name}-unknown-init", lambda tmp: None,
         lambda _, c=cls: c(opening_angle=0.5), "opening_angle")
    case(f"param-{name}-converter-str", lambda tmp: None, lambda _, c=cls: c("au"), "converter")

# F. bad times ------------------------------------------------------------------------------------
BAD_TIMES = [("nan", np.nan, "t_end"), ("inf", np.inf, "t_end"), ("negative", -0.5, "t_end"),
             ("before-now", 1 / 64, "t_end"), ("wrong-dim", 0.1 * u.m, "t_end"), ("length-nbody", 1 * nbody.length, "t_end"),
             ("string", "soon", "t_end"), ("array", np.array([0.1, 0.2]), "t_end"), ("none", None, "t_end"),
             ("physical-no-converter", 1 * u.yr, "t_end")]
for name in CODE_NAMES:
    for label, t, field in BAD_TIMES:
        def make(tmp, n=name, advance=(label == "before-now")):
            code = make_code(n)
            if advance:
                code.evolve_model(2 / 64)
            return code
        case(f"evolve_model-{name}-{label}", make, lambda code, t=t: code.evolve_model(t), field)
        if label in ("nan", "inf", "negative", "before-now", "string", "none", "wrong-dim"):
            case(f"evolve-{name}-{label}", make, lambda code, t=t: code.evolve(t), field)
def _stopped(tmp):
    code = make_code("direct")
    code.stop()
    return code


case("evolve-stopped", _stopped, lambda code: code.evolve_model(0.1), "stopped")
case("kick-stopped", _stopped, lambda code: code.kick(None, np.zeros((6, 3))), "stopped")
case("add-stopped", _stopped, lambda code: code.particles.add_particles(star_set(seed=8)), "stopped")

# G. kicks, injections, step ceilings -------------------------------------------------------------
KICKS = [("float-indices", np.array([0.0, 1.0]), np.zeros((2, 3)), "indices"),
         ("out-of-range", np.array([0, 99]), np.zeros((2, 3)), "index"),
         ("negative-index", np.array([-100]), np.zeros((1, 3)), "index"),
         ("2d-indices", np.array([[0, 1]]), np.zeros((2, 3)), "indices"),
         ("string-indices", ["a"], np.zeros((1, 3)), "indices"),
         ("dv-shape", np.array([0, 1]), np.zeros((3, 3)), "dv"),
         ("dv-width", np.array([0, 1]), np.zeros((2, 2)), "dv"),
         ("dv-nan", np.array([0, 1]), np.array([[0, np.nan, 0], [0, 0, 0]]), "dv"),
         ("dv-string", np.array([0]), np.full((1, 3), "x"), "dv"),
         ("dv-all-shape", None, np.zeros((1, 3)), "dv")]
for name in CODE_NAMES:
    for label, idx, dv, field in KICKS:
        case(f"kick-{name}-{label}", lambda tmp, n=name: make_code(n),
             lambda code, i=idx, d=dv: code.kick(i, d), field)
SPH_CALLS = [
    ("inject-nan", lambda c: c.inject_energy(np.array([0, 1]), np.array([np.nan, 1.0])), "du"),
    ("inject-negative-u", lambda c: c.inject_energy(np.array([0]), np.array([-1e3])), "u"),
    ("inject-shape", lambda c: c.inject_energy(np.array([0, 1]), np.ones(3)), "du"),
    ("inject-string", lambda c: c.inject_energy(np.array([0]), "hot"), "du"),
    ("inject-dup-index", lambda c: c.inject_energy(np.array([1, 1]), np.ones(2)), "unique"),
    ("inject-out-of-range", lambda c: c.inject_energy(np.array([1000]), np.ones(1)), "index"),
    ("ceiling-zero", lambda c: c.set_step_ceiling(np.array([0]), 0.0), "dt"),
    ("ceiling-negative", lambda c: c.set_step_ceiling(None, -1.0), "dt"),
    ("ceiling-nan", lambda c: c.set_step_ceiling(np.array([0, 1]), np.nan), "dt"),
    ("ceiling-shape", lambda c: c.set_step_ceiling(np.array([0, 1]), np.ones(3)), "dt"),
    ("ceiling-string", lambda c: c.set_step_ceiling(np.array([0]), "short"), "dt"),
    ("ceiling-float-index", lambda c: c.set_step_ceiling(np.array([0.5]), 0.1), "indices"),
    ("prediction-shape", lambda c: c.set_velocity_prediction(np.array([0]), np.zeros((2, 3)), 0.0), "acc"),
    ("prediction-nan", lambda c: c.set_velocity_prediction(np.array([0]), np.full((1, 3), np.nan), 0.0), "acc"),
    ("prediction-t_ref", lambda c: c.set_velocity_prediction(np.array([0]), np.zeros((1, 3)), np.nan), "t_ref"),
]
for started in (False, True):
    for label, act, field in SPH_CALLS:
        def make(tmp, started=started):
            code = make_code("sph")
            if started:
                code.levels  # noqa: B018  (builds the state: densities, steps)
            return code
        case(f"sph-{label}{'-started' if started else ''}", make, act, field)
for name in [n for n in CODE_NAMES if issubclass(codes.get(n), GravityCode)]:
    for label, call, field in [
        ("nan-point", lambda c: c.get_gravity_at_point(None, [np.nan], [0.0], [0.0]), "x"),
        ("wrong-unit", lambda c: c.get_gravity_at_point(None, [1.0] * u.kg, [0.0], [0.0]), "x"),
        ("eps-mismatch", lambda c: c.get_potential_at_point(1.0, [1.0], [0.0], [0.0]), "eps"),
        ("string-point", lambda c: c.get_potential_at_point(None, ["a"], [0.0], [0.0]), "x"),
        ("field_at-shape", lambda c: c.field_at(np.zeros((3, 2))), "points"),
        ("field_at-nan", lambda c: c.field_at(np.array([[np.nan, 0.0, 0.0]])), "points"),
        ("self_field-range", lambda c: c.self_field(np.array([50])), "target"),
    ]:
        case(f"field-{name}-{label}", lambda tmp, n=name: make_code(n), call, field)

# H. FAST ---------------------------------------------------------------------------------------


def fast_inputs(tmp, gravity_filled=False, other_conv=False):
    gas = make_code("sph")
    stars = make_code("collisionless")
    grav = codes.gravity.TreeGravity(CONV if other_conv else None, epsilon=0.05)
    if gravity_filled:
        grav.particles.add_particles(star_set(seed=9))
    return [grav, gas, stars]


def fast(args, **kw):
    from bridge import FAST

    grav, *systems = args
    kw.setdefault("dt_max", 1 / 16)
    return FAST(grav, systems, **kw)


FAST_BAD = [("dt_max", v) for v in (0.0, -1.0, np.nan, np.inf, "0.1", None, 0.1 * u.m)] + \
           [("step_factor", v) for v in (0.0, -0.1, np.nan, "x", [0.1])] + \
           [("max_ratio_level", v) for v in (-1, 2.5, 31, "10", None)] + \
           [("max_level", v) for v in (0, 51, 3.5, "30")] + \
           [("integrator", v) for v in ("leapfrog", "FAST", 3, None)]
for k, v in FAST_BAD:
    case(f"fast-{k}-{v!r}"[:60], fast_inputs, lambda a, k=k, v=v: fast(a, **{k: v}), k)
case("fast-gravity-filled", lambda tmp: fast_inputs(tmp, gravity_filled=True), lambda a: fast(a), "gravity")
case("fast-gravity-none", fast_inputs, lambda a: fast([None, *a[1:]]), "gravity")
case("fast-gravity-collisionless", fast_inputs, lambda a: fast([a[2], *a[1:2]]), "gravity")
case("fast-mismatched-converters", lambda tmp: fast_inputs(tmp, other_conv=True), lambda a: fast(a), "converter")
case("fast-no-systems", fast_inputs, lambda a: fast(a[:1]), "systems")
case("fast-system-not-code", fast_inputs, lambda a: fast([a[0], "gas"]), "systems")


def _fast_stopped(tmp):
    a = fast_inputs(tmp)
    a[2].stop()
    return a


case("fast-system-stopped", _fast_stopped, lambda a: fast(a), "stopped")
for label, t in [("nan", np.nan), ("negative", -1.0), ("below-the-deepest-step", 1e-25), ("string", "x"),
                 ("quantity", 1 * u.s)]:
    def make(tmp):
        return fast(fast_inputs(tmp))
    case(f"fast-evolve-{label}", make, lambda f, t=t: f.evolve(t), "t_end")

# I. Cooling and SupernovaFeedback ----------------------------------------------------------------


def cooling(**kw):
    from codes.hydro import Cooling

    kw.setdefault("converter", OTHER_CONV)
    return Cooling(kw.pop("converter"), **kw)


def feedback(**kw):
    from codes.hydro import SupernovaFeedback

    kw.setdefault("rate", 1.0)
    kw.setdefault("energy_per_event", 1e-3)
    return SupernovaFeedback(**kw)


for label, kw, field in [
    ("no-converter", dict(converter=None), "converter"),
    ("converter-str", dict(converter="kpc"), "converter"),
    ("mu-zero", dict(mu=0.0), "mu"), ("mu-nan", dict(mu=np.nan), "mu"), ("mu-string", dict(mu="0.6"), "mu"),
    ("X-big", dict(X=1.5), "X"), ("X-zero", dict(X=0.0), "X"),
    ("gamma-one", dict(gamma=1.0), "gamma"), ("gamma-list", dict(gamma=[5 / 3]), "gamma"),
    ("T_floor-low", dict(T_floor=1.0), "T_floor"), ("T_floor-unit", dict(T_floor=1 * u.m), "T_floor"),
    ("T_floor-nan", dict(T_floor=np.nan), "T_floor"), ("T_floor-string", dict(T_floor="cold"), "T_floor"),
    ("nodes-one-only", dict(T_nodes=[1e4, 1e5]), "Lambda_nodes"),
    ("nodes-shape", dict(T_nodes=[1e4, 1e5], Lambda_nodes=[1e-22]), "T_nodes"),
    ("nodes-negative", dict(T_nodes=[1e4, 1e5], Lambda_nodes=[1e-22, -1e-22]), "Lambda_nodes"),
    ("nodes-unsorted", dict(T_nodes=[1e5, 1e4], Lambda_nodes=[1e-22, 1e-22]), "T_nodes"),
    ("nodes-unit", dict(T_nodes=[1e4, 1e5] * u.m, Lambda_nodes=[1e-22, 1e-22]), "T_nodes"),
    ("nodes-string", dict(T_nodes=["a", "b"], Lambda_nodes=[1e-22, 1e-22]), "T_nodes"),
]:
    case(f"cooling-{label}", lambda tmp: None, lambda _, kw=kw: cooling(**kw), field)
for label, kw, field in [
    ("rate-zero", dict(rate=0.0), "rate"), ("rate-nan", dict(rate=np.nan), "rate"),
    ("rate-negative", dict(rate=-1.0), "rate"), ("rate-string", dict(rate="often"), "rate"),
    ("rate-unit", dict(rate=1 * u.m), "rate"), ("rate-array", dict(rate=[1.0, 2.0]), "rate"),
    ("energy-zero", dict(energy_per_event=0.0), "energy_per_event"),
    ("energy-unit", dict(energy_per_event=1 * u.kg), "energy_per_event"),
    ("energy-physical", dict(energy_per_event=1e51 * u.erg), "energy_per_event"),
    ("threshold-negative", dict(density_threshold=-1.0), "density_threshold"),
    ("threshold-number-density", dict(density_threshold=1 / u.cm**3, converter=OTHER_CONV), "density_threshold"),
    ("n_heated", dict(n_heated=2), "n_heated"), ("n_heated-str", dict(n_heated="all"), "n_heated"),
    ("seed-negative", dict(seed=-1), "seed"), ("seed-float", dict(seed=1.5), "seed"),
    ("start_time-nan", dict(start_time=np.nan), "start_time"),
    ("converter-str", dict(converter="kpc", rate=1 / u.Myr), "converter"),
]:
    case(f"feedback-{label}", lambda tmp: None, lambda _, kw=kw: feedback(**kw), field)

# J. initial conditions -------------------------------------------------------------------------
from codes.ic import evrard, galaxy, plummer  # noqa: E402

for label, kw, field in [
    ("n-zero", dict(n=0), "n"), ("n-float", dict(n=10.5), "n"), ("n-string", dict(n="10"), "n"),
    ("n-negative", dict(n=-5), "n"), ("mass-negative", dict(n=10, mass=-1.0), "mass"),
    ("mass-nan", dict(n=10, mass=np.nan), "mass"), ("mass-string", dict(n=10, mass="1"), "mass"),
    ("mass-zero", dict(n=10, mass=0.0), "mass"), ("mass-quantity", dict(n=10, mass=1 * u.Msun), "mass"),
    ("seed-string", dict(n=10, seed="x"), "seed"), ("seed-negative", dict(n=10, seed=-3), "seed"),
    ("converter-str", dict(n=10, converter="au"), "converter"), ("n-bool", dict(n=True), "n"),
]:
    case(f"plummer-{label}", lambda tmp: None, lambda _, kw=kw: plummer(**kw), field)
for label, kw, field in [
    ("n-small", dict(n=3), "n"), ("n-float", dict(n=100.0), "n"), ("sampling", dict(n=100, sampling="grid"), "sampling"),
    ("u-negative", dict(n=100, u=-1.0), "u"), ("u-nan", dict(n=100, u=np.nan), "u"),
    ("u-string", dict(n=100, u="warm"), "u"), ("n_neighbours-zero", dict(n=100, n_neighbours=0.0), "n_neighbours"),
    ("n_neighbours-negative", dict(n=100, n_neighbours=-58.0), "n_neighbours"),
    ("seed-string", dict(n=100, sampling="random", seed="x"), "seed"),
]:
    case(f"evrard-{label}", lambda tmp: None, lambda _, kw=kw: evrard(**kw), field)
for label, kw, field in [
    ("n_halo-zero", dict(n_halo=0), "n_halo"), ("n_disk-float", dict(n_disk=2.5), "n_disk"),
    ("n_gas-negative", dict(n_gas=-1), "n_gas"), ("n_gas-without-gas-mass", dict(n_gas=10, gas_mass=0.0), "n_gas"),
    ("halo_mass-negative", dict(halo_mass=-1.0), "halo_mass"), ("disk_scale-nan", dict(disk_scale=np.nan), "disk_scale"),
    ("disk_mass-unit", dict(disk_mass=1 * u.kpc), "disk_mass"), ("toomre_q-array", dict(toomre_q=[1.0, 2.0]), "toomre_q"),
    ("gas_temperature-unit", dict(gas_temperature=1 * u.m), "gas_temperature"),
    ("unknown", dict(bulge_mass=1.0), "bulge_mass"), ("converter-str", dict(converter="kpc"), "converter"),
    ("seed-string", dict(seed="x"), "seed"), ("softening-negative", dict(softening=-0.1), "softening"),
]:
    def g(kw=kw):
        args = dict(n_halo=40, n_disk=10, n_gas=10)
        args.update(kw)
        return galaxy(args.pop("n_halo"), args.pop("n_disk"), args.pop("n_gas"), **args)
    case(f"galaxy-{label}", lambda tmp: None, lambda _, g=g: g(), field)

# K. snapshots ----------------------------------------------------------------------------------


def snap_target(tmp):
    from codes.io import write_snapshot

    path = tmp / "snap.hdf5"
    stars = star_set(converter=CONV, seed=4)
    write_snapshot(path, {1: stars}, 0.0)
    return {"path": path, "bytes": path.read_bytes(), "stars": stars, "gas": gas_set(CONV)}


def write(t, **kw):
    from codes.io import write_snapshot

    args = dict(path=t["path"], parts_by_type={1: t["stars"]}, time=1.0)
    args.update(kw)
    return write_snapshot(args.pop("path"), args.pop("parts_by_type"), args.pop("time"), **args)


def check_file(t):
    assert t["path"].read_bytes() == t["bytes"], "the existing snapshot changed"


for label, kw, field in [
    ("time-nan", dict(time=np.nan), "time"), ("time-negative", dict(time=-1.0), "time"),
    ("time-unit", dict(time=1 * u.m), "time"), ("time-string", dict(time="now"), "time"),
    ("time-array", dict(time=[1.0, 2.0]), "time"), ("box-negative", dict(box_size=-1.0), "box_size"),
    ("units", dict(units="cgs"), "units"), ("metadata-list", dict(metadata=[1, 2]), "metadata"),
    ("metadata-nan", dict(metadata={"x": np.nan}), "metadata"),
    ("metadata-quantity", dict(metadata={"x": 1 * u.s}), "metadata"),
    ("type-unknown", dict(parts_by_type={"bulge": None}), "bulge"),
    ("type-number", dict(parts_by_type={9: None}), "9"),
    ("type-not-set", lambda t: dict(parts_by_type={1: np.ones((3, 3))}), "Particles"),
    ("types-twice", lambda t: dict(parts_by_type={1: t["stars"], "dm": t["stars"]}), "twice"),
    ("not-a-dict", lambda t: dict(parts_by_type=[t["stars"]]), "parts_by_type"),
    ("empty", lambda t: dict(parts_by_type={1: t["stars"][:0]}), "no particles"),
    ("gas-missing-fields", lambda t: dict(parts_by_type={0: t["stars"]}), "gas"),
    ("no-converter", lambda t: dict(parts_by_type={1: star_set(seed=5)}), "converter"),
    ("converter-str", dict(converter="kpc"), "converter"),
    ("dup-ids", lambda t: dict(parts_by_type={1: t["stars"], 4: t["stars"]}), "ids"),
    ("nan-field", lambda t: dict(parts_by_type={1: _with_nan(t["stars"])}), "position"),
    ("path-none", dict(path=None), "path"), ("path-int", dict(path=3), "path"),
    ("no-directory", lambda t: dict(path=t["path"].parent / "missing" / "s.hdf5"), "directory"),
]:
    def act(t, kw=kw):
        try:
            write(t, **(kw(t) if callable(kw) else kw))
        finally:
            check_file(t)
    case(f"write_snapshot-{label}", snap_target, act, field)


def _with_nan(p):
    q = p.copy()
    q.raw("position")[0, 0] = np.nan
    return q


def _read(t, path):
    from codes.io import read_snapshot

    return read_snapshot(path(t) if callable(path) else path)


def _garbage(t):
    p = t["path"].parent / "garbage.hdf5"
    p.write_bytes(b"not an hdf5 file at all")
    return p


def _truncated(t):
    p = t["path"].parent / "half.hdf5"
    p.write_bytes(t["bytes"][: len(t["bytes"]) // 2])
    return p


for label, path, field in [("missing", lambda t: t["path"].parent / "none.hdf5", "no such file"),
                           ("garbage", _garbage, "HDF5"), ("truncated", _truncated, "HDF5"),
                           ("directory", lambda t: t["path"].parent, "no such file"),
                           ("none", None, "path"), ("int", 7, "path")]:
    case(f"read_snapshot-{label}", snap_target, lambda t, p=path: _read(t, p), field)

# L. Bridge ------------------------------------------------------------------------------------


def _bridge(tmp):
    from bridge import Bridge

    b = Bridge(timestep=1 / 64)
    b.add_system(make_code("direct"))
    return b


def _bridge_state(b):
    return {"dt": b._dt, "t": b._t, "systems": state_of(b.systems)}


for label, call, field in [
    ("timestep-zero", lambda b: setattr(b, "timestep", 0.0), "timestep"),
    ("timestep-nan", lambda b: setattr(b, "timestep", np.nan), "timestep"),
    ("timestep-unit", lambda b: setattr(b, "timestep", 1 * u.m), "timestep"),
    ("timestep-string", lambda b: setattr(b, "timestep", "x"), "timestep"),
    ("evolve-nan", lambda b: b.evolve_model(np.nan), "t_end"),
    ("evolve-negative", lambda b: b.evolve_model(-1.0), "t_end"),
    ("evolve-unit", lambda b: b.evolve_model(1 * u.kg), "t_end"),
    ("kick-shape", lambda b: b.kick(None, np.zeros((2, 3))), "dv"),
    ("converter-str", lambda b: type(b)(converter="au"), "converter"),
]:
    case(f"bridge-{label}", _bridge, call, field)

# M. scene builders -----------------------------------------------------------------------------
from bridge.scenes import evrard as evrard_scene  # noqa: E402
from bridge.scenes import galaxy as galaxy_scene  # noqa: E402

for label, kw, field in [("n-small", dict(n=2), "n"), ("cfl-negative", dict(n=100, cfl=-0.3), "cfl"),
                         ("integrator", dict(n=100, integrator="rk4"), "integrator"),
                         ("eps-negative", dict(n=100, eps=-0.02), "epsilon"),
                         ("theta-zero", dict(n=100, theta=0.0), "theta"),
                         ("dt_max-zero", dict(n=100, dt_max=0.0), "dt_max")]:
    case(f"scene-evrard-{label}", lambda tmp: None, lambda _, kw=kw: evrard_scene.build(**kw), field)
for label, kw, field in [("n-zero", dict(n=0), "n = 0"), ("cfl-nan", dict(n=30, cfl=np.nan), "cfl"),
                         ("sn_rate-negative", dict(n=30, sn_rate=-1.0), "rate"),
                         ("seed-negative", dict(n=30, seed=-2), "seed")]:
    case(f"scene-galaxy-{label}", lambda tmp: None, lambda _, kw=kw: galaxy_scene.build(**kw), field)

# N. found by review: lists of Quantities, ragged lists, bools for counts, None for required values,
# repeated or Quantity kicks, a None seed, an unhashable kernel name
case("particles-quantity-list", lambda tmp: None,
     lambda _: Particles(2, converter=CONV, mass=[1 * u.Msun, 2 * u.Msun]), "mass")
case("particles-ragged", lambda tmp: None, lambda _: Particles(2, position=[[1, 2, 3], [1, 2]]), "position")
for name, param in [("sph", "max_level"), ("sph", "limiter_levels"), ("tree", "leaf_size"), ("tree", "threads")]:
    case(f"param-{name}-{param}-bool", lambda tmp, n=name: make_code(n),
         lambda code, k=param: setattr(code.parameters, k, True), param)
for name, param in [("sph", "cfl"), ("tree", "theta"), ("direct", "epsilon")]:
    case(f"param-{name}-{param}-none", lambda tmp, n=name: make_code(n),
         lambda code, k=param: setattr(code.parameters, k, None), param)
for name in [n for n in CODE_NAMES if n != "sph"]:
    case(f"kick-{name}-repeated-index", lambda tmp, n=name: make_code(n),
         lambda code: code.kick(np.array([1, 1]), np.ones((2, 3))), "unique")
    case(f"kick-{name}-quantity-dv", lambda tmp, n=name: make_code(n),
         lambda code: code.kick(None, np.ones((6, 3)) * u.km / u.s), "dv")
case("scene-galaxy-seed-none", lambda tmp: None, lambda _: galaxy_scene.build(n=30, seed=None), "seed")


def _swift_kernel_list(t):
    from codes.io import write_swift_snapshot

    try:
        write_swift_snapshot(t["path"], {1: t["stars"]}, 1.0, kernel=["cubic"])
    finally:
        check_file(t)


case("write_swift_snapshot-kernel-list", snap_target, _swift_kernel_list, "kernel")


# --------------------------------------------------------------------------- the test


def test_valid_edge_inputs_are_accepted():
    # the other side of the checks: 0-d arrays are numbers, [] is an empty index list,
    # a step of one tick is a step
    from codes.collisionless import Collisionless
    from codes.hydro import SPH
    from codes.gravity import TreeGravity

    c = Collisionless()
    c.particles.add_particles(star_set())
    c.evolve(np.array(0.5))
    assert c.time == 0.5
    sph = SPH(cfl=np.array(0.2), gamma=np.array(1.4))
    assert sph.parameters.cfl == 0.2 and isinstance(sph.parameters.gamma, float)
    assert TreeGravity(theta=np.float32(0.5), leaf_size=np.int64(4)).parameters.leaf_size == 4
    g = make_code("tree")
    v = g.particles.raw("velocity").copy()
    g.kick([], np.zeros((0, 3)))
    assert np.array_equal(g.particles.raw("velocity"), v)
    gas = SPH(timestep=0.25, max_level=40)
    gas.particles.add_particles(codes.ic.evrard(300))
    gas.evolve(0.25)
    tick = 0.25 / 2**40
    gas.evolve(0.25 + 4 * tick)  # 1e-12 after a time of 0.25: not round-off to snap away
    assert gas.time == 0.25 + 4 * tick


def test_enough_cases():
    assert len(CASES) >= 200
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("c", CASES, ids=[c.id for c in CASES])
def test_malformed_input_is_refused(c: Case, tmp_path, capfd):
    target = c.make(tmp_path)
    before = _bridge_state(target) if type(target).__name__ == "Bridge" else state_of(target)
    # a malformed input once made rebound spin forever inside C: end the run with a traceback on
    # the real stderr instead of hanging CI (a Python-level alarm cannot interrupt a C loop)
    with capfd.disabled():
        faulthandler.dump_traceback_later(tol("fuzz.case_seconds"), exit=True, file=sys.__stderr__)
        try:
            with pytest.raises(Exception) as info:
                c.act(target)
        finally:
            faulthandler.cancel_dump_traceback_later()
    exc = info.value
    assert isinstance(exc, CodeError), f"undocumented exception {type(exc).__name__}: {exc}"
    msg = str(exc)
    for name in c.names:
        assert name.lower() in msg.lower(), f"message does not name {name!r}: {msg}"
    after = _bridge_state(target) if type(target).__name__ == "Bridge" else state_of(target)
    assert same(before, after), "state changed before the error"
