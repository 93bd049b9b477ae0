"""The ant colony on (cell, heading) states: the basic and improved ACO for an AGV with a footprint.

:func:`run_aco_lattice` runs when an :class:`~agv_aco.planners.aco.config.AcoConfig` has a
``footprint`` (``run_aco`` hands over). The move graph is the one A* searches
(:func:`agv_aco.planners.astar.footprint_moves`): an ant at cell ``u`` with heading ``h`` may take the
move along ``h``, or any other allowed move when ``u`` is a turn cell (the in-place turn disc is clear),
and at the start any allowed move (the AGV is placed facing its first move). The paper's parts apply
unchanged to the allowed moves: eta is the config's heuristic over the move matrix restricted to the
footprint-clear moves, eq. 6 builds the initial pheromone on it, eqs. 3-5 update tau on the
``(cell, direction)`` edges, eq. 12 schedules alpha and the MAX-MIN bounds clip tau. The tabu list is
over states (an ant may pass a cell again with another heading, e.g. to turn round in a wider spot). An
ant's tour length, which sets its deposit Q / L, is its metres plus ``turn_cost`` per 45 degrees turned.
"""

from __future__ import annotations

import time
from typing import Any

import numba
import numpy as np

from agv_aco.core.footprint import Footprint, footprint_path_problems
from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.planners.aco.config import AcoConfig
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
from agv_aco.planners.aco.kernels import seed_rng, update_pheromone
from agv_aco.planners.aco.pheromone import initial_pheromone
from agv_aco.planners.astar import SQRT2, _search_states, footprint_failure, footprint_moves, state_slots
from agv_aco.planners.result import PlanResult, make_result


@numba.njit(cache=True, inline="always")
def _units(h1, h2):
    if h1 < 0:
        return 0
    d = abs(h1 - h2) % 8
    return min(d, 8 - d)


@numba.njit(cache=True)
def run_iteration_states(tau, etab, d, nb, bits, turn_ok, start, goal, ants, alpha, goal_greedy, rho, q, bounded,
                         tau_min, tau_max, turn_cost, wcache, wstamp, iter_id, visit, visit_base, paths, dirs, plen,
                         lengths, arrived, backtrack):
    """One iteration of ``ants`` ants on (cell, heading) states, then the pheromone update (eqs. 3-5, MAX-MIN).

    Like :func:`agv_aco.planners.aco.kernels.run_iteration`, with the heading rule on the candidates and a
    tabu list over states (``visit`` has ``8 * cells`` stamps). Returns the same six numbers.
    """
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
    update_pheromone(tau, wstamp, iter_id, rho, q, bounded, tau_min, tau_max, ants, paths, dirs, plen, lengths, arrived)
    return arrivals, stuck, best_ant, best_len, sum_len, backtracks


def _check_resources(c: AcoConfig, n: int) -> None:
    work = float(c.ants) * c.iterations * n * 8
    memory = (n * 10 * 8 * 8 + c.ants * (8 * n + 1) * 5 + 8 * n * 8) / 2**20
    if memory > c.max_memory_mb:
        raise ValueError(f"footprint-aware ACO on {n:,} cells with {c.ants:,} ants needs about {memory:,.0f} MB, above "
                         f"the limit option max_memory_mb={c.max_memory_mb:g} (fewer ants or raise max_memory_mb)")
    if work > c.max_work:
        raise ValueError(f"footprint-aware ACO on {n:,} cells (x 8 headings) with {c.ants:,} ants x {c.iterations:,} "
                         f"iterations is up to {work:.3g} ant steps, above the limit option max_work={c.max_work:.3g}")


