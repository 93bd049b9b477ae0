"""The ant colony on (cell, heading) states: the basic and improved ACO for an AGV with a footprint.

:func:`lattice_space` is the state space of :func:`agv_aco.planners.aco.colony.run_aco` when an
:class:`~agv_aco.planners.aco.config.AcoConfig` has a ``footprint`` (the config names it:
:func:`~agv_aco.planners.aco.config.state_space`). The move graph is the one A* searches
(:func:`agv_aco.planners.states.footprint_moves`): an ant at cell ``u`` with heading ``h`` may take the
move along ``h``, or any other allowed move when ``u`` is a turn cell (the in-place turn disc is clear),
and at the start any allowed move (the AGV is placed facing its first move). The paper's parts apply
unchanged to the allowed moves: eta is the config's heuristic over the move matrix restricted to the
footprint-clear moves, eq. 6 builds the initial pheromone on it, eqs. 3-5 update tau on the
``(cell, direction)`` edges, eq. 12 schedules alpha and the MAX-MIN bounds clip tau. The tabu list is
over states (an ant may pass a cell again with another heading, e.g. to turn round in a wider spot). An
ant's tour length, which sets its deposit Q / L, is its metres plus ``turn_cost`` per 45 degrees turned.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from agv_aco.core.footprint import Footprint, footprint_path_problems
from agv_aco.core.footprint_options import footprint_of
from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.planners.aco.config import AcoConfig
from agv_aco.planners.aco.heuristics import heuristic_matrix
from agv_aco.planners.aco.iterations import ant_buffers
from agv_aco.planners.aco.kernels import ColonyParams, ColonyTables, compiled_for, update_pheromone
from agv_aco.planners.aco.limits import HEADINGS, lattice_limits
from agv_aco.planners.aco.pheromone import initial_pheromone
from agv_aco.planners.aco.skeleton import Iteration, StateSpace, colony_params, run_colony
from agv_aco.planners.result import PlanResult, make_result
from agv_aco.planners.states import footprint_failure, footprint_moves, search_states, state_slots, step_lengths


@numba.njit(cache=True, inline="always")
def _units(h1, h2):
    if h1 < 0:
        return 0
    d = abs(h1 - h2) % 8
    return min(d, 8 - d)


class LatticeMoves(NamedTuple):
    """The footprint's moves: allowed, footprint-clear directions per cell (bits) and where a turn in place is clear."""

    bits: np.ndarray  # (H*W,) uint8
    turn_ok: np.ndarray  # (H*W,) bool


