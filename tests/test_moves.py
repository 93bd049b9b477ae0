import numpy as np
from helpers import grid_from

from agv_aco.core.grid import SQRT2
from agv_aco.core.moves import allowed_labels, count_removed, move_matrix, step_matrix
from agv_aco.planners import plan


def test_step_matrix_eq11_lengths_and_forbidden_grid():
    g = grid_from(["...", ".#.", "..."])
    d = step_matrix(g)
    assert d.shape == (9, 8)
    centre = g.index((1, 1))
    assert np.all(np.isinf(d[centre]))  # an obstacle has no moves
    tl = g.index((0, 0))
    # from the top-left corner: right (label 4) and bottom (label 6) straight; the diagonal to the
    # blocked centre is off, and off-map directions are inf
    assert allowed_labels(g, (0, 0), d) == [4, 6]
    assert d[tl, 3] == 1.0 and d[tl, 5] == 1.0
    # (0,1) -> (1,2) diagonal past the obstacle corner is forbidden; with corner cutting it is allowed
    top = g.index((0, 1))
    assert np.isinf(d[top, 4])
    assert step_matrix(g, corner_cutting=True)[top, 4] == SQRT2


def test_cell_size_scales_steps():
    g = grid_from(["..", ".."]).with_occupancy(np.zeros((2, 2), bool))
    from agv_aco.core.grid import GridMap

    g2 = GridMap(g.occupancy, cell_size=0.5)
    d = step_matrix(g2)
    assert d[0, 3] == 0.5 and d[0, 4] == SQRT2 * 0.5


def test_dead_corner_pocket_is_pruned_but_goal_never_is():
    # the cell (0, 2) is a pocket: its only exit is back down to (1, 2)
    g = grid_from(["##.##", ".....", "....."])
    base = step_matrix(g)
    into_pocket = (g.index((1, 2)), 1)  # label 2 = top
    assert np.isfinite(base[into_pocket])
    pruned = move_matrix(g, dead_corners="single", goal=g.index((2, 4)))
    assert np.isinf(pruned[into_pocket])
    assert count_removed(base, pruned) >= 1
    kept = move_matrix(g, dead_corners="single", goal=g.index((0, 2)))
    assert np.isfinite(kept[into_pocket])


def test_fixpoint_prunes_dead_end_corridor_single_pass_does_not():
    g = grid_from(["#####.#", "#####.#", "......."])
    goal = g.index((2, 0))
    entry = (g.index((2, 5)), 1)  # step up into the corridor of length 2
    single = move_matrix(g, dead_corners="single", goal=goal)
    fix = move_matrix(g, dead_corners="fixpoint", goal=goal)
    assert np.isfinite(single[entry])
    assert np.isinf(fix[entry])
    assert plan(g, (2, 6), (2, 0), dead_corners="fixpoint").length == 6.0
