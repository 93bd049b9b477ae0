"""Experiments as pure functions returning tables: Table 2 reproduction, ablation, multi-map runs, rho sweep.

A table is a list of plain dicts (one per row), ready for CSV, JSON or Markdown
(:mod:`agv_aco.experiments.tables`). Every function takes explicit seeds, so a table is
reproducible; ``progress=True`` shows a tqdm bar on stderr.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.metrics import path_clearance
from agv_aco.maps.catalog import default_task
from agv_aco.planners import PlanResult, plan, planner_info

#: Table 2 of the paper (20x20 random map, 30 runs, M = 50, NC_max = 50; times in MATLAB seconds).
PAPER_TABLE2: dict[str, tuple[float, float]] = {
    "length": (35.1, 33.6),
    "turns": (19, 14),
    "iterations_to_stable": (16, 9),
    "time_to_stable_s": (0.259, 0.175),
    "run_time_s": (1.130, 1.268),
}
INDICATORS: dict[str, str] = {
    "length": "path length",
    "turns": "turning times",
    "iterations_to_stable": "iterations until stable",
    "time_to_stable_s": "time until stable (s)",
    "run_time_s": "program run time (s)",
    "stuck_total": "stuck ants per run",
    "clearance_min": "min clearance to obstacles",
    "success": "success rate",
}


@dataclass
class RunSet:
    """The runs of one planner over a list of seeds on one map and task."""

    planner: str
    options: dict[str, Any]
    seeds: list[int]
    results: list[PlanResult]

    def values(self, key: str) -> np.ndarray:
        """One indicator per run (``length``, ``turns``, ``success`` or a ``stats`` key); nan where missing."""
        out = []
        for r in self.results:
            if key == "length":
                out.append(r.length if r.success else np.nan)
            elif key == "turns":
                out.append(r.turns if r.success else np.nan)
            elif key == "success":
                out.append(float(r.success))
            else:
                v = r.stats.get(key, np.nan)
                out.append(np.nan if v is None else float(v))
        return np.asarray(out, dtype=float)

    def history(self, key: str = "best_so_far") -> np.ndarray:
        """(runs, iterations) array of one history series."""
        return np.vstack([np.asarray(r.history[key], dtype=float) for r in self.results])

    def best(self) -> PlanResult:
        """The shortest successful run; ties go to fewer turns, then to the earlier seed."""
        ok = [r for r in self.results if r.success]
        return min(ok, key=lambda r: (round(r.length, 9), r.turns)) if ok else self.results[0]


def run_seeds(grid: GridMap, start: Cell, goal: Cell, planner: str, seeds: Iterable[int], progress: Any = None,
              **options: Any) -> RunSet:
    """Run ``planner`` once per seed (a tqdm bar, if given, is advanced once per run).

    Each successful result gets ``stats["clearance_min"]`` / ``["clearance_mean"]``: the distance of
    its centre line from obstacle squares (0 = it touches an obstacle corner), the safety claim.
    """
    seeds = [int(s) for s in seeds]
    results = []
    for s in seeds:
        was_enabled = gc.isenabled()
        gc.disable()  # as timeit does: a collection of a large heap would land in one run's time
        try:
            r = plan(grid, start, goal, planner=planner, seed=s, **options)
        finally:
            if was_enabled:
                gc.enable()
        if r.success:
            c = path_clearance(grid, r.path, walls=False)
            r.stats["clearance_min"], r.stats["clearance_mean"] = c.minimum, c.mean
        results.append(r)
        if progress is not None:
            progress.update(1)
    return RunSet(planner, dict(options), seeds, results)


def _bar(total: int, enabled: bool, desc: str) -> tqdm:
    return tqdm(total=total, disable=not enabled, desc=desc, leave=False)


def warm_up(grid: GridMap, start: Cell, goal: Cell, planners: Sequence[str] = ("aco-basic", "aco-improved")) -> None:
    """Compile (or load from cache) the numba kernels so timings exclude compilation."""
    for p in planners:
        plan(grid, start, goal, planner=p, seed=0, ants=2, iterations=2)


def astar_optimum(grid: GridMap, start: Cell, goal: Cell, corner_cutting: bool) -> float:
    """A* optimal length under the given corner rule (dead corners never change the optimum)."""
    r = plan(grid, start, goal, planner="astar", corner_cutting=corner_cutting)
    return r.length if r.success else float("nan")


def _rules(planner: str, options: dict[str, Any]) -> bool:
    """Whether ``planner`` with ``options`` plans under corner cutting (the A* optimum it is compared with)."""
    info = planner_info(planner)
    return bool(getattr(info.configure({k: v for k, v in options.items() if k in info.defaults}), "corner_cutting", False))


@dataclass
class Table2:
    """Table 2 reproduced: rows (list of dicts), the run sets behind them, and the A* optima."""

    rows: list[dict[str, Any]]
    basic: RunSet
    improved: RunSet
    astar: dict[str, float]
    extra: dict[str, RunSet] = field(default_factory=dict)


def _stats(v: np.ndarray) -> tuple[float, float]:
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0


def table2(grid: GridMap, start: Cell, goal: Cell, seeds: int | Sequence[int] = 30, ants: int = 50,
           iterations: int = 50, basic: str = "aco-basic", improved: str = "aco-improved",
           basic_options: dict | None = None, improved_options: dict | None = None, progress: bool = False,
           extra: Sequence[str] = ()) -> Table2:
    """The paper's protocol: ``seeds`` runs of basic and improved ACO on one map; mean, std, ratios, paper values."""
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    bo = {"ants": ants, "iterations": iterations, **(basic_options or {})}
    io = {"ants": ants, "iterations": iterations, **(improved_options or {})}
    warm_up(grid, start, goal, [basic, improved, *extra])
    bar = _bar(len(seed_list) * (2 + len(extra)), progress, "table 2")
    b, i = run_interleaved(grid, start, goal, (basic, bo), (improved, io), seed_list, bar)
    ex = {name: run_seeds(grid, start, goal, name, seed_list, bar, ants=ants, iterations=iterations) for name in extra}
    bar.close()
    opt = {"basic_rules": astar_optimum(grid, start, goal, _rules(basic, bo)),
           "improved_rules": astar_optimum(grid, start, goal, _rules(improved, io))}
    rows = []
    for key, label in INDICATORS.items():
        bm, bs = _stats(b.values(key))
        im, is_ = _stats(i.values(key))
        pb, pi = PAPER_TABLE2.get(key, (np.nan, np.nan))
        row = {"indicator": label, "key": key, "basic_mean": bm, "basic_std": bs, "improved_mean": im,
               "improved_std": is_, "ratio": im / bm if bm else float("nan"), "paper_basic": pb, "paper_improved": pi,
               "paper_ratio": pi / pb if pb == pb else float("nan"),
               "astar_basic_rules": opt["basic_rules"] if key == "length" else float("nan"),
               "astar_improved_rules": opt["improved_rules"] if key == "length" else float("nan"),
               "basic_median": _median(b.values(key)), "improved_median": _median(i.values(key))}
        if key in TIMING:  # machine time: the median of the per-seed ratios, with its interval
            pr = paired_ratio(b.values(key), i.values(key))
            row.update(ratio=pr["median"], ratio_low=pr["low"], ratio_high=pr["high"], ratio_pairs=pr["pairs"],
                       ratio_kind="median of paired per-seed ratios", resolved=pr["resolved"])
        else:
            row.update(ratio_low=float("nan"), ratio_high=float("nan"), ratio_pairs=0, ratio_kind="ratio of the means",
                       resolved=True)
        for name, rs in ex.items():
            row[f"{name}_mean"], row[f"{name}_std"] = _stats(rs.values(key))
        rows.append(row)
    return Table2(rows, b, i, opt, ex)


