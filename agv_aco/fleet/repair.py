"""A second starting point for lacam's refiner: prioritized planning with soft collisions, repaired by large
neighbourhoods until no collision is left (MAPF-LNS2 style; kernels in :mod:`agv_aco.fleet.repair_kernels`).

LaCAM's first solution comes fast but far from the bound on rooms and mazes (PIBT's agents make way by wandering);
plain prioritized planning fails there (an order leaves some agent no path). Planning every agent against the
others with collisions allowed but priced, then replanning a colliding agent and those it collides with until
none collide, gives a solution with the paths prioritized planning would give where it succeeds (random-32-32-20 at
200 agents: 1.26x the bound at once, against LaCAM's 1.62x); on room-32-32-4 and maze-32-32-2 the last collisions
take seconds to minutes (docs/fleet.md), and lacam then keeps LaCAM's start.
"""

from __future__ import annotations

import time

import numpy as np

from agv_aco.fleet.instance import FleetInstance
from agv_aco.fleet.lns_kernels import agent_losses
from agv_aco.fleet.pp import precedence_order, shortest_route
from agv_aco.fleet.repair_kernels import repair, reverse_columns, soft_plan_all

#: collisions are priced at this many steps of loss in one agent's search
SOFT_WEIGHT = 64
#: the soft search's heuristic weight (weighted A*): 1 finds each agent's least-priced path
INFLATE = 1
#: agents replanned together by one repair step
REPAIR_SIZE = 4
#: A* states one search may expand, per (cell, t) state of the table: while planning the start, and while repairing
#: (a search that runs out there only rejects its neighbourhood)
EXPANSIONS_PER_STATE, REPAIR_EXPANSIONS_PER_STATE = 4.0, 4.0
#: kernel iterations between two looks at the clock: grown while a chunk takes under CHUNK_SECONDS
CHUNK_SECONDS = 0.02


def _hopeless(first: int, now_left: int, t_start: float, now: float, deadline: float) -> bool:
    """True once a fifth of the repair's time is spent and, at the rate so far, the collisions left would take more
    than the time that remains."""
    spent, left = now - t_start, deadline - now
    if spent < 0.2 * (spent + left):
        return False
    rate = (first - now_left) / max(spent, 1e-9)
    return rate <= 0 or now_left / rate > left


def table_bytes(n_cells: int, horizon: int, columns: int) -> int:
    """Bytes of the soft table and the search's per-state arrays for ``horizon`` steps."""
    states = n_cells * (horizon + 1)
    return states * (4 + 4 * columns) + states * (4 + 8 + 8)  # cnt, mv; stamp, parent, best


def repair_solution(instance: FleetInstance, dist: np.ndarray, nb: np.ndarray, starts: np.ndarray, goals: np.ndarray,
                    horizon: int, rng: np.ndarray, deadline: float, stats: dict, iterations: int | None = None,
                    weight: int = SOFT_WEIGHT, size: int = REPAIR_SIZE, order: np.ndarray | None = None) -> np.ndarray | None:
    """(T+1, K) flat configurations of a conflict-free solution arriving by ``horizon``, or None when the collisions
    are not all repaired by ``deadline`` (or within ``iterations`` repair steps); ``stats`` gets the work done. The
    agents are planned in ``order`` (default: pp's precedence order on their shortest paths)."""
    k, n = instance.n_agents, instance.grid.n_cells
    t0 = time.perf_counter()
    columns = int((nb >= 0).sum(axis=1).max())
    nbc = np.ascontiguousarray(nb[:, :columns])
    rev = reverse_columns(nbc)
    span = horizon + 1
    cnt = np.zeros((span, n), dtype=np.int32)
    mv = np.zeros((span, n, columns), dtype=np.int32)
    stamp = np.zeros(n * span, dtype=np.int32)
    parent = np.empty(n * span, dtype=np.int64)
    best = np.empty(n * span, dtype=np.int64)
    gen = np.zeros(1, dtype=np.int64)
    counters = np.zeros(5, dtype=np.int64)  # iterations, accepted, collisions removed, A* expansions, A* searches
    paths = np.empty((k, span), dtype=np.int32)
    moves8 = instance.moves == 8
    w = instance.grid.width
    cap = int(EXPANSIONS_PER_STATE * n * span)
    cap_repair = max(int(REPAIR_EXPANSIONS_PER_STATE * n * span), 1)
    if order is None:  # starts on others' shortest paths first, goals on them last (pp's precedence)
        routes = [shortest_route(nb, dist[i], int(starts[i])) for i in range(k)]
        order = precedence_order(routes, np.array([len(r) - 1 for r in routes]), None)
    order = np.asarray(order, dtype=np.int64)
    total, done, step = 0, 0, 1
    while done < k:  # in chunks of agents, the clock read between them
        if iterations is None and time.perf_counter() >= deadline:
            stats["repair"] = f"the time limit passed while planning: {done:,} of {k:,} agents planned"
            return None
        t_chunk = time.perf_counter()
        got = soft_plan_all(order, done, min(done + step, k), paths, cnt, mv, dist, nbc, rev, starts, goals, w, moves8,
                            weight, INFLATE, stamp, parent, best, gen, counters, cap)
        if got < 0:
            stats["repair"] = "a soft search ran out of expansions"
            return None
        total += got
        done = min(done + step, k)
        if time.perf_counter() - t_chunk < CHUNK_SECONDS:
            step *= 2
    stats.update(repair_first_collisions=int(total), repair_plan_s=time.perf_counter() - t0,
                 repair_first_sum_of_loss=int(agent_losses(paths, goals).sum()))
    total_box = np.array([total], dtype=np.int64)
    t_repair = time.perf_counter()
    backup = np.empty((size, span), dtype=np.int32)
    chunk = 1
    while True:  # the kernel runs at least once (with nothing to do it returns at once), so a warm-up compiles it
        if iterations is not None:
            chunk = max(min(chunk, iterations - int(counters[0])), 0)
        t_chunk = time.perf_counter()
        repair(chunk, min(size, k), paths, total_box, cnt, mv, dist, nbc, rev, starts, goals, w, moves8, weight, INFLATE,
               rng, stamp, parent, best, gen, backup, counters, cap_repair)
        if total_box[0] <= 0 or (counters[0] >= iterations if iterations is not None else time.perf_counter() >= deadline):
            break
        if iterations is None and _hopeless(int(total), int(total_box[0]), t_repair, time.perf_counter(), deadline):
            stats["repair"] = "given up: at its rate the collisions would outlast the time"
            break
        if time.perf_counter() - t_chunk < CHUNK_SECONDS and chunk < 1 << 16:
            chunk *= 2
    stats.update(repair_iterations=int(counters[0]), repair_accepted=int(counters[1]),
                 repair_searches=int(counters[4]), repair_expansions=int(counters[3]),
                 repair_collisions=int(total_box[0]), repair_s=time.perf_counter() - t0)
    if total_box[0] > 0:
        return None
    at = paths == goals[:, None]
    moving = ~(at[:, :-1] & at[:, 1:])
    last = int(np.flatnonzero(moving.any(axis=0)).max()) + 1 if moving.any() else 0
    return np.ascontiguousarray(paths[:, : last + 1].T)
