"""The paper's grid map: occupancy, serial numbering (eq. 1), cell centres and the eight directions.

Cells are ``(row, col)`` tuples with row 0 the top row (numpy and MovingAI's y). The paper's serial
number is ``S = row * W + col + 1`` (1..H*W, left to right, top to bottom) and its coordinates put
the origin at the map's lower-left corner with y up: ``x = (col + 0.5) * l``, ``y = (H - row - 0.5) * l``.

Direction labels 1..8 run clockwise from the top-left neighbour::

    1 2 3        1 top-left   2 top     3 top-right
    8 i 4        4 right      5 bottom-right
    7 6 5        6 bottom     7 bottom-left   8 left

so the odd labels are the diagonals and eq. 11 holds as printed (step l for even labels, sqrt(2)*l
for odd ones). The paper's text numbers them differently, which contradicts its own eq. 11.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from math import ceil, sqrt
from typing import Any

import numpy as np

from agv_aco.validate import check_cell, check_real

Cell = tuple[int, int]

#: (d_row, d_col) of direction label k at index k - 1 (clockwise from top-left).
DIRECTION_OFFSETS: np.ndarray = np.array(
    [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)], dtype=np.int64
)
DIRECTION_NAMES: tuple[str, ...] = (
    "top-left", "top", "top-right", "right", "bottom-right", "bottom", "bottom-left", "left",
)
#: row and column offsets of direction index k as contiguous arrays (what the numba kernels take)
DIRECTION_ROWS: np.ndarray = DIRECTION_OFFSETS[:, 0].copy()
DIRECTION_COLS: np.ndarray = DIRECTION_OFFSETS[:, 1].copy()
#: True where direction index k (label k + 1) is a diagonal step.
DIAGONAL: np.ndarray = np.array([True, False] * 4)
SQRT2 = sqrt(2.0)


def direction_label(d_row: int, d_col: int) -> int:
    """Label 1..8 of the step ``(d_row, d_col)`` between two 8-neighbours."""
    for k, (dr, dc) in enumerate(DIRECTION_OFFSETS):
        if dr == d_row and dc == d_col:
            return k + 1
    raise ValueError(f"({d_row}, {d_col}) is not a step to one of the 8 neighbours")


@dataclass(frozen=True, eq=False)
class GridMap:
    """An immutable H x W occupancy grid (True = obstacle) with cell width ``cell_size``.

    ``origin`` ``(x, y, yaw)`` places the map in a world frame (a ROS map's origin: the lower-left corner
    of the lower-left cell, in metres and radians); it moves poses (:mod:`agv_aco.core.poses`), not cells.
    """

    occupancy: np.ndarray
    cell_size: float = 1.0
    name: str = ""
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"occupancy must be a non-empty 2-D array, got shape {occ.shape}")
        if occ.dtype != bool:
            if occ.dtype == object or not np.isin(occ, (0, 1)).all():
                raise ValueError("occupancy must be boolean or contain only 0 (free) and 1 (obstacle)")
            occ = occ.astype(bool)
        occ = np.array(occ, dtype=bool, copy=True)
        occ.setflags(write=False)
        object.__setattr__(self, "occupancy", occ)
        object.__setattr__(self, "cell_size", check_real("cell_size", self.cell_size, 1e-6, 1e6))
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")
        if len(tuple(self.origin)) != 3:
            raise ValueError(f"origin must be (x, y, yaw), got {self.origin!r}")
        object.__setattr__(self, "origin", tuple(check_real(f"origin[{i}]", v) for i, v in enumerate(self.origin)))

    def cached(self, key: tuple, make: Callable[[], Any]) -> Any:
        """A value derived from this (immutable) map, made once per ``key`` (move matrices, neighbour tables)."""
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    # --- shape -------------------------------------------------------------------------------
    @property
    def height(self) -> int:
        return int(self.occupancy.shape[0])

    @property
    def width(self) -> int:
        return int(self.occupancy.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width

    @property
    def n_cells(self) -> int:
        return self.height * self.width

    def __repr__(self) -> str:
        blocked = int(self.occupancy.sum())
        label = f" {self.name!r}" if self.name else ""
        return f"GridMap{label}({self.height}x{self.width}, {blocked} blocked, cell_size={self.cell_size})"

    # --- cells -------------------------------------------------------------------------------
    def in_bounds(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < self.height and 0 <= c < self.width

    def is_free(self, cell: Cell) -> bool:
        """True when ``cell`` is on the map and not an obstacle."""
        return self.in_bounds(cell) and not bool(self.occupancy[cell[0], cell[1]])

    def free_cells(self) -> list[Cell]:
        return [(int(r), int(c)) for r, c in zip(*np.nonzero(~self.occupancy), strict=True)]

    def check_cell(self, cell: Cell, what: str = "cell") -> Cell:
        """Return ``cell`` as an int tuple, or raise ValueError naming it if not a pair of integers, off the map or blocked."""
        r, c = check_cell(what, cell)
        if not self.in_bounds((r, c)):
            raise ValueError(
                f"{what} {(r, c)} is off the map: rows 0..{self.height - 1}, cols 0..{self.width - 1}"
            )
        if self.occupancy[r, c]:
            raise ValueError(f"{what} {(r, c)} is on an obstacle cell")
        return r, c

    # --- numbering (eq. 1) -------------------------------------------------------------------
    def index(self, cell: Cell) -> int:
        """0-based flat index ``row * W + col`` (the serial number minus one)."""
        return int(cell[0]) * self.width + int(cell[1])

    def cell(self, index: int) -> Cell:
        """Cell of a 0-based flat index."""
        return divmod(int(index), self.width)

    def serial(self, cell: Cell) -> int:
        """The paper's serial number S (1-based, left to right, top to bottom)."""
        if not self.in_bounds(cell):
            raise ValueError(f"cell {tuple(cell)} is off the map")
        return self.index(cell) + 1

    def cell_of_serial(self, s: int) -> Cell:
        if not 1 <= s <= self.n_cells:
            raise ValueError(f"serial number must be in 1..{self.n_cells}, got {s}")
        return self.cell(s - 1)

    def centre_of_serial(self, s: int) -> tuple[float, float]:
        """Eq. 1 generalised to H x W and cell width l: the centre (x, y) of cell S."""
        if not 1 <= s <= self.n_cells:
            raise ValueError(f"serial number must be in 1..{self.n_cells}, got {s}")
        w, h, l = self.width, self.height, self.cell_size
        return ((s - 1) % w + 0.5) * l, (h + 0.5 - ceil(s / w)) * l

    def centre(self, cell: Cell) -> tuple[float, float]:
        """Centre (x, y) of a cell in the paper's frame (origin lower-left, y up)."""
        r, c = cell
        return (c + 0.5) * self.cell_size, (self.height - r - 0.5) * self.cell_size

    def cell_at(self, x: float, y: float) -> Cell:
        """The cell containing the point (x, y) of the paper's frame (may be off the map)."""
        return int(self.height - 1 - np.floor(y / self.cell_size)), int(np.floor(x / self.cell_size))

    def centres(self, path: list[Cell]) -> np.ndarray:
        """(N, 2) array of the centres of ``path``'s cells."""
        if len(path) == 0:
            return np.zeros((0, 2))
        p = np.asarray(path, dtype=float)
        return np.column_stack(((p[:, 1] + 0.5) * self.cell_size, (self.height - p[:, 0] - 0.5) * self.cell_size))

    def neighbour(self, cell: Cell, label: int) -> Cell:
        """The neighbour of ``cell`` in direction ``label`` (1..8); may be off the map."""
        if not 1 <= label <= 8:
            raise ValueError(f"direction label must be in 1..8, got {label}")
        dr, dc = DIRECTION_OFFSETS[label - 1]
        return int(cell[0] + dr), int(cell[1] + dc)

    def with_occupancy(self, occupancy: np.ndarray, name: str | None = None) -> GridMap:
        return GridMap(occupancy, self.cell_size, self.name if name is None else name, self.origin)
