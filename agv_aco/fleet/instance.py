"""FleetInstance: one multi-agent path finding (MAPF) problem on a grid map, validated, and its three sources.

The move model (Stern et al., "Multi-Agent Pathfinding: Definitions, Variants, and Benchmarks", SoCS 2019):
time is discrete; at each step every agent waits or moves to a neighbouring free cell. ``moves=4`` (the
default, the MAPF benchmark's convention) allows the four straight unit moves; ``moves=8`` adds the
diagonals under the paper's forbidden-grid rule (a diagonal only when both cells beside it are free, from
:func:`agv_aco.core.moves.step_matrix`). Sources: the first K rows of a MovingAI ``.scen`` file
(:meth:`FleetInstance.from_scen`), K seeded random pairs (:func:`random_instance`) and warehouse layouts
with starts and goals on the cells beside shelves (:func:`warehouse_instance`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_aco.core.connectivity import region_labels
from agv_aco.core.grid import DIRECTION_COLS, DIRECTION_ROWS, Cell, GridMap
from agv_aco.core.moves import step_matrix
from agv_aco.maps.io import MapFormatError, load_map, read_lines
from agv_aco.maps.scenarios import read_scenarios, scenario_map_path
from agv_aco.maps.warehouse import WarehouseLayout, layout_params, parse_warehouse, warehouse
from agv_aco.validate import check_int, check_seed, show

#: the most agents a source may draw (an instance is bounded by its free cells)
MAX_AGENTS = 1_000_000


def _neighbour_table(grid: GridMap, moves: int) -> np.ndarray:
    """(H*W, 9) int32: column 0 the cell itself, then its allowed neighbours (clockwise from top), -1 padding."""
    def make() -> np.ndarray:
        d = step_matrix(grid, corner_cutting=False)
        h, w = grid.shape
        nb = np.full((h * w, 9), -1, dtype=np.int32)
        free = ~grid.occupancy.reshape(-1)
        idx = np.arange(h * w, dtype=np.int32)
        nb[free, 0] = idx[free]
        order = [1, 3, 5, 7] if moves == 4 else [1, 2, 3, 4, 5, 6, 7, 0]  # top, right, bottom, left (then diagonals)
        rows, cols = np.divmod(idx, w)
        fill = np.ones(h * w, dtype=np.int32)  # next free column per cell
        for k in order:
            ok = free & np.isfinite(d[:, k])
            target = (rows + DIRECTION_ROWS[k]) * w + cols + DIRECTION_COLS[k]
            cells = idx[ok]
            nb[cells, fill[cells]] = target[ok]
            fill[cells] += 1
        nb.setflags(write=False)
        return nb

    return grid.cached(("fleet-neighbours", moves), make)


def _component_labels(grid: GridMap) -> np.ndarray:
    """Connected-part labels of the cells, for moves=4 and moves=8 alike (diagonals never cut corners)."""
    return grid.cached(("fleet-components",), lambda: region_labels(grid))


def _check_moves(moves: object) -> int:
    if isinstance(moves, bool) or moves not in (4, 8):
        raise ValueError(f"moves must be 4 or 8, got {show(moves)}")
    return int(moves)  # type: ignore[call-overload]


@dataclass(frozen=True)
class FleetInstance:
    """K agents with distinct free starts and distinct free goals, each goal reachable from its start."""

    grid: GridMap
    starts: tuple[Cell, ...]
    goals: tuple[Cell, ...]
    moves: int = 4
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.grid, GridMap):
            raise ValueError(f"grid must be a GridMap, got {show(self.grid)}")
        moves = _check_moves(self.moves)
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {show(self.name)}")
        for what, cells in (("start", self.starts), ("goal", self.goals)):
            if isinstance(cells, (str, bytes)) or not hasattr(cells, "__len__") or not hasattr(cells, "__iter__"):
                raise ValueError(f"{what}s must be a sequence of (row, col) cells, got {show(cells)}")
        k = len(self.starts)
        if k != len(self.goals):
            raise ValueError(f"{k} starts but {len(self.goals)} goals: give one goal per agent")
        if not k:
            raise ValueError("a fleet instance needs at least 1 agent, got 0")
        free = int((~self.grid.occupancy).sum())
        if k > free:
            raise ValueError(f"{k} agents but the map has only {free} free cells")
        starts, goals = self._cells("start", self.starts), self._cells("goal", self.goals)
        for what, cells in (("start", starts), ("goal", goals)):
            seen: dict[Cell, int] = {}
            for i, c in enumerate(cells):
                if c in seen:
                    raise ValueError(f"agent {i} has the same {what} {c} as agent {seen[c]}: {what}s must be distinct")
                seen[c] = i
        label = _component_labels(self.grid)
        w = self.grid.width
        for i, (s, g) in enumerate(zip(starts, goals, strict=True)):
            if label[s[0] * w + s[1]] != label[g[0] * w + g[1]]:
                raise ValueError(f"agent {i}: goal {g} is unreachable from start {s} with moves={moves}")
        object.__setattr__(self, "starts", starts)
        object.__setattr__(self, "goals", goals)
        object.__setattr__(self, "moves", moves)

    def _cells(self, what: str, cells: object) -> tuple[Cell, ...]:
        return tuple(self.grid.check_cell(c, f"agent {i} {what}") for i, c in enumerate(cells))  # type: ignore[attr-defined]

    # --- queries -------------------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return len(self.starts)

    def neighbour_table(self) -> np.ndarray:
        """(H*W, 9) int32 flat indices: column 0 the cell itself (wait), then the allowed moves, -1 padding (all -1 on
        a blocked cell); read-only and cached per (map, moves)."""
        return _neighbour_table(self.grid, self.moves)

    def neighbours(self, cell: Cell) -> list[Cell]:
        """The cells one allowed move from ``cell`` (waiting not included)."""
        r, c = cell
        if not self.grid.is_free((r, c)):
            return []
        row = self.neighbour_table()[self.grid.index((r, c))]
        return [self.grid.cell(int(v)) for v in row[1:] if v >= 0]

    def move_allowed(self, a: Cell, b: Cell) -> bool:
        """True when an agent on free cell ``a`` may be on ``b`` one step later (``a == b`` is a wait)."""
        if not (self.grid.is_free(a) and self.grid.is_free(b)):
            return False
        if tuple(a) == tuple(b):
            return True
        return self.grid.index(b) in self.neighbour_table()[self.grid.index(a), 1:]

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"FleetInstance{label}({self.n_agents} agents on {self.grid!r}, moves={self.moves})"

    # --- sources -------------------------------------------------------------------------------
    @classmethod
    def from_scen(cls, path: str | os.PathLike, agents: int, map_grid: GridMap | None = None, moves: int = 4) -> FleetInstance:
        """The first ``agents`` rows of a MovingAI ``.scen`` file (its map from ``../maps`` unless ``map_grid`` is given)."""
        rows = read_scenarios(path)
        lines = read_lines(path, "scenario file")
        line_of = [n for n, text in enumerate(lines[1:], start=2) if text.strip()]
        if not rows:
            raise MapFormatError(path, None, "no scenario rows")
        k = check_int("agents", agents, 1, MAX_AGENTS)
        if k > len(rows):
            raise ValueError(f"agents={k} but {path} has only {len(rows)} scenario rows")
        if map_grid is None:
            map_path = scenario_map_path(path)
            if not map_path.is_file():
                raise ValueError(f"{path}: its map {rows[0].map!r} is not at {map_path}; pass the map")
            map_grid = load_map(map_path)
        map_name = Path(rows[0].map).name
        for i, row in enumerate(rows[:k]):
            if Path(row.map).name != map_name:
                raise MapFormatError(path, line_of[i], f"expected a row on map {map_name!r}, found one on {row.map!r}")
            if (row.height, row.width) != map_grid.shape:
                raise MapFormatError(path, line_of[i], f"expected a {map_grid.height}x{map_grid.width} map (height x width), "
                                                       f"found {row.height}x{row.width}")
        return cls(map_grid, tuple(r.start for r in rows[:k]), tuple(r.goal for r in rows[:k]), moves,
                   f"{Path(path).name}:{k}")


def _pairs(grid: GridMap, cells: np.ndarray, k: int, seed: int | None) -> tuple[list[int], list[int]]:
    """``k`` distinct starts among ``cells`` and distinct goals among ``cells`` in each start's connected part."""
    rng = np.random.default_rng(seed)
    label = _component_labels(grid)
    starts = [int(s) for s in rng.permutation(cells)[:k]]
    pools = {int(c): rng.permutation(cells[label[cells] == c]) for c in np.unique(label[starts])}
    used = dict.fromkeys(pools, 0)
    goals = []
    for i, s in enumerate(starts):
        c = int(label[s])
        if used[c] >= pools[c].size:
            raise ValueError(f"agent {i}: no goal left among the candidate cells reachable from {grid.cell(s)}")
        goals.append(int(pools[c][used[c]]))
        used[c] += 1
    return starts, goals


