"""Numba kernel of LaCAM / LaCAM*: a search over configurations with PIBT generating each successor.

LaCAM (Okumura, "LaCAM: Search-Based Algorithm for Quick Multi-Agent Pathfinding", AAAI 2023) runs a
depth-first search whose nodes are configurations (one cell per agent). Each high-level node keeps a
lazily grown tree of low-level constraints "agent i goes to cell v" (breadth first, agents in the node's
priority order); every visit pops one constraint set and lets PIBT (pibt_kernels) complete the rest of the
next configuration. A configuration seen before is not expanded again, so the search is complete: it finds a
solution if one exists, or empties its stack. LaCAM* (Okumura, "Improving LaCAM for Scalable Eventually
Optimal Multi-Agent Pathfinding", IJCAI 2023) keeps going after the first solution: every node records its
successors with the edge cost (the sum-of-loss step cost), reaching a known configuration re-inserts it and
relaxes the costs from there (Dijkstra-style rewriting of parents), and nodes whose cost plus heuristic
cannot beat the best solution are dropped; an empty stack then proves the solution optimal.

All state lives in arrays owned by the caller (``lacam.py``), so the search runs in chunks of iterations and
the caller looks at the clock between them. ``state`` holds the counters below.
"""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.fleet.pibt_kernels import crosses, pibt_step, rand01, rand_below

# state indices
S_NODES, S_LL, S_EDGES, S_SP, S_GOAL, S_ITERS, S_KNOWN, S_PIBT_FAIL, S_REWRITES = range(9)
STATE_SIZE = 9
# return codes of lacam_search
CHUNK_DONE, FOUND, EXHAUSTED, MEMORY = 0, 1, 2, 3


@numba.njit(cache=True)
def config_hash(c: np.ndarray) -> np.uint64:
    """A 64-bit hash of a configuration."""
    h = np.uint64(1469598103934665603)
    for i in range(c.shape[0]):
        h ^= np.uint64(c[i]) + np.uint64(0x9E3779B97F4A7C15) + (h << np.uint64(6)) + (h >> np.uint64(2))
        h *= np.uint64(1099511628211)
    return h


@numba.njit(cache=True)
def _find(table: np.ndarray, hashes: np.ndarray, cfg: np.ndarray, c: np.ndarray, hv: np.uint64) -> tuple[int, int]:
    """(node holding configuration c or -1, the slot where it is or would go) in the open-addressing table."""
    mask = table.shape[0] - 1
    slot = np.int64(hv & np.uint64(mask))
    while True:
        n = table[slot]
        if n < 0:
            return -1, slot
        if hashes[n] == hv:
            same = True
            for i in range(c.shape[0]):
                if cfg[n, i] != c[i]:
                    same = False
                    break
            if same:
                return n, slot
        slot = (slot + 1) & mask


@numba.njit(cache=True)
def _add_node(c: np.ndarray, parent: int, step_cost: int, state: np.ndarray, cfg: np.ndarray, prio: np.ndarray,
              order: np.ndarray, g: np.ndarray, h: np.ndarray, par: np.ndarray, hashes: np.ndarray, hv: np.uint64,
              table: np.ndarray, slot: int, q_head: np.ndarray, q_tail: np.ndarray, adj: np.ndarray, dist: np.ndarray,
              goals: np.ndarray, n_cells: int, ll_parent: np.ndarray, ll_who: np.ndarray, ll_where: np.ndarray,
              ll_depth: np.ndarray, ll_next: np.ndarray) -> int:
    """Store a new high-level node for configuration c (room checked by the caller); returns its index."""
    n = state[S_NODES]
    state[S_NODES] += 1
    k = c.shape[0]
    hsum = 0
    for i in range(k):
        cfg[n, i] = c[i]
        d = dist[i, c[i]]
        hsum += d
        if parent < 0:
            prio[n, i] = d / (n_cells + 1.0)
        elif d != 0:
            prio[n, i] = prio[parent, i] + 1.0
        else:
            prio[n, i] = prio[parent, i] - np.floor(prio[parent, i])
    order[n] = np.argsort(-prio[n], kind="mergesort").astype(np.int32)
    h[n] = hsum
    g[n] = 0 if parent < 0 else g[parent] + step_cost
    par[n] = parent
    hashes[n] = hv
    table[slot] = n
    adj[n] = -1
    m = state[S_LL]  # the root of its constraint tree: no constraint
    state[S_LL] += 1
    ll_parent[m], ll_who[m], ll_where[m], ll_depth[m], ll_next[m] = -1, -1, -1, 0, -1
    q_head[n] = m
    q_tail[n] = m
    return n


