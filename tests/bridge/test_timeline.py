"""The block-step rules of codes/timeline.py, each against the property that defines it.

level_for is the one rounding rule (the longest ladder step not above the
wanted one, exactly, also where log2 rounds the wrong way); next_level
shrinks freely and grows one level only on ticks aligned to twice the old
step; fit_levels deepens a step until it starts aligned and ends by its stop;
wake_tick and era_end are the next multiples of a step; tick_before and
tick_at_or_after bracket an off-grid time; final_ladder ends an off-ladder stretch exactly (also tests/bridge/test_fast_end_times.py). A
sequence of steps built from these rules tiles an era with every step on
its own grid, the invariant FAST and SPH rely on.
"""

from fractions import Fraction

import numpy as np
import pytest

from codes import timeline as tl
from codes.errors import TimeError
from codes.timeline import Timeline


# ---------------------------------------------------------------- level_for
@pytest.mark.parametrize("dt_max", [1.0, 0.1, 1 / 16, 3.0, 7e-5])
def test_level_for_rounds_exactly_at_powers_of_two(dt_max):
    for k in range(0, 61):
        step = dt_max / 2.0**k  # exact: a power of two
        assert tl.level_for(step, dt_max) == k  # a wanted step equal to a ladder step gets it
        assert tl.level_for(np.nextafter(step, 0.0), dt_max) == k + 1  # one ulp shorter: the next level
        assert tl.level_for(np.nextafter(step, np.inf), dt_max) == k  # one ulp longer: still this one


def test_level_for_is_the_longest_ladder_step_not_above_the_wanted_one(rng):
    dt_max = 0.1
    wanted = dt_max * 10.0 ** rng.uniform(-15, 1, 20000)
    k = tl.level_for(wanted, dt_max)
    step = dt_max / np.exp2(k.astype(float))
    assert np.all(step <= wanted)  # never above the wanted step (in floating point, as used)
    longer = dt_max / np.exp2((k - 1).astype(float))
    assert np.all((k == 0) | (longer > wanted))  # and the next longer one is above it
    assert np.all(k[wanted >= dt_max] == 0)


def test_level_for_makes_zero_negative_and_nan_steps_unreachable():
    # once an exp2 overflow outside the errstate block: FloatingPointError under np.errstate(all="raise")
    with np.errstate(all="raise"):
        k = tl.level_for(np.array([0.0, -1.0, np.nan]), 1.0)
    assert list(k) == [tl.UNREACHABLE] * 3


# ---------------------------------------------------------------- next_level, aligned_level
K = 5  # a ladder of 2^5 ticks per era: small enough to enumerate every case


def test_next_level_shrinks_at_any_step_end_and_grows_one_level_only_on_aligned_ticks():
    for k_old in range(K + 1):
        length = 1 << (K - k_old)
        for tick in range(length, 1 << K, length):  # every end of a level-k_old step inside the era
            for k_want in range(K + 1):
                new = int(tl.next_level(k_old, k_want, tick, K))
                assert tick % (1 << (K - new)) == 0  # the new step starts on a multiple of its length
                if k_want >= k_old:
                    assert new == k_want  # shrinking (or keeping) is free
                else:
                    grows = tick % (2 * length) == 0 and k_old > 0
                    assert new == (k_old - 1 if grows else k_old)  # one level, only where aligned


def test_aligned_level_is_the_shallowest_level_that_may_start_at_a_tick():
    for tick in range(1, 1 << K):
        k = tl.aligned_level(tick, K)
        assert tick % (1 << (K - k)) == 0
        assert k == 0 or tick % (1 << (K - k + 1)) != 0
    assert tl.aligned_level(0, K) == 0


def test_steps_chosen_by_the_rules_tile_the_era_on_their_own_grid(rng):
    # one particle through 40 eras with random wanted levels: every step starts aligned, none
    # crosses the era end, growth is at most one level per step, and the era ends exactly
    K = 10
    top = 1 << K
    for _ in range(40):
        now, k = 0, int(rng.integers(0, K + 1))
        while now < top:
            length = 1 << (K - k)
            assert now % length == 0 and now + length <= top
            now += length
            if now == top:
                break
            want = int(rng.integers(0, K + 1))
            k_new = int(tl.fit_levels([tl.next_level(k, want, now, K)], [now], top, K)[0])
            assert k_new >= k - 1
            k = k_new
        assert now == top