@numba.njit(cache=True)
def run_iteration_states(tables, moves, walks, params, alpha, iter_id, visit_base):
    """One iteration of ``ants`` ants on (cell, heading) states, then the pheromone update (eqs. 3-5, MAX-MIN).

    Like :func:`agv_aco.planners.aco.kernels.run_iteration`, with the heading rule on the candidates and a
    tabu list over states (``visit`` has ``8 * cells`` stamps). Returns the same six numbers.
    """
    tau, etab, d, nb, wcache, wstamp, visit = tables
    bits, turn_ok = moves
    paths, dirs, plen, lengths, arrived = walks
    start, goal, ants, goal_greedy, backtrack = params.start, params.goal, params.ants, params.goal_greedy, params.backtrack
    turn_cost = params.turn_cost
    w = np.empty(8)
    arrivals = 0
    stuck = 0
    best_ant = -1
    best_len = np.inf
    sum_len = 0.0
    backtracks = 0
    for a in range(ants):
        mark = visit_base + a + 1
        cur = start
        hd = -1
        for k in range(8):
            visit[start * 8 + k] = mark
        paths[a, 0] = cur
        steps = 1
        length = 0.0
        ok = False
        while True:
            if cur == goal:
                ok = True
                break
            if wstamp[cur] != iter_id:
                for k in range(8):
                    if (bits[cur] >> k) & 1:
                        if alpha == 1.0:
                            wcache[cur, k] = tau[cur, k] * etab[cur, k]
                        else:
                            wcache[cur, k] = tau[cur, k] ** alpha * etab[cur, k]
                    else:
                        wcache[cur, k] = 0.0
                wstamp[cur] = iter_id
            can_turn = hd < 0 or turn_ok[cur]
            total = 0.0
            count = 0
            nxt = -1
            for k in range(8):
                w[k] = -1.0
                if not (bits[cur] >> k) & 1:
                    continue
                if k != hd and not can_turn:
                    continue
                j = nb[cur, k]
                if visit[j * 8 + k] == mark:
                    continue
                if goal_greedy and j == goal:
                    nxt = k
                    break
                w[k] = wcache[cur, k]
                total += w[k]
                count += 1
            if nxt < 0:
                if count == 0:
                    if backtrack and steps > 1:
                        steps -= 1
                        prev = paths[a, steps - 1]
                        k = dirs[a, steps - 1]
                        hprev = dirs[a, steps - 2] if steps >= 2 else -1
                        length -= d[prev, k] + turn_cost * _units(hprev, k)
                        cur = prev
                        hd = hprev
                        backtracks += 1
                        continue
                    break
                if total > 0.0:
                    r = np.random.random() * total
                    acc = 0.0
                    for k in range(8):
                        if w[k] >= 0.0:
                            acc += w[k]
                            nxt = k
                            if acc > r:
                                break
                else:
                    pick = int(np.random.random() * count)
                    for k in range(8):
                        if w[k] >= 0.0:
                            nxt = k
                            if pick == 0:
                                break
                            pick -= 1
            j = nb[cur, nxt]
            dirs[a, steps - 1] = nxt
            length += d[cur, nxt] + turn_cost * _units(hd, nxt)
            paths[a, steps] = j
            steps += 1
            visit[j * 8 + nxt] = mark
            cur = j
            hd = nxt
        plen[a] = steps
        arrived[a] = ok
        if ok:
            lengths[a] = length
            arrivals += 1
            sum_len += length
            if length < best_len:
                best_len = length
                best_ant = a
        else:
            lengths[a] = np.inf
            stuck += 1
    update_pheromone(tables, walks, params, iter_id)
    return arrivals, stuck, best_ant, best_len, sum_len, backtracks


