import numpy as np
import pytest

from codes.errors import TimeError
from codes.timeline import Timeline


def test_boundaries_end_exactly_at_t_end_with_short_last_step():
    tl = Timeline(0.0, 0.1)
    b = tl.boundaries(0.0, 0.35)
    assert b[-1] == 0.35 and len(b) == 4
    assert b[:3] == [0.1 * 1, 0.1 * 2, 0.1 * 3]


def test_grid_point_within_snap_is_not_a_sliver_step():
    tl = Timeline(0.0, 0.1)
    b = tl.boundaries(0.0, 0.30000000000000004)
    assert len(b) == 3 and b[-1] == 0.30000000000000004


def test_no_drift_after_a_million_steps():
    tl = Timeline(0.0, 0.1)
    t = tl.time(10**6)
    assert t == 0.1 * 10**6  # one multiply: no accumulated round-off
    acc = 0.0
    for _ in range(10**6):
        acc += 0.1
    assert acc != t  # the accumulation AMUSE-style codes do drifts


def test_power_of_two_levels():
    tl = Timeline(0.0, 1.0, max_level=10)
    assert tl.level_ticks(0) == 1024 and tl.level_ticks(10) == 1
    assert tl.boundaries(0.0, 0.25, level=2) == [0.25]


def test_bad_timelines_are_refused():
    with pytest.raises(TimeError):
        Timeline(0.0, 0.0)
    with pytest.raises(TimeError):
        Timeline(np.nan, 1.0)
    with pytest.raises(TimeError):
        Timeline(0.0, 1.0).boundaries(1.0, 0.5)
