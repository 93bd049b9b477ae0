"""``cbs``: conflict-based search (Sharon, Stern, Felner and Sturtevant, AIJ 2015): optimal sum of costs, small fleets.

The high level is a best-first search over constraint trees: each node holds constraints per agent and
each agent's shortest path under its constraints (space-time A*, :mod:`agv_aco.fleet.space_time`, with
the constraints as blocked vertices and moves). The node with the least sum of costs is expanded at
its first conflict (earliest time): a vertex conflict of agents a and b at (v, t) makes two children, one
forbidding a at (v, t) and one forbidding b; a swap or a crossing of diagonals (``moves=8``) forbids
one agent's move at that step in each child. Every valid solution keeps at least one child's
constraint, so the first conflict-free node popped has the optimal sum of costs (ties broken by fewer
conflicts, then by creation order, so a run is deterministic). The tree grows exponentially with the
conflicts: CBS is for small instances; ``max_nodes`` and the time limit bound it, and a failure says
how far it got (nodes expanded, the best sum of costs still open, a lower bound on the optimum).
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from agv_aco.fleet.distances import goal_distances
from agv_aco.fleet.instance import FleetInstance
from agv_aco.fleet.registry import register_solver
from agv_aco.fleet.resources import check_budget
from agv_aco.fleet.result import FleetResult
from agv_aco.fleet.space_time import STATE_BYTES, Reservations, Workspace, cell_graph, search
from agv_aco.validate import Int, Real, check_fields, option

#: constraint kinds: a vertex (cell at t) or a move (from cell to cell, leaving at t)
VERTEX, MOVE = 0, 1


@dataclass(frozen=True)
class CBSConfig:
    """The options of conflict-based search."""

    max_nodes: int = option(200_000, Int(1, 10**9), "constraint-tree nodes expanded at most")
    max_expansions: int = option(5_000_000, Int(1, 10**10), "space-time states one low-level search may expand")
    max_memory_mb: float = option(1024.0, Real(1.0, 1e6), "refuse a low-level search whose arrays would exceed this (MB)")
    max_work: float = option(2e10, Real(1.0, 1e15), "refuse a run whose goal distances need more cell visits (K x H*W)")

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass
class _Node:
    constraints: dict[int, tuple[tuple[int, int, int, int], ...]]  # agent -> ((kind, t, u, v), ...)
    paths: list[np.ndarray]
    cost: int
    conflicts: int = 0
    depth: int = 0
    first: tuple | None = field(default=None, repr=False)


def _at(path: np.ndarray, t: int) -> int:
    return int(path[t]) if t < len(path) else int(path[-1])


@numba.njit(cache=True)
def _conflicts(pos, width, moves8):
    """Pairwise scan of (K, T) flat cells: (count, first as [kind, a, b, t, ua, va, ub, vb]); kind 0 vertex, 1 move."""
    k, horizon = pos.shape
    first = np.full(8, -1, dtype=np.int64)
    count = 0
    for t in range(horizon):
        for a in range(k):
            ua = pos[a, t]
            for b in range(a + 1, k):
                if pos[b, t] == ua:
                    count += 1
                    if first[0] < 0:
                        first[:] = (0, a, b, t, ua, -1, -1, -1)
        if t + 1 >= horizon:
            continue
        for a in range(k):
            ua, va = pos[a, t], pos[a, t + 1]
            if ua == va:
                continue
            for b in range(a + 1, k):
                ub, vb = pos[b, t], pos[b, t + 1]
                if ub == vb:
                    continue
                hit = ub == va and vb == ua  # swap
                if not hit and moves8:
                    r0, c0, r1, c1 = ua // width, ua % width, va // width, va % width
                    if r0 != r1 and c0 != c1:
                        x, y = r0 * width + c1, r1 * width + c0
                        hit = (ub == x and vb == y) or (ub == y and vb == x)
                if hit:
                    count += 1
                    if first[0] < 0:
                        first[:] = (1, a, b, t, ua, va, ub, vb)
    return count, first


def find_conflicts(paths: list[np.ndarray], width: int, moves8: bool) -> tuple[int, tuple | None]:
    """(number of conflicting pairs-steps, the earliest conflict) of flat-cell paths (agents rest at their last cell).

    A conflict is ``("vertex", a, b, t, v)`` or ``("move", a, b, t, (ua, va), (ub, vb))`` (a swap or a crossing
    of diagonals, leaving at t); at one time step vertex conflicts come before moves."""
    horizon = max(len(p) for p in paths)
    pos = np.empty((len(paths), horizon), dtype=np.int64)
    for i, p in enumerate(paths):
        pos[i, : len(p)] = p
        pos[i, len(p):] = p[-1]
    count, f = _conflicts(pos, width, moves8)
    if f[0] < 0:
        return int(count), None
    kind, a, b, t, ua, va, ub, vb = (int(x) for x in f)
    if kind == 0:
        return int(count), ("vertex", a, b, t, ua)
    return int(count), ("move", a, b, t, (ua, va), (ub, vb))


class _LowLevel:
    """One agent's shortest path under its constraints (space-time A* on a fresh table per call)."""

    def __init__(self, instance: FleetInstance, config: CBSConfig):
        self.instance = instance
        self.config = config
        self.w = instance.grid.width
        self.n = instance.grid.height * self.w
        self.nb = instance.neighbour_table()
        self.dist = goal_distances(instance)
        self.graphs = [cell_graph(self.nb, self.dist[i], instance.grid.index(instance.starts[i]),
                                  instance.grid.index(instance.goals[i])) for i in range(instance.n_agents)]
        self.workspace = Workspace()
        self.expansions = 0

    def path(self, agent: int, constraints: tuple[tuple[int, int, int, int], ...]) -> np.ndarray | None:
        res = Reservations(self.n, horizon=8)
        t_max = max((c[1] for c in constraints), default=0)
        moves = [c for c in constraints if c[0] == MOVE]
        eblock = None
        if moves:
            eblock = np.zeros((max(c[1] for c in moves) + 1, self.n, self.nb.shape[1]), dtype=np.bool_)
            for _, t, u, v in moves:
                col = np.flatnonzero(self.nb[u] == v)
                eblock[t, u, col] = True
        for kind, t, u, _ in constraints:
            if kind == VERTEX:
                res.block(u, t)
        states = self.n * (t_max + 3)
        if states * STATE_BYTES > self.config.max_memory_mb * 2**20:
            raise MemoryError(f"agent {agent}'s low-level search needs {states:,} states, more than "
                              f"max_memory_mb={self.config.max_memory_mb:g}")
        cells, n_exp = search(self.graphs[agent], res, agent, self.w, self.instance.moves == 8, self.workspace,
                              eblock=eblock, max_expansions=self.config.max_expansions, extra_time=t_max)
        self.expansions += n_exp
        return cells if cells.size else None


