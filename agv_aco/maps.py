"""Map I/O (MovingAI ``.map``/``.scen`` and plain 0/1 text) and seeded random maps.

MovingAI passability follows the benchmark's rule: ``.``, ``G`` and ``S`` are free, every other
character is blocked. A plain text grid has one row per line of ``0`` (free) and ``1`` (obstacle)
characters, optionally separated by spaces or commas; lines starting with ``#`` are comments.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from agv_aco.grid import Cell, GridMap

PASSABLE = frozenset(".GS")
#: The project's default map: the paper's setting (20x20, random obstacles), corner to corner.
DEFAULT_MAP_SEED = 2024
DEFAULT_MAP_DENSITY = 0.3


class MapFormatError(ValueError):
    """A map or scenario file that does not parse; the message names the file, line and expectation."""

    def __init__(self, path: str | os.PathLike, line: int | None, message: str):
        self.path, self.line = str(path), line
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class Scenario:
    """One row of a MovingAI ``.scen`` file, with cells as (row, col)."""

    bucket: int
    map: str
    width: int
    height: int
    start: Cell
    goal: Cell
    optimal_length: float
    #: how far a correct optimal length may differ from the printed one (see ``read_scenarios``)
    tolerance: float = 1e-6


def _read_lines(path: str | os.PathLike) -> list[str]:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.read().splitlines()
    except FileNotFoundError:
        raise FileNotFoundError(f"map file not found: {path}") from None


def _header_int(path, lines: list[str], n: int, key: str) -> int:
    if n >= len(lines):
        raise MapFormatError(path, n + 1, f"expected '{key} <integer>', found end of file")
    parts = lines[n].split()
    if len(parts) != 2 or parts[0].lower() != key:
        raise MapFormatError(path, n + 1, f"expected '{key} <integer>', found {lines[n]!r}")
    try:
        value = int(parts[1])
    except ValueError:
        raise MapFormatError(path, n + 1, f"expected an integer {key}, found {parts[1]!r}") from None
    if value <= 0:
        raise MapFormatError(path, n + 1, f"expected a positive {key}, found {value}")
    return value


def read_movingai_map(path: str | os.PathLike, cell_size: float = 1.0) -> GridMap:
    """Read a MovingAI ``.map`` file (``type``, ``height``, ``width``, ``map`` headers then rows)."""
    lines = _read_lines(path)
    if not lines or not lines[0].lower().startswith("type"):
        found = lines[0] if lines else "an empty file"
        raise MapFormatError(path, 1, f"expected 'type octile', found {found!r}")
    # height and width may come in either order
    dims: dict[str, int] = {}
    for n in (1, 2):
        key = lines[n].split()[0].lower() if n < len(lines) and lines[n].split() else ""
        if key not in ("height", "width") or key in dims:
            missing = "height" if "height" not in dims else "width"
            found = repr(lines[n]) if n < len(lines) else "end of file"
            raise MapFormatError(path, n + 1, f"expected '{missing} <integer>', found {found}")
        dims[key] = _header_int(path, lines, n, key)
    h, w = dims["height"], dims["width"]
    if len(lines) < 4 or lines[3].strip().lower() != "map":
        found = repr(lines[3]) if len(lines) > 3 else "end of file"
        raise MapFormatError(path, 4, f"expected 'map', found {found}")
    rows = lines[4:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != h:
        raise MapFormatError(path, 4 + min(len(rows), h) + 1,
                             f"expected {h} map rows (height {h}), found {len(rows)}")
    occ = np.empty((h, w), dtype=bool)
    for r, row in enumerate(rows):
        row = row.rstrip("\r")
        if len(row) != w:
            raise MapFormatError(path, 5 + r, f"expected a row of {w} characters (width {w}), found {len(row)}")
        occ[r] = [ch not in PASSABLE for ch in row]
    return GridMap(occ, cell_size, Path(path).stem)


def read_text_map(path: str | os.PathLike, cell_size: float = 1.0) -> GridMap:
    """Read a plain grid of 0 (free) / 1 (obstacle) rows."""
    rows: list[list[bool]] = []
    first_line: int | None = None
    for n, raw in enumerate(_read_lines(path), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = line.replace(",", " ").split()
        if len(cells) == 1:
            cells = list(cells[0])
        bad = [ch for ch in cells if ch not in ("0", "1")]
        if bad:
            raise MapFormatError(path, n, f"expected only 0 (free) and 1 (obstacle), found {bad[0]!r}")
        if rows and len(cells) != len(rows[0]):
            raise MapFormatError(path, n, f"expected a row of {len(rows[0])} cells (as on line {first_line}), "
                                          f"found {len(cells)}")
        if not rows:
            first_line = n
        rows.append([ch == "1" for ch in cells])
    if not rows:
        raise MapFormatError(path, None, "expected rows of 0/1 cells, found none")
    return GridMap(np.array(rows, dtype=bool), cell_size, Path(path).stem)


def load_map(path: str | os.PathLike, cell_size: float = 1.0) -> GridMap:
    """Read a map file, MovingAI ``.map`` or plain 0/1 text, by its content."""
    lines = _read_lines(path)
    first = next((ln.strip() for ln in lines if ln.strip()), "")
    if first.lower().startswith("type") or str(path).endswith(".map"):
        return read_movingai_map(path, cell_size)
    return read_text_map(path, cell_size)


def write_movingai_map(grid: GridMap, path: str | os.PathLike) -> None:
    """Write ``grid`` as a MovingAI ``.map`` (``.`` free, ``@`` blocked)."""
    rows = ["".join("@" if b else "." for b in row) for row in grid.occupancy]
    text = f"type octile\nheight {grid.height}\nwidth {grid.width}\nmap\n" + "\n".join(rows) + "\n"
    Path(path).write_text(text, encoding="utf-8")


def write_text_map(grid: GridMap, path: str | os.PathLike) -> None:
    """Write ``grid`` as rows of 0/1 characters."""
    rows = ["".join("1" if b else "0" for b in row) for row in grid.occupancy]
    Path(path).write_text("\n".join(rows) + "\n", encoding="utf-8")


def save_map(grid: GridMap, path: str | os.PathLike) -> None:
    """Write by extension: ``.map`` as MovingAI, anything else as 0/1 text."""
    (write_movingai_map if str(path).endswith(".map") else write_text_map)(grid, path)


def read_scenarios(path: str | os.PathLike) -> list[Scenario]:
    """Read a MovingAI ``.scen`` file (tab or space separated rows after ``version``).

    Each row's ``tolerance`` follows the file's printed precision: files that print every length with
    the same number of decimals are fixed-point, the others ``%g`` (six significant digits).
    """
    lines = _read_lines(path)
    if not lines or not lines[0].lower().startswith("version"):
        raise MapFormatError(path, 1, f"expected 'version 1', found {lines[0]!r}" if lines else
                             "expected 'version 1', found an empty file")
    out: list[Scenario] = []
    decimals: list[int] = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split("\t") if "\t" in line else line.split()
        if len(parts) != 9:
            raise MapFormatError(path, n, f"expected 9 fields (bucket map width height sx sy gx gy length), "
                                          f"found {len(parts)}")
        try:
            b, w, h, sx, sy, gx, gy = (int(parts[i]) for i in (0, 2, 3, 4, 5, 6, 7))
            opt = float(parts[8])
        except ValueError:
            raise MapFormatError(path, n, f"expected integers and a length, found {line!r}") from None
        text = parts[8].strip()
        decimals.append(len(text.split(".")[1]) if "." in text else 0)
        out.append(Scenario(b, parts[1], w, h, (sy, sx), (gy, gx), opt))
    fixed = len(set(decimals)) == 1
    return [replace(sc, tolerance=_tolerance(sc.optimal_length, decimals[0] if fixed else None)) for sc in out]


def _tolerance(value: float, fixed_decimals: int | None) -> float:
    """Printed precision: a fixed number of decimals (half a unit of the last, at least 1e-6), or
    ``%g``'s six significant digits (one unit of the sixth: the generators rounded sums of sqrt(2))."""
    if fixed_decimals is not None:
        return max(0.5 * 10.0 ** -fixed_decimals, 1e-6)
    return 10.0 ** (math.floor(math.log10(max(value, 1e-12))) - 5)