#: the indicators measured in machine time: reported as paired per-seed ratios with an interval
TIMING = ("time_to_stable_s", "run_time_s")


def run_interleaved(grid: GridMap, start: Cell, goal: Cell, first: tuple[str, dict[str, Any]],
                    second: tuple[str, dict[str, Any]], seeds: Sequence[int], progress: Any = None) -> tuple[RunSet, RunSet]:
    """Both planners on each seed in turn, the order alternating seed by seed (first, second; second, first; ...).

    A slow spell of the machine (other load, a frequency change) then lands on both runs of a pair,
    not on one planner's whole block, so the per-seed time ratios compare like with like.
    """
    out: dict[int, list[PlanResult]] = {0: [], 1: []}
    for k, s in enumerate(int(x) for x in seeds):
        for j in ((0, 1) if k % 2 == 0 else (1, 0)):
            name, opts = (first, second)[j]
            out[j].append(run_seeds(grid, start, goal, name, [s], progress, **opts).results[0])
    seed_list = [int(x) for x in seeds]
    return (RunSet(first[0], dict(first[1]), seed_list, out[0]), RunSet(second[0], dict(second[1]), seed_list, out[1]))


def median_interval(v: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The distribution-free (order-statistic) interval for the median: [x_(k), x_(n+1-k)], binomial coverage >= level.

    NaN when n is too small for that coverage (n < 6 at 95%).
    """
    x = np.sort(np.asarray(v, dtype=float)[np.isfinite(v)])
    n = len(x)
    alpha = (1.0 - level) / 2.0
    k, cdf = 0, 0.0  # the largest k with P(Binom(n, 1/2) <= k - 1) <= alpha
    for j in range(n + 1):
        cdf += math.comb(n, j) / 2.0 ** n
        if cdf > alpha:
            k = j
            break
    if k == 0:
        return float("nan"), float("nan")
    return float(x[k - 1]), float(x[n - k])


def paired_ratio(basic: np.ndarray, improved: np.ndarray, level: float = 0.95) -> dict[str, Any]:
    """Per-seed ratios improved / basic (pairs with both finite and basic > 0): median, its interval, resolved.

    ``resolved`` is False when the interval contains 1 (or cannot be formed): the data do not say which is faster.
    """
    b, i = np.asarray(basic, dtype=float), np.asarray(improved, dtype=float)
    ok = np.isfinite(b) & np.isfinite(i) & (b > 0)
    r = i[ok] / b[ok]
    low, high = median_interval(r, level)
    resolved = bool(np.isfinite(low) and (high < 1.0 or low > 1.0))
    return {"median": _median(r), "low": low, "high": high, "pairs": int(ok.sum()), "resolved": resolved}


def _median(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else float("nan")


def summarize_runs(rs: RunSet, optimum: float | None = None) -> dict[str, Any]:
    """One row of means and stds of a run set (plus the gap to ``optimum`` when given)."""
    row: dict[str, Any] = {"planner": rs.planner, "runs": len(rs.results)}
    for key in ("length", "turns", "iterations_to_stable", "time_to_stable_s", "run_time_s", "stuck_total", "success",
                "clearance_min"):
        row[f"{key}_mean"], row[f"{key}_std"] = _stats(rs.values(key))
    if optimum is not None:
        row["astar"] = optimum
        row["gap_pct"] = 100.0 * (row["length_mean"] / optimum - 1.0) if optimum == optimum else float("nan")
        row["optimal_runs"] = float(np.mean(np.abs(rs.values("length") - optimum) < 1e-6))
    return row


#: Ablation rows: label -> (planner, options); same seeds for all.
ABLATION: dict[str, tuple[str, dict[str, Any]]] = {
    "basic": ("aco-basic", {}),
    "+ init pheromone (eq. 6)": ("aco-basic+init", {}),
    "+ heuristic repaired (eq. 10)": ("aco-basic+heuristic", {}),
    "+ heuristic literal (eq. 10)": ("aco-basic+literal", {}),
    "+ dynamic alpha (eq. 12)": ("aco-basic+alpha", {}),
    "+ forbidden grid + dead corners": ("aco-basic+grid", {}),
    "+ tau bounds (MAX-MIN)": ("aco-basic+bounds", {}),
    "all (improved, repaired eq. 10)": ("aco-improved", {}),
    "all (improved, literal eq. 10)": ("aco-improved-literal", {}),
    "all but init": ("aco-improved", {"init_pheromone": False}),
    "all but heuristic": ("aco-improved", {"heuristic": "basic"}),
    "all but dynamic alpha": ("aco-improved", {"dynamic_alpha": False}),
    "all but grid (corner cutting, no dead corners)": ("aco-improved", {"corner_cutting": True, "dead_corners": "none"}),
    "all but bounds": ("aco-improved", {"tau_min": None, "tau_max": None}),
    "all, dead corners fixpoint (until no change)": ("aco-improved", {"dead_corners": "fixpoint"}),
    "all, forbidden grid without dead corners": ("aco-improved", {"dead_corners": "none"}),
}

#: The basic ACO readings beside the improved one: rules and heuristic, like for like.
BASELINES: dict[str, tuple[str, dict[str, Any]]] = {
    "aco-basic (eta 1/d_ij, corner cutting)": ("aco-basic", {}),
    "aco-basic, forbidden grid": ("aco-basic", {"corner_cutting": False}),
    "aco-basic-goal (eta 1/d_je, corner cutting)": ("aco-basic-goal", {}),
    "aco-basic-goal, forbidden grid": ("aco-basic-goal", {"corner_cutting": False}),
    "aco-improved (repaired eq. 10)": ("aco-improved", {}),
    "aco-improved-literal (eq. 10 as printed)": ("aco-improved-literal", {}),
}


def ablation(grid: GridMap, start: Cell, goal: Cell, seeds: int | Sequence[int] = 30, ants: int = 50,
             iterations: int = 50, variants: dict[str, tuple[str, dict[str, Any]]] | None = None,
             progress: bool = False) -> list[dict[str, Any]]:
    """Each improvement alone on basic ACO, all together, and all but one; same seeds, means and stds."""
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    variants = ABLATION if variants is None else variants
    warm_up(grid, start, goal, sorted({p for p, _ in variants.values()}))
    bar = _bar(len(seed_list) * len(variants), progress, "ablation")
    rows = []
    for label, (planner, opts) in variants.items():
        o = {"ants": ants, "iterations": iterations, **opts}
        rs = run_seeds(grid, start, goal, planner, seed_list, bar, **o)
        row = {"variant": label, **summarize_runs(rs, astar_optimum(grid, start, goal, _rules(planner, o)))}
        row["corner_cutting"] = _rules(planner, o)
        rows.append(row)
    bar.close()
    return rows


def multi_map(maps: Sequence[GridMap], seeds: int | Sequence[int] = 30, ants: int = 50, iterations: int = 50,
              planners: Sequence[str] = ("aco-basic", "aco-improved"), progress: bool = False,
              tasks: Sequence[tuple[Cell, Cell]] | None = None, **options: Any) -> list[dict[str, Any]]:
    """Every planner on every map (default task corner to corner) over the same seeds: one row per map and planner."""
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    bar = _bar(len(maps) * len(planners) * len(seed_list), progress, "maps")
    rows = []
    for k, grid in enumerate(maps):
        start, goal = tasks[k] if tasks is not None else default_task(grid)
        for p in planners:
            o = {"ants": ants, "iterations": iterations, **options}
            rs = run_seeds(grid, start, goal, p, seed_list, bar, **o)
            rows.append({"map": grid.name or f"map{k}", "map_index": k, "start": start, "goal": goal,
                         **summarize_runs(rs, astar_optimum(grid, start, goal, _rules(p, o)))})
    bar.close()
    return rows


def aggregate(rows: Sequence[dict[str, Any]], by: str = "planner") -> list[dict[str, Any]]:
    """Mean over maps of the per-map means (length gap, turns, stable iterations, stuck ants, optimal runs)."""
    out = []
    for name in dict.fromkeys(r[by] for r in rows):
        sel = [r for r in rows if r[by] == name]
        agg: dict[str, Any] = {by: name, "maps": len(sel)}
        for key in ("gap_pct", "optimal_runs", "length_mean", "turns_mean", "iterations_to_stable_mean",
                    "stuck_total_mean", "run_time_s_mean", "success_mean"):
            v = np.array([r.get(key, np.nan) for r in sel], dtype=float)
            agg[key] = float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")
        agg["gap_pct_max"] = float(np.nanmax([r["gap_pct"] for r in sel]))
        out.append(agg)
    return out


def paired_ratios(rows: Sequence[dict[str, Any]], basic: str, improved: str) -> list[dict[str, Any]]:
    """Per map improved/basic ratio of each indicator's mean, then the mean over maps, beside the paper's ratio."""
    b = {r["map_index"]: r for r in rows if r["planner"] == basic}
    i = {r["map_index"]: r for r in rows if r["planner"] == improved}
    keys = sorted(set(b) & set(i))
    out = []
    for key in ("length", "turns", "iterations_to_stable", "time_to_stable_s", "run_time_s"):
        ratios = np.array([i[k][f"{key}_mean"] / b[k][f"{key}_mean"] for k in keys], dtype=float)
        pb, pi = PAPER_TABLE2[key]
        out.append({"indicator": INDICATORS[key], "maps": len(keys), "ratio_mean": float(np.nanmean(ratios)),
                    "ratio_min": float(np.nanmin(ratios)), "ratio_max": float(np.nanmax(ratios)),
                    "improved_better_maps": int(np.sum(ratios < 1.0)), "paper_ratio": pi / pb})
    return out


def sweep_rho(grid: GridMap, start: Cell, goal: Cell, rhos: Sequence[float] = (0.1, 0.2, 0.3, 0.4, 0.5),
              seeds: int = 30, planners: Sequence[str] = ("aco-basic", "aco-improved"), ants: int = 50,
              iterations: int = 50, maps: Sequence[GridMap] = (), progress: bool = False) -> list[dict[str, Any]]:
    """Mean best length and stable iteration per rho on the given map (and the mean over extra ``maps``)."""
    rows = []
    for p in planners:
        for rho in rhos:
            rs = run_seeds(grid, start, goal, p, range(seeds), None, ants=ants, iterations=iterations, rho=rho)
            row = {"planner": p, "rho": rho, **summarize_runs(rs, astar_optimum(grid, start, goal, _rules(p, {})))}
            if maps:
                mm = multi_map(maps, seeds, ants, iterations, [p], progress, rho=rho)
                row["maps_gap_pct"] = float(np.mean([r["gap_pct"] for r in mm]))
                row["maps_stable_mean"] = float(np.mean([r["iterations_to_stable_mean"] for r in mm]))
            rows.append(row)
    return rows
