"""Every instruction set this CPU can run against the scalar set (codes/_native/include/codes/simd.hpp).

The set is chosen once per process (codes._native.info(); CODES_SIMD forces one), so each set runs the same
problems in its own subprocess and the results are compared here: the double kernels and the SPH loops
bitwise (they keep the scalar loop's operations and summation order, compiled with -ffp-contract=off), the
mixed-precision kernels within the bounds of tests/tolerances.toml [simd].
"""

import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import tol

from codes._native import info

SETS = info()["usable"]

# One process per set: direct and tree fields in both precisions, and a few SPH steps (density, force,
# limiter, predictor) on a periodic random gas.
SCRIPT = r"""
import sys
import numpy as np
from codes import Particles
from codes._native import info
from codes.gravity.direct import direct_field
from codes.gravity.octree import TreeField
from codes.hydro import SPH
from codes.ic import smoothing_guess

rng = np.random.default_rng(7)
out = {"isa": np.array(info()["isa"])}
n = 3000
x = rng.normal(size=(n, 3))
m = rng.uniform(0.5, 1.5, n) / n
idx = np.arange(n)
for soft in ("plummer", "spline"):
    for prec in ("double", "mixed"):
        f = direct_field(x, x, m, 0.02, soft, self_index=idx, precision=prec)
        out[f"direct_{soft}_{prec}_acc"], out[f"direct_{soft}_{prec}_pot"] = f.acceleration, f.potential
    for kernel in ("double", "mixed"):
        f = TreeField(x, m, 0.02, theta=0.6, softening=soft, kernel=kernel).field()
        out[f"tree_{soft}_{kernel}_acc"], out[f"tree_{soft}_{kernel}_pot"] = f.acceleration, f.potential
pts = x[:200] + 1e-3
f = TreeField(x, m, 0.01, theta=0.6, kernel="double").field_at(pts, eps=0.01)
out["tree_at_double_acc"] = f.acceleration
ng = 1500
gas = Particles(ng, fields=("u", "h"), mass=np.full(ng, 1.0 / ng), position=rng.uniform(0, 1, (ng, 3)),
                velocity=rng.normal(0, 0.3, (ng, 3)), u=rng.uniform(0.5, 1.5, ng),
                h=smoothing_guess(np.full(ng, 1.0 / ng), 1.0, 32))
code = SPH(timestep=0.01, box=(1.0, 1.0, 1.0), threads=2)
code.particles.add_particles(gas)
code.evolve(0.02)
out["sph_pos"], out["sph_vel"], out["sph_u"] = code.positions, code.velocities, code.particles.u
np.savez(sys.argv[1], **out)
"""


def _run(isa: str, path):
    env = {**os.environ, "CODES_SIMD": isa}
    subprocess.run([sys.executable, "-c", SCRIPT, str(path)], env=env, check=True, timeout=600)
    return dict(np.load(path))


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("isa")
    return {isa: _run(isa, d / f"{isa}.npz") for isa in SETS}


def test_each_process_ran_the_set_it_was_given(results):
    assert SETS[0] == "scalar"
    for isa, r in results.items():
        assert str(r["isa"]) == isa


@pytest.mark.parametrize("isa", SETS[1:])
def test_double_kernels_and_sph_give_the_scalar_bits(results, isa):
    ref, got = results["scalar"], results[isa]
    exact = [k for k in ref if "double" in k or k.startswith("sph_")]
    assert len(exact) == 12
    for k in exact:
        assert np.array_equal(got[k], ref[k]), k


def _rms_rel(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1) / np.sum(b**2, axis=1))))


@pytest.mark.parametrize("isa", SETS)
def test_mixed_direct_sum_is_within_its_bound(results, isa):
    r = results[isa]
    acc, ref = r["direct_plummer_mixed_acc"], r["direct_plummer_double_acc"]
    err = np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert np.median(err) < tol("simd.direct_mixed_median")
    assert err.max() < tol("simd.direct_mixed_max")
    assert np.max(np.abs(r["direct_plummer_mixed_pot"] / r["direct_plummer_double_pot"] - 1)) < tol(
        "simd.direct_mixed_max")
    # spline softening always runs the double kernel
    assert np.array_equal(r["direct_spline_mixed_acc"], r["direct_spline_double_acc"])


@pytest.mark.parametrize("isa", SETS)
@pytest.mark.parametrize("soft", ["plummer", "spline"])
def test_mixed_tree_change_is_a_tenth_of_the_theta_error(results, isa, soft):
    r = results[isa]
    exact = r[f"direct_{soft}_double_acc"]
    theta_err = _rms_rel(r[f"tree_{soft}_double_acc"], exact)
    change = _rms_rel(r[f"tree_{soft}_mixed_acc"], r[f"tree_{soft}_double_acc"])
    assert change < 0.1 * theta_err
    assert change < tol("tree.mixed_rel")


@pytest.mark.parametrize("bad", ["nonsense", "neon", "avx512", "avx2"])
def test_a_set_this_cpu_or_build_lacks_is_refused_at_import(bad):
    if bad in SETS:
        pytest.skip(f"this CPU runs {bad}")
    p = subprocess.run([sys.executable, "-c", "import codes"], env={**os.environ, "CODES_SIMD": bad},
                       capture_output=True, text=True, timeout=120)
    assert p.returncode != 0
    assert f"CODES_SIMD={bad}" in p.stderr and ("lacks" in p.stderr or "not an instruction set" in p.stderr)


def test_info_says_what_runs_and_why():
    i = info()
    assert i["isa"] == SETS[-1] or os.environ.get("CODES_SIMD") == i["isa"]
    assert i["reason"] and i["lanes_double"] >= 1 and i["lanes_float"] >= 1
