"""Plain values for results files: the one cleaner from numpy and Python values to JSON and CSV text."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def jsonable(v: Any) -> Any:
    """A JSON-ready copy: numpy scalars and arrays to Python, tuples to lists, nan/inf to None, keys to str."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def csv_text(v: Any) -> str:
    """One CSV cell: bools as true/false, floats exactly (``repr``), NaN and None empty, tuples as lists."""
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        v = v.item()
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    if isinstance(v, tuple):
        return str(list(v))
    return str(v)
