"""``aco-plus``: the project's own extension of the improved ACO for large and maze-like maps (not the paper's).

Every component is a field of :class:`PlusConfig` (a subclass of
:class:`~agv_aco.planners.aco.config.AcoConfig`, so every ACO option keeps its meaning and rule) and
can be switched; :data:`PLUS_ABLATION` names the variants with one component switched. The
components (1-6 on by default, 7 off):

1. ``heuristic="progress"``: eta = exp(-(d_ij + h_j - h_i) / l) with the octile distance h to the goal
   (:mod:`agv_aco.planners.aco.heuristics`); eq. 10's contrast fades with the distance to the goal.
2. ``backtrack=True``: a stuck ant steps back instead of dying (maze-like maps).
3. ``local_search=3`` (corridor radius, 0 = off): the iteration-best ant's path is re-optimised by
   Dijkstra inside the cells within 3 of it, repeated up to ``ls_rounds`` times
   (:mod:`agv_aco.planners.aco.local_search`). Only the improved path is deposited; the ants choose
   the corridor, the search straightens it.
4. ``deposit="schedule"``: MAX-MIN style, one path deposits per iteration: the iteration-best one,
   and every ``gb_every``-th (2nd) iteration the global best (``"iteration-best"``, ``"global-best"``: always
   that one). The deposit is ``rho * tau_max * L_gb / L`` so the best path's pheromone tends to
   ``tau_max`` whatever the map's scale (eq. 4's Q / L is 0.25 at L = 400, under the paper's tau_min = 5).
5. ``restart_after=15`` (0 = off): when the global best has not improved for that many iterations, every
   edge is reset to ``tau_max`` (MMAS's restart on stagnation).
6. ``prune=True``: before the ants walk, the cells no shortest path can use (simplicial cells: dead-end
   corridors, pockets, room corners; :mod:`agv_aco.core.pruning`) are removed from the move graph. The
   optimum is kept exactly; on a maze the ants then walk the corridors that lead somewhere instead of
   backtracking out of dead ends (maze512-1-0: 126,283 of 131,071 free cells go).
7. ``bound`` (off by default; e.g. 1.25): an ant stops once its length plus the octile distance left
   exceeds ``bound`` times the best length so far. It saves a quarter of the ant steps on mazes, but
   on room maps, where the octile distance is a poor bound, it stops almost every ant and the colony
   stops learning (8room_000: 18.8% gap against 6.3%), so it is not a default.

Speed: pheromone evaporates lazily (a per-cell stamp; an edge is brought up to date, ``(1 - rho)^dt``
then ``tau_min``, when an ant reads it or a deposit writes it), so an iteration costs the ants' steps,
not a pass over every edge; only two path buffers are kept (the current ant's and the
iteration-best). Lazy evaporation is exact in arithmetic but not bit-for-bit the eager loop of
``aco-basic``/``aco-improved`` (``keep**dt`` vs ``dt`` products), which is why only ``aco-plus`` uses it.
The weight cache the roulette reads (tau^alpha * eta^beta per edge, recomputed at a cell's first visit
in an iteration) is float32; tau and eta^beta stay float64 (deposits accumulate in tau). The tabu
list is a bit set and neighbours are flat offsets (:mod:`agv_aco.planners.aco.plus_kernels` says
why); measured by ``scripts/bench_scale.py`` (docs/scale.md).

Pheromone starts at ``tau_max`` everywhere (MMAS); ``init_pheromone=True`` instead scales eq. 6 into
``[tau_min, tau_max]``. The same seed gives the same result; every path is checked against its move matrix.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from agv_aco.core.connectivity import reachable
from agv_aco.core.grid import DIRECTION_COLS, DIRECTION_ROWS, SQRT2, Cell, GridMap
from agv_aco.core.metrics import path_problems
from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.core.pruning import pruned_moves, simplicial_prune
from agv_aco.planners.aco.colony import unreachable_reason
from agv_aco.planners.aco.config import IMPROVED, AcoConfig
from agv_aco.planners.aco.heuristics import GOAL_AWARE, heuristic_matrix, octile_to_goal
from agv_aco.planners.aco.kernels import compiled_for
from agv_aco.planners.aco.limits import plus_limits
from agv_aco.planners.aco.local_search import improve_path
from agv_aco.planners.aco.pheromone import initial_pheromone
from agv_aco.planners.aco.plus_kernels import PlusParams, PlusTables, PlusWalk, greedy_walk, plus_ants, plus_deposit
from agv_aco.planners.aco.skeleton import Iteration, StateSpace, run_colony
from agv_aco.planners.result import PlanResult, make_result
from agv_aco.validate import Bool, Choice, Int, Real, option

DEPOSITS: tuple[str, ...] = ("schedule", "iteration-best", "global-best")


@dataclass(frozen=True)
class PlusConfig(AcoConfig):
    """The options of ``aco-plus``: every :class:`AcoConfig` field plus its own components."""

    local_search: int = option(3, Int(0, 64), "aco-plus: corridor radius of the local search (0: off)")
    ls_rounds: int = option(8, Int(1, 1000), "aco-plus: at most this many corridor re-optimisations per path")
    deposit: str = option("schedule", Choice(*DEPOSITS), "aco-plus: the depositing path: iteration-best, global-best or schedule")
    gb_every: int = option(2, Int(1, 100_000), "aco-plus: with deposit=schedule the global best deposits every N iterations")
    restart_after: int = option(15, Int(0, 100_000), "aco-plus: reset tau after N iterations without improvement (0: off)")
    prune: bool = option(True, Bool(), "aco-plus: remove the cells no shortest path uses (dead ends, pockets) first")
    bound: float = option(0.0, Real(0.0, 1e6), "aco-plus: an ant stops when its length plus the octile distance left "
                                               "exceeds this times the best length so far (0: off, the default)")


#: ``aco-plus``'s defaults: the improved ACO's move rules (forbidden grid, dead corners), its M and NC_max,
#: with its own heuristic, backtracking, local search, deposit schedule, MAX-MIN bounds in [0.05, 1] and restarts.
PLUS = PlusConfig(**{**{f.name: getattr(IMPROVED, f.name) for f in fields(IMPROVED)}, "heuristic": "progress", "backtrack": True,
                     "init_pheromone": False, "dynamic_alpha": False, "tau_min": 0.05, "tau_max": 1.0, "beta": 2.0})

#: Ablation of ``aco-plus``: each component off, and the one that is off by default on (variant name -> the fields
#: it changes).
PLUS_ABLATION: dict[str, dict[str, Any]] = {
    "aco-plus": {},
    "-progress (eq. 10 repaired)": {"heuristic": "repaired"},
    "-backtrack": {"backtrack": False},
    "-local search": {"local_search": 0},
    "-schedule (iteration-best)": {"deposit": "iteration-best"},
    "-restarts": {"restart_after": 0},
    "-pruning": {"prune": False},
    "+bound 1.25 (off by default)": {"bound": 1.25},
}


def compact_moves(grid: GridMap, d: np.ndarray, nb: np.ndarray, c: PlusConfig, start: int, goal: int) -> np.ndarray:
    """The uint16 move word per cell :func:`plus_ants` reads (allowed directions, step into the goal), cached on the
    map per move rules and task."""
    def make():
        ok = np.isfinite(d)
        meta = (ok * (1 << np.arange(8))).sum(axis=1).astype(np.uint16)
        rows, ks = np.nonzero(ok & (nb == goal))
        meta[rows] |= ((ks + 1) << 8).astype(np.uint16)
        meta.setflags(write=False)
        return meta

    return grid.cached(("aco-plus-moves", bool(c.corner_cutting), c.dead_corners, bool(c.prune), start, goal), make)


def walk_moves(grid: GridMap, start: Cell, goal: Cell, c: PlusConfig) -> tuple[np.ndarray, int]:
    """(the move matrix the ants and the local search walk, the number of pruned cells): the rules' D, without
    the pruned cells when ``c.prune``.

    The cells are pruned on the rule-only graph (no dead corners: the dead-corner rule removes the direct
    moves the simplicial test relies on) and then removed from D; every shortest path of D avoids them,
    so the optimum stays. Cached on the map per task and rules.
    """
    s, e = grid.index(start), grid.index(goal)
    d = move_matrix(grid, bool(c.corner_cutting), c.dead_corners, e)
    if not c.prune:
        return d, 0

    def make():
        nb = neighbour_table(grid)
        removed = simplicial_prune(move_matrix(grid, bool(c.corner_cutting), "none", e), nb, s, e)
        out = pruned_moves(d, nb, removed)
        out.setflags(write=False)
        return out, int(removed.sum())

    return grid.cached(("aco-plus-pruned", tuple(start), tuple(goal), bool(c.corner_cutting), c.dead_corners), make)


def _setup(grid: GridMap, d: np.ndarray, start: Cell, goal: Cell, c: PlusConfig, tmin: float, tmax: float):
    """(eta^beta, tau0, init stats) for ``c`` on this map and task (cached on the map per task and options)."""
    key = ("aco-plus-setup", tuple(start), tuple(goal), bool(c.corner_cutting), c.dead_corners, bool(c.prune),
           c.heuristic, c.omega, c.lam, c.beta, bool(c.init_pheromone), c.sigma, tmin, tmax)

    def make():
        eta = heuristic_matrix(grid, d, start, goal, c.heuristic, c.omega, c.lam)
        # 0 on every forbidden move whatever beta (0 ** 0 is 1): the ant kernel relies on it
        etab = np.ascontiguousarray(np.where(np.isfinite(d), eta ** c.beta, 0.0))
        allowed = np.isfinite(d)
        if c.init_pheromone:
            t6, info = initial_pheromone(grid, d, start, goal, c.sigma)
            top = float(t6.max()) if t6.size else 1.0
            tau0 = np.where(allowed, np.clip(t6 / top * tmax, tmin, tmax), 0.0) if top > 0 else np.where(allowed, tmax, 0.0)
        else:
            tau0 = np.where(allowed, tmax, 0.0)
            info = {"init_mode": "uniform", "init_fallback": False}
        etab.setflags(write=False)
        tau0.setflags(write=False)
        return etab, tau0, info

    return grid.cached(key, make)


class PlusSpace(StateSpace):
    """aco-plus's cells: the pruned move graph, lazy evaporation, the local search, the deposit schedule, restarts."""

    tolerance = 1e-9

    def __init__(self, grid: GridMap, c: PlusConfig, rules_d: np.ndarray, d: np.ndarray, nb: np.ndarray,
                 tables: PlusTables, params: PlusParams, tau0: np.ndarray, tmax: float, cap: float):
        self.grid, self.c, self.rules_d, self.d, self.nb = grid, c, rules_d, d, nb
        self.tables, self.params, self.tau0, self.tmax, self.cap = tables, params, tau0, tmax, cap
        n = grid.n_cells
        self.walk = PlusWalk(np.zeros(n, dtype=np.int32), np.zeros(n, dtype=np.int8), np.zeros(n, dtype=np.int32),
                             np.zeros(n, dtype=np.int8))
        self.ls = (np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int8))  # the local search's path and directions
        self.scratch = (np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n, dtype=np.int64))  # mark, dist, prev
        self.mark_base = 1
        self.it_walk: tuple[np.ndarray, np.ndarray, float, int] = (self.walk.best_path, self.walk.best_dirs, np.inf, 0)
        self.since = self.restarts = self.ant_steps = self.bounded_total = 0
        self.ls_gain = self.ls_time = 0.0
        self.kernel = compiled_for(plus_ants, tables, self.walk, params, 1, 1.0, np.inf)

    def extra_history(self, iterations: int) -> dict[str, np.ndarray]:
        return {"ant_best": np.full(iterations, np.inf), "restarts": np.zeros(iterations, dtype=np.int64)}

    def iterate(self, it: int, alpha: float, best_length: float, hist: dict[str, np.ndarray]) -> Iteration:
        c = self.c
        bound = c.bound * best_length if c.bound > 0 else np.inf
        arr, stuck, b_len, b_m, sum_len, backs, steps, n_bounded = self.kernel(self.tables, self.walk, self.params, it + 1,
                                                                              alpha, bound)
        self.bounded_total += n_bounded
        self.ant_steps += steps
        if arr == 0:
            return Iteration(arr, stuck, backs, np.inf, sum_len)
        hist["ant_best"][it] = b_len
        it_path, it_dirs, it_len, it_m = self.walk.best_path, self.walk.best_dirs, b_len, b_m
        if c.local_search > 0:
            tl = time.perf_counter()
            mark, dist, prev = self.scratch
            it_len, it_m, _, self.mark_base = improve_path(self.d, self.nb, self.grid.width, it_path, b_m, b_len,
                                                           c.local_search, c.ls_rounds, mark, self.mark_base, dist, prev,
                                                           *self.ls)
            self.ls_time += time.perf_counter() - tl
            self.ls_gain += b_len - it_len
            it_path, it_dirs = self.ls
        self.it_walk = (it_path, it_dirs, it_len, it_m)
        return Iteration(arr, stuck, backs, it_len, sum_len)

    def keep(self) -> tuple[np.ndarray, np.ndarray]:
        it_path, it_dirs, _, it_m = self.it_walk
        return it_path[:it_m].astype(np.int64), it_dirs[: it_m - 1].copy()

    def finish(self, it: int, walk: Iteration, improved: bool, best_length: float, best: Any,
               hist: dict[str, np.ndarray]) -> None:
        c, tb = self.c, self.tables
        if walk.arrivals > 0:
            use_gb = c.deposit == "global-best" or (c.deposit == "schedule" and (it + 1) % c.gb_every == 0)
            if use_gb:
                dep_path, dep_dirs, dep_len, dep_m = best[0], best[1], best_length, len(best[0])
            else:
                it_path, dep_dirs, dep_len, dep_m = self.it_walk
                dep_path = it_path[:dep_m].astype(np.int64)
            plus_deposit(tb.tau, tb.tstamp, tb.powk, it + 1, self.params.tmin, self.cap, dep_path, dep_dirs, dep_m,
                         float(c.rho) * self.tmax * best_length / dep_len)
        self.since = 0 if improved else self.since + 1
        if c.restart_after and self.since >= c.restart_after and it + 1 < c.iterations:
            tb.tau[:] = self.tau0
            tb.tstamp[:] = it + 1
            self.since = 0
            self.restarts += 1
            hist["restarts"][it] = 1

    def totals(self) -> dict[str, Any]:
        return {"local_search_time_s": self.ls_time, "ant_steps": int(self.ant_steps), "restarts": self.restarts,
                "local_search_gain": float(self.ls_gain), "bounded_total": self.bounded_total}

    def result(self, name: str, best: tuple[np.ndarray, np.ndarray], stats: dict[str, Any],
               hist: dict[str, np.ndarray]) -> PlanResult:
        cells = [self.grid.cell(int(i)) for i in best[0]]
        problems = path_problems(self.grid, cells, bool(self.c.corner_cutting), moves=self.rules_d)
        if problems:  # a bug, never expected: the kernels and the local search only take allowed moves
            raise RuntimeError(f"aco-plus produced an invalid path: {problems[0]}")
        return make_result(self.grid, name, cells, stats, history=hist)


