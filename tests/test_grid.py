import numpy as np
import pytest

from agv_aco.core.grid import DIAGONAL, DIRECTION_OFFSETS, GridMap, direction_label


def test_serial_numbering_matches_eq1_on_square_map():
    g = GridMap(np.zeros((5, 5), bool))
    for s in range(1, 26):
        x, y = g.centre_of_serial(s)
        # eq. 1 as printed, m = 5
        assert x == pytest.approx((s - 1) % 5 + 0.5)
        assert y == pytest.approx(5 + 0.5 - np.ceil(s / 5))
        cell = g.cell_of_serial(s)
        assert g.serial(cell) == s
        assert g.centre(cell) == pytest.approx((x, y))
        assert g.cell_at(x, y) == cell


def test_numbering_is_left_to_right_top_to_bottom_on_rectangular_map():
    g = GridMap(np.zeros((3, 4), bool), cell_size=2.0)
    assert g.serial((0, 0)) == 1 and g.serial((0, 3)) == 4 and g.serial((1, 0)) == 5 and g.serial((2, 3)) == 12
    assert g.centre((0, 0)) == (1.0, 5.0)  # top-left cell, origin at the lower-left corner
    assert g.centre((2, 3)) == (7.0, 1.0)
    assert g.centre_of_serial(12) == (7.0, 1.0)


def test_direction_labels_odd_are_diagonal_so_eq11_holds():
    for k, (dr, dc) in enumerate(DIRECTION_OFFSETS):
        label = k + 1
        assert direction_label(int(dr), int(dc)) == label
        assert DIAGONAL[k] == (label % 2 == 1) == (dr != 0 and dc != 0)
    g = GridMap(np.zeros((3, 3), bool))
    assert g.neighbour((1, 1), 1) == (0, 0)  # top-left
    assert g.neighbour((1, 1), 4) == (1, 2)  # right
    assert g.neighbour((1, 1), 8) == (1, 0)  # left


def test_grid_is_immutable_and_validates():
    occ = np.zeros((2, 2), bool)
    g = GridMap(occ)
    occ[0, 0] = True
    assert not g.occupancy[0, 0]  # copied
    with pytest.raises(ValueError):
        g.occupancy[0, 0] = True
    with pytest.raises(ValueError, match="cell_size"):
        GridMap(np.zeros((2, 2)), cell_size=0)
    with pytest.raises(ValueError, match="2-D"):
        GridMap(np.zeros(3))
    with pytest.raises(ValueError, match="only 0"):
        GridMap(np.full((2, 2), 2))


def test_check_cell_names_the_cell():
    g = GridMap(np.array([[0, 1], [0, 0]]))
    assert g.check_cell((1, 1), "goal") == (1, 1)
    with pytest.raises(ValueError, match=r"start \(5, 0\) is off the map"):
        g.check_cell((5, 0), "start")
    with pytest.raises(ValueError, match=r"goal \(0, 1\) is on an obstacle"):
        g.check_cell((0, 1), "goal")
    with pytest.raises(ValueError, match="pair of integers"):
        g.check_cell("a", "start")
    with pytest.raises(ValueError, match="serial number"):
        g.cell_of_serial(5)
