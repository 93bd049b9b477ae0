"""Warehouse layouts (issue 14): the parametric generator, the maps in maps/, and evaluate --warehouse."""

from __future__ import annotations

import re

import numpy as np
import pytest
from helpers import ROOT

from agv_aco.core.connectivity import largest_region
from agv_aco.maps import load_map, parse_warehouse, warehouse, warehouse_layout
from envs.eval.cases import warehouse_cases

#: the generated maps in maps/ and their parameters (maps/README.md lists the same)
MAPS = {
    "warehouse-5-1-4-3-1-3-0.map": {},
    "warehouse-10-2-8-4-2-4-1.map": {"shelf_length": 10, "shelf_depth": 2, "shelf_rows": 8, "shelf_cols": 4,
                                     "aisle": 2, "end_width": 4, "border": 1},
    "warehouse-10-1-20-5-1-6-0.map": {"shelf_length": 10, "shelf_depth": 1, "shelf_rows": 20, "shelf_cols": 5,
                                      "aisle": 1, "end_width": 6, "border": 0},
}


def test_layout_geometry():
    g = warehouse(shelf_length=4, shelf_depth=2, shelf_rows=3, shelf_cols=2, aisle=1, end_width=2, border=1)
    # height: 2 border + 3 x 2 shelf + 4 x 1 aisle; width: 2 border + 2 x 2 ends + 2 x 4 shelf + 1 aisle
    assert g.shape == (12, 15) and g.name == "warehouse-4-2-3-2-1-2-1"
    occ = g.occupancy
    assert occ[0].all() and occ[-1].all() and occ[:, 0].all() and occ[:, -1].all()
    assert occ[2:4, 3:7].all()  # the first shelf
    assert not occ[1, 1:-1].any() and not occ[1:-1, 1:3].any()  # the top aisle and the left end are free
    assert int(occ[1:-1, 1:-1].sum()) == 3 * 2 * 2 * 4  # every shelf cell, nothing else inside the border
    free = ~occ
    assert (largest_region(g) == free).all()  # the aisles connect every free cell


@pytest.mark.parametrize("bad, message", [
    ({"shelf_rows": 0}, "shelf_rows"), ({"aisle": 1.5}, "aisle"), ({"shelves": 3}, "no parameter 'shelves'"),
    ({"shelf_cols": 1000, "shelf_length": 1000}, "more than"),
])
def test_bad_parameters_are_named(bad, message):
    with pytest.raises(ValueError, match=message):
        warehouse_layout(**bad)


def test_parse_warehouse():
    assert parse_warehouse("shelf_rows=6, aisle=2") == warehouse_layout(shelf_rows=6, aisle=2)
    for text, message in [("shelf_rows", "KEY=VALUE"), ("aisle=1,aisle=2", "twice"), ("aisle=x", "integer")]:
        with pytest.raises(ValueError, match=message):
            parse_warehouse(text)


@pytest.mark.parametrize("name", sorted(MAPS))
def test_the_generated_maps_in_maps_are_the_generator_s(name):
    g = load_map(ROOT / "maps" / name)
    want = warehouse(**MAPS[name])
    assert np.array_equal(g.occupancy, want.occupancy) and f"{want.name}.map" == name
    readme = (ROOT / "maps" / "README.md").read_text()
    assert re.search(rf"`{re.escape(name)}`", readme)


def test_warehouse_cases_with_tasks():
    (corner,) = warehouse_cases(["shelf_rows=3,shelf_cols=2"])
    assert corner.task == "corners" and corner.source["generator"]["warehouse"]["shelf_rows"] == 3
    four = warehouse_cases(["shelf_rows=3,shelf_cols=2"], tasks=4, seed=1)
    assert len({(c.start, c.goal) for c in four}) == 4 and [c.task for c in four] == [f"random:{k}" for k in range(4)]
    with pytest.raises(ValueError, match="--warehouse 'bogus=1'"):
        warehouse_cases(["bogus=1"])
