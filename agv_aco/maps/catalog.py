"""Named maps: the project's default map and task, and :func:`resolve_map` for a name or a file path."""

from __future__ import annotations

import os

from agv_aco.core.grid import Cell, GridMap
from agv_aco.maps.generate import random_map
from agv_aco.maps.io import load_map

#: The project's default map: the paper's setting (20x20, random obstacles), corner to corner.
DEFAULT_MAP_SEED = 2024
DEFAULT_MAP_DENSITY = 0.3


def default_map() -> GridMap:
    """The project's default 20x20 map (the paper's random-map setting); also ``maps/default-20x20.map``."""
    g = random_map(20, 20, DEFAULT_MAP_DENSITY, seed=DEFAULT_MAP_SEED)
    return GridMap(g.occupancy, 1.0, "default-20x20")


def default_task(grid: GridMap) -> tuple[Cell, Cell]:
    """The paper's task on a map: top-left cell to bottom-right cell."""
    return (0, 0), (grid.height - 1, grid.width - 1)


def resolve_map(name: str | os.PathLike, cell_size: float = 1.0) -> GridMap:
    """A map file path, or ``"default"`` for the built-in 20x20 map (the same in the API and the CLI)."""
    if isinstance(name, str) and name == "default":
        return default_map()
    if not isinstance(name, (str, os.PathLike)):
        raise ValueError(f"map must be a GridMap, a map file path or 'default', got {name!r}")
    return load_map(name, cell_size)
