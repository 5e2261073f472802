"""The scaling model (codes/parallel/model.py): its terms are the stated formulas of the counted inputs."""

import math

import pytest

from codes.parallel.model import BOX_BYTES, NODE_BYTES, Network, Workload, predict, scale

W = Workload(n_particles=20000, evaluations=35, steps=33, gravity_1=8.0, other_1=1.0, interaction_growth=1.08,
             boxes_per_eval=500.0, let_bytes_2=4e5, seconds_per_box=3e-4, seconds_per_union=1e-4)


def test_one_rank_is_the_measured_one_rank_run():
    assert predict(W, 1, Network("x", 1e-6, 1e10))["total"] == W.gravity_1 + W.other_1


def test_the_network_term_is_rounds_times_latency_plus_bytes_over_bandwidth():
    n = 16
    lat = predict(W, n, Network("lat", 1e-6, math.inf))["network"]
    small = 1e-6 * math.ceil(math.log2(n))
    assert lat == pytest.approx(W.evaluations * (2 * small + W.steps / W.evaluations * small + 2 * (n - 1) * 1e-6))
    bw = predict(W, n, Network("bw", 0.0, 1e9))["network"]
    per_eval = BOX_BYTES * W.boxes_per_eval * (n - 1) / n + W.let_bytes_2 * (2 / n) ** (2 / 3) + NODE_BYTES * (n - 2)
    assert bw == pytest.approx(W.evaluations * per_eval / 1e9)


def test_work_divides_by_the_ranks_and_the_let_build_grows_with_the_far_ranks():
    a, b = predict(W, 64, Network("x", 0, math.inf)), predict(W, 128, Network("x", 0, math.inf))
    assert b["other"] == pytest.approx(a["other"] / 2)
    # near ranks' group boxes (26 of them, each rank holding 1/n of the boxes) plus one union per far rank
    assert b["let_build"] == pytest.approx(W.evaluations * (3e-4 * 500 * 26 / 128 + 1e-4 * 127))


def test_scaling_to_the_same_n_changes_nothing():
    assert scale(W, W.n_particles) == W
