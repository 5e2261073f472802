"""Cost follows the work: a step with 0.1% of N active costs ~0.1% of a full step plus a small O(N)."""

import numpy as np
import pytest
from helpers import tol

from bridge.bench.sph import _best, _setup


def cost_ratio(side, repeats=3):
    code = _setup(side, 1, seed=7)
    n = side**3
    full = _best(code, np.arange(n, dtype=np.int64), 2)
    act = np.sort(np.random.default_rng(3).choice(n, max(1, n // 1000), replace=False)).astype(np.int64)
    builds = code.counters.tree_builds
    few = _best(code, act, repeats)
    assert code.counters.tree_builds == builds  # small steps refresh the tree, never rebuild it
    return few["wall"] / full["wall"], few, full


def test_step_with_few_active_costs_little():
    ratio, few, full = cost_ratio(32)
    assert ratio < tol("sph.cost_ratio_small")
    assert few["seconds_density"] + few["seconds_force"] < 0.01 * (full["seconds_density"] + full["seconds_force"])


@pytest.mark.slow
def test_step_with_0p1_percent_active_at_1e6():
    ratio, few, full = cost_ratio(100)
    print(f"N = 1e6: full step {full['wall']:.3f} s, 0.1% step {few['wall']:.4f} s, ratio {ratio:.4f}")
    assert ratio < tol("sph.cost_ratio")