@numba.njit(cache=True)
def _step_cost(a: np.ndarray, b: np.ndarray, goals: np.ndarray) -> int:
    """Sum-of-loss cost of the move from configuration a to b: agents not staying on their goal."""
    cost = 0
    for i in range(a.shape[0]):
        if not (a[i] == goals[i] and b[i] == goals[i]):
            cost += 1
    return cost


@numba.njit(cache=True)
def lacam_search(nb: np.ndarray, deg: np.ndarray, dist: np.ndarray, starts: np.ndarray, goals: np.ndarray,
                 swap: bool, width8: int, anytime: bool, restart_rate: float, max_iters: int, state: np.ndarray, rng: np.ndarray,
                 cfg: np.ndarray, prio: np.ndarray, order: np.ndarray, g: np.ndarray, h: np.ndarray, par: np.ndarray,
                 hashes: np.ndarray, table: np.ndarray, q_head: np.ndarray, q_tail: np.ndarray, adj: np.ndarray,
                 ll_parent: np.ndarray, ll_who: np.ndarray, ll_where: np.ndarray, ll_depth: np.ndarray,
                 ll_next: np.ndarray, e_to: np.ndarray, e_next: np.ndarray, e_cost: np.ndarray, stack: np.ndarray,
                 rq: np.ndarray, inq: np.ndarray) -> int:
    """Run up to ``max_iters`` LaCAM(*) iterations; returns CHUNK_DONE, FOUND (first solution), EXHAUSTED or MEMORY."""
    k = goals.shape[0]
    n_cells = nb.shape[0]
    cap_n, cap_l, cap_e, cap_s = cfg.shape[0], ll_parent.shape[0], e_to.shape[0], stack.shape[0]
    occ_now = np.full(n_cells, -1, dtype=np.int32)
    occ_next = np.full(n_cells, -1, dtype=np.int32)
    cand = np.empty((k, nb.shape[1]), dtype=np.int32)
    keys = np.empty((k, nb.shape[1]))
    q_to = np.empty(k, dtype=np.int32)
    if state[S_NODES] == 0:  # the root: the start configuration
        hv = config_hash(starts)
        _, slot = _find(table, hashes, cfg, starts, hv)
        _add_node(starts, -1, 0, state, cfg, prio, order, g, h, par, hashes, hv, table, slot, q_head, q_tail, adj,
                  dist, goals, n_cells, ll_parent, ll_who, ll_where, ll_depth, ll_next)
        stack[0] = 0
        state[S_SP] = 1
    for _ in range(max_iters):
        sp = state[S_SP]
        if sp == 0:
            return EXHAUSTED
        n = stack[sp - 1]
        goal = state[S_GOAL]
        if goal < 0 and h[n] == 0:
            state[S_GOAL] = n
            return FOUND
        if goal >= 0 and g[goal] <= g[n] + h[n]:
            state[S_SP] = sp - 1
            continue
        m = q_head[n]
        if m < 0:
            state[S_SP] = sp - 1
            continue
        if state[S_LL] + nb.shape[1] + 1 > cap_l or state[S_NODES] >= cap_n or state[S_EDGES] >= cap_e or sp + 2 > cap_s:
            return MEMORY
        state[S_ITERS] += 1
        q_head[n] = ll_next[m]
        if q_head[n] < 0:
            q_tail[n] = -1
        depth = ll_depth[m]
        if depth < k:  # grow the constraint tree: agent order[n, depth] to each of its cells, shuffled
            i = order[n, depth]
            v = cfg[n, i]
            cnt = 0
            for j in range(nb.shape[1]):
                if nb[v, j] < 0:
                    break
                cand[0, cnt] = nb[v, j]
                cnt += 1
            for j in range(cnt - 1, 0, -1):
                r = rand_below(rng, j + 1)
                t = cand[0, j]
                cand[0, j] = cand[0, r]
                cand[0, r] = t
            for j in range(cnt):
                c = state[S_LL]
                state[S_LL] += 1
                ll_parent[c], ll_who[c], ll_where[c], ll_depth[c], ll_next[c] = m, i, cand[0, j], depth + 1, -1
                if q_tail[n] < 0:
                    q_head[n] = c
                else:
                    ll_next[q_tail[n]] = c
                q_tail[n] = c
        # the next configuration: the constraints of m, then PIBT for the others
        q_from = cfg[n]
        for i in range(k):
            occ_now[q_from[i]] = i
            q_to[i] = -1
        ok = True
        c = m
        while ll_depth[c] > 0:
            i, loc = ll_who[c], ll_where[c]
            if occ_next[loc] >= 0:
                ok = False
                break
            pre = q_from[i]
            if occ_next[pre] >= 0 and occ_now[loc] >= 0 and occ_next[pre] == occ_now[loc]:
                ok = False
                break
            if crosses(pre, loc, width8, occ_now, q_to):
                ok = False
                break
            q_to[i] = loc
            occ_next[loc] = i
            c = ll_parent[c]
        if ok:
            ok = pibt_step(order[n], nb, deg, dist, goals, q_from, q_to, occ_now, occ_next, cand, keys, rng, swap, width8)
        for i in range(k):
            occ_now[q_from[i]] = -1
        if not ok:
            occ_next[:] = -1
            state[S_PIBT_FAIL] += 1
            continue
        for i in range(k):
            occ_next[q_to[i]] = -1
        hv = config_hash(q_to)
        known, slot = _find(table, hashes, cfg, q_to, hv)
        cost = _step_cost(q_from, q_to, goals)
        e = state[S_EDGES]
        state[S_EDGES] += 1
        e_cost[e] = cost
        e_next[e] = adj[n]
        adj[n] = e
        if known >= 0:
            state[S_KNOWN] += 1
            e_to[e] = known
            if anytime:  # rewrite: relax the costs from n through the edges (label correcting)
                head, tail = 0, 1
                rq[0] = n
                inq[n] = True
                while head != tail:
                    a = rq[head]
                    head = (head + 1) % rq.shape[0]
                    inq[a] = False
                    f = adj[a]
                    while f >= 0:
                        b = e_to[f]
                        gv = g[a] + e_cost[f]
                        if gv < g[b]:
                            state[S_REWRITES] += 1
                            g[b] = gv
                            par[b] = a
                            if not inq[b]:
                                inq[b] = True
                                rq[tail] = b
                                tail = (tail + 1) % rq.shape[0]
                            goal = state[S_GOAL]
                            if goal >= 0 and g[b] + h[b] < g[goal] and state[S_SP] < cap_s - 1:
                                stack[state[S_SP]] = b
                                state[S_SP] += 1
                        f = e_next[f]
            target = 0 if rand01(rng) < restart_rate else known
            goal = state[S_GOAL]
            if (goal < 0 or g[target] + h[target] < g[goal]) and state[S_SP] < cap_s:
                stack[state[S_SP]] = target
                state[S_SP] += 1
            continue
        new = _add_node(q_to, n, cost, state, cfg, prio, order, g, h, par, hashes, hv, table, slot, q_head, q_tail, adj,
                        dist, goals, n_cells, ll_parent, ll_who, ll_where, ll_depth, ll_next)
        e_to[e] = new
        stack[state[S_SP]] = new
        state[S_SP] += 1
    return CHUNK_DONE


@numba.njit(cache=True)
def backtrack(goal: int, par: np.ndarray, cfg: np.ndarray) -> np.ndarray:
    """The configurations from the root to ``goal`` along the parent links, (T+1, K)."""
    length = 0
    n = goal
    while n >= 0:
        length += 1
        n = par[n]
    out = np.empty((length, cfg.shape[1]), dtype=np.int32)
    n = goal
    for t in range(length - 1, -1, -1):
        out[t] = cfg[n]
        n = par[n]
    return out
