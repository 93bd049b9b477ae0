"""Start/goal tasks on a map: the corner task, a seeded random task, and checks that a task can be driven.

* :func:`corner_task`: the free cells nearest (Euclidean) the top-left and bottom-right corners, in
  the largest connected region (what ``agv-aco evaluate`` uses on map files).
* :func:`random_task`: a random start/goal pair in the largest connected region, at least
  ``min_fraction`` of the map's diagonal apart if such a pair turns up in ``tries`` draws.
* :func:`corners_or_nearest`: the corner cells themselves when both are free and connected, else
  :func:`corner_task` (the simulator's default task: the paper's corner-to-corner task wherever it
  exists, and a working task on a map whose corner cell is blocked).
* :func:`random_partner`: a random cell connected to a given one, far from it (one end of a task fixed).
* :func:`check_task`: a ValueError naming both cells when a task's cells are blocked or not connected.

Connectivity follows the default move rules (8 moves, no corner cutting; :mod:`agv_aco.core.connectivity`).
"""

from __future__ import annotations

import math

import numpy as np

from agv_aco.core.connectivity import connected, connected_region, largest_region
from agv_aco.core.grid import Cell, GridMap
from agv_aco.validate import check_int, check_real, check_seed

Task = tuple[Cell, Cell]


def _rng(seed: int | np.random.Generator | None, name: str = "seed") -> np.random.Generator:
    s = check_seed(name, seed)
    return s if isinstance(s, np.random.Generator) else np.random.default_rng(s)


def _task_region(grid: GridMap) -> tuple[np.ndarray, np.ndarray]:
    """The cells of the largest connected region; a region of fewer than 2 cells (no task with start != goal) is refused."""
    rows, cols = np.nonzero(largest_region(grid))
    if len(rows) < 2:
        raise ValueError(f"map {grid.name or 'given'} ({grid.height}x{grid.width}): its largest connected region has "
                         f"{len(rows)} free cell(s), so every task would start on its goal; give a map with two "
                         "connected free cells")
    return rows, cols


def corner_task(grid: GridMap) -> Task:
    """The free cells nearest (Euclidean) the top-left and bottom-right corners, in the largest connected region.

    A map whose largest region is one cell (start == goal, a free "success") is a ValueError naming the map.
    """
    rows, cols = _task_region(grid)
    h, w = grid.shape
    i = int(np.argmin(rows.astype(float) ** 2 + cols.astype(float) ** 2))
    j = int(np.argmin((h - 1 - rows).astype(float) ** 2 + (w - 1 - cols).astype(float) ** 2))
    if i == j:  # one cell nearest both corners (an odd region): the goal is the region's cell farthest from it
        j = int(np.argmax((rows - rows[i]).astype(float) ** 2 + (cols - cols[i]).astype(float) ** 2))
    return (int(rows[i]), int(cols[i])), (int(rows[j]), int(cols[j]))


def corners_or_nearest(grid: GridMap) -> Task:
    """The top-left and bottom-right cells if both are free and connected, else :func:`corner_task`."""
    a, b = (0, 0), (grid.height - 1, grid.width - 1)
    if a != b and grid.is_free(a) and grid.is_free(b) and connected(grid, a, b):  # a 1x1 map has no corner task
        return a, b
    return corner_task(grid)


def random_task(grid: GridMap, rng_or_seed: int | np.random.Generator | None, min_fraction: float = 0.4,
                tries: int = 1000) -> Task:
    """A random start/goal pair in the largest region, >= ``min_fraction`` of the diagonal apart if possible.

    ``rng_or_seed``: an integer seed >= 0 (the same seed gives the same pair), None, or a
    ``numpy.random.Generator`` (drawn from, so an env's ``np_random`` advances). Of ``tries`` draws
    the first pair far enough apart is taken, else the farthest drawn. A map whose largest region is
    one cell is a ValueError naming the map (the only task would start on its goal).
    """
    rng = _rng(rng_or_seed, "rng_or_seed")
    min_fraction = check_real("min_fraction", min_fraction, 0.0, 1.0)
    tries = check_int("tries", tries, 1)
    rows, cols = _task_region(grid)
    return _draw_pair(rows, cols, rng, min_fraction * math.hypot(*grid.shape), tries)