def random_instance(grid: GridMap, agents: int, seed: int, moves: int = 4) -> FleetInstance:
    """``agents`` distinct random starts and distinct random goals, each goal in its start's connected part."""
    moves = _check_moves(moves)
    seed = check_seed("seed", seed)
    free = np.flatnonzero(~grid.occupancy.reshape(-1))
    k = check_int("agents", agents, 1, MAX_AGENTS)
    if k > free.size:
        raise ValueError(f"agents={k} but the map has only {free.size} free cells")
    starts, goals = _pairs(grid, free, k, seed)
    return FleetInstance(grid, tuple(grid.cell(int(s)) for s in starts), tuple(grid.cell(g) for g in goals), moves,
                         f"{grid.name or 'map'}-random-{k}-seed{seed}")


def beside_shelves(grid: GridMap, border: int = 0) -> np.ndarray:
    """Flat indices of the free cells with a straight neighbour that is a shelf (a blocked cell inside the border)."""
    occ = grid.occupancy
    h, w = occ.shape
    shelf = occ.copy()
    if border:
        shelf[:border, :] = shelf[h - border:, :] = False
        shelf[:, :border] = shelf[:, w - border:] = False
    near = np.zeros_like(occ)
    near[1:, :] |= shelf[:-1, :]
    near[:-1, :] |= shelf[1:, :]
    near[:, 1:] |= shelf[:, :-1]
    near[:, :-1] |= shelf[:, 1:]
    return np.flatnonzero((near & ~occ).reshape(-1))