def plus_space(grid: GridMap, start: Cell, goal: Cell, c: PlusConfig, stats: dict[str, Any]) -> PlusSpace | str:
    """aco-plus's tables for a run of ``c`` (the reason instead when the goal is unreachable)."""
    s, e = grid.index(start), grid.index(goal)
    rules_d = move_matrix(grid, bool(c.corner_cutting), c.dead_corners, e)
    nb = neighbour_table(grid)
    if not reachable(rules_d, nb, s, e):
        return unreachable_reason(start, goal, c)
    bounded = c.tau_min is not None
    tmin = float(c.tau_min) if bounded else 0.0
    tmax = float(c.tau_max) if bounded else 1.0
    d, stats["pruned_cells"] = walk_moves(grid, start, goal, c)
    etab, tau0, info = _setup(grid, d, start, goal, c, tmin, tmax)
    # the octile distance left, read only by the optional bound
    hgoal = (grid.cached(("octile-to-goal", tuple(goal)), lambda: octile_to_goal(grid, goal)) if c.bound > 0
             else np.zeros(1))
    stats.update(copy.deepcopy(info))
    n = grid.n_cells
    pad = grid.width + 1
    tables = PlusTables(
        tau0.copy(), np.zeros(n, dtype=np.int32), (1.0 - float(c.rho)) ** np.arange(c.iterations + 2, dtype=np.float64),
        etab, compact_moves(grid, d, nb, c, s, e),
        np.array([grid.cell_size * (SQRT2 if k % 2 == 0 else 1.0) for k in range(8)]),
        (DIRECTION_ROWS * grid.width + DIRECTION_COLS).astype(np.int64),
        np.zeros(n * 8, dtype=np.float32),  # float32: half the bytes per step; only the roulette reads it
        np.zeros(n, dtype=np.int32), np.zeros((n + 2 * pad + 63) // 64 + 1, dtype=np.uint64), np.zeros(n, dtype=np.int32),
        hgoal)
    params = PlusParams(tmin, pad, int(s), int(e), int(c.ants), c.heuristic in GOAL_AWARE, bool(c.backtrack))
    return PlusSpace(grid, c, rules_d, d, nb, tables, params, tau0, tmax, float(c.tau_max) if bounded else np.inf)


def run_aco_plus(grid: GridMap, start: Cell, goal: Cell, config: PlusConfig = PLUS, seed: Any = None,
                 name: str = "aco-plus") -> PlanResult:
    """Run ``aco-plus`` under ``config`` (see the module docstring); history and stats as :func:`run_aco`."""
    return run_colony(grid, start, goal, config, seed, name, plus_space, plus_limits)


def greedy_local_search(grid: GridMap, start: Cell, goal: Cell, config: PlusConfig = PLUS) -> tuple[float, float]:
    """The local search alone, without ants: (greedy length, length after the local search).

    The greedy path follows the largest eta^beta (ties: the lowest direction), stepping back from dead
    ends like a backtracking ant, then :func:`improve_path` runs with ``config``'s radius and rounds.
    ``(inf, inf)`` when the greedy walk finds no path. This is the baseline that shows the ants' share.
    """
    c = config
    s, e = grid.index(start), grid.index(goal)
    d, _ = walk_moves(grid, start, goal, c)
    nb = neighbour_table(grid)
    bounded = c.tau_min is not None
    tmin, tmax = (float(c.tau_min), float(c.tau_max)) if bounded else (0.0, 1.0)
    etab, _, _ = _setup(grid, d, start, goal, c, tmin, tmax)
    length, m, path = greedy_walk(etab, d, nb, s, e)
    if m == 0:
        return np.inf, np.inf
    n = grid.n_cells
    if c.local_search == 0:
        return length, length
    out, odirs = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int8)
    new_len, _, _, _ = improve_path(d, nb, grid.width, path, m, length, c.local_search, c.ls_rounds,
                                    np.zeros(n, dtype=np.int64), 1, np.zeros(n), np.zeros(n, dtype=np.int64), out, odirs)
    return float(length), float(new_len)
