"""The ant colony run: basic ACO (eqs. 2-5) and the improved ACO of the paper, each improvement a config field.

One function, :func:`run_aco`, runs every variant; the planners ``aco-basic``, ``aco-improved`` and
the ablation variants differ only in their :class:`~agv_aco.planners.aco.config.AcoConfig` (see
:mod:`agv_aco.planners.aco.config`). The improvements:

1. ``init_pheromone=True``: eq. 6's differentiated initial pheromone around the sub-optimal path
   (falls back to the clear-line form when the procedure fails; ``stats["init_fallback"]``).
2. ``heuristic="repaired"`` (or ``"literal"``): eq. 10 instead of eq. 2's 1/d_ij.
3. ``dynamic_alpha=True``: eq. 12, alpha = NC_max / (NC_max - NC + 1) capped at ``alpha_max``.
4. ``corner_cutting=False`` (the forbidden grid) and ``dead_corners="single"`` (direction labels, the paper's one extra layer).

plus the MAX-MIN bounds ``tau_min``/``tau_max`` (None = unbounded). ``backtrack=True`` (not in the
paper, off by default) lets a stuck ant step back instead of dying, for maze-like maps. The basic ACO cuts corners
(``corner_cutting=True``): the forbidden grid is one of the paper's improvements. Every returned path
is checked against the move matrix it was planned under; ``stats["corner_cutting"]`` and
``stats["dead_corners"]`` record the rules.

Before any allocation :func:`check_resources` estimates the run's work (``ants x iterations x
cells`` ant steps, the most the ants can walk) and memory (the per-ant path arrays, ``ants x cells x
5`` bytes, and about ten ``H*W x 8`` float tables) and refuses a run above ``max_work`` or
``max_memory_mb``, naming the largest ants and iterations that fit.
"""

from __future__ import annotations

import copy
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from agv_aco.core.connectivity import reachable
from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.metrics import path_problems
from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.planners.aco.config import BASIC, AcoConfig
from agv_aco.planners.aco.heuristics import GOAL_AWARE, heuristic_matrix
from agv_aco.planners.aco.iterations import (
    alpha_schedule,
    ant_buffers,
    base_stats,
    kernel_seed,
    new_history,
    no_run_stats,
    run_stats,
)
from agv_aco.planners.aco.kernels import run_iteration, seed_rng
from agv_aco.planners.aco.lattice import run_aco_lattice
from agv_aco.planners.aco.pheromone import initial_pheromone
from agv_aco.planners.result import PlanResult, make_result

#: bytes per cell of the H*W x 8 float64 tables (moves, neighbours, heuristic and its power, pheromone,
#: weight cache, the eq. 6 and eq. 10 temporaries): ten of them, measured at 400-810 bytes per cell
TABLE_BYTES_PER_CELL = 10 * 8 * 8
#: bytes per ant and cell of the path arrays (int32 cells + int8 directions)
ANT_BYTES_PER_CELL = 5


def estimate_resources(config: AcoConfig, n_cells: int) -> tuple[float, float]:
    """(work in ant steps, memory in MB) of one run on a map of ``n_cells`` cells, before allocating anything."""
    work = float(config.ants) * config.iterations * n_cells
    memory = n_cells * (TABLE_BYTES_PER_CELL + ANT_BYTES_PER_CELL * config.ants) / 2**20
    return work, memory


def _ants(n: int) -> str:
    return f"{n:,} ant" if n == 1 else f"{n:,} ants"


