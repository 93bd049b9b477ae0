"""Evaluation tasks: map cases (a map, its id, a start and a goal) from the generator or from map files.

Tasks on map files are chosen by :func:`agv_aco.maps.tasks.corner_task` (the free cells nearest the
top-left and bottom-right corners inside the largest connected region) or
:func:`agv_aco.maps.tasks.random_task` (a seeded random pair in that region, at least 40% of the
map's diagonal apart), seeded per file by ``task_seed``.
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agv_aco.core.grid import Cell, GridMap
from agv_aco.maps.generate import random_maps
from agv_aco.maps.io import load_map
from agv_aco.maps.tasks import corner_task, random_task
from agv_aco.validate import check_int, check_real
from envs.eval.manifest import sha256_file


@dataclass
class MapCase:
    """One evaluation task: a map, its id (the CSV's ``map_id``), a start and a goal cell.

    ``source`` says where the map came from, for the results manifest: ``{"generator": {...}}`` or
    ``{"file": path, "file_sha256": ..., "task": ...}``.
    """

    map_id: str
    grid: GridMap
    start: Cell
    goal: Cell
    source: dict[str, Any] = field(default_factory=dict)


def generated_cases(n: int, size: int | tuple[int, int] = 20, density: float = 0.3, seed: int = 0) -> list[MapCase]:
    """``n`` random maps (seeds ``seed .. seed + n - 1``), top-left to bottom-right cell, start and goal connected."""
    n = check_int("the number of maps", n, 0)
    h, w = (size, size) if isinstance(size, (int, np.integer)) and not isinstance(size, bool) else size
    h, w = check_int("map height", h, 2, 10_000), check_int("map width", w, 2, 10_000)
    density = check_real("density", density, 0.0, 1.0, high_open=True)
    seed = check_int("seed", seed, 0)
    maps = random_maps(n, (h, w), density, seed)
    return [MapCase(f"random-{h}x{w}-d{density:g}-s{seed + i}", g, (0, 0), (h - 1, w - 1),
                    {"generator": {"size": [h, w], "density": density, "seed": seed + i}}) for i, g in enumerate(maps)]


def task_seed(seed: int, stem: str) -> int:
    """The seed of a map file's random task: the base seed plus a hash of the file's stem (distinct per file)."""
    return seed + zlib.crc32(stem.encode()) % 100000


def task_case(grid: GridMap, stem: str, task: str = "corners", seed: int = 0, start: Cell | None = None,
              goal: Cell | None = None, source: dict[str, Any] | None = None) -> MapCase:
    """One map's case: its task (``corners``, ``random`` seeded by :func:`task_seed`, or the given cells) and map id."""
    if task not in ("corners", "random"):
        raise ValueError(f"task must be 'corners' or 'random', got {task!r}")
    if task == "random":
        s, e = random_task(grid, task_seed(seed, stem))
        map_id = f"{stem}-task{seed}"
    else:
        s, e = corner_task(grid)
        map_id = stem
    s, e = start or s, goal or e
    if start or goal:
        map_id = f"{stem}-{s[0]}.{s[1]}-{e[0]}.{e[1]}"
    src = {**(source or {}), "task": "given" if start or goal else task}
    return MapCase(map_id, grid, grid.check_cell(s, "start"), grid.check_cell(e, "goal"), src)


def file_cases(paths: Iterable[str | os.PathLike], task: str = "corners", seed: int = 0,
               start: Cell | None = None, goal: Cell | None = None) -> list[MapCase]:
    """Map files (MovingAI ``.map`` or 0/1 text) with a task: ``corners``, ``random`` (seeded) or the given cells."""
    if task not in ("corners", "random"):
        raise ValueError(f"task must be 'corners' or 'random', got {task!r}")
    return [task_case(load_map(p), Path(p).stem, task, seed, start, goal,
                      {"file": str(p), "file_sha256": sha256_file(p)}) for p in paths]