def warehouse_instance(spec_or_layout: WarehouseLayout | str | GridMap, agents: int, seed: int, moves: int = 4) -> FleetInstance:
    """Random distinct starts and distinct goals among the cells beside shelves of a warehouse layout.

    ``spec_or_layout`` is a :class:`WarehouseLayout`, its ``key=value,...`` text, or a GridMap whose blocked cells
    are all shelves.
    """
    border = 0
    if isinstance(spec_or_layout, GridMap):
        grid = spec_or_layout
    else:
        layout = parse_warehouse(spec_or_layout) if isinstance(spec_or_layout, str) else spec_or_layout
        if not isinstance(layout, WarehouseLayout):
            raise ValueError(f"expected a WarehouseLayout, its text or a GridMap, got {show(spec_or_layout)}")
        grid = warehouse(**layout_params(layout))
        border = layout.border
    moves = _check_moves(moves)
    seed = check_seed("seed", seed)
    k = check_int("agents", agents, 1, MAX_AGENTS)
    cells = beside_shelves(grid, border)
    if k > cells.size:
        raise ValueError(f"agents={k} but {grid.name or 'the warehouse'} has only {cells.size} cells beside shelves")
    starts, goals = _pairs(grid, cells, k, seed)
    return FleetInstance(grid, tuple(grid.cell(int(s)) for s in starts), tuple(grid.cell(g) for g in goals), moves,
                         f"{grid.name or 'warehouse'}-{k}-seed{seed}")
