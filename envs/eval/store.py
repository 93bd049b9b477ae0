"""The results file of a sweep: a CSV of one row per run, appended and flushed row by row, read back as records."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

from agv_aco.plain import csv_text
from envs.eval.rollout import COLUMNS, RolloutRecord, record_from_row

Key = tuple[str, str, int]


def _repair_tail(path: Path) -> None:
    """Cut a partial last line (a run killed mid-write) so appended rows start on a fresh line."""
    with open(path, "rb+") as f:
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)


def read_records(path: str | os.PathLike) -> list[RolloutRecord]:
    """Every complete row of a sweep CSV as a record."""
    p = Path(path)
    if not p.exists():
        return []
    with open(p, newline="", encoding="utf-8") as f:
        text = f.read()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]
    return [record_from_row(r) for r in csv.DictReader(lines) if r.get("map_id") is not None and None not in r.values()]


def record_key(rec: RolloutRecord) -> Key:
    """The resume key of a run: ``(map_id, planner spec, seed)``."""
    return rec.map_id, rec.planner, int(rec.seed)


class CsvSink:
    """Appends rows to a sweep CSV (header first when new), flushing each one."""

    def __init__(self, path: str | os.PathLike, overwrite: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if overwrite and self.path.exists():
            self.path.unlink()
        new = not self.path.exists() or self.path.stat().st_size == 0
        if not new:
            _repair_tail(self.path)
            with open(self.path, newline="", encoding="utf-8") as f:
                header = next(csv.reader(f), [])
            if header != COLUMNS:
                raise ValueError(f"{self.path} has other columns than this version writes; use another --out or --overwrite")
        self._f = open(self.path, "a", newline="", encoding="utf-8")
        self._w = csv.DictWriter(self._f, fieldnames=COLUMNS)
        if new:
            self._w.writeheader()
            self._f.flush()

    def write(self, row: dict[str, Any]) -> None:
        """Append one row and flush it, so a killed sweep keeps it."""
        self._w.writerow({k: csv_text(row.get(k, "")) for k in COLUMNS})
        self._f.flush()

    def close(self) -> None:
        """Close the file."""
        self._f.close()
