"""Parametric warehouse layouts in the family of the MAPF benchmark's ``warehouse-W-H-...`` maps.

The MAPF benchmark (Stern et al., SoCS 2019; movingai.com/benchmarks/mapf.html) has warehouse maps
drawn as a block of shelves with one-or-two-cell aisles and open work areas at both ends. This
generator draws that family from its parameters (in cells)::

    border | end area | shelf . aisle . shelf . aisle ... shelf | end area | border

* ``shelf_rows`` x ``shelf_cols`` shelves, each ``shelf_depth`` rows tall and ``shelf_length`` columns long;
* ``aisle`` free cells between neighbouring shelves, both ways, and above the top and below the bottom row;
* ``end_width`` free columns at the left and right ends (the stations where goods are picked);
* ``border`` blocked cells around the whole map (0: none; MovingAI maps are closed at their edges anyway).

``warehouse(...)`` returns a :class:`GridMap` named ``warehouse-...`` from its parameters
(:func:`warehouse_name`); every free cell is connected (the aisles form a grid). ``parse_warehouse``
reads the ``--warehouse`` text ``key=value,...`` of ``agv-aco evaluate``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from agv_aco.core.grid import GridMap
from agv_aco.specs import parse_options
from agv_aco.validate import Int, check_fields, option

#: the largest side a generated warehouse may have (cells)
MAX_SIDE = 4096


@dataclass(frozen=True)
class WarehouseLayout:
    """The parameters of a warehouse layout (cells); see the module docstring."""

    shelf_length: int = option(5, Int(1, 1000), "columns of one shelf")
    shelf_depth: int = option(1, Int(1, 100), "rows of one shelf")
    shelf_rows: int = option(4, Int(1, 1000), "rows of shelves")
    shelf_cols: int = option(3, Int(1, 1000), "columns of shelves")
    aisle: int = option(1, Int(1, 100), "free cells between shelves (and above and below the block)")
    end_width: int = option(3, Int(0, 1000), "free columns at the left and right ends")
    border: int = option(0, Int(0, 100), "blocked cells around the map")

    def __post_init__(self) -> None:
        check_fields(self)
        h, w = self.shape
        if max(h, w) > MAX_SIDE:
            raise ValueError(f"warehouse of {h}x{w} cells: a side is more than {MAX_SIDE}; use fewer or smaller shelves")

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) in cells."""
        h = 2 * self.border + self.shelf_rows * self.shelf_depth + (self.shelf_rows + 1) * self.aisle
        w = (2 * self.border + 2 * self.end_width + self.shelf_cols * self.shelf_length
             + (self.shelf_cols - 1) * self.aisle)
        return h, w


def warehouse_name(layout: WarehouseLayout) -> str:
    """``warehouse-L-D-R-C-A-E-B``: shelf length, depth, rows, columns, aisle, end width, border."""
    p = layout
    return (f"warehouse-{p.shelf_length}-{p.shelf_depth}-{p.shelf_rows}-{p.shelf_cols}-{p.aisle}-"
            f"{p.end_width}-{p.border}")


def warehouse_layout(**params: Any) -> WarehouseLayout:
    """A checked :class:`WarehouseLayout` from keyword parameters (an unknown key is a ValueError naming it)."""
    known = {f.name for f in fields(WarehouseLayout)}
    bad = sorted(set(params) - known)
    if bad:
        raise ValueError(f"warehouse has no parameter {bad[0]!r}; parameters: {', '.join(sorted(known))}")
    return replace(WarehouseLayout(), **params)


def warehouse(shelf_length: int = 5, shelf_depth: int = 1, shelf_rows: int = 4, shelf_cols: int = 3,
              aisle: int = 1, end_width: int = 3, border: int = 0, cell_size: float = 1.0) -> GridMap:
    """A warehouse map of ``shelf_rows x shelf_cols`` shelves with aisles and open ends (module docstring)."""
    p = WarehouseLayout(shelf_length, shelf_depth, shelf_rows, shelf_cols, aisle, end_width, border)
    h, w = p.shape
    occ = np.zeros((h, w), dtype=bool)
    if p.border:
        occ[: p.border, :] = occ[-p.border:, :] = True
        occ[:, : p.border] = occ[:, -p.border:] = True
    for i in range(p.shelf_rows):
        r0 = p.border + p.aisle + i * (p.shelf_depth + p.aisle)
        for j in range(p.shelf_cols):
            c0 = p.border + p.end_width + j * (p.shelf_length + p.aisle)
            occ[r0: r0 + p.shelf_depth, c0: c0 + p.shelf_length] = True
    return GridMap(occ, cell_size, warehouse_name(p))


def parse_warehouse(text: str) -> WarehouseLayout:
    """``"shelf_rows=6,shelf_cols=4,aisle=2"`` -> a layout (the other parameters at their defaults)."""
    given = parse_options([t for t in str(text).split(",") if t.strip()], "a warehouse parameter (KEY=VALUE)")
    params: dict[str, Any] = {}
    for key, value in given.items():
        try:
            params[key] = int(value)
        except ValueError:
            raise ValueError(f"parameter {key}: expected an integer, got {value!r}") from None
    return warehouse_layout(**params)


def layout_params(layout: WarehouseLayout) -> dict[str, int]:
    """The parameters as a plain dict (for manifests and maps/README.md)."""
    return asdict(layout)
