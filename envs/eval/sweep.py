"""Evaluation sweeps: planners x maps x seeds through :func:`envs.eval.rollout.rollout`, one CSV row per run.

:func:`run_sweep` runs every (map, planner, seed) in worker processes (``forkserver``, plain data in,
one row dict out), writes each row to the CSV (:mod:`envs.eval.store`) and flushes it as it finishes,
and on a rerun skips the keys ``(map_id, planner, seed)`` already in the file (resume), so an
interrupted sweep keeps its rows and never repeats one.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import sys
import traceback
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from agv_aco.core.grid import GridMap
from agv_aco.plain import csv_text
from envs.eval.cases import MapCase
from envs.eval.drivers import driver_kinds, register_driver_kind
from envs.eval.rollout import RolloutRecord, record_from_row, rollout
from envs.eval.specs import check_specs, parse_eval_spec
from envs.eval.store import CsvSink, read_records, record_key

#: the default planners of ``agv-aco evaluate``: the optimum, the unsafe baseline and the two ACOs
DEFAULT_PLANNERS = "astar,astar:corner_cutting=true,aco-basic,aco-improved"


_CASES: dict[str, MapCase] = {}
_OPTS: dict[str, Any] = {}


def _warm_up(specs: Sequence[str]) -> None:
    """Load every planner's numba kernels (and the env's) on a 4x4 map, so no run's plan time includes compiling."""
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
    bar = tqdm(total=len(todo), disable=not progress, unit="run", desc="evaluate", file=sys.stderr)

    def take(ok: bool, payload: Any) -> None:
        if ok:
            sink.write(payload)
            new.append(record_from_row({k: csv_text(v) for k, v in payload.items()}))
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
