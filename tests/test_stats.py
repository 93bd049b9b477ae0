import math

import pytest

from agv_aco.stats import mean_ci, proportion_ci, t95


def test_mean_ci_matches_textbook_values():
    e = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    assert e.value == 3.0 and e.n == 5
    assert e.high - e.value == pytest.approx(2.776 * math.sqrt(2.5) / math.sqrt(5), rel=1e-3)
    assert mean_ci([float("nan"), 2.0, float("inf")]).n == 1
    assert mean_ci([]).n == 0 and str(mean_ci([])) == "n/a"


def test_wilson_interval_is_inside_unit_range_and_not_degenerate_at_zero():
    zero = proportion_ci(0, 100)
    assert zero.value == 0 and zero.low == 0 and 0.02 < zero.high < 0.05
    full = proportion_ci(100, 100)
    assert full.high == 1 and 0.95 < full.low < 0.98
    half = proportion_ci(50, 100)
    assert half.low == pytest.approx(0.404, abs=2e-3) and half.high == pytest.approx(0.596, abs=2e-3)


def test_t95_tends_to_normal():
    assert t95(1) == pytest.approx(12.706)
    assert t95(200) == pytest.approx(1.972, abs=2e-3)
    assert math.isnan(t95(0))


def test_mean_ci_is_clipped_to_the_support_by_construction():
    from agv_aco.stats import NONNEGATIVE

    counts = [0, 0, 0, 0, 8]  # the skewed collision counts whose t interval reached below zero
    raw, clipped = mean_ci(counts), mean_ci(counts, NONNEGATIVE)
    assert raw.low < 0 and clipped.low == 0.0 and clipped.high == raw.high and clipped.value == raw.value
    two = mean_ci([5.0, 43.8], NONNEGATIVE)  # two files: t(1) = 12.7 made [-191, 240]
    assert two.low == 0.0 and two.high > 43.8
    rate = mean_ci([0.0, 1.0, 1.0], (0.0, 1.0))
    assert 0.0 <= rate.low <= rate.value <= rate.high <= 1.0
    with pytest.raises(ValueError, match="outside the support"):
        mean_ci([-1.0, 2.0], NONNEGATIVE)
    with pytest.raises(ValueError, match="low <= high"):
        mean_ci([1.0], (2.0, 1.0))


def test_summary_intervals_stay_in_range():
    from envs.eval.rollout import RolloutRecord
    from envs.eval.summary import summarize

    recs = [RolloutRecord(map_id=f"m{i}", planner="p", seed=0, driven=True, success=True, collisions=c, contact_time_s=0.1 * c,
                          planned_length=length, turns=1.0, time_to_goal_s=30.0, min_clearance=0.01 * c, mean_clearance=0.3,
                          plan_success=True, plan_time_s=0.001, replans=0.0, driven_length=length)
            for i, (c, length) in enumerate([(0, 5.0), (0, 43.8), (0, 5.0), (8, 5.0)])]
    row = summarize(recs)[0]
    for key in ("collisions", "contact_time_s", "planned_length", "min_clearance", "plan_time_ms", "turns"):
        assert row[key].low >= 0.0, key
    for key in ("success", "collision_rate", "clean"):
        assert 0.0 <= row[key].low <= row[key].high <= 1.0, key
