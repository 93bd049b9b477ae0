"""Aggregate evaluation runs over training seeds with rliable (Agarwal et al. 2021): IQM, optimality gap, etc.

The input is the CSV rows of ``agv-aco evaluate`` (one file or more per *task*, e.g. the static and the
dynamic scene). Each spec is mapped to an *algorithm* and a *run* (:func:`algorithm_and_run`): a learned
policy ``ppo:DIR/NAME_s3.zip`` is run ``3`` of algorithm ``ppo:DIR/NAME_s*.zip`` (one trained model per
seed, so the runs are training seeds); a planner spec is its own algorithm and its runs are the sweep's
run seeds (the moving obstacles differ per run seed; in a static scene a deterministic planner's runs
are the same). A run's score on a task is a rate over the task's maps (:data:`METRICS`, in [0, 1],
1 best), so a score matrix is (runs, tasks) per algorithm, as rliable expects.

:func:`aggregate_table` gives the interquartile mean, the mean, the median and the optimality gap
(``1 - score`` below the target 1, averaged) with 95% stratified-bootstrap percentile intervals over
runs (rliable's ``StratifiedBootstrap``: runs are resampled within each task); :func:`improvement_table`
the probability of improvement P(X > Y) with its interval, and :func:`performance_profiles` the
fraction of run-task scores above each threshold, with bands. The intervals describe the spread over
runs (training seeds); the maps of a task are fixed, so map-to-map sampling error is not in them (the
per-spec Wilson intervals of :func:`envs.eval.summary.summarize` are). rliable (``pip install -e
'.[rl]'``: rliable 1.2.0 with arch 7.2.0 and pandas < 3, which arch 7.2 needs) is imported only here.
"""

from __future__ import annotations

import contextlib
import csv
import math
import re
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _true(v: Any) -> bool:
    return str(v).strip().lower() in ("true", "1", "yes")


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


#: per-run rates over a task's maps, each in [0, 1] with 1 best: name -> (rows -> score)
METRICS: dict[str, Callable[[Sequence[Mapping[str, Any]]], float]] = {
    "success": lambda rows: float(np.mean([_true(r["success"]) for r in rows])),
    # reached the goal without a single collision
    "clean_success": lambda rows: float(np.mean([_true(r["success"]) and _num(r["collisions"]) == 0 for r in rows])),
    # driven runs without a collision (a run that was not driven counts as not collision-free)
    "collision_free": lambda rows: float(np.mean([_true(r["driven"]) and _num(r["collisions"]) == 0 for r in rows])),
}
_SEED_IN_NAME = re.compile(r"_s(\d+)(?=(\.best)?\.zip)")


def algorithm_and_run(planner: str, seed: int | str) -> tuple[str, str]:
    """``("ppo:m/ppo_dyn_s3.zip", 0)`` -> ``("ppo:m/ppo_dyn_s*.zip", "3")``; a planner spec -> ``(spec, seed)``."""
    m = _SEED_IN_NAME.search(planner)
    if m and ":" in planner:
        return planner[:m.start(1)] + "*" + planner[m.end(1):], m.group(1)
    return planner, str(seed)


def read_rows(paths: Iterable[str | Path]) -> list[dict[str, str]]:
    """The rows of evaluate CSVs, concatenated."""
    rows: list[dict[str, str]] = []
    for p in paths:
        with Path(p).open(newline="") as fh:
            rows += list(csv.DictReader(fh))
    return rows


def score_matrices(tasks: Mapping[str, Sequence[Mapping[str, Any]]], metric: str = "clean_success",
                   label: Callable[[str, Any], tuple[str, str]] = algorithm_and_run,
                   algorithms: Sequence[str] | None = None, dropped: list[str] | None = None) -> dict[str, np.ndarray]:
    """Algorithm -> (runs, tasks) scores: ``METRICS[metric]`` of each run's rows in each task (tasks in order).

    Every run must have rows in every task: else a ValueError naming the gap, or, when a ``dropped``
    list is given, the run is left out and named in it. The runs are sorted (numerically when they are
    numbers). ``algorithms`` keeps and orders a subset.
    """
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {', '.join(METRICS)}, got {metric!r}")
    per: dict[str, dict[str, dict[str, list]]] = {}  # algo -> run -> task -> rows
    for task, rows in tasks.items():
        for r in rows:
            algo, run = label(r["planner"], r["seed"])
            per.setdefault(algo, {}).setdefault(run, {}).setdefault(task, []).append(r)
    names = list(algorithms) if algorithms is not None else list(per)
    out: dict[str, np.ndarray] = {}
    for algo in names:
        if algo not in per:
            raise ValueError(f"no rows of algorithm {algo!r}; there are: {', '.join(per)}")
        runs = sorted(per[algo], key=lambda s: (0, int(s), "") if s.isdigit() else (1, 0, s))
        if dropped is not None:
            gaps = [run for run in runs if any(not per[algo][run].get(task) for task in tasks)]
            dropped += [f"{algo} run {run}" for run in gaps]
            runs = [run for run in runs if run not in gaps]
            if not runs:
                continue
        mat = np.empty((len(runs), len(tasks)))
        for i, run in enumerate(runs):
            for j, task in enumerate(tasks):
                rows = per[algo][run].get(task)
                if not rows:
                    raise ValueError(f"algorithm {algo!r} run {run} has no rows in task {task!r}")
                mat[i, j] = METRICS[metric](rows)
        out[algo] = mat
    return out