def _connected(occ: np.ndarray, start: Cell, goal: Cell) -> bool:
    from agv_aco.planners import plan

    return plan(GridMap(occ), start, goal).success


def random_map(height: int = 20, width: int | None = None, density: float = 0.3, seed=None,
               start: Cell | None = (0, 0), goal: Cell | None = (-1, -1), max_tries: int = 1000,
               cell_size: float = 1.0) -> GridMap:
    """A seeded random map with ``round(density * cells)`` obstacles, start and goal free and connected.

    ``seed`` is an int, None or a ``numpy.random.Generator``. Negative start/goal coordinates count
    from the far edge (``(-1, -1)`` is the bottom-right cell). With ``start`` or ``goal`` None no
    cell is kept free and connectivity is not checked. Connectivity uses the default move rules
    (8 moves, no corner cutting).
    """
    width = height if width is None else width
    if int(height) < 2 or int(width) < 2:
        raise ValueError(f"height and width must be integers >= 2, got {height}x{width}")
    if not 0.0 <= float(density) < 1.0:
        raise ValueError(f"density must be in [0, 1), got {density}")
    if int(max_tries) < 1:
        raise ValueError(f"max_tries must be >= 1, got {max_tries}")
    h, w = int(height), int(width)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    keep = []
    for what, cell in (("start", start), ("goal", goal)):
        if cell is None:
            continue
        r, c = int(cell[0]) % h if cell[0] < 0 else int(cell[0]), int(cell[1]) % w if cell[1] < 0 else int(cell[1])
        if not (0 <= r < h and 0 <= c < w):
            raise ValueError(f"{what} {tuple(cell)} is off a {h}x{w} map")
        keep.append((r, c))
    flat_keep = {r * w + c for r, c in keep}
    candidates = np.array([i for i in range(h * w) if i not in flat_keep])
    k = int(round(float(density) * h * w))
    k = min(k, len(candidates))
    for _ in range(int(max_tries)):
        occ = np.zeros(h * w, dtype=bool)
        occ[rng.choice(candidates, size=k, replace=False)] = True
        occ = occ.reshape(h, w)
        if len(keep) < 2 or _connected(occ, keep[0], keep[1]):
            return GridMap(occ, cell_size, f"random-{h}x{w}-{density:g}")
    raise ValueError(f"no connected {h}x{w} map with density {density} in {max_tries} tries; lower the density")


def default_map() -> GridMap:
    """The project's default 20x20 map (the paper's random-map setting); also ``maps/default-20x20.map``."""
    g = random_map(20, 20, DEFAULT_MAP_DENSITY, seed=DEFAULT_MAP_SEED)
    return GridMap(g.occupancy, 1.0, "default-20x20")


def default_task(grid: GridMap) -> tuple[Cell, Cell]:
    """The paper's task on a map: top-left cell to bottom-right cell."""
    return (0, 0), (grid.height - 1, grid.width - 1)
