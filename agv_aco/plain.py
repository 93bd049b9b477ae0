"""Plain values and files for results records: the one cleaner from numpy and Python values to JSON and CSV
text, a file's content hash, and the one atomic write (a temporary file renamed into place), so a results
file is either the old or the new one."""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Callable
from pathlib import Path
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


def sha256_file(path: str | os.PathLike) -> str:
    """The sha256 of a file's bytes, read in chunks: what a results record names a map or model file by."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def replace_atomically(path: str | os.PathLike, write: Callable[[Path], Any]) -> None:
    """Call ``write(tmp)`` on a temporary path beside ``path``, then rename it over ``path`` (never half a file).

    The temporary file is made by ``write`` itself, so it gets the umask's mode like any other file.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically, flushed to disk before the rename."""
    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    replace_atomically(path, write)