def aggregate_table(scores: Mapping[str, np.ndarray], reps: int = 2000, seed: int = 0) -> dict[str, dict[str, tuple]]:
    """Algorithm -> {iqm, mean, median, optimality_gap: (value, low, high)} with stratified-bootstrap 95% intervals."""
    from rliable import library as rly
    from rliable import metrics

    def agg(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x), metrics.aggregate_median(x),
                         metrics.aggregate_optimality_gap(x, 1.0)])

    with _quiet(seed):
        point, ci = rly.get_interval_estimates(dict(scores), agg, reps=reps, random_state=np.random.RandomState(seed))
    keys = ("iqm", "mean", "median", "optimality_gap")
    return {a: {k: (float(point[a][i]), float(ci[a][0, i]), float(ci[a][1, i])) for i, k in enumerate(keys)}
            for a in scores}


def improvement_table(scores: Mapping[str, np.ndarray], pairs: Sequence[tuple[str, str]], reps: int = 2000,
                      seed: int = 0) -> dict[tuple[str, str], tuple[float, float, float]]:
    """(X, Y) -> P(X > Y) (ties count half, averaged over tasks) with its stratified-bootstrap 95% interval."""
    from rliable import library as rly
    from rliable import metrics

    d = {f"{i}": (scores[x], scores[y]) for i, (x, y) in enumerate(pairs)}
    with _quiet(seed):
        point, ci = rly.get_interval_estimates(d, metrics.probability_of_improvement, reps=reps,
                                               random_state=np.random.RandomState(seed))
    out = {}
    for i, pair in enumerate(pairs):
        lo, hi = np.ravel(ci[f"{i}"])
        out[pair] = (float(np.ravel(point[f"{i}"])[0]), float(lo), float(hi))
    return out


def performance_profiles(scores: Mapping[str, np.ndarray], taus: np.ndarray | None = None, reps: int = 2000,
                         seed: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Taus, algorithm -> fraction of run-task scores > tau, algorithm -> (2, len(taus)) 95% band."""
    from rliable import library as rly

    taus = np.linspace(0.0, 1.0, 41) if taus is None else np.asarray(taus, float)
    with _quiet(seed):  # create_performance_profile draws from numpy's global generator
        prof, cis = rly.create_performance_profile(dict(scores), taus, reps=reps)
    return taus, {a: np.asarray(v) for a, v in prof.items()}, {a: np.asarray(v) for a, v in cis.items()}


@contextlib.contextmanager
def _quiet(seed: int | None = None) -> Iterator[None]:
    """Seed numpy's global generator for the block (rliable's profiles, and arch 7.2 under rliable 1.2, draw from
    it despite ``random_state``), restoring it after; silence arch's warning that ``random_state`` is deprecated."""
    state = np.random.get_state()
    if seed is not None:
        np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
            yield
    finally:
        np.random.set_state(state)


def _fmt(t: tuple[float, float, float], pct: bool = True) -> str:
    v, lo, hi = t
    return f"{100 * v:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]" if pct else f"{v:.2f} [{lo:.2f}, {hi:.2f}]"


def aggregate_markdown(table: Mapping[str, Mapping[str, tuple]], scores: Mapping[str, np.ndarray]) -> str:
    """The aggregate table as Markdown (percent of the score; 95% stratified-bootstrap CIs)."""
    lines = ["| algorithm | runs x tasks | IQM % | mean % | median % | optimality gap % |", "|---|---:|---:|---:|---:|---:|"]
    for a, row in table.items():
        r, t = scores[a].shape
        lines.append(f"| `{a}` | {r} x {t} | {_fmt(row['iqm'])} | {_fmt(row['mean'])} | {_fmt(row['median'])} | "
                     f"{_fmt(row['optimality_gap'])} |")
    return "\n".join(lines)


def improvement_markdown(table: Mapping[tuple[str, str], tuple[float, float, float]]) -> str:
    """P(X > Y) rows as Markdown."""
    lines = ["| X | Y | P(X > Y) [95% CI] |", "|---|---|---:|"]
    for (x, y), t in table.items():
        lines.append(f"| `{x}` | `{y}` | {_fmt(t, pct=False)} |")
    return "\n".join(lines)
