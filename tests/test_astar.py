"""A* and Dijkstra: optimal lengths checked against evidence that does not come from the planners' own code.

The evidence: published MovingAI optimal lengths (a committed subset in tests/data, so these tests
never skip) and a plain-Python Dijkstra (tests/helpers.py) with the move rule written out in the
test suite. The plain search is checked against MovingAI first, so its golden numbers for the
project's default map are trustworthy: 33.3137 = 22 + 8 sqrt 2 under the forbidden grid and
29.2132 = 8 + 15 sqrt 2 with corner cutting.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import DATA, MOVINGAI, ROOT, grid_from, plain_shortest_length, read_octile

from agv_aco import default_map, is_valid_path, load_map, plan
from agv_aco.experiments.movingai import run_scenarios
from agv_aco.maps import read_scenarios

GOLDEN = 22 + 8 * math.sqrt(2)  # 33.3137...: 8 diagonal and 22 straight steps
GOLDEN_CUT = 8 + 15 * math.sqrt(2)  # 29.2132...: 15 diagonal and 8 straight steps
SCEN_FILES = {  # file -> rows kept in tests/data (tests/data/README.md)
    "maze-32-32-2-random-1.scen": 68, "random-32-32-20-random-1.scen": 83, "room-32-32-4-random-1.scen": 70,
}


def _map_of(scen: Path) -> Path:
    return MOVINGAI / "maps" / Path(read_scenarios(scen)[0].map).name


def test_committed_subset_is_complete():
    """The subset the independent checks rely on is all there (a lost file or row fails here, not silently)."""
    files = {p.name: len(read_scenarios(p)) for p in sorted((MOVINGAI / "scen").glob("*.scen"))}
    assert files == SCEN_FILES
    for scen in (MOVINGAI / "scen").glob("*.scen"):
        assert _map_of(scen).is_file()
    assert (DATA / "README.md").is_file()


@pytest.mark.parametrize("name", sorted(SCEN_FILES))
def test_plain_search_reproduces_movingai(name):
    """The test suite's own Dijkstra matches every kept published optimum, and corner cutting does not:
    the rule written out in tests/helpers.py is MovingAI's, and these rows tell the two rules apart."""
    scen = MOVINGAI / "scen" / name
    blocked = read_octile(_map_of(scen))
    rows = read_scenarios(scen)
    bad = [(i, s.optimal_length, got) for i, s in enumerate(rows)
           if abs((got := plain_shortest_length(blocked, s.start, s.goal)) - s.optimal_length) > s.tolerance]
    assert not bad
    shorter = [s for s in rows if plain_shortest_length(blocked, s.start, s.goal, True) < s.optimal_length - 1e-6]
    assert len(shorter) > len(rows) / 2


@pytest.mark.parametrize("planner", ["astar", "dijkstra"])
@pytest.mark.parametrize("name", sorted(SCEN_FILES))
def test_planner_reproduces_movingai(name, planner):
    """A* and Dijkstra match the published optimal length of every kept row; with corner cutting most rows differ."""
    scen = MOVINGAI / "scen" / name
    runs = run_scenarios(scen, planner=planner, maps_dir=MOVINGAI / "maps")
    assert len(runs) == SCEN_FILES[name] and not any(r.skipped for r in runs)
    bad = [(r.row, r.optimal_length, r.length) for r in runs if not r.match]
    assert not bad, f"{name}: {bad}"
    cut = run_scenarios(scen, planner=planner, maps_dir=MOVINGAI / "maps", corner_cutting=True)
    assert sum(r.length < r.optimal_length - 1e-6 for r in cut) > len(cut) / 2


def test_blocked_scenario_rows_are_skipped_not_failed(tmp_path):
    """A row whose start is blocked (random-32-32-20's stray 'T' cell, x=30 y=17) is reported skipped, not failed."""
    scen = tmp_path / "scen" / "t.scen"
    scen.parent.mkdir()
    kept = (MOVINGAI / "scen" / "random-32-32-20-random-1.scen").read_text().splitlines()[1]
    scen.write_text(f"version 1\n{kept}\n0\trandom-32-32-20.map\t32\t32\t30\t17\t0\t0\t1.00000000\n")
    first, blocked = run_scenarios(scen, maps_dir=MOVINGAI / "maps")
    assert first.skipped is None and first.match
    assert blocked.skipped == "start or goal blocked" and not blocked.match and math.isnan(blocked.length)
    assert read_octile(MOVINGAI / "maps" / "random-32-32-20.map")[17][30]


def test_golden_optimum_of_the_default_map():
    """33.3137 (forbidden grid) and 29.2132 (corner cutting) from the plain search, and every planner agrees."""
    blocked = read_octile(ROOT / "maps" / "default-20x20.map")
    g = default_map()
    assert np.array_equal(np.array(blocked), g.occupancy)  # the planners see the map the plain search reads
    s, e = (0, 0), (19, 19)
    assert plain_shortest_length(blocked, s, e) == pytest.approx(GOLDEN, abs=1e-9)
    assert plain_shortest_length(blocked, s, e, corner_cutting=True) == pytest.approx(GOLDEN_CUT, abs=1e-9)

    a, d = plan(g, s, e), plan(g, s, e, planner="dijkstra")
    aco = plan(g, s, e, planner="aco-improved", seed=0)
    for r in (a, d, aco):
        assert r.success and r.length == pytest.approx(GOLDEN, abs=1e-9), r.planner
        assert is_valid_path(g, r.path, s, e)
    assert a.stats["expanded"] <= d.stats["expanded"] and a.stats["time_s"] > 0

    cut = {"corner_cutting": True}
    a, d = plan(g, s, e, **cut), plan(g, s, e, planner="dijkstra", **cut)
    aco = plan(g, s, e, planner="aco-improved", seed=0, **cut)
    for r in (a, d, aco):
        assert r.success and r.length == pytest.approx(GOLDEN_CUT, abs=1e-9), r.planner
        assert is_valid_path(g, r.path, s, e, corner_cutting=True)
        assert not is_valid_path(g, r.path, s, e)  # the shorter path does cut a corner


def test_classic_aco_map_optima():
    """The classic MATLAB ACO map: 37.8995 forbidden grid, 34.3848 with corner cutting (plain search and A*)."""
    path = DATA / "classic-aco-20x20.map"
    blocked, g = read_octile(path), load_map(path)
    for cc, expected in ((False, 37.8995), (True, 34.3848)):
        assert plain_shortest_length(blocked, (0, 0), (19, 19), cc) == pytest.approx(expected, abs=1e-4)
        assert plan(g, (0, 0), (19, 19), corner_cutting=cc).length == pytest.approx(expected, abs=1e-4)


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
