"""Evaluation sweeps: planners x maps x seeds through :func:`envs.rollout.rollout`, one CSV row per run.

* Map cases (:class:`MapCase`: an id, a grid, a start and a goal) come from the random-map
  generator (:func:`generated_cases`, the paper's corner-to-corner task) or from map files
  (:func:`file_cases`: the project's ``maps/`` and MovingAI ``.map`` files, read in place) with a
  task chosen by :func:`corner_task` (the free cells nearest the top-left and bottom-right corners
  inside the largest connected region) or :func:`random_task` (a seeded random pair in that region,
  at least 40% of the map's diagonal apart).
* :func:`run_sweep` runs every (map, planner, seed) in worker processes (``forkserver``, plain data
  in, one row dict out), writes each row to the CSV and flushes it as it finishes, and on a rerun
  skips the keys ``(map_id, planner, seed)`` already in the file (resume), so an interrupted sweep
  keeps its rows and never repeats one.
* :func:`summarize` gives a per-planner table with 95% confidence intervals (``agv_aco.stats``).
"""

from __future__ import annotations

import csv
import math
import multiprocessing as mp
import os
import sys
import traceback
import zlib
from collections import deque
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agv_aco.grid import Cell, GridMap
from agv_aco.maps import load_map, random_map
from agv_aco.stats import Estimate, mean_ci, proportion_ci
from envs.rollout import COLUMNS, EvalSpec, RolloutRecord, driver_kinds, parse_eval_spec, record_from_row, register_driver_kind

#: the default planners of ``agv-aco evaluate``: the optimum, the unsafe baseline and the two ACOs
DEFAULT_PLANNERS = "astar,astar:corner_cutting=true,aco-basic,aco-improved"

Key = tuple[str, str, int]


@dataclass
class MapCase:
    """One evaluation task: a map, its id (the CSV's ``map_id``), a start and a goal cell."""

    map_id: str
    grid: GridMap
    start: Cell
    goal: Cell


def generated_cases(n: int, size: int | tuple[int, int] = 20, density: float = 0.3, seed: int = 0) -> list[MapCase]:
    """``n`` random maps (seeds ``seed .. seed + n - 1``), top-left to bottom-right cell, start and goal connected."""
    h, w = (size, size) if isinstance(size, (int, np.integer)) else size
    out = []
    for i in range(int(n)):
        s = int(seed) + i
        g = random_map(h, w, density, seed=s)
        out.append(MapCase(f"random-{h}x{w}-d{density:g}-s{s}", g, (0, 0), (h - 1, w - 1)))
    return out


def largest_region(grid: GridMap) -> np.ndarray:
    """Boolean mask of the largest 4-connected free region (= connected under the forbidden-grid rule)."""
    free = ~grid.occupancy
    h, w = free.shape
    label = np.full((h, w), -1, dtype=np.int64)
    best, best_n, n_lab = -1, 0, 0
    for r0, c0 in zip(*np.nonzero(free), strict=True):
        if label[r0, c0] >= 0:
            continue
        label[r0, c0] = n_lab
        q, count = deque([(int(r0), int(c0))]), 0
        while q:
            r, c = q.popleft()
            count += 1
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < h and 0 <= cc < w and free[rr, cc] and label[rr, cc] < 0:
                    label[rr, cc] = n_lab
                    q.append((rr, cc))
        if count > best_n:
            best, best_n = n_lab, count
        n_lab += 1
    if best < 0:
        raise ValueError(f"map {grid.name or grid!r} has no free cell")
    return label == best


def corner_task(grid: GridMap) -> tuple[Cell, Cell]:
    """The free cells nearest (Euclidean) the top-left and bottom-right corners, in the largest connected region."""
    region = largest_region(grid)
    rows, cols = np.nonzero(region)
    h, w = grid.shape
    i = int(np.argmin(rows.astype(float) ** 2 + cols.astype(float) ** 2))
    j = int(np.argmin((h - 1 - rows).astype(float) ** 2 + (w - 1 - cols).astype(float) ** 2))
    return (int(rows[i]), int(cols[i])), (int(rows[j]), int(cols[j]))


