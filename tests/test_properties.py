"""Property tests on random maps: the reference planners' invariants and the move rules' guarantees.

A* and Dijkstra share one search kernel, so agreeing with each other proves little; both are also
compared with the plain-Python Dijkstra of tests/helpers.py, which shares no code with agv_aco.
"""

import math

import numpy as np
from helpers import plain_shortest_length
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_aco import GridMap, is_valid_path, plan
from agv_aco.core.metrics import path_problems
from agv_aco.core.moves import _prune_dead_corners, move_matrix, neighbour_table


@st.composite
def map_and_task(draw, max_side=14):
    h = draw(st.integers(2, max_side))
    w = draw(st.integers(2, max_side))
    density = draw(st.floats(0.0, 0.45))
    seed = draw(st.integers(0, 2**31 - 1))
    occ = np.random.default_rng(seed).random((h, w)) < density
    free = np.argwhere(~occ)
    if len(free) < 2:
        occ[0, 0] = occ[h - 1, w - 1] = False
        free = np.argwhere(~occ)
    i = draw(st.integers(0, len(free) - 1))
    j = draw(st.integers(0, len(free) - 1).filter(lambda k: k != i))
    return GridMap(occ), tuple(int(v) for v in free[i]), tuple(int(v) for v in free[j])


SETTINGS = settings(max_examples=150, deadline=None)


@SETTINGS
@given(map_and_task())
def test_astar_and_dijkstra_equal_the_plain_search_and_paths_obey_rules(task):
    """Both reference planners find the plain search's optimum (or none when it finds none), on valid paths."""
    grid, start, goal = task
    blocked = grid.occupancy.tolist()
    for cc in (False, True):
        a = plan(grid, start, goal, corner_cutting=cc)
        d = plan(grid, start, goal, planner="dijkstra", corner_cutting=cc)
        expected = plain_shortest_length(blocked, start, goal, corner_cutting=cc)
        assert a.success == d.success == math.isfinite(expected)
        if a.success:
            assert math.isclose(a.length, expected, abs_tol=1e-9)
            assert math.isclose(a.length, d.length, abs_tol=1e-9)
            for r in (a, d):
                assert is_valid_path(grid, r.path, start, goal, corner_cutting=cc)
                steps = zip(r.path, r.path[1:], strict=False)
                assert math.isclose(r.length, sum(math.dist(p, q) for p, q in steps), abs_tol=1e-9)


@SETTINGS
@given(map_and_task())
def test_dead_corner_pruning_never_changes_the_optimum(task):
    grid, start, goal = task
    base = plan(grid, start, goal)
    for mode in ("single", "fixpoint"):
        pruned = plan(grid, start, goal, dead_corners=mode)
        assert pruned.success == base.success
        if base.success:
            assert math.isclose(pruned.length, base.length, abs_tol=1e-9)
            moves = move_matrix(grid, dead_corners=mode, goal=grid.index(goal))
            assert path_problems(grid, pruned.path, moves=moves) == []


@SETTINGS
@given(map_and_task())
def test_corner_cutting_is_never_longer(task):
    grid, start, goal = task
    safe = plan(grid, start, goal)
    cut = plan(grid, start, goal, corner_cutting=True)
    if safe.success:
        assert cut.success and cut.length <= safe.length + 1e-9


@settings(max_examples=60, deadline=None)
@given(map_and_task(max_side=10))
def test_fixpoint_is_a_fixpoint(task):
    """One more pass of the rule over the fixpoint graph removes nothing (no public API runs one pass: private use)."""
    grid, _, goal = task
    fix = move_matrix(grid, dead_corners="fixpoint", goal=grid.index(goal))
    again = _prune_dead_corners(fix, neighbour_table(grid), grid.index(goal), False)
    assert np.array_equal(np.isinf(again), np.isinf(fix))
