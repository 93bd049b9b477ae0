"""Basic and improved ACO: validity, determinism, options, history, heuristics, eq. 6 sub-optimal path."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import grid_from
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from agv_aco.core.geometry import line_cells
from agv_aco.core.grid import GridMap
from agv_aco.core.metrics import path_length, path_problems
from agv_aco.core.moves import move_matrix, step_matrix
from agv_aco.maps import default_map, default_task, random_map
from agv_aco.planners import plan
from agv_aco.planners.aco import pheromone
from agv_aco.planners.aco.heuristics import heuristic_matrix
from agv_aco.planners.aco.iterations import alpha_schedule, stable_iteration

FAST = {"ants": 6, "iterations": 6}
PLANNERS = ["aco-basic", "aco-basic-goal", "aco-improved", "aco-improved-literal", "aco-basic+grid", "aco-basic+init"]


def check_result(grid: GridMap, start, goal, r) -> None:
    """A successful ACO result: valid under its recorded rules, consistent, never shorter than A*."""
    assert r.success, r.reason
    assert r.path[0] == start and r.path[-1] == goal
    assert len(set(r.path)) == len(r.path), "tabu list: no cell twice"
    cc, dc = r.stats["corner_cutting"], r.stats["dead_corners"]
    moves = move_matrix(grid, cc, dc, grid.index(goal))
    assert path_problems(grid, r.path, cc, moves=moves) == []
    assert path_problems(grid, r.path, cc) == []
    assert r.length == pytest.approx(path_length(r.path, grid.cell_size), abs=1e-9)
    opt = plan(grid, start, goal, planner="astar", corner_cutting=cc)
    assert r.length >= opt.length - 1e-9
    assert r.history["best_so_far"][-1] == pytest.approx(r.length, abs=1e-9)


@settings(deadline=None, max_examples=25)
@given(h=st.integers(3, 10), w=st.integers(3, 10), density=st.floats(0.0, 0.35), map_seed=st.integers(0, 10_000),
       seed=st.integers(0, 2**31), planner=st.sampled_from(PLANNERS), backtrack=st.booleans(),
       dead=st.sampled_from(["none", "single", "fixpoint"]))
def test_paths_valid_and_never_shorter_than_astar(h, w, density, map_seed, seed, planner, backtrack, dead):
    try:
        grid = random_map(h, w, density, seed=map_seed, max_tries=50)
    except ValueError:  # no connected map at this size and density
        assume(False)
    start, goal = default_task(grid)
    rules = {} if planner == "aco-basic+grid" else {"dead_corners": dead}  # that variant fixes its rules
    r = plan(grid, start, goal, planner=planner, seed=seed, backtrack=backtrack, **rules, **FAST)
    if backtrack and r.reason is None:
        assert r.success and r.stats["stuck_total"] == 0  # a backtracking ant only dies if the goal is unreachable
    if r.success:
        check_result(grid, start, goal, r)
    else:
        assert r.reason and r.path == [] and r.length == float("inf")


@pytest.mark.parametrize("planner", ["aco-basic", "aco-improved", "aco-improved-literal", "aco-basic-goal"])
def test_default_map_full_protocol_valid(planner):
    grid = default_map()
    start, goal = default_task(grid)
    r = plan(grid, start, goal, planner=planner, seed=3)
    check_result(grid, start, goal, r)


def test_same_seed_same_result_and_seeds_differ():
    grid = default_map()
    s, e = default_task(grid)
    a = plan(grid, s, e, planner="aco-basic", seed=7, iterations=20)
    b = plan(grid, s, e, planner="aco-basic", seed=7, iterations=20)
    assert a.path == b.path
    for key in a.history:
        if key != "elapsed_s":  # wall times differ, everything else is replayed exactly
            np.testing.assert_array_equal(a.history[key], b.history[key])
    runs = [plan(grid, s, e, planner="aco-basic", seed=k, iterations=20) for k in range(4)]
    assert len({tuple(r.history["mean_length"].round(9)) for r in runs}) > 1
    # an interleaved other run must not disturb a seeded run (the generator is re-seeded per run)
    plan(grid, s, e, planner="aco-improved", seed=99, **FAST)
    c = plan(grid, s, e, planner="aco-basic", seed=7, iterations=20)
    assert c.path == a.path and c.stats["rng_seed"] == a.stats["rng_seed"]


@pytest.mark.parametrize("options, name", [
    ({"ants": 0}, "ants"), ({"iterations": 2.5}, "iterations"), ({"iterations": True}, "iterations"),
    ({"rho": 1.0}, "rho"), ({"rho": 0}, "rho"), ({"beta": -1}, "beta"), ({"alpha": float("nan")}, "alpha"),
    ({"q": 0}, "q"), ({"heuristic": "magic"}, "heuristic"), ({"dead_corners": "all"}, "dead_corners"),
    ({"tau_min": 5.0}, "tau_max"), ({"tau_min": 10.0, "tau_max": 5.0}, "tau_max"),
    ({"dynamic_alpha": True, "alpha_max": 0.5}, "alpha_max"), ({"init_pheromone": "yes"}, "init_pheromone"),
    ({"sigma": -2}, "sigma"), ({"tau0": 0}, "tau0"),
])
def test_option_validation_names_the_option(options, name):
    grid = default_map()
    with pytest.raises(ValueError, match=name):
        plan(grid, (0, 0), (19, 19), planner="aco-basic", seed=0, **options)


def test_unknown_option_rejected():
    with pytest.raises(ValueError, match="no option"):
        plan(default_map(), (0, 0), (19, 19), planner="aco-improved", ants_count=3)


def test_unreachable_goal_is_a_failed_result():
    grid = grid_from([
        "....",
        "..##",
        "..#.",
    ])
    for planner in ("aco-basic", "aco-improved"):
        r = plan(grid, (0, 0), (2, 3), planner=planner, seed=0, **FAST)
        assert not r.success and "unreachable" in r.reason
    # reachable only by cutting a corner: basic (corner cutting) succeeds, improved (forbidden grid) fails
    grid = grid_from([
        "...#",
        "..#.",
    ])
    assert plan(grid, (0, 0), (1, 3), planner="aco-basic", seed=0, **FAST).success
    r = plan(grid, (0, 0), (1, 3), planner="aco-improved", seed=0, **FAST)
    assert not r.success and "forbidden grid" in r.reason


def test_history_shapes_and_stats():
    grid = default_map()
    s, e = default_task(grid)
    r = plan(grid, s, e, planner="aco-improved", seed=1, ants=10, iterations=12)
    for key in ("best_so_far", "iteration_best", "mean_length", "arrivals", "stuck", "alpha", "elapsed_s"):
        assert r.history[key].shape == (12,), key
    assert np.all(r.history["arrivals"] + r.history["stuck"] == 10)
    b = r.history["best_so_far"]
    assert np.all(np.diff(b[np.isfinite(b)]) <= 1e-12)
    it = r.stats["iterations_to_stable"]
    assert 1 <= it <= 12 and b[it - 1] == pytest.approx(b[-1]) and (it == 1 or b[it - 2] > b[-1])
    assert r.stats["time_to_stable_s"] <= r.stats["run_time_s"]
    assert r.stats["stuck_total"] == r.history["stuck"].sum()
    np.testing.assert_allclose(r.history["alpha"], alpha_schedule(12, 2.0))
    assert r.stats["corner_cutting"] is False and r.stats["dead_corners"] == "single"
    assert plan(grid, s, e, planner="aco-basic", seed=1, **FAST).stats["corner_cutting"] is True


def test_alpha_schedule_eq12():
    a = alpha_schedule(50, 2.0)
    assert a[0] == 1.0 and a[-1] == 2.0 and np.all(np.diff(a) >= 0)
    assert a[24] == pytest.approx(50 / 26) and a[25] == 2.0  # NC = 26: 50 / 25 = 2
    assert alpha_schedule(4, 10.0)[-1] == 4.0


def test_stable_iteration():
    assert stable_iteration(np.array([np.inf, 5.0, 4.0, 4.0])) == 3
    assert stable_iteration(np.array([3.0, 3.0])) == 1
    assert stable_iteration(np.array([np.inf, np.inf])) == 0


def test_literal_heuristic_guards():
    grid = GridMap(np.zeros((6, 6), dtype=bool))
    d = step_matrix(grid, False)
    goal = (5, 5)
    eta = heuristic_matrix(grid, d, (0, 0), goal, "literal")
    inner = grid.index((2, 2))
    assert np.all(eta[inner, [0, 2, 4, 6]] == 0.0), "flaw (b): diagonals zeroed beside straight moves"
    assert np.all(eta[inner, [1, 3, 5, 7]] > 0.0)
    assert np.all(np.isfinite(eta))
    assert eta[grid.index((4, 4)), 4] == 1.0, "goal edge: finite placeholder, the planner steps onto the goal"
    # guard (c): a cell whose allowed moves all have one length keeps eta > 0
    g2 = grid_from([
        "#.#",
        "...",
        "#.#",
    ])
    d2 = step_matrix(g2, False)
    eta2 = heuristic_matrix(g2, d2, (0, 1), (2, 1), "literal")
    c = g2.index((1, 1))
    assert np.all(eta2[c][np.isfinite(d2[c])] > 0.0)
    rep = heuristic_matrix(grid, d, (0, 0), goal, "repaired")
    assert np.all(rep[np.isfinite(d)] > 0.0), "repaired: no allowed move gets eta 0"
    assert rep[inner, 4] == rep[inner].max(), "repaired: the diagonal towards the goal is the best candidate"


def test_literal_planner_moves_straight_except_onto_goal():
    grid = GridMap(np.zeros((6, 6), dtype=bool))
    r = plan(grid, (0, 0), (5, 5), planner="aco-improved-literal", seed=0, **FAST)
    steps = np.abs(np.diff(np.array(r.path), axis=0)).sum(axis=1)
    assert np.all(steps[:-1] == 1) and steps[-1] == 2
    assert r.length == pytest.approx(8 + np.sqrt(2))


def test_suboptimal_path_on_a_wall():
    grid = grid_from([
        ".......",
        ".......",
        "...#...",
        "...#...",
        "...#...",
        "...#...",
        ".......",
    ])
    sub = pheromone.suboptimal_path(grid, (3, 0), (3, 6))
    assert sub.ok
    assert sub.vertices == [(3, 0), (3, 2), (1, 3), (3, 6)]  # up: 2 obstacle cells, down: 4
    assert sub.breakpoints == [(3, 3)]
    expect = 2 + np.hypot(2, 1) + np.hypot(2, 3)
    assert sub.length == pytest.approx(expect)
    d = step_matrix(grid, False)
    tau, info = pheromone.initial_pheromone(grid, d, (3, 0), (3, 6), 20.0)
    assert info["init_mode"] == "suboptimal" and not info["init_fallback"]
    assert np.all(tau[~np.isfinite(d)] == 0) and np.all(tau[np.isfinite(d)] > 0)
    # higher pheromone near the sub-optimal path than far from it
    assert tau[grid.index((1, 3)), 3] > tau[grid.index((6, 3)), 3]


def test_line_cells():
    assert line_cells((0, 0), (0, 3)) == [(0, 0), (0, 1), (0, 2), (0, 3)]
    assert line_cells((0, 0), (2, 2)) == [(0, 0), (1, 1), (2, 2)]
    cells = line_cells((0, 0), (1, 4))
    assert cells[0] == (0, 0) and cells[-1] == (1, 4) and len(cells) == 5
    assert all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1 for a, b in zip(cells, cells[1:], strict=False))
    assert line_cells((2, 2), (2, 2)) == [(2, 2)]
    grid = grid_from(["...", ".#.", "..."])
    assert pheromone.line_is_clear(grid, (0, 0), (0, 2)) and not pheromone.line_is_clear(grid, (1, 0), (1, 2))


def test_initial_pheromone_clear_line_and_fallback(monkeypatch):
    grid = GridMap(np.zeros((5, 5), dtype=bool))
    d = step_matrix(grid, False)
    tau, info = pheromone.initial_pheromone(grid, d, (0, 0), (4, 4), 20.0)
    assert info["init_mode"] == "line"
    assert tau[0, 4] == pytest.approx(20.0)  # on the line: d_si + d_ij + d_je = d_se
    assert not pheromone.suboptimal_path(grid_from(["...", ".#.", "..."]), (1, 0), (1, 2), max_breaks=0).ok
    fail = pheromone.SubOptimalPath([(0, 0)], np.inf, False, "test failure")
    monkeypatch.setattr(pheromone, "suboptimal_path", lambda *a, **k: fail)
    grid = grid_from(["...", ".#.", "..."])
    r = plan(grid, (1, 0), (1, 2), planner="aco-improved", seed=0, **FAST)
    assert r.success and r.stats["init_fallback"] is True and r.stats["init_mode"] == "fallback"
    assert r.stats["init_fallback_reason"] == "test failure"


def test_improved_reaches_the_optimum_on_the_default_map():
    grid = default_map()
    s, e = default_task(grid)
    opt = plan(grid, s, e, planner="astar").length
    lengths = [plan(grid, s, e, planner="aco-improved", seed=k).length for k in range(5)]
    assert np.mean(lengths) <= opt * 1.01


def test_backtracking_ants_never_get_stuck_on_a_reachable_goal():
    grid = grid_from([
        "..........",
        ".########.",
        ".#......#.",
        ".#.####.#.",
        ".#.#..#.#.",
        ".#.#.##.#.",
        ".#.#....#.",
        ".#.######.",
        ".#........",
        ".#########",
    ])
    start, goal = (0, 0), (4, 4)
    r = plan(grid, start, goal, planner="aco-improved", seed=2, backtrack=True, **FAST)
    assert r.stats["stuck_total"] == 0 and r.history["arrivals"].sum() == 36
    check_result(grid, start, goal, r)
    plain = plan(grid, start, goal, planner="aco-improved", seed=2, **FAST)
    assert plain.stats["backtracks_total"] == 0