# ---------------------------------------------------------------- fit_levels, wake_tick, era_end
def test_fit_levels_gives_the_shallowest_aligned_level_that_ends_by_the_stop():
    top = 1 << K
    for start in range(top):
        for stop in range(start + 1, top + 1):
            for level in range(K + 1):
                got = int(tl.fit_levels([level], [start], stop, K)[0])
                ok = [k for k in range(level, K + 1)
                      if start % (1 << (K - k)) == 0 and start + (1 << (K - k)) <= stop]
                assert got == ok[0]


def test_wake_tick_and_era_end_are_the_next_multiples_strictly_after_now():
    for tick in range(0, 3 << K):
        for level in range(K + 1):
            s = 1 << (K - level)
            w = int(tl.wake_tick(tick, level, K))
            assert w % s == 0 and 0 < w - tick <= s
        e = tl.era_end(tick, K)
        assert e % (1 << K) == 0 and 0 < e - tick <= 1 << K


def test_gravity_floor_level_caps_the_ratio_at_two_to_the_m():
    hydro = np.arange(0, 20)
    for m in (0, 1, 10):
        floor = tl.gravity_floor_level(hydro, m)
        assert np.all(2.0 ** (hydro - floor) == 2.0**m)  # dt_g at the floor is 2^m dt_h


def test_final_ladder_ends_random_stretches_exactly(rng):
    for span in rng.uniform(1e-6, 1.999, 300):
        dt, ticks = tl.final_ladder(float(span), 1.0, 30)
        assert ticks * (dt / 2**30) == span and 0.5 < dt <= 1.0


def test_ticks_before_and_after_an_off_grid_time_bracket_it(rng):
    # the callers (SPH and FAST ending off the grid) use these only where ticks_on_grid found no grid
    # point within its snap; there the bracket holds as the codes compute times: origin + T * tick
    checked = 0
    for _ in range(20000):
        origin = float(rng.uniform(0, 10))
        tick = tl.tick_length(float(rng.uniform(0.01, 1.0)), int(rng.integers(0, 40)))
        t = origin + float(rng.uniform(0, 2.0 ** int(rng.integers(1, 40)))) * tick
        if tl.ticks_on_grid(t, origin, tick) is not None:
            continue
        before, after = tl.tick_before(t, origin, tick), tl.tick_at_or_after(t, origin, tick)
        assert origin + before * tick <= t <= origin + after * tick and after == before + 1
        checked += 1
    assert checked > 19000
    assert tl.tick_at_or_after(np.inf, 0.0, 1.0) is None


# ---------------------------------------------------------------- Timeline (shared-step codes, Bridge)
def test_a_boundary_is_one_rounding_from_the_exact_time_however_many_steps():
    # origin + k * tick, one multiply and one add: the error does not grow with k
    # (t += dt accumulates ~k / 2 ulps instead, AMUSE issue #562)
    tl_ = Timeline(0.3, 0.1, max_level=3)
    origin, tick = Fraction(tl_.origin), Fraction(tl_.dt_max) / 8
    for k in (1, 7, 10**3, 10**6, 10**9, 2**40 + 3):
        t = tl_.time(k)
        assert abs(Fraction(t) - (origin + k * tick)) <= Fraction(np.spacing(t))


def test_boundaries_end_exactly_at_t_end_with_no_sliver_step():
    tl_ = Timeline(0.0, 0.1)
    b = tl_.boundaries(0.0, 0.35)
    assert b[-1] == 0.35 and len(b) == 4 and b[:3] == [tl_.time(k) for k in (1, 2, 3)]
    # a requested end a rounding error past a grid point is that point, not a step of 1e-17
    b = tl_.boundaries(0.0, 0.1 + 0.2)  # 0.30000000000000004
    assert len(b) == 3 and b[-1] == 0.1 + 0.2
    assert tl_.boundaries(0.0, 0.25, level=0)[:2] == [tl_.time(1), tl_.time(2)]
    assert Timeline(0.0, 1.0, max_level=10).boundaries(0.0, 0.25, level=2) == [0.25]


def test_bad_timelines_are_refused():
    with pytest.raises(TimeError):
        Timeline(0.0, 0.0)
    with pytest.raises(TimeError):
        Timeline(np.nan, 1.0)
    with pytest.raises(TimeError):
        Timeline(0.0, 1.0, max_level=63)
    with pytest.raises(TimeError):
        Timeline(0.0, 1.0).boundaries(1.0, 0.5)
