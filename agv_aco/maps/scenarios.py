"""MovingAI scenario files (``.scen``): start/goal tasks with their published optimal lengths."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

from agv_aco.core.grid import Cell
from agv_aco.maps.io import MapFormatError, read_lines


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




def read_scenarios(path: str | os.PathLike) -> list[Scenario]:
    """Read a MovingAI ``.scen`` file (tab or space separated rows after ``version``).

    Each row's ``tolerance`` follows the file's printed precision: files that print every length with
    the same number of decimals are fixed-point, the others ``%g`` (six significant digits).
    """
    lines = read_lines(path, "scenario file")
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
        if not math.isfinite(opt) or opt < 0:
            raise MapFormatError(path, n, f"expected an optimal length >= 0 (finite), found {parts[8].strip()!r}")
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




def scenario_map_path(scen_path: str | os.PathLike, maps_dir: str | os.PathLike | None = None) -> Path:
    """The .map file a .scen file refers to, looked up by file name in ``maps_dir`` (default: ``../maps`` of the scen)."""
    rows = read_scenarios(scen_path)
    if not rows:
        raise ValueError(f"{scen_path}: no scenario rows")
    folder = Path(maps_dir) if maps_dir else Path(scen_path).resolve().parent.parent / "maps"
    return folder / Path(rows[0].map).name
