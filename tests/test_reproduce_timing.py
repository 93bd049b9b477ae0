"""Table 2's machine times (issue 20): interleaved runs, the median of paired per-seed ratios with an order-statistic
interval, "not resolved" when it contains 1; the paper's columns only beside the paper's own map and task."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from agv_aco.experiments import protocols
from agv_aco.maps import default_map, default_task
from envs.cli import main
from envs.cli.reproduce import format_table2

ROOT = Path(__file__).resolve().parents[1]


def test_the_median_interval_is_the_binomial_order_statistics() -> None:
    # n = 30: P(Binom(30, 1/2) <= 9) = 0.021 <= 0.025 < P(<= 10) = 0.049, so [x_(10), x_(21)] (coverage 95.7%)
    x = np.arange(1.0, 31.0)
    assert protocols.median_interval(np.random.default_rng(0).permutation(x)) == (10.0, 21.0)
    # n = 6 is the smallest sample with a 95% interval: [min, max] (coverage 1 - 2/64)
    assert protocols.median_interval(np.array([5.0, 1, 3, 2, 6, 4])) == (1.0, 6.0)
    assert all(math.isnan(v) for v in protocols.median_interval(np.array([1.0, 2, 3, 4, 5])))
    assert protocols.median_interval(np.array([1.0, np.nan, 2, 3, 4, 5, 6])) == (1.0, 6.0)  # NaN runs left out


def test_a_paired_ratio_is_resolved_only_when_its_interval_leaves_1() -> None:
    basic = np.full(20, 10.0)
    faster = protocols.paired_ratio(basic, basic * np.linspace(0.5, 0.9, 20))
    assert faster["resolved"] and faster["high"] < 1 and faster["median"] == pytest.approx(0.7, abs=0.02)
    mixed = protocols.paired_ratio(basic, basic * np.linspace(0.6, 1.4, 20))
    assert not mixed["resolved"] and mixed["low"] < 1 < mixed["high"] and mixed["pairs"] == 20
    # per-seed pairing, not the ratio of the means: one slow outlier run does not move the median
    slow = basic.copy()
    slow[0] = 1000.0
    assert protocols.paired_ratio(slow, basic * 0.8)["median"] == pytest.approx(0.8)


def test_the_two_planners_alternate_seed_by_seed(monkeypatch) -> None:
    order = []
    real = protocols.run_seeds

    def spy(grid, start, goal, planner, seeds, progress=None, **options):
        order.append((planner, list(seeds)))
        return real(grid, start, goal, planner, seeds, progress, **options)

    monkeypatch.setattr(protocols, "run_seeds", spy)
    g = default_map()
    s, e = default_task(g)
    t = protocols.table2(g, s, e, seeds=4, ants=5, iterations=3)
    assert order == [("aco-basic", [0]), ("aco-improved", [0]), ("aco-improved", [1]), ("aco-basic", [1]),
                     ("aco-basic", [2]), ("aco-improved", [2]), ("aco-improved", [3]), ("aco-basic", [3])]
    assert t.basic.seeds == t.improved.seeds == [0, 1, 2, 3]
    # the same seed gives the same plan either way: interleaving changes the clock, not the results
    alone = real(g, s, e, "aco-improved", [0, 1, 2, 3], ants=5, iterations=3)
    assert [r.path for r in alone.results] == [r.path for r in t.improved.results]
    run = next(r for r in t.rows if r["key"] == "run_time_s")
    assert run["ratio_kind"] == "median of paired per-seed ratios" and run["ratio_pairs"] == 4
    assert math.isnan(run["ratio_low"]) and not run["resolved"]  # 4 pairs: too few for a 95% interval
    shown = {r["indicator"]: r for r in format_table2(t.rows)}
    assert "not resolved" in shown["program run time (s)"]["ratio impr/basic"]


def test_reproduce_prints_intervals_and_keeps_the_paper_beside_its_own_map_only(tmp_path, capsys) -> None:
    fast = ["--seeds", "6", "--ants", "5", "--iterations", "5", "--maps", "0", "--no-plots", "--quiet"]
    assert main(["reproduce", *fast, "--out", str(tmp_path / "a")]) == 0
    text = capsys.readouterr().out
    assert "paper basic" in text and "median of the per-seed ratios" in text
    run_line = next(line for line in text.splitlines() if line.startswith("| program run time"))
    assert "[" in run_line and "]" in run_line  # 6 pairs: an interval, [min, max]
    other = ROOT / "maps" / "warehouse-24x24.map"
    assert main(["reproduce", *fast, "--map", str(other), "--out", str(tmp_path / "b")]) == 0
    text = capsys.readouterr().out
    assert "paper basic" not in text and "paper ratio" not in text and "not comparable" in text
    rows = json.loads((tmp_path / "b" / "table2.json").read_text())
    assert all(r["paper_basic"] is None and r["paper_ratio"] is None for r in rows)