class LatticeSpace(StateSpace):
    """The paper's colony on (cell, heading) states for a footprint (see the module docstring)."""

    def __init__(self, grid: GridMap, c: AcoConfig, fp: Footprint, tables: ColonyTables, moves: LatticeMoves,
                 params: ColonyParams):
        self.grid, self.c, self.fp, self.tables, self.moves, self.params = grid, c, fp, tables, moves, params
        self.walks = ant_buffers(c.ants, HEADINGS * grid.n_cells + 1)
        self.best_ant = -1
        self.kernel = compiled_for(run_iteration_states, tables, moves, self.walks, params, 1.0, 1, 0)
        self.no_path_note = f"; a safe path for the {fp.describe()} exists"

    def iterate(self, it: int, alpha: float, best_length: float, hist: dict[str, np.ndarray]) -> Iteration:
        arr, stuck, self.best_ant, b_len, sum_len, backs = self.kernel(self.tables, self.moves, self.walks,
                                                                               self.params, alpha, it + 1, it * self.c.ants)
        return Iteration(arr, stuck, backs, b_len, sum_len)

    def keep(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.walks.plen[self.best_ant]
        return self.walks.paths[self.best_ant, :m].copy(), self.walks.dirs[self.best_ant, : m - 1].copy()

    def result(self, name: str, best: tuple[np.ndarray, np.ndarray], stats: dict[str, Any],
               hist: dict[str, np.ndarray]) -> PlanResult:
        grid, d = self.grid, self.tables.d
        cells = [grid.cell(int(i)) for i in best[0]]
        headings = [int(k) for k in best[1]]
        headings.append(headings[-1])
        problems = footprint_path_problems(grid, self.fp, cells, headings)
        if problems:  # a bug, never expected: the kernel only takes allowed moves and turns
            raise RuntimeError(f"footprint-aware ACO produced an unsafe path: {problems[0]}")
        turn_points = [i for i in range(1, len(cells) - 1) if headings[i] != headings[i - 1]]
        units = sum(min(abs(headings[i] - headings[i - 1]) % 8, 8 - abs(headings[i] - headings[i - 1]) % 8)
                    for i in range(1, len(cells) - 1))
        res = make_result(grid, name, cells, stats, history=hist)
        res.headings, res.turn_points = headings, turn_points
        res.length = float(sum(d[int(best[0][i]), headings[i]] for i in range(len(cells) - 1)))
        stats.update(cost=res.length + float(self.c.turn_cost) * units, turn_units=units)
        return res


def _lattice_tau(grid: GridMap, d: np.ndarray, start: Cell, goal: Cell, c: AcoConfig, stats: dict[str, Any]) -> np.ndarray:
    """The initial pheromone on the lattice's moves (eq. 6 or uniform tau0), clipped to the MAX-MIN bounds."""
    if c.init_pheromone:
        tau, info = initial_pheromone(grid, d, start, goal, c.sigma)
        stats.update(info)
    else:
        tau = np.where(np.isfinite(d), c.tau0, 0.0)
        stats.update(init_mode="uniform", init_fallback=False)
    if c.tau_min is not None:
        tau = np.clip(tau, float(c.tau_min), float(c.tau_max))
    return np.ascontiguousarray(tau, dtype=np.float64)


def lattice_space(grid: GridMap, start: Cell, goal: Cell, c: AcoConfig, stats: dict[str, Any]) -> LatticeSpace | str:
    """The lattice's tables for a run of ``c`` (the reason instead when no footprint-safe path exists)."""
    fp = footprint_of(c)
    s, e = grid.index(start), grid.index(goal)
    d0 = move_matrix(grid, bool(c.corner_cutting), c.dead_corners, e)
    bits, turn_ok, t_pre = footprint_moves(grid, fp, d0, (bool(c.corner_cutting), c.dead_corners,
                                                         e if c.dead_corners != "none" else -1))
    allowed = ((bits[:, None] >> np.arange(8, dtype=np.uint8)) & 1).astype(bool)
    d = np.ascontiguousarray(np.where(allowed, d0, np.inf))
    nb = neighbour_table(grid)
    stats.update({"footprint": (fp.length, fp.width), "margin": fp.margin, "turn_cost": float(c.turn_cost),
                  "footprint_precompute_s": t_pre})
    exists, _, _ = search_states(bits, turn_ok, step_lengths(grid), grid.width, s, e, 1.0, grid.cell_size, 0.0,
                                 state_slots(grid, turn_ok, True, (fp.length, fp.width, fp.margin)))
    if len(exists) == 0:
        return footprint_failure(grid, fp, bits, turn_ok, start, goal)
    eta = heuristic_matrix(grid, d, start, goal, c.heuristic, c.omega, c.lam)
    etab = np.ascontiguousarray(eta ** c.beta) if c.beta != 1.0 else np.ascontiguousarray(eta)
    tau = _lattice_tau(grid, d, start, goal, c, stats)
    n = grid.n_cells
    tables = ColonyTables(tau, etab, d, nb, np.zeros((n, 8)), np.zeros(n, dtype=np.int64),
                          np.zeros(HEADINGS * n, dtype=np.int64))
    return LatticeSpace(grid, c, fp, tables, LatticeMoves(bits, turn_ok), colony_params(c, s, e, float(c.turn_cost)))


def run_aco_lattice(grid: GridMap, start: Cell, goal: Cell, config: AcoConfig, seed: Any = None,
                    name: str = "aco") -> PlanResult:
    """The colony of ``config`` on (cell, heading) states for ``config.footprint`` (see the module docstring)."""
    return run_colony(grid, start, goal, config, seed, name, lattice_space, lattice_limits)