def random_task(grid: GridMap, seed: int, min_fraction: float = 0.4, tries: int = 1000) -> tuple[Cell, Cell]:
    """A seeded random start/goal pair in the largest region, >= ``min_fraction`` of the diagonal apart if possible."""
    region = largest_region(grid)
    rows, cols = np.nonzero(region)
    rng = np.random.default_rng(seed)
    want = min_fraction * math.hypot(*grid.shape)
    best, best_d = None, -1.0
    for _ in range(tries):
        a, b = rng.integers(len(rows), size=2)
        d = math.hypot(rows[a] - rows[b], cols[a] - cols[b])
        if d > best_d:
            best, best_d = (a, b), d
        if d >= want:
            break
    a, b = best
    return (int(rows[a]), int(cols[a])), (int(rows[b]), int(cols[b]))


def file_cases(paths: Iterable[str | os.PathLike], task: str = "corners", seed: int = 0,
               start: Cell | None = None, goal: Cell | None = None) -> list[MapCase]:
    """Map files (MovingAI ``.map`` or 0/1 text) with a task: ``corners``, ``random`` (seeded) or the given cells."""
    if task not in ("corners", "random"):
        raise ValueError(f"task must be 'corners' or 'random', got {task!r}")
    out = []
    for p in paths:
        g = load_map(p)
        stem = Path(p).stem
        if task == "random":
            s, e = random_task(g, seed + zlib.crc32(stem.encode()) % 100000)
            map_id = f"{stem}-task{seed}"
        else:
            s, e = corner_task(g)
            map_id = stem
        s, e = start or s, goal or e
        if start or goal:
            map_id = f"{stem}-{s[0]}.{s[1]}-{e[0]}.{e[1]}"
        out.append(MapCase(map_id, g, g.check_cell(s, "start"), g.check_cell(e, "goal")))
    return out


# --- CSV ------------------------------------------------------------------------------------------
def _cell_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    if isinstance(v, (np.floating, np.integer)):
        return _cell_text(v.item())
    return str(v)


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
        self._w.writerow({k: _cell_text(row.get(k, "")) for k in COLUMNS})
        self._f.flush()

    def close(self) -> None:
        """Close the file."""
        self._f.close()


# --- workers --------------------------------------------------------------------------------------
_CASES: dict[str, MapCase] = {}
_OPTS: dict[str, Any] = {}


def _warm_up(specs: Sequence[str]) -> None:
    """Load every planner's numba kernels (and the env's) on a 4x4 map, so no run's plan time includes compiling."""
    from envs.rollout import rollout

    g = GridMap(np.zeros((4, 4), dtype=bool))
    for spec in specs:
        es = parse_eval_spec(spec)
        if es.kind == "planner":
            try:
                rollout(g, (0, 0), (3, 3), es, 0, stuck_time_s=1.0, env_kwargs={"time_limit": 2.0})
            except Exception:  # the real run reports it
                pass


def _init_worker(cases: list[MapCase], opts: dict[str, Any], kinds: dict, modules: list[str],
                 warm: Sequence[str] = ()) -> None:
    import importlib

    for m in modules:
        importlib.import_module(m)
    for prefix, factory in kinds.items():
        register_driver_kind(prefix, factory)
    _CASES.clear()
    _CASES.update({c.map_id: c for c in cases})
    _OPTS.clear()
    _OPTS.update(opts)
    _warm_up(warm)


def _run_one(map_id: str, spec: str, seed: int) -> tuple[bool, Any]:
    """One run in a worker: (True, row) or (False, error text)."""
    from envs.rollout import rollout

    c = _CASES[map_id]
    try:
        rec = rollout(c.grid, c.start, c.goal, spec, seed, map_id=map_id, **_OPTS)
        return True, rec.to_row()
    except Exception:  # reported by the parent, never written as a row
        return False, f"{map_id} {spec} seed {seed}: {traceback.format_exc(limit=3)}"


@dataclass
class SweepResult:
    """What a sweep did: every record now in the CSV, how many were new or skipped, errors."""

    records: list[RolloutRecord]
    new: int
    skipped: int
    errors: list[str]


def check_specs(specs: Sequence[str]) -> list[EvalSpec]:
    """Parse every spec (errors name the bad one) and refuse duplicates."""
    parsed = [parse_eval_spec(s) for s in specs]
    texts = [p.text for p in parsed]
    dup = sorted({t for t in texts if texts.count(t) > 1})
    if dup:
        raise ValueError(f"spec {dup[0]!r} is given twice")
    if not parsed:
        raise ValueError("no planner spec given")
    return parsed


