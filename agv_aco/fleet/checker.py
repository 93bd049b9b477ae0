"""An independent solution checker: every conflict of a set of paths under the MAPF definitions.

It uses only the grid's occupancy and the move rule, written again here (no solver code, not even the
instance's neighbour table), so a solver bug cannot hide behind a shared helper. Definitions (Stern et al.,
SoCS 2019), with ``p_i(t)`` agent i's cell at time t (its goal after the end of its path):

* ``vertex``: ``p_i(t) == p_j(t)``;
* ``edge`` (swap): ``p_i(t) == p_j(t+1)`` and ``p_i(t+1) == p_j(t)``, reported at the arrival time t+1;
* ``crossing`` (``moves=8`` only): two diagonal moves in the same 2x2 block at the same step, one along each
  diagonal (their segments cross at the block's centre);
* ``following`` (only with ``following=True``): ``p_i(t+1) == p_j(t)`` while j moves away (no swap): the
  gap a physical AGV needs;
* per path: ``empty``, ``start`` (does not begin at the start), ``goal`` (does not end at the goal),
  ``off-map``, ``obstacle``, ``move`` (a step the rule forbids: longer than one cell, diagonal with
  ``moves=4``, or cutting an obstacle's corner with ``moves=8``).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from agv_aco.core.grid import Cell
from agv_aco.fleet.instance import FleetInstance


@dataclass(frozen=True)
class Conflict:
    """One violation: its ``kind``, the agents (sorted; for ``following`` the follower first), the time step, the cells."""

    kind: str
    agents: tuple[int, ...]
    time: int
    cells: tuple[Cell, ...]

    def describe(self) -> str:
        who = "agent" if len(self.agents) == 1 else "agents"
        cells = ", ".join(map(str, self.cells))
        return f"{self.kind} conflict of {who} {', '.join(map(str, self.agents))} at t={self.time} at {cells}"


def _cell(a: np.ndarray) -> Cell:
    return int(a[0]), int(a[1])


def _path_conflicts(instance: FleetInstance, i: int, path: list[Cell]) -> tuple[list[Conflict], np.ndarray | None]:
    """The per-path conflicts of agent i and its cells as an (L, 2) array (None when some cell is off the map)."""
    out: list[Conflict] = []
    if len(path) == 0:
        return [Conflict("empty", (i,), 0, ())], None
    p = np.array([(int(r), int(c)) for r, c in path], dtype=np.int64).reshape(-1, 2)
    occ = instance.grid.occupancy
    h, w = occ.shape
    start, goal = instance.starts[i], instance.goals[i]
    if _cell(p[0]) != start:
        out.append(Conflict("start", (i,), 0, (_cell(p[0]), start)))
    if _cell(p[-1]) != goal:
        out.append(Conflict("goal", (i,), len(p) - 1, (_cell(p[-1]), goal)))
    inside = (p[:, 0] >= 0) & (p[:, 0] < h) & (p[:, 1] >= 0) & (p[:, 1] < w)
    for t in np.flatnonzero(~inside):
        out.append(Conflict("off-map", (i,), int(t), (_cell(p[t]),)))
    if not inside.all():
        return out, None
    blocked = occ[p[:, 0], p[:, 1]]
    for t in np.flatnonzero(blocked):
        out.append(Conflict("obstacle", (i,), int(t), (_cell(p[t]),)))
    d = p[1:] - p[:-1]
    bad = (np.abs(d) > 1).any(axis=1)
    diagonal = (d[:, 0] != 0) & (d[:, 1] != 0)
    if instance.moves == 4:
        bad |= diagonal
    else:  # forbidden-grid rule: both cells beside a diagonal step free
        a, b = p[:-1], p[1:]
        side1 = occ[a[:, 0], np.clip(b[:, 1], 0, w - 1)]
        side2 = occ[np.clip(b[:, 0], 0, h - 1), a[:, 1]]
        bad |= diagonal & ~(np.abs(d) > 1).any(axis=1) & (side1 | side2)
    for t in np.flatnonzero(bad):
        out.append(Conflict("move", (i,), int(t) + 1, (_cell(p[t]), _cell(p[t + 1]))))
    return out, p


def check_solution(instance: FleetInstance, paths: list[list[Cell]], following: bool = False) -> list[Conflict]:
    """Every conflict of ``paths`` (one per agent, the FleetResult convention) on ``instance``; [] when valid."""
    k = instance.n_agents
    if len(paths) != k:
        raise ValueError(f"{len(paths)} paths for {k} agents: give one path per agent")
    out: list[Conflict] = []
    arrays: dict[int, np.ndarray] = {}
    for i, path in enumerate(paths):
        found, p = _path_conflicts(instance, i, path)
        out += found
        if p is not None:
            arrays[i] = p
    if len(arrays) >= 2:
        out += _pair_conflicts(instance, arrays, following)
    return sorted(out, key=lambda c: (c.time, c.kind, c.agents, c.cells))


def _pair_conflicts(instance: FleetInstance, arrays: dict[int, np.ndarray], following: bool) -> list[Conflict]:
    """Vertex, edge, crossing and following conflicts among the paths that stay on the map."""
    h, w = instance.grid.shape
    n = h * w
    ids = np.array(sorted(arrays), dtype=np.int64)
    horizon = max(len(arrays[i]) for i in ids)
    pos = np.empty((ids.size, horizon), dtype=np.int64)  # flat index per (agent, t), padded with the last cell
    for row, i in enumerate(ids):
        p = arrays[int(i)]
        flat = p[:, 0] * w + p[:, 1]
        pos[row, : flat.size] = flat
        pos[row, flat.size:] = flat[-1]

    def cell(f: int) -> Cell:
        return int(f) // w, int(f) % w

    out: list[Conflict] = []
    times = np.broadcast_to(np.arange(horizon, dtype=np.int64), pos.shape)
    # vertex: the same (t, cell) twice
    key = (times * n + pos).reshape(-1)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    dup = np.flatnonzero(sk[1:] == sk[:-1])
    groups: dict[int, set[int]] = defaultdict(set)
    for j in dup:
        for m in (order[j], order[j + 1]):
            groups[int(sk[j])].add(int(ids[m // horizon]))
    for kk, agents in groups.items():
        t, f = divmod(kk, n)
        out.append(Conflict("vertex", tuple(sorted(agents)), int(t), (cell(f),)))
    if horizon < 2:
        return out
    u, v = pos[:, :-1], pos[:, 1:]
    t1 = times[:, 1:]
    moving = u != v
    agent_of = np.broadcast_to(ids[:, None], u.shape)
    mu, mv, mt, ma = u[moving], v[moving], t1[moving], agent_of[moving]
    # edge (swap): a move u->v and a move v->u at the same step
    fwd = (mt * n + mu) * n + mv
    rev = (mt * n + mv) * n + mu
    by_fwd: dict[int, list[int]] = defaultdict(list)
    hits = np.flatnonzero(np.isin(rev, fwd))
    for j in np.flatnonzero(np.isin(fwd, rev[hits])):
        by_fwd[int(fwd[j])].append(int(ma[j]))
    for j in hits:
        a = int(ma[j])
        for b in by_fwd.get(int(rev[j]), []):
            if a < b:
                out.append(Conflict("edge", (a, b), int(mt[j]), (cell(mu[j]), cell(mv[j]))))
    if instance.moves == 8:  # crossing diagonals in one 2x2 block
        ur, uc, vr, vc = mu // w, mu % w, mv // w, mv % w
        diag = (ur != vr) & (uc != vc)
        main = (vr - ur) == (vc - uc)
        block = (mt * n + np.minimum(ur, vr) * w + np.minimum(uc, vc))
        sets: dict[int, tuple[list[int], list[int]]] = defaultdict(lambda: ([], []))
        for j in np.flatnonzero(diag):
            sets[int(block[j])][0 if main[j] else 1].append(int(j))
        for mains, antis in sets.values():
            for a in mains:
                for b in antis:
                    x, y = (a, b) if ma[a] < ma[b] else (b, a)
                    out.append(Conflict("crossing", (int(ma[x]), int(ma[y])), int(mt[x]),
                                        (cell(mu[x]), cell(mv[x]), cell(mu[y]), cell(mv[y]))))
    if following:  # i enters at t+1 the cell j leaves at t+1 (no swap)
        leave = mt * n + mu
        enter = mt * n + mv
        leavers: dict[int, list[int]] = defaultdict(list)
        for j in np.flatnonzero(np.isin(leave, enter)):
            leavers[int(leave[j])].append(int(j))
        for a in np.flatnonzero(np.isin(enter, leave)):
            for b in leavers.get(int(enter[a]), []):
                if ma[a] != ma[b] and mv[b] != mu[a]:
                    out.append(Conflict("following", (int(ma[a]), int(ma[b])), int(mt[a]), (cell(mv[a]),)))
    return out
