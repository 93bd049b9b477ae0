"""Evaluation tasks: map cases (a map, its id, a start and a goal) from the generator or from map files.

Tasks on map files are chosen by :func:`corner_task` (the free cells nearest the top-left and
bottom-right corners inside the largest connected region) or :func:`random_task` (a seeded random
pair in that region, at least 40% of the map's diagonal apart).
"""

from __future__ import annotations

import math
import os
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_aco.core.connectivity import largest_region
from agv_aco.core.grid import Cell, GridMap
from agv_aco.maps.generate import random_maps
from agv_aco.maps.io import load_map


@dataclass
class MapCase:
    """One evaluation task: a map, its id (the CSV's ``map_id``), a start and a goal cell."""

    map_id: str
    grid: GridMap
    start: Cell
    goal: Cell


def generated_cases(n: int, size: int | tuple[int, int] = 20, density: float = 0.3, seed: int = 0) -> list[MapCase]:
    """``n`` random maps (seeds ``seed .. seed + n - 1``), top-left to bottom-right cell, start and goal connected."""
    h, w = (size, size) if isinstance(size, (int, np.integer)) else size
    maps = random_maps(n, (h, w), density, seed)
    return [MapCase(f"random-{h}x{w}-d{density:g}-s{int(seed) + i}", g, (0, 0), (h - 1, w - 1)) for i, g in enumerate(maps)]


def corner_task(grid: GridMap) -> tuple[Cell, Cell]:
    """The free cells nearest (Euclidean) the top-left and bottom-right corners, in the largest connected region."""
    region = largest_region(grid)
    rows, cols = np.nonzero(region)
    h, w = grid.shape
    i = int(np.argmin(rows.astype(float) ** 2 + cols.astype(float) ** 2))
    j = int(np.argmin((h - 1 - rows).astype(float) ** 2 + (w - 1 - cols).astype(float) ** 2))
    return (int(rows[i]), int(cols[i])), (int(rows[j]), int(cols[j]))


def random_task(grid: GridMap, seed: int, min_fraction: float = 0.4, tries: int = 1000) -> tuple[Cell, Cell]:
    """A seeded random start/goal pair in the largest region, >= ``min_fraction`` of the diagonal apart if possible."""
    region = largest_region(grid)
    rows, cols = np.nonzero(region)
    rng = np.random.default_rng(seed)
    want = min_fraction * math.hypot(*grid.shape)
    best, best_d = None, -1.0
    for _ in range(tries):
        a, b = rng.integers(len(rows), size=2)
        d = math.hypot(rows[a] - rows[b], cols[a] - cols[b])
        if d > best_d:
            best, best_d = (a, b), d
        if d >= want:
            break
    a, b = best
    return (int(rows[a]), int(cols[a])), (int(rows[b]), int(cols[b]))


def file_cases(paths: Iterable[str | os.PathLike], task: str = "corners", seed: int = 0,
               start: Cell | None = None, goal: Cell | None = None) -> list[MapCase]:
    """Map files (MovingAI ``.map`` or 0/1 text) with a task: ``corners``, ``random`` (seeded) or the given cells."""
    if task not in ("corners", "random"):
        raise ValueError(f"task must be 'corners' or 'random', got {task!r}")
    out = []
    for p in paths:
        g = load_map(p)
        stem = Path(p).stem
        if task == "random":
            s, e = random_task(g, seed + zlib.crc32(stem.encode()) % 100000)
            map_id = f"{stem}-task{seed}"
        else:
            s, e = corner_task(g)
            map_id = stem
        s, e = start or s, goal or e
        if start or goal:
            map_id = f"{stem}-{s[0]}.{s[1]}-{e[0]}.{e[1]}"
        out.append(MapCase(map_id, g, g.check_cell(s, "start"), g.check_cell(e, "goal")))
    return out
