"""Small helpers shared by the tests (importable because pytest puts tests/ on sys.path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agv_aco.core.grid import GridMap

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT.parent / "shared" / "benchmarks"


def grid_from(rows: list[str]) -> GridMap:
    """Map from strings: '#' or '@' blocked, anything else free."""
    return GridMap(np.array([[ch in "#@" for ch in row] for row in rows]))
