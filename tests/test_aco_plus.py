"""aco-plus: every path valid under its rules, never shorter than A*, replayable; options, ablation, local search."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import grid_from
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from test_aco import check_result

from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.maps import default_map, default_task, random_map
from agv_aco.planners import plan, planner_info
from agv_aco.planners.aco.config import AcoConfig
from agv_aco.planners.aco.local_search import improve_path
from agv_aco.planners.aco.plus import PLUS, PLUS_ABLATION, PlusConfig, greedy_local_search

FAST = {"ants": 6, "iterations": 8}


@settings(deadline=None, max_examples=30)
@given(h=st.integers(3, 14), w=st.integers(3, 14), density=st.floats(0.0, 0.4), map_seed=st.integers(0, 10_000),
       seed=st.integers(0, 2**31), variant=st.sampled_from(sorted(PLUS_ABLATION)),
       deposit=st.sampled_from(["schedule", "iteration-best", "global-best"]), radius=st.integers(0, 3),
       dead=st.sampled_from(["none", "single", "fixpoint"]), cc=st.booleans())
def test_paths_valid_connected_free_and_never_shorter_than_astar(h, w, density, map_seed, seed, variant, deposit,
                                                                  radius, dead, cc):
    try:
        grid = random_map(h, w, density, seed=map_seed, max_tries=50)
    except ValueError:
        assume(False)
    start, goal = default_task(grid)
    opts = {**PLUS_ABLATION[variant], "deposit": deposit, "dead_corners": dead, "corner_cutting": cc, **FAST}
    if "local_search" not in PLUS_ABLATION[variant]:
        opts["local_search"] = radius
    r = plan(grid, start, goal, planner="aco-plus", seed=seed, **opts)
    if r.success:
        check_result(grid, start, goal, r)  # rules, connected, free cells, no cell twice, length, >= A*
    else:
        assert r.reason and r.path == []
        if opts.get("backtrack", True) and r.stats.get("stuck_total", 0) == 0:
            pytest.fail("a backtracking colony may only fail on an unreachable goal")


def test_same_seed_same_result_and_seeds_differ():
    grid = random_map(40, 40, 0.25, seed=3)
    s, e = default_task(grid)
    a = plan(grid, s, e, planner="aco-plus", seed=11, iterations=20)
    b = plan(grid, s, e, planner="aco-plus", seed=11, iterations=20)
    assert a.path == b.path
    for key in a.history:
        if key != "elapsed_s":
            np.testing.assert_array_equal(a.history[key], b.history[key])
    runs = [plan(grid, s, e, planner="aco-plus", seed=k, iterations=20, local_search=0) for k in range(4)]
    assert len({tuple(r.history["mean_length"].round(9)) for r in runs}) > 1


def test_defaults_find_near_optimal_paths_on_a_64_map_and_the_default_map():
    grid = random_map(64, 64, 0.2, seed=77)
    s, e = default_task(grid)
    r = plan(grid, s, e, planner="aco-plus", seed=0)
    check_result(grid, s, e, r)
    assert r.length <= 1.05 * plan(grid, s, e, planner="astar").length
    g = default_map()
    s, e = default_task(g)
    r = plan(g, s, e, planner="aco-plus", seed=0, iterations=20)
    check_result(g, s, e, r)
    assert r.length == pytest.approx(plan(g, s, e, planner="astar").length)


def test_backtracking_colony_solves_a_maze_with_dead_ends():
    grid = grid_from(["....#.....",
                      "###.#.###.",
                      "....#...#.",
                      ".######.#.",
                      "........#.",
                      "#######.#.",
                      ".........."])
    s, e = (0, 0), (0, 9)
    r = plan(grid, s, e, planner="aco-plus", seed=1, **FAST)
    check_result(grid, s, e, r)
    assert r.stats["stuck_total"] == 0
    assert r.length == pytest.approx(plan(grid, s, e, planner="astar").length)


def test_config_is_an_aco_config_with_validated_options():
    assert isinstance(PLUS, AcoConfig) and isinstance(PLUS, PlusConfig)
    info = planner_info("aco-plus")
    assert info.config == PLUS and info.defaults["local_search"] == 3
    for bad, name in [({"local_search": -1}, "local_search"), ({"deposit": "best"}, "deposit"),
                      ({"gb_every": 0}, "gb_every"), ({"restart_after": 1.5}, "restart_after")]:
        with pytest.raises(ValueError, match=name):
            plan(default_map(), (0, 0), (19, 19), planner="aco-plus", seed=0, **bad)
    with pytest.raises(ValueError, match="deposit"):
        dataclasses.replace(PLUS, deposit="nope")
    assert info.parse({"local_search": "3", "deposit": "global-best"}) == {"local_search": 3, "deposit": "global-best"}


def test_improve_path_never_lengthens_and_reaches_the_optimum_with_a_wide_corridor():
    grid = random_map(30, 30, 0.25, seed=5)
    s, e = default_task(grid)
    si, ei = grid.index(s), grid.index(e)
    d = move_matrix(grid, False, "none", ei)
    nb = neighbour_table(grid)
    greedy, after = greedy_local_search(grid, s, e, dataclasses.replace(PLUS, dead_corners="none"))
    opt = plan(grid, s, e, planner="astar").length
    assert opt - 1e-9 <= after <= greedy + 1e-9
    basic = plan(grid, s, e, planner="aco-basic", seed=0, corner_cutting=False, **FAST)
    assume_path = basic.path if basic.success else None
    if assume_path is None:
        return
    path = np.array([grid.index(c) for c in assume_path], dtype=np.int64)
    n = grid.n_cells
    out, odirs = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int8)
    length, m, _, _ = improve_path(d, nb, grid.width, path, len(path), basic.length, 30, 4, np.zeros(n, dtype=np.int64),
                                   1, np.zeros(n), np.zeros(n, dtype=np.int64), out, odirs)
    assert length == pytest.approx(opt)
    assert out[0] == si and out[m - 1] == ei


def test_paper_planners_untouched_by_plus_options():
    info = planner_info("aco-improved")
    assert not hasattr(info.config, "local_search") and info.config.heuristic == "repaired"
    with pytest.raises(ValueError, match="local_search"):
        plan(default_map(), (0, 0), (19, 19), planner="aco-improved", seed=0, local_search=2)