def run_aco_lattice(grid: GridMap, start: Cell, goal: Cell, config: AcoConfig, seed: Any = None,
                    name: str = "aco") -> PlanResult:
    """The colony of ``config`` on (cell, heading) states for ``config.footprint`` (see the module docstring)."""
    t0 = time.perf_counter()
    c = config
    n = grid.n_cells
    _check_resources(c, n)
    fp = Footprint(float(c.footprint[0]), float(c.footprint[1]), float(c.margin))
    rng_seed = kernel_seed(seed)
    s, e = grid.index(start), grid.index(goal)
    d0 = move_matrix(grid, bool(c.corner_cutting), c.dead_corners, e)
    bits, turn_ok, t_pre = footprint_moves(grid, fp, d0, (bool(c.corner_cutting), c.dead_corners,
                                                         e if c.dead_corners != "none" else -1))
    allowed = ((bits[:, None] >> np.arange(8, dtype=np.uint8)) & 1).astype(bool)
    d = np.ascontiguousarray(np.where(allowed, d0, np.inf))
    nb = neighbour_table(grid)
    stats = {**base_stats(c, seed, rng_seed), "footprint": (fp.length, fp.width), "margin": fp.margin,
             "turn_cost": float(c.turn_cost), "footprint_precompute_s": t_pre}
    steps = np.where(np.arange(8) % 2 == 0, SQRT2, 1.0) * grid.cell_size
    exists, _, _ = _search_states(bits, turn_ok, steps, grid.width, s, e, 1.0, grid.cell_size, 0.0,
                                  state_slots(grid, turn_ok, True, (fp.length, fp.width, fp.margin)))
    if len(exists) == 0:
        stats.update(no_run_stats(t0))
        return make_result(grid, name, [], stats, reason=footprint_failure(grid, fp, bits, turn_ok, start, goal))
    eta = heuristic_matrix(grid, d, start, goal, c.heuristic, c.omega, c.lam)
    etab = np.ascontiguousarray(eta ** c.beta) if c.beta != 1.0 else np.ascontiguousarray(eta)
    if c.init_pheromone:
        tau, info = initial_pheromone(grid, d, start, goal, c.sigma)
        stats.update(info)
    else:
        tau = np.where(np.isfinite(d), c.tau0, 0.0)
        stats.update(init_mode="uniform", init_fallback=False)
    bounded = c.tau_min is not None
    tmin = float(c.tau_min) if bounded else 0.0
    tmax = float(c.tau_max) if bounded else np.inf
    if bounded:
        tau = np.clip(tau, tmin, tmax)
    tau = np.ascontiguousarray(tau, dtype=np.float64)
    n_it = c.iterations
    alphas = alpha_schedule(n_it, c.alpha_max) if c.dynamic_alpha else np.full(n_it, float(c.alpha))
    greedy = c.heuristic in GOAL_AWARE
    wcache = np.zeros((n, 8))
    wstamp = np.zeros(n, dtype=np.int64)
    visit = np.zeros(8 * n, dtype=np.int64)
    maxlen = 8 * n + 1
    paths, dirs, plen, lengths, arrived = ant_buffers(c.ants, maxlen)
    hist = new_history(n_it, alphas)
    best_len, best = np.inf, None
    seed_rng(rng_seed)
    t_setup = time.perf_counter()
    for it in range(n_it):
        arr, stuck, b_ant, b_len, sum_len, backs = run_iteration_states(
            tau, etab, d, nb, bits, turn_ok, s, e, c.ants, float(alphas[it]), greedy, float(c.rho), float(c.q),
            bounded, tmin, tmax, float(c.turn_cost), wcache, wstamp, it + 1, visit, it * c.ants, paths, dirs, plen,
            lengths, arrived, bool(c.backtrack))
        hist["backtracks"][it] = backs
        if arr > 0:
            hist["iteration_best"][it] = b_len
            hist["mean_length"][it] = sum_len / arr
            if b_len < best_len - 1e-12:
                best_len = b_len
                best = (paths[b_ant, : plen[b_ant]].copy(), dirs[b_ant, : plen[b_ant] - 1].copy())
        hist["arrivals"][it] = arr
        hist["stuck"][it] = stuck
        hist["best_so_far"][it] = best_len
        hist["elapsed_s"][it] = time.perf_counter() - t0
    stats.update(run_stats(hist, t0, t_setup, time.perf_counter()), ants=c.ants, iterations=n_it)
    if best is None:
        return make_result(grid, name, [], stats, history=hist,
                           reason=f"no ant reached the goal in {n_it} iterations of {c.ants} ants "
                                  f"({stats['stuck_total']} got stuck); a safe path for the {fp.describe()} exists")
    cells = [grid.cell(int(i)) for i in best[0]]
    headings = [int(k) for k in best[1]]
    headings.append(headings[-1])
    problems = footprint_path_problems(grid, fp, cells, headings)
    if problems:  # a bug, never expected: the kernel only takes allowed moves and turns
        raise RuntimeError(f"footprint-aware ACO produced an unsafe path: {problems[0]}")
    turn_points = [i for i in range(1, len(cells) - 1) if headings[i] != headings[i - 1]]
    units = sum(min(abs(headings[i] - headings[i - 1]) % 8, 8 - abs(headings[i] - headings[i - 1]) % 8)
                for i in range(1, len(cells) - 1))
    res = make_result(grid, name, cells, stats, history=hist)
    res.headings, res.turn_points = headings, turn_points
    res.length = float(sum(d[int(best[0][i]), headings[i]] for i in range(len(cells) - 1)))
    stats.update(cost=res.length + float(c.turn_cost) * units, turn_units=units)
    return res
