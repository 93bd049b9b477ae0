"""The results file of a sweep: a CSV of one row per run, appended and flushed row by row, read back as records.

Reading is strict: a header cut mid-line, other columns, a row with the wrong number of fields, a
cell that is not of its column's type (a number, ``true``/``false``) or a repeated run key is a
``ValueError`` naming the file and the line. The only damage tolerated is the one a killed sweep
leaves: a partial *last* line after a complete header (no newline at its end), which reading skips
and :class:`CsvSink` cuts before appending. Nothing here ever truncates a file to nothing.
:func:`results_lock` is the lock a sweep holds on its CSV (``fcntl.flock`` on ``runs.csv.lock``).
"""

from __future__ import annotations

import csv
import fcntl
import io
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import fields
from pathlib import Path
from typing import Any

from agv_aco.plain import csv_text
from agv_aco.validate import input_file
from envs.eval.rollout import COLUMNS, RolloutRecord, record_from_row

Key = tuple[str, str, int]

_HELP = "repair or move it, use another --out, or --overwrite to replace it"
_INT = re.compile(r"-?\d+")


def _column_kinds() -> dict[str, str]:
    kinds = {}
    for f in fields(RolloutRecord):
        if f.name not in COLUMNS:
            continue
        default = f.default
        kinds[f.name] = "bool" if isinstance(default, bool) else "int" if f.name == "seed" else \
            "float" if isinstance(default, float) else "text"
    return kinds


_KINDS = _column_kinds()


def lock_path(csv_path: str | os.PathLike) -> Path:
    """The lock file beside a results CSV: ``runs.csv`` -> ``runs.csv.lock``."""
    return Path(f"{os.fspath(csv_path)}.lock")


def _split_tail(data: bytes) -> tuple[bytes, bytes]:
    """(the complete lines, a partial last line without its newline)."""
    cut = data.rfind(b"\n") + 1
    return data[:cut], data[cut:]


def _check_cell(p: Path, line: int, name: str, value: str) -> None:
    kind = _KINDS[name]
    if kind == "bool":
        ok = value.lower() in ("true", "false")
        want = "true or false"
    elif kind == "int":
        ok = bool(_INT.fullmatch(value)) and (name != "seed" or int(value) >= 0)
        want = "an integer >= 0"
    elif kind == "float":
        want = "a number (empty for none)"
        try:
            ok = value == "" or isinstance(float(value), float)
        except ValueError:
            ok = False
    else:
        ok = bool(value) or name not in ("map_id", "planner")
        want = "non-empty text"
    if not ok:
        raise ValueError(f"{p} line {line}: column {name} must be {want}, got {value!r}; {_HELP}")


def read_numbered(path: str | os.PathLike) -> list[tuple[int, RolloutRecord]]:
    """Every complete row of a sweep CSV as ``(line number, record)``; a damaged file is a ValueError naming the line."""
    p = Path(path)
    if not p.exists():
        return []
    input_file(p, "results file", max_bytes=None)  # a folder, a FIFO, a device: refused before reading
    with open(p, "rb") as f:
        data = f.read()
    complete, partial = _split_tail(data)
    try:
        text = complete.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = complete[: exc.start].count(b"\n") + 1
        raise ValueError(f"{p} line {line}: not UTF-8 text; {_HELP}") from None
    if not text:
        if partial:
            raise ValueError(f"{p} line 1: the header is cut mid-line ({partial[:40].decode('utf-8', 'replace')!r}); "
                             f"{_HELP}")
        return []
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader)
        if header != COLUMNS:
            raise ValueError(f"{p} line 1: other columns than this version writes (expected {','.join(COLUMNS[:3])},... "
                             f"{len(COLUMNS)} columns, got {len(header)}); {_HELP}")
        out: list[tuple[int, RolloutRecord]] = []
        seen: dict[Key, int] = {}
        start = reader.line_num + 1
        for row in reader:
            line, start = start, reader.line_num + 1
            if len(row) != len(COLUMNS):
                what = "an empty line" if not row else f"{len(row)} fields"
                raise ValueError(f"{p} line {line}: {what}, expected {len(COLUMNS)} fields; {_HELP}")
            for name, value in zip(COLUMNS, row, strict=True):
                _check_cell(p, line, name, value)
            rec = record_from_row(dict(zip(COLUMNS, row, strict=True)))
            key = record_key(rec)
            if key in seen:
                raise ValueError(f"{p} line {line}: the run {key} is already on line {seen[key]}; {_HELP}")
            seen[key] = line
            out.append((line, rec))
    except csv.Error as exc:
        raise ValueError(f"{p} line {reader.line_num}: {exc}; {_HELP}") from None
    return out


def read_records(path: str | os.PathLike) -> list[RolloutRecord]:
    """Every complete row of a sweep CSV as a record (see :func:`read_numbered` for what is refused)."""
    return [rec for _, rec in read_numbered(path)]


def record_key(rec: RolloutRecord) -> Key:
    """The resume key of a run: ``(map_id, planner spec, seed)``."""
    return rec.map_id, rec.planner, int(rec.seed)


def _repair_tail(path: Path) -> None:
    """Cut a partial last line (a run killed mid-write) so appended rows start on a fresh line; a cut header is an error."""
    with open(path, "rb+") as f:
        data = f.read()
        complete, partial = _split_tail(data)
        if partial and not complete:
            raise ValueError(f"{path} line 1: the header is cut mid-line; {_HELP}")
        if partial:
            f.truncate(len(complete))


class CsvSink:
    """Appends rows to a sweep CSV (header first when new), flushing each one.

    ``overwrite`` starts the file afresh; otherwise an existing file must have this version's header
    (checked, never rewritten) and only a partial last line is cut.
    """

    def __init__(self, path: str | os.PathLike, overwrite: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = overwrite or not self.path.exists() or self.path.stat().st_size == 0
        if not new:
            _repair_tail(self.path)
            with open(self.path, newline="", encoding="utf-8") as f:
                header = next(csv.reader(f), [])
            if header != COLUMNS:
                raise ValueError(f"{self.path} line 1: other columns than this version writes; {_HELP}")
        self._f = open(self.path, "w" if new else "a", newline="", encoding="utf-8")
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


@contextmanager
def results_lock(csv_path: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive ``flock`` on ``runs.csv.lock`` (holding this pid) while the block runs; never waits.

    A second sweep on the same CSV gets a ValueError naming the pid that holds it. After a clean exit
    the lock file is removed (while still locked); a sweep that locked a file already removed that way
    (its inode is no longer the path's) refuses, so two sweeps never hold two different lock files.
    """
    lock = lock_path(csv_path)
    if lock.is_dir():
        raise ValueError(f"the lock file {lock} of {csv_path} is a folder; use another --out")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            raise ValueError(f"another evaluate is writing {csv_path} (pid {pid}, lock {lock}); wait for it to finish "
                             "or use another --out") from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            raise ValueError(f"another evaluate is writing {csv_path} (it removed the lock {lock} as this one took it); "
                             "run again")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield lock
        lock.unlink(missing_ok=True)  # a clean exit: nothing left beside the CSV (still locked while removed)
    finally:
        os.close(fd)  # releases the lock
