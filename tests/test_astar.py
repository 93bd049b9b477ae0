import math

import numpy as np
import pytest
from helpers import grid_from

from agv_aco import default_map, is_valid_path, plan
from agv_aco.experiments.movingai import run_scenarios


def test_astar_and_dijkstra_on_default_map():
    g = default_map()
    a = plan(g, (0, 0), (19, 19))
    d = plan(g, (0, 0), (19, 19), planner="dijkstra")
    assert a.success and d.success
    assert a.length == pytest.approx(d.length)
    assert a.length == pytest.approx(33.31370849898476)
    assert is_valid_path(g, a.path, (0, 0), (19, 19))
    assert a.stats["expanded"] <= d.stats["expanded"]
    assert a.stats["time_s"] > 0


def test_classic_aco_map_optima(bench_dir):
    from agv_aco import load_map

    g = load_map(bench_dir / "classic-aco-20x20.map")
    assert plan(g, (0, 0), (19, 19)).length == pytest.approx(37.8995, abs=1e-4)
    assert plan(g, (0, 0), (19, 19), corner_cutting=True).length == pytest.approx(34.3848, abs=1e-4)


def test_movingai_sample_of_every_scenario_file(bench_dir):
    """A* reproduces the published optimal lengths on a spread of rows of every .scen file."""
    files = sorted((bench_dir / "movingai" / "scen").glob("*.scen"))
    assert len(files) == 12
    for scen in files:
        from agv_aco.maps import read_scenarios

        n = len(read_scenarios(scen))
        rows = sorted(set(np.linspace(0, n - 1, 15).astype(int).tolist()))
        runs = [r for r in run_scenarios(scen, rows) if r.skipped is None]
        assert runs, scen.name
        bad = [(r.row, r.optimal_length, r.length) for r in runs if not r.match]
        assert not bad, f"{scen.name}: {bad}"


def test_nighthaven_blocked_rows_are_skipped(bench_dir):
    scen = bench_dir / "movingai" / "scen" / "nighthaven.map.scen"
    runs = run_scenarios(scen, list(range(60)))
    assert any(r.skipped for r in runs)
    assert all(r.match for r in runs if r.skipped is None)


def test_unreachable_goal_is_a_result_not_an_error():
    g = grid_from(["..#..", "..#..", "..#.."])
    for name in ("astar", "dijkstra"):
        r = plan(g, (0, 0), (2, 4), planner=name)
        assert not r.success and r.path == [] and math.isinf(r.length)
        assert "unreachable" in r.reason and "(2, 4)" in r.reason


def test_diagonal_gap_is_blocked_without_corner_cutting():
    g = grid_from([".#", "#."])
    assert not plan(g, (0, 0), (1, 1)).success
    r = plan(g, (0, 0), (1, 1), corner_cutting=True)
    assert r.success and r.length == pytest.approx(math.sqrt(2))


def test_bad_queries_raise_clear_errors():
    g = grid_from(["...", ".#.", "..."])
    with pytest.raises(ValueError, match=r"start \(3, 0\) is off the map"):
        plan(g, (3, 0), (0, 0))
    with pytest.raises(ValueError, match=r"goal \(1, 1\) is on an obstacle"):
        plan(g, (0, 0), (1, 1))
    with pytest.raises(ValueError, match="unknown planner 'nope'"):
        plan(g, (0, 0), (2, 2), planner="nope")
    with pytest.raises(ValueError, match="has no option 'ants'"):
        plan(g, (0, 0), (2, 2), ants=5)
    with pytest.raises(ValueError, match="dead_corners must be one of"):
        plan(g, (0, 0), (2, 2), dead_corners="maybe")


def test_start_equals_goal_is_the_trivial_path():
    g = grid_from(["..", ".."])
    r = plan(g, (1, 1), (1, 1))
    assert r.success and r.path == [(1, 1)] and r.length == 0 and "start equals goal" in r.reason
