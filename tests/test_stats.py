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