def run_sweep(cases: Sequence[MapCase], specs: Sequence[str], seeds: Sequence[int], out: str | os.PathLike,
              workers: int = 1, env_kwargs: dict[str, Any] | None = None, stuck_time_s: float = 8.0,
              overwrite: bool = False, progress: bool = True, limit: int | None = None,
              modules: Sequence[str] = ()) -> SweepResult:
    """Run every (case, spec, seed) not yet in ``out``; append each row as it finishes.

    ``limit`` stops after that many new runs (a controlled interruption, for tests). ``modules``
    are imported in each worker first (modules that register driver kinds).
    """
    parsed = check_specs(specs)
    ids = [c.map_id for c in cases]
    if len(set(ids)) != len(ids):
        raise ValueError("map ids must be unique")
    fp = tuple(float(v) for v in (env_kwargs or {}).get("footprint", (0.6, 0.4)))
    existing = [] if overwrite else read_records(out)
    other = {(r.footprint_length, r.footprint_width) for r in existing} - {fp}
    if other:
        a = sorted(other)[0]
        raise ValueError(f"{out} holds runs with footprint {a[0]:g}x{a[1]:g} m, this sweep drives {fp[0]:g}x{fp[1]:g}; "
                         "use another --out or --overwrite")
    done = {record_key(r) for r in existing}
    todo = [(c.map_id, p.text, int(s)) for c in cases for s in seeds for p in parsed if (c.map_id, p.text, int(s)) not in done]
    skipped = sum(1 for c in cases for s in seeds for p in parsed) - len(todo)
    if limit is not None:
        todo = todo[: int(limit)]
    opts = {"env_kwargs": dict(env_kwargs or {}), "stuck_time_s": float(stuck_time_s)}
    kinds = driver_kinds()
    sink = CsvSink(out, overwrite=overwrite)
    new: list[RolloutRecord] = []
    errors: list[str] = []
    from tqdm import tqdm

    bar = tqdm(total=len(todo), disable=not progress, unit="run", desc="evaluate", file=sys.stderr)

    def take(ok: bool, payload: Any) -> None:
        if ok:
            sink.write(payload)
            new.append(record_from_row({k: _cell_text(v) for k, v in payload.items()}))
        else:
            errors.append(payload)
        bar.update(1)

    try:
        if workers <= 1 or len(todo) <= 1:
            _init_worker(list(cases), opts, kinds, list(modules), sorted({k[1] for k in todo}))
            for key in todo:
                take(*_run_one(*key))
        else:
            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            used = {k[0] for k in todo}
            with ProcessPoolExecutor(max_workers=int(workers), mp_context=mp.get_context(method), initializer=_init_worker,
                                     initargs=([c for c in cases if c.map_id in used], opts, kinds, list(modules),
                                               sorted({k[1] for k in todo}))) as ex:
                pending = set()
                it = iter(todo)
                try:
                    for key in it:  # keep a bounded queue so an interrupt loses little queued work
                        pending.add(ex.submit(_run_one, *key))
                        if len(pending) >= 4 * int(workers):
                            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                            for f in finished:
                                take(*f.result())
                    for f in list(pending):
                        take(*f.result())
                except BaseException:
                    for f in pending:
                        f.cancel()
                    raise
    finally:
        bar.close()
        sink.close()
    return SweepResult(existing + new, len(new), skipped, errors)


# --- summary --------------------------------------------------------------------------------------
def _est(e: Estimate, digits: int = 3, pct: bool = False) -> str:
    if e.n == 0 or math.isnan(e.value):
        return "n/a"
    if pct:
        return f"{100 * e.value:.0f}% [{100 * e.low:.0f}, {100 * e.high:.0f}]"
    return f"{e.value:.{digits}g} [{e.low:.{digits}g}, {e.high:.{digits}g}]"


