import math

import pytest
from helpers import grid_from

from agv_aco.core.metrics import count_turns, is_valid_path, path_clearance, path_length, path_problems


def test_length_and_turns():
    path = [(0, 0), (0, 1), (1, 2), (2, 3), (2, 4), (3, 4)]
    assert path_length(path) == pytest.approx(1 + 2 * math.sqrt(2) + 1 + 1)
    assert path_length(path, cell_size=2.0) == pytest.approx(2 * (3 + 2 * math.sqrt(2)))
    assert count_turns(path) == 3
    assert count_turns([(0, 0), (0, 1), (0, 2)]) == 0
    assert count_turns([(0, 0)]) == 0 and path_length([(0, 0)]) == 0


def test_path_problems_name_each_violation():
    g = grid_from(["...", ".#.", "..."])
    assert path_problems(g, [(0, 0), (0, 1), (0, 2)]) == []
    assert "obstacle" in path_problems(g, [(0, 0), (1, 1)])[0]
    assert "off the map" in path_problems(g, [(0, 0), (-1, 0)])[0]
    assert "not a move to a neighbour" in path_problems(g, [(0, 0), (0, 2)])[0]
    cut = [(0, 1), (1, 2)]
    assert "not allowed" in path_problems(g, cut)[0]
    assert path_problems(g, cut, corner_cutting=True) == []
    assert not is_valid_path(g, [])
    assert not is_valid_path(g, [(0, 0), (0, 1)], goal=(2, 2))


def test_clearance_of_corner_cut_is_zero_and_open_corridor_is_half_a_cell():
    g = grid_from(["...", ".#.", "..."])
    assert path_clearance(g, [(0, 1), (1, 2)], walls=False).minimum == pytest.approx(0.0, abs=1e-9)
    corridor = grid_from(["#####", ".....", "#####"])
    c = path_clearance(corridor, [(1, 0), (1, 1), (1, 2), (1, 3), (1, 4)])
    assert c.minimum == pytest.approx(0.5) and c.mean == pytest.approx(0.5)
    open_map = grid_from(["....."] * 5)
    assert path_clearance(open_map, [(2, 2)]).minimum == pytest.approx(2.5)
    assert math.isinf(path_clearance(open_map, [(2, 2)], walls=False).minimum)
