"""Map files: MovingAI ``.map`` and plain 0/1 text, read with errors that name the file, line and expectation.

MovingAI passability follows the benchmark's rule: ``.``, ``G`` and ``S`` are free; ``@``, ``O``,
``T`` and ``W`` are blocked; any other character is an error. A plain text grid has one row per
line of ``0`` (free) and ``1`` (obstacle) characters, optionally separated by spaces, tabs or
commas; lines starting with ``#`` are comments. Lines end at ``\n`` or ``\r\n`` only (no other
character splits a row). Inputs must be regular UTF-8 files of at most
:data:`agv_aco.validate.MAX_INPUT_BYTES` bytes (checked before reading).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from agv_aco.core.grid import GridMap
from agv_aco.maps.errors import MapFormatError
from agv_aco.validate import MAX_INPUT_BYTES, input_file

_SEPARATORS = re.compile(r"[ \t,]+")
PASSABLE = frozenset(".GS")
BLOCKED = frozenset("@OTW")


def read_lines(path: str | os.PathLike, what: str = "map file", max_bytes: int | None = MAX_INPUT_BYTES) -> list[str]:
    """The lines of a regular UTF-8 text file (checked first: no folder, FIFO, device or oversized file)."""
    p = input_file(path, what, max_bytes)
    data = p.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise MapFormatError(path, line, f"expected UTF-8 text, found the byte 0x{data[exc.start]:02x}") from None
    if "\x00" in text:
        raise MapFormatError(path, text[: text.index("\x00")].count("\n") + 1, "expected text, found a NUL byte")
    # lines end at "\n" (or "\r\n") only: str.splitlines would also split at \x0b, \x0c, \x1c-\x1e, \x85,
    # \u2028 and \u2029, turning one row into two and putting every later line number off by one
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [ln[:-1] if ln.endswith("\r") else ln for ln in lines]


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
    lines = read_lines(path)
    if not lines or not lines[0].lower().startswith("type"):
        found = lines[0] if lines else "an empty file"
        raise MapFormatError(path, 1, f"expected 'type octile', found {found!r}")
    kind = lines[0].split()
    if len(kind) != 2 or kind[0].lower() != "type" or kind[1].lower() != "octile":
        # a hexagonal (or any other) grid has other neighbours: reading it as octile would plan through the wrong moves
        raise MapFormatError(path, 1, f"expected 'type octile' (the only grid type this tool plans on), found {lines[0]!r}")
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
    occ = []  # rows checked before any allocation: a header's width alone (say 10**20) allocates nothing
    for r, row in enumerate(rows):
        row = row.rstrip("\r")
        if len(row) != w:
            raise MapFormatError(path, 5 + r, f"expected a row of {w} characters (width {w}), found {len(row)}")
        bad = next((i for i, ch in enumerate(row) if ch not in PASSABLE and ch not in BLOCKED), None)
        if bad is not None:
            raise MapFormatError(path, 5 + r, f"expected a MovingAI terrain character (free .GS, blocked @OTW) in column "
                                              f"{bad + 1}, found {row[bad]!r}")
        occ.append([ch not in PASSABLE for ch in row])
    return GridMap(np.array(occ, dtype=bool), cell_size, Path(path).stem)


def read_text_map(path: str | os.PathLike, cell_size: float = 1.0) -> GridMap:
    """Read a plain grid of 0 (free) / 1 (obstacle) rows."""
    rows: list[list[bool]] = []
    first_line: int | None = None
    n = 0
    for n, raw in enumerate(read_lines(path), start=1):
        line = raw.strip(" \t")
        if not line or line.startswith("#"):
            continue
        cells = _SEPARATORS.split(line)  # spaces, tabs, commas only: str.split() would take any Unicode space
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
        raise MapFormatError(path, max(n, 1), "expected rows of 0/1 cells, found none")
    return GridMap(np.array(rows, dtype=bool), cell_size, Path(path).stem)


def load_map(path: str | os.PathLike, cell_size: float = 1.0) -> GridMap:
    """Read a map file: a ROS map_server ``.yaml`` (its resolution is the cell size), else MovingAI ``.map`` or 0/1
    text by content."""
    from agv_aco.maps import ros

    if ros.is_ros_yaml(path):
        return ros.load_ros_map(path)
    lines = read_lines(path)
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
    """Write by extension: ``.yaml``/``.yml`` as a ROS map_server map (+ PGM), ``.map`` as MovingAI, else 0/1 text."""
    from agv_aco.maps import ros

    if ros.is_ros_yaml(path):
        ros.write_ros_map(grid, path)
        return
    (write_movingai_map if str(path).endswith(".map") else write_text_map)(grid, path)