def summarize(records: Sequence[RolloutRecord], order: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Per planner: rates (Wilson CIs) and means (t CIs); collision and clearance figures over driven runs.

    ``success``: reached the goal; ``clean``: reached it without a single collision (both over all runs).
    """
    by: dict[str, list[RolloutRecord]] = {}
    for r in records:
        by.setdefault(r.planner, []).append(r)
    names = [n for n in (order or []) if n in by] + [n for n in by if n not in (order or [])]
    rows = []
    for name in names:
        rs = by[name]
        driven = [r for r in rs if r.driven]
        ok = [r for r in driven if r.success]
        mins = [r.min_clearance for r in driven]
        rows.append({
            "planner": name, "runs": len(rs), "maps": len({r.map_id for r in rs}),
            "plan_success": proportion_ci(sum(r.plan_success for r in rs), len(rs)),
            "success": proportion_ci(len(ok), len(rs)),
            "clean": proportion_ci(sum(r.collisions == 0 for r in ok), len(rs)),
            "collision_rate": proportion_ci(sum(r.collisions >= 1 for r in driven), len(driven)),
            "collisions": mean_ci([r.collisions for r in driven]),
            "contact_time_s": mean_ci([r.contact_time_s for r in driven]),
            "min_clearance": mean_ci(mins),
            "worst_clearance": float(min(mins)) if mins else math.nan,
            "mean_clearance": mean_ci([r.mean_clearance for r in driven]),
            "corner_cut_rate": proportion_ci(sum((r.corner_cuts or 0) > 0 for r in rs if r.plan_success),
                                             sum(r.plan_success for r in rs)),
            "planned_length": mean_ci([r.planned_length for r in rs]),
            "driven_length": mean_ci([r.driven_length for r in ok]),
            "turns": mean_ci([r.turns for r in rs]),
            "driven_turns": mean_ci([r.driven_turns for r in ok]),
            "time_to_goal_s": mean_ci([r.time_to_goal_s for r in ok]),
            "plan_time_ms": mean_ci([1000 * r.plan_time_s for r in rs]),
            "stuck_rate": proportion_ci(sum(r.stuck for r in driven), len(driven)),
        })
    return rows


SUMMARY_COLUMNS = [
    ("planner", "planner"), ("runs", "runs"), ("success", "success"), ("clean", "clean success"),
    ("collision_rate", "collision rate"),
    ("collisions", "collisions / run"), ("min_clearance", "min clearance m"), ("worst_clearance", "worst m"),
    ("planned_length", "planned length"), ("driven_length", "driven length (ok)"), ("turns", "planned turns"),
    ("time_to_goal_s", "time to goal s (ok)"), ("plan_time_ms", "plan time ms"), ("stuck_rate", "stuck"),
]


def summary_markdown(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str]] = SUMMARY_COLUMNS) -> str:
    """The summary as a Markdown table: value [95% CI low, high]; rates in %."""
    head = "| " + " | ".join(t for _, t in columns) + " |"
    sep = "|" + "|".join("---" if k == "planner" else "---:" for k, _ in columns) + "|"
    lines = [head, sep]
    for r in rows:
        cells = []
        for k, _ in columns:
            v = r[k]
            if isinstance(v, Estimate):
                pct = k.endswith("rate") or k in ("success", "clean", "plan_success")
                cells.append(_est(v, 3, pct))
            elif isinstance(v, float):
                cells.append("n/a" if math.isnan(v) else f"{v:.3g}")
            else:
                cells.append(f"`{v}`" if k == "planner" else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def paired_collisions(records: Sequence[RolloutRecord], unsafe: str, safe: str) -> dict[str, Any]:
    """On the (map, seed) runs where ``unsafe`` collided: how often ``safe`` collided too."""
    idx = {(r.map_id, r.seed, r.planner): r for r in records}
    hit = [(m, s) for (m, s, p), r in idx.items() if p == unsafe and r.driven and r.collisions >= 1]
    both = [k for k in hit if (k[0], k[1], safe) in idx and idx[(k[0], k[1], safe)].driven]
    safe_coll = [k for k in both if idx[(k[0], k[1], safe)].collisions >= 1]
    return {"unsafe": unsafe, "safe": safe, "unsafe_collided": len(hit), "paired": len(both),
            "safe_collided": len(safe_coll), "safe_rate": proportion_ci(len(safe_coll), len(both))}


__all__ = ["DEFAULT_PLANNERS", "CsvSink", "MapCase", "SweepResult", "check_specs", "corner_task", "file_cases",
           "generated_cases", "largest_region", "paired_collisions", "random_task", "read_records", "record_key",
           "run_sweep", "summarize", "summary_markdown"]