def _draw_pair(rows: np.ndarray, cols: np.ndarray, rng: np.random.Generator, want: float, tries: int) -> Task:
    """Of ``tries`` random pairs of the cells ``(rows[i], cols[i])``, the first ``want`` apart, else the farthest.

    A pair of one cell twice never counts as far enough: the draws go on (past ``tries`` if need be) until
    two distinct cells turn up, so no task starts on its goal.
    """
    best, best_d = None, -1.0
    for i in range(tries + 10_000):
        if i >= tries and best_d > 0:
            break
        a, b = rng.integers(len(rows), size=2)
        d = math.hypot(rows[a] - rows[b], cols[a] - cols[b])
        if d > best_d:
            best, best_d = (a, b), d
        if d >= want and d > 0:
            break
    if best_d <= 0:
        raise ValueError(f"no two distinct cells drawn from a region of {len(rows)} cell(s)")
    a, b = best
    return (int(rows[a]), int(cols[a])), (int(rows[b]), int(cols[b]))


def random_partner(grid: GridMap, cell: Cell, rng_or_seed: int | np.random.Generator | None,
                   min_fraction: float = 0.4, tries: int = 1000) -> Cell:
    """A random free cell connected to ``cell``, >= ``min_fraction`` of the diagonal away if one turns up in ``tries``."""
    rng = _rng(rng_or_seed, "rng_or_seed")
    cell = grid.check_cell(cell, "cell")
    rows, cols = np.nonzero(connected_region(grid, cell))
    if len(rows) < 2:
        raise ValueError(f"map {grid.name or 'given'} ({grid.height}x{grid.width}): the region of cell {cell} has "
                         f"{len(rows)} free cell(s), so every task would start on its goal; give a map with two "
                         "connected free cells")
    want = min_fraction * math.hypot(*grid.shape)
    best, best_d = 0, -1.0
    for _ in range(check_int("tries", tries, 1)):
        k = int(rng.integers(len(rows)))
        d = math.hypot(rows[k] - cell[0], cols[k] - cell[1])
        if d > best_d:
            best, best_d = k, d
        if d >= want:
            break
    if best_d <= 0:
        raise ValueError(f"{tries} random draws gave cell {cell} itself every time; draw more (tries)")
    return int(rows[best]), int(cols[best])


def check_task(grid: GridMap, start: Cell, goal: Cell, what: str = "task") -> Task:
    """``(start, goal)`` if both cells are free and connected, else a ValueError naming the cells and the map."""
    start, goal = grid.check_cell(start, f"{what} start"), grid.check_cell(goal, f"{what} goal")
    if not connected(grid, start, goal):
        raise ValueError(f"{what}: start {start} and goal {goal} are not connected on {grid.name or grid!r} "
                         "(no path of free cells under the forbidden-grid rule)")
    return start, goal


def random_tasks(grid: GridMap, n: int, seed: int, min_fraction: float = 0.4, tries: int = 1000) -> list[Task]:
    """``n`` distinct seeded tasks of :func:`random_task`, drawn one after another from one generator.

    The first is ``random_task(grid, seed)`` itself; a pair already drawn (either way round) is drawn
    again. A map whose largest region cannot give ``n`` distinct pairs is a ValueError naming it.
    The same list is every source of these tasks: ``agv-aco evaluate --tasks N`` and the env's
    ``scenarios=random_tasks(grid, n, seed)``.
    """
    n = check_int("the number of tasks", n, 1, 100_000)
    rng = _rng(check_int("seed", seed, 0))
    min_fraction = check_real("min_fraction", min_fraction, 0.0, 1.0)
    tries = check_int("tries", tries, 1)
    rows, cols = _task_region(grid)  # once: every draw is random_task's on this region
    want = min_fraction * math.hypot(*grid.shape)
    out: list[Task] = []
    seen: set[frozenset] = set()
    for _ in range(20 * n + 100):
        s, g = _draw_pair(rows, cols, rng, want, tries)
        key = frozenset((s, g))
        if s == g or key in seen:
            continue
        seen.add(key)
        out.append((s, g))
        if len(out) == n:
            return out
    raise ValueError(f"{grid.name or 'the map'}: only {len(out)} distinct tasks found in its largest region, "
                     f"{n} asked for; ask for fewer")
