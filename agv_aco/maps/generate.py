"""Seeded random maps: one map (:func:`random_map`) and a batch of them (:func:`random_maps`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from agv_aco.core.connectivity import connected
from agv_aco.core.grid import Cell, GridMap
from agv_aco.validate import Int, Real, check_cell, check_int, check_real, check_seed


def _on_map(what: str, cell: Any, h: int, w: int) -> Cell:
    """A cell with negative coordinates counted from the far edge (-1 is the last row or column)."""
    r, c = check_cell(what, cell)
    rr, cc = r + h if r < 0 else r, c + w if c < 0 else c
    if not (0 <= rr < h and 0 <= cc < w):
        raise ValueError(f"{what} {(r, c)} is off a {h}x{w} map (rows -{h}..{h - 1}, cols -{w}..{w - 1})")
    return rr, cc


def random_map(height: int = 20, width: int | None = None, density: float = 0.3, seed: Any = None,
               start: Cell | None = (0, 0), goal: Cell | None = (-1, -1), max_tries: int = 1000,
               cell_size: float = 1.0) -> GridMap:
    """A seeded random map with ``round(density * cells)`` obstacles, start and goal free and connected.

    ``seed`` is an int >= 0, None or a ``numpy.random.Generator``. Negative start/goal coordinates
    count from the far edge (``(-1, -1)`` is the bottom-right cell). With ``start`` or ``goal`` None no
    cell is kept free and connectivity is not checked. Connectivity uses the default move rules
    (8 moves, no corner cutting).
    """
    width = height if width is None else width
    h, w = check_int("height", height, 2, 10_000), check_int("width", width, 2, 10_000)
    density = check_real("density", density, 0.0, 1.0, high_open=True)
    max_tries = Int(1, 1_000_000).check("max_tries", max_tries)
    cell_size = Real(1e-6, 1e6).check("cell_size", cell_size)
    seed = check_seed("seed", seed)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    keep = [_on_map(what, cell, h, w) for what, cell in (("start", start), ("goal", goal)) if cell is not None]
    flat_keep = {r * w + c for r, c in keep}
    candidates = np.array([i for i in range(h * w) if i not in flat_keep])
    k = min(int(round(density * h * w)), len(candidates))
    for _ in range(max_tries):
        occ = np.zeros(h * w, dtype=bool)
        occ[rng.choice(candidates, size=k, replace=False)] = True
        grid = GridMap(occ.reshape(h, w), cell_size, f"random-{h}x{w}-{density:g}")
        if len(keep) < 2 or connected(grid, keep[0], keep[1]):
            return grid
    raise ValueError(f"no connected {h}x{w} map with density {density} in {max_tries} tries; lower the density")


def random_maps(n: int, size: int | tuple[int, int] = 20, density: float = 0.3, seed: int = 0) -> list[GridMap]:
    """``n`` random maps, map k from seed ``seed + k``, top-left and bottom-right cells connected.

    Map k is named ``random-HxW-DENSITY-seedS``; every batch of maps in the project comes from here.
    """
    n = check_int("n", n, 0)
    h, w = (size, size) if isinstance(size, (int, np.integer)) else size
    seed = check_int("seed", seed, 0)
    out = []
    for k in range(n):
        g = random_map(h, w, density, seed=seed + k)
        out.append(GridMap(g.occupancy, g.cell_size, f"random-{h}x{w}-{density:g}-seed{seed + k}"))
    return out