def check_resources(config: AcoConfig, height: int, width: int) -> None:
    """Refuse a run above ``max_memory_mb`` or ``max_work``, naming the estimate, the limit and what would fit."""
    n = height * width
    work, memory = estimate_resources(config, n)
    size = f"{height}x{width} map ({n:,} cells)"
    if memory > config.max_memory_mb:
        budget = config.max_memory_mb * 2**20
        fit_ants = int((budget - n * TABLE_BYTES_PER_CELL) // (ANT_BYTES_PER_CELL * n))
        fit = f"at most {_ants(fit_ants)} at this map size" if fit_ants >= 1 else \
            f"even 1 ant does not fit: at most {int(budget // (TABLE_BYTES_PER_CELL + ANT_BYTES_PER_CELL)):,} cells"
        raise ValueError(f"ACO on a {size} with {_ants(config.ants)} needs about {memory:,.0f} MB, above the limit "
                         f"option max_memory_mb={config.max_memory_mb:g}; {fit} (or raise max_memory_mb)")
    if work > config.max_work:
        fit_ants = int(config.max_work // (config.iterations * n))
        fit_its = int(config.max_work // (config.ants * n))
        fit = f"at most {_ants(fit_ants)} at {config.iterations:,} iterations or {fit_its:,} iterations at " \
              f"{_ants(config.ants)} at this map size" if max(fit_ants, fit_its) >= 1 else \
            f"even 1 ant for 1 iteration does not fit: at most {int(config.max_work):,} cells"
        raise ValueError(f"ACO on a {size} with {_ants(config.ants)} x {config.iterations:,} iterations is up to "
                         f"{work:.3g} ant steps, above the limit option max_work={config.max_work:.3g}; {fit} "
                         "(or raise max_work)")


#: how many (task, options) setups :func:`setup_tables` keeps per map (most recent first out last)
SETUP_CACHE_SIZE = 8


def setup_tables(grid: GridMap, d: np.ndarray, start: Cell, goal: Cell, c: AcoConfig) -> tuple[np.ndarray, np.ndarray, dict]:
    """(eta^beta, initial tau clipped to the bounds, init stats) of a run, cached on the map per task and options.

    The heuristic (eq. 2 or eq. 10) and the initial pheromone (eq. 6 with its sub-optimal path) depend
    only on the map, the move rules, start, goal and a few options, not on the seed: repeated runs on
    one task (seeds, benchmarks, Table 2) compute them once. The arrays are read-only; the run copies
    tau. At most :data:`SETUP_CACHE_SIZE` setups are kept per map (the oldest is dropped).
    """
    key = (tuple(start), tuple(goal), bool(c.corner_cutting), c.dead_corners, c.heuristic, c.omega, c.lam, c.beta,
           bool(c.init_pheromone), c.sigma, c.tau0, c.tau_min, c.tau_max)
    cache: OrderedDict = grid.cached(("aco-setup",), OrderedDict)
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    eta = heuristic_matrix(grid, d, start, goal, c.heuristic, c.omega, c.lam)
    etab = np.ascontiguousarray(eta ** c.beta) if c.beta != 1.0 else np.ascontiguousarray(eta)
    if c.init_pheromone:
        tau, info = initial_pheromone(grid, d, start, goal, c.sigma)
    else:
        tau = np.where(np.isfinite(d), c.tau0, 0.0)
        info = {"init_mode": "uniform", "init_fallback": False}
    if c.tau_min is not None:
        tau = np.clip(tau, float(c.tau_min), float(c.tau_max))
    tau = np.ascontiguousarray(tau, dtype=np.float64)
    etab.setflags(write=False)
    tau.setflags(write=False)
    cache[key] = (etab, tau, info)
    while len(cache) > SETUP_CACHE_SIZE:
        cache.popitem(last=False)
    return cache[key]


def unreachable_result(grid: GridMap, name: str, stats: dict[str, Any], start: Cell, goal: Cell, c: AcoConfig,
                       t0: float) -> PlanResult:
    """The result of a run whose goal no move sequence under ``c``'s rules reaches (no ant walks)."""
    stats.update(no_run_stats(t0))
    rules = "corner cutting" if c.corner_cutting else "the forbidden grid"
    return make_result(grid, name, [], stats, reason=f"goal {tuple(goal)} is unreachable from start {tuple(start)} "
                                                     f"under {rules}")


def run_aco(grid: GridMap, start: Cell, goal: Cell, config: AcoConfig = BASIC, seed: Any = None,
            name: str = "aco") -> PlanResult:
    """Run the ant colony under ``config``; the result carries per-iteration history and stats."""
    if config.footprint is not None:  # the same colony on (cell, heading) states: agv_aco.planners.aco.lattice
        return run_aco_lattice(grid, start, goal, config, seed, name)
    t0 = time.perf_counter()
    c = config
    check_resources(c, grid.height, grid.width)
    rng_seed = kernel_seed(seed)
    s, e = grid.index(start), grid.index(goal)
    d = move_matrix(grid, bool(c.corner_cutting), c.dead_corners, e)
    nb = neighbour_table(grid)
    n = grid.n_cells
    stats = base_stats(c, seed, rng_seed)
    if not reachable(d, nb, s, e):
        return unreachable_result(grid, name, stats, start, goal, c, t0)
    bounded = c.tau_min is not None
    tmin = float(c.tau_min) if bounded else 0.0
    tmax = float(c.tau_max) if bounded else np.inf
    etab, tau0, info = setup_tables(grid, d, start, goal, c)
    stats.update(copy.deepcopy(info))
    tau = tau0.copy()
    alphas = alpha_schedule(c.iterations, c.alpha_max) if c.dynamic_alpha else np.full(c.iterations, float(c.alpha))
    greedy = c.heuristic in GOAL_AWARE
    n_it = c.iterations
    wcache = np.zeros((n, 8))
    wstamp = np.zeros(n, dtype=np.int64)
    visit = np.zeros(n, dtype=np.int64)
    paths, dirs, plen, lengths, arrived = ant_buffers(c.ants, n)
    hist = new_history(n_it, alphas)
    best_len, best_path = np.inf, None
    ant_steps = 0
    seed_rng(rng_seed)
    t_setup = time.perf_counter()
    for it in range(n_it):
        arr, stuck, b_ant, b_len, sum_len, backs = run_iteration(
            tau, etab, d, nb, s, e, c.ants, float(alphas[it]), greedy, float(c.rho), float(c.q), bounded, tmin, tmax,
            wcache, wstamp, it + 1, visit, it * c.ants, paths, dirs, plen, lengths, arrived, bool(c.backtrack))
        hist["backtracks"][it] = backs
        ant_steps += int(plen.sum()) - c.ants + 2 * backs  # forward steps kept + each backtrack's step and its undo
        if arr > 0:
            hist["iteration_best"][it] = b_len
            hist["mean_length"][it] = sum_len / arr
            if b_len < best_len - 1e-12:
                best_len = b_len
                best_path = paths[b_ant, : plen[b_ant]].copy()
        hist["arrivals"][it] = arr
        hist["stuck"][it] = stuck
        hist["best_so_far"][it] = best_len
        hist["elapsed_s"][it] = time.perf_counter() - t0
    stats.update(run_stats(hist, t0, t_setup, time.perf_counter()), ant_steps=ant_steps, ants=c.ants, iterations=n_it)
    if best_path is None:
        return make_result(grid, name, [], stats, history=hist,
                           reason=f"no ant reached the goal in {n_it} iterations of {c.ants} ants "
                                  f"({stats['stuck_total']} got stuck)")
    cells = [grid.cell(int(i)) for i in best_path]
    problems = path_problems(grid, cells, bool(c.corner_cutting), moves=d)
    if problems:  # a bug, never expected: the kernels only take allowed moves
        raise RuntimeError(f"ACO produced an invalid path: {problems[0]}")
    res = make_result(grid, name, cells, stats, history=hist)
    return res
