"""Simplicial-cell pruning keeps the optimum, never removes the start or goal, and peels dead-end corridors."""

from __future__ import annotations

import heapq

import numpy as np
import pytest
from helpers import MOVINGAI, grid_from
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.core.pruning import pruned_moves, simplicial_prune
from agv_aco.maps import default_task, random_map
from agv_aco.maps.io import load_map
from agv_aco.planners import plan


def dijkstra(d: np.ndarray, nb: np.ndarray, s: int, e: int) -> float:
    """Shortest length from s to e over the finite entries of d (a plain heap search, not the planners' code)."""
    best = {s: 0.0}
    heap = [(0.0, s)]
    while heap:
        g, u = heapq.heappop(heap)
        if u == e:
            return g
        if g > best[u]:
            continue
        for k in range(8):
            if np.isfinite(d[u, k]):
                v, ng = int(nb[u, k]), g + float(d[u, k])
                if ng < best.get(v, np.inf) - 1e-12:
                    best[v] = ng
                    heapq.heappush(heap, (ng, v))
    return np.inf


@settings(deadline=None, max_examples=60)
@given(h=st.integers(2, 16), w=st.integers(2, 16), density=st.floats(0.0, 0.45), seed=st.integers(0, 10_000),
       cc=st.booleans(), dead=st.sampled_from(["none", "single"]))
def test_pruning_keeps_the_optimum_and_the_endpoints(h, w, density, seed, cc, dead):
    rng = np.random.default_rng(seed)
    occ = rng.random((h, w)) < density
    cells = np.argwhere(~occ)
    if len(cells) < 2:
        return
    a, b = rng.choice(len(cells), 2, replace=False)
    grid = grid_from(["".join("#" if x else "." for x in row) for row in occ])
    s, e = grid.index(tuple(cells[a])), grid.index(tuple(cells[b]))
    nb = neighbour_table(grid)
    removed = simplicial_prune(move_matrix(grid, cc, "none", e), nb, s, e)
    assert not removed[s] and not removed[e]
    assert not removed[occ.ravel()].any()  # obstacles are not reported
    d = move_matrix(grid, cc, dead, e)
    dp = pruned_moves(d, nb, removed)
    assert np.all(np.isinf(dp) | (dp == d))  # only removes moves
    assert dijkstra(dp, nb, s, e) == pytest.approx(dijkstra(d, nb, s, e))


def test_dead_end_corridors_of_width_one_and_two_are_peeled():
    grid = grid_from(["........",
                      "........",
                      "##..##.#",
                      "##..##.#",
                      "##..##.#"])
    s, e = grid.index((0, 0)), grid.index((0, 7))
    nb = neighbour_table(grid)
    d0 = move_matrix(grid, False, "none", e)
    removed = simplicial_prune(d0, nb, s, e)
    stub2 = [(r, c) for r in (2, 3, 4) for c in (2, 3)]  # width 2, leads nowhere
    stub1 = [(r, 6) for r in (2, 3, 4)]  # width 1
    assert all(removed[grid.index(c)] for c in stub2 + stub1)
    assert not removed[s] and not removed[e]
    assert dijkstra(pruned_moves(d0, nb, removed), nb, s, e) == pytest.approx(7.0)
    maze = load_map(MOVINGAI / "maps" / "maze-32-32-2.map")
    free = np.argwhere(~maze.occupancy)
    s, e = maze.index(tuple(free[0])), maze.index(tuple(free[-1]))
    d0 = move_matrix(maze, False, "none", e)
    removed = simplicial_prune(d0, neighbour_table(maze), s, e)
    assert removed.sum() > 0.3 * np.isfinite(d0).any(axis=1).sum()  # a maze is mostly dead ends
    d = pruned_moves(d0, neighbour_table(maze), removed)
    assert dijkstra(d, neighbour_table(maze), s, e) == pytest.approx(dijkstra(d0, neighbour_table(maze), s, e))


def test_aco_plus_reports_pruning_and_bounding_and_both_switch_off():
    grid = random_map(40, 40, 0.25, seed=3)
    s, e = default_task(grid)
    on = plan(grid, s, e, planner="aco-plus", seed=2, iterations=15)
    off = plan(grid, s, e, planner="aco-plus", seed=2, iterations=15, prune=False, bound=0.0)
    assert on.stats["pruned_cells"] > 0 and on.stats["bounded_total"] == 0  # bound is off by default
    assert off.stats["pruned_cells"] == 0 and off.stats["bounded_total"] == 0
    bounded = plan(grid, s, e, planner="aco-plus", seed=2, iterations=15, bound=1.05)
    assert bounded.stats["bounded_total"] > 0
    opt = plan(grid, s, e, planner="astar").length
    assert min(on.length, off.length, bounded.length) >= opt - 1e-9
    with pytest.raises(ValueError, match="bound"):
        plan(grid, s, e, planner="aco-plus", seed=0, bound=-1.0)