def run_cbs(instance: FleetInstance, config: CBSConfig, seed: int, deadline: float) -> FleetResult:
    """Conflict-based search (see the module docstring); ``seed`` is unused (CBS is deterministic)."""
    span = 2 * (instance.grid.height + instance.grid.width) + 2  # time steps of a search across the map and back
    check_budget("cbs", instance, {"one low-level search": STATE_BYTES * instance.grid.n_cells * span},
                 config.max_memory_mb, config.max_work, "CBS is for small instances")
    low = _LowLevel(instance, config)
    k = instance.n_agents
    w = instance.grid.width
    moves8 = instance.moves == 8
    paths = []
    for i in range(k):
        p = low.path(i, ())
        if p is None:  # cannot happen on a validated instance, but say so rather than crash
            return FleetResult(False, "cbs", [], f"agent {i} has no path even alone", {})
        paths.append(p)
    count, first = find_conflicts(paths, w, moves8)
    root = _Node({}, paths, int(sum(len(p) - 1 for p in paths)), count, 0, first)
    tie = itertools.count()
    open_: list[tuple[int, int, int, _Node]] = [(root.cost, root.conflicts, next(tie), root)]
    expanded = 0
    stats: dict[str, Any] = {"root_cost": root.cost}
    while open_:
        cost, _, _, node = heapq.heappop(open_)
        if node.first is None:
            out = [[(int(c) // w, int(c) % w) for c in p] for p in node.paths]
            stats.update(nodes_expanded=expanded, low_level_expansions=low.expansions, open_nodes=len(open_))
            return FleetResult(True, "cbs", out, "", stats)
        if expanded >= config.max_nodes or time.perf_counter() > deadline:
            why = f"max_nodes={config.max_nodes} expanded" if expanded >= config.max_nodes else "the time limit passed"
            stats.update(nodes_expanded=expanded, low_level_expansions=low.expansions, open_nodes=len(open_) + 1,
                         cost_lower_bound=cost)
            return FleetResult(False, "cbs", [], f"{why}: {expanded} constraint-tree nodes expanded, the optimal sum of "
                                                 f"costs is at least {cost} (root {root.cost})", stats)
        expanded += 1
        kind, a, b, t, *where = node.first
        if kind == "vertex":
            branches = [(a, (VERTEX, t + 0, where[0], -1)), (b, (VERTEX, t, where[0], -1))]
        else:
            (ua, va), (ub, vb) = where
            branches = [(a, (MOVE, t, ua, va)), (b, (MOVE, t, ub, vb))]
        for agent, con in branches:
            cons = dict(node.constraints)
            cons[agent] = cons.get(agent, ()) + (con,)
            try:
                p = low.path(agent, cons[agent])
            except MemoryError as exc:
                return FleetResult(False, "cbs", [], str(exc), stats)
            if p is None:
                continue
            paths = list(node.paths)
            paths[agent] = p
            count, first = find_conflicts(paths, w, moves8)
            child = _Node(cons, paths, int(sum(len(q) - 1 for q in paths)), count, node.depth + 1, first)
            heapq.heappush(open_, (child.cost, child.conflicts, next(tie), child))
    stats.update(nodes_expanded=expanded, low_level_expansions=low.expansions)
    return FleetResult(False, "cbs", [], f"no solution exists: the constraint tree is exhausted after {expanded} nodes", stats)


CBS = CBSConfig()
register_solver("cbs", run_cbs, CBS, seeded=False,
                description="conflict-based search (Sharon et al. 2015): optimal sum of costs, for small instances")
