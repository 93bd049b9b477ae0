"""Numba kernels of a second starting point for lacam's refiner: prioritized planning with soft collisions, then
collision repair by large neighbourhoods (after Li, Chen, Harabor, Stuckey, Koenig, "MAPF-LNS2: Fast Repairing for
Multi-Agent Path Finding via Large Neighborhood Search", AAAI 2022).

Every agent has a path of exactly H+1 steps (the goal after arrival), counted in a table that allows several agents
per (t, cell): ``cnt[t, v]`` agents at v at t and ``mv[t, v, k]`` agents moving from v along neighbour column k
between t and t+1. One agent's search (:func:`soft_astar`) minimises its loss plus ``weight`` times its collisions
(vertex, swap, with 8 moves crossing, and, after arrival, everybody who passes its goal later) against the table;
the repair loop takes a colliding agent and the agents it collides with (or, half the time, the agents near its
first collision) out, replans them in random order, and keeps the new paths unless the collisions rose (equal ones
too, as MAPF-LNS2 does). At zero collisions the paths are a solution; how fast that comes and how close to the
bound it is depends on the map (docs/fleet.md).
"""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.fleet.lns_kernels import int_heap_pop, int_heap_push
from agv_aco.fleet.pibt_kernels import rand01, rand_below

#: a spatial neighbourhood: the agents within this many cells of a collision ...
NEAR_CELLS = 12
#: ... at most this many steps before or after it
NEAR_STEPS = 3


@numba.njit(cache=True)
def column_of(nb: np.ndarray, u: int, v: int) -> int:
    """The neighbour column k with nb[u, k] == v (0 for a wait), -1 if v is not one move from u."""
    for k in range(nb.shape[1]):
        if nb[u, k] == v:
            return k
        if nb[u, k] < 0:
            break
    return -1


@numba.njit(cache=True)
def reverse_columns(nb: np.ndarray) -> np.ndarray:
    """rev[v, k]: the column of the move back from nb[v, k] to v (-1 where there is no move)."""
    rev = np.full(nb.shape, -1, dtype=np.int32)
    for v in range(nb.shape[0]):
        for k in range(nb.shape[1]):
            u = nb[v, k]
            if u < 0:
                break
            rev[v, k] = column_of(nb, u, v)
    return rev


@numba.njit(cache=True)
def table_update(i: int, paths: np.ndarray, cnt: np.ndarray, mv: np.ndarray, nb: np.ndarray, sign: int) -> None:
    """Add (sign 1) or remove (sign -1) agent i's path to or from the soft table."""
    big_t = paths.shape[1] - 1
    for t in range(big_t + 1):
        cnt[t, paths[i, t]] += sign
    for t in range(big_t):
        u, v = paths[i, t], paths[i, t + 1]
        if u != v:
            mv[t, u, column_of(nb, u, v)] += sign


@numba.njit(cache=True)
def _crossings(t: int, u: int, v: int, mv: np.ndarray, nb: np.ndarray, width: int) -> int:
    """Agents in the table taking the other diagonal of the 2x2 block of the diagonal move u -> v at t."""
    ur, uc, vr, vc = u // width, u % width, v // width, v % width
    if ur == vr or uc == vc:
        return 0
    a = ur * width + vc
    b = vr * width + uc
    c = 0
    k = column_of(nb, a, b)
    if k > 0:
        c += mv[t, a, k]
    k = column_of(nb, b, a)
    if k > 0:
        c += mv[t, b, k]
    return c


@numba.njit(cache=True)
def path_collisions(i: int, paths: np.ndarray, cnt: np.ndarray, mv: np.ndarray, nb: np.ndarray, width: int,
                    moves8: bool, in_table: bool) -> int:
    """Collisions of agent i's path with the table's other paths (``in_table``: its own path is counted in it)."""
    big_t = paths.shape[1] - 1
    own = 1 if in_table else 0
    c = 0
    for t in range(big_t + 1):
        c += cnt[t, paths[i, t]] - own
    for t in range(big_t):
        u, v = paths[i, t], paths[i, t + 1]
        if u != v:
            k = column_of(nb, v, u)
            if k > 0:
                c += mv[t, v, k]
            if moves8:
                c += _crossings(t, u, v, mv, nb, width)
    return c


@numba.njit(cache=True)
def path_loss(i: int, paths: np.ndarray, goal: int) -> int:
    """Steps of agent i's path that are not a stay on its goal."""
    loss = 0
    for t in range(paths.shape[1] - 1):
        if not (paths[i, t] == goal and paths[i, t + 1] == goal):
            loss += 1
    return loss


@numba.njit(cache=True)
def soft_astar(start: int, goal: int, dist_i: np.ndarray, nb: np.ndarray, rev: np.ndarray, cnt: np.ndarray,
               mv: np.ndarray, width: int, moves8: bool, weight: int, inflate: int, stamp: np.ndarray, gen: int,
               parent: np.ndarray, best: np.ndarray, out: np.ndarray, max_expansions: int, counters: np.ndarray) -> bool:
    """The path (into ``out``, H+1 cells) of least loss + ``weight`` x collisions with the table, arriving by H and
    staying; False when the expansions ran out first. ``inflate`` > 1 weights the distance heuristic (weighted A*:
    fewer states, paths within that factor of the least). Adds its expansions to counters[3], one search to counters[4]."""
    big_t = cnt.shape[0] - 1
    span = big_t + 1
    counters[4] += 1
    if dist_i[start] > big_t:
        return False
    stay = np.zeros(big_t + 2, dtype=np.int64)  # stay[t]: agents on the goal from t to H
    for t in range(big_t, -1, -1):
        stay[t] = stay[t + 1] + cnt[t, goal]
    keys = np.empty(1024, dtype=np.int64)
    vals = np.empty(1024, dtype=np.int64)
    s0 = start * span
    stamp[s0] = gen
    parent[s0] = -1
    best[s0] = weight * cnt[0, start]
    two = 2 * span
    keys, vals, size = int_heap_push(keys, vals, 0, (best[s0] + inflate * dist_i[start]) * two + 2 * big_t + 1, np.int64(s0))
    found = -1
    expanded = 0
    while size > 0:
        key = keys[0]
        s, size = int_heap_pop(keys, vals, size)
        if s < 0:  # a finish: stay on the goal from this state on
            found = -s - 1
            break
        v = s // span
        t = s % span
        j = key // two - inflate * dist_i[v]
        if j != best[s]:
            continue  # a stale entry
        if v == goal:
            fin = j + weight * stay[t + 1]
            keys, vals, size = int_heap_push(keys, vals, size, fin * two + 2 * (big_t - t), np.int64(-s - 1))
        expanded += 1
        if expanded > max_expansions:
            break
        tn = t + 1
        if tn > big_t:
            continue
        for k in range(nb.shape[1]):
            u = nb[v, k]
            if u < 0:
                break
            if tn + dist_i[u] > big_t:
                continue
            c = cnt[tn, u]
            if u != v:
                kb = rev[v, k]
                if kb > 0:
                    c += mv[t, u, kb]
                if moves8:
                    c += _crossings(t, v, u, mv, nb, width)
            j2 = j + weight * c + (0 if (u == v and v == goal) else 1)
            s2 = u * span + tn
            if stamp[s2] == gen and best[s2] <= j2:
                continue
            stamp[s2] = gen
            parent[s2] = s
            best[s2] = j2
            key2 = (j2 + inflate * dist_i[u]) * two + 2 * (big_t - tn) + 1
            keys, vals, size = int_heap_push(keys, vals, size, key2, np.int64(s2))
    counters[3] += expanded
    if found < 0:
        return False
    arrival = found % span
    s = found
    for t in range(arrival, -1, -1):
        out[t] = s // span
        s = parent[s]
    out[arrival + 1:] = goal
    return True


@numba.njit(cache=True, nogil=True)  # nogil: lacam repairs in a thread beside its LNS
def soft_plan_all(order: np.ndarray, first: int, last: int, paths: np.ndarray, cnt: np.ndarray, mv: np.ndarray,
                  dist: np.ndarray, nb: np.ndarray, rev: np.ndarray, starts: np.ndarray, goals: np.ndarray, width: int,
                  moves8: bool, weight: int, inflate: int, stamp: np.ndarray, parent: np.ndarray, best: np.ndarray,
                  gen_box: np.ndarray, counters: np.ndarray, max_expansions: int) -> int:
    """Prioritized planning with soft collisions: agents order[first:last], each against those already in the table.
    Returns their collisions, -1 if a search ran out of expansions."""
    total = 0
    tmp = np.empty(paths.shape[1], dtype=np.int32)
    for x in range(first, last):
        i = order[x]
        gen_box[0] += 1
        if not soft_astar(starts[i], goals[i], dist[i], nb, rev, cnt, mv, width, moves8, weight, inflate, stamp, gen_box[0],
                          parent, best, tmp, max_expansions, counters):
            return -1
        paths[i] = tmp
        total += path_collisions(i, paths, cnt, mv, nb, width, moves8, False)
        table_update(i, paths, cnt, mv, nb, 1)
    return total


@numba.njit(cache=True)
def _collides(a: int, j: int, paths: np.ndarray, width: int, moves8: bool) -> bool:
    """True when the paths of agents a and j collide (vertex, swap, or with 8 moves a crossing)."""
    big_t = paths.shape[1] - 1
    for t in range(big_t + 1):
        if paths[a, t] == paths[j, t]:
            return True
    for t in range(big_t):
        u, v, p, q = paths[a, t], paths[a, t + 1], paths[j, t], paths[j, t + 1]
        if u != v and p == v and q == u:
            return True
        if moves8 and u != v and p != q:
            ur, uc, vr, vc = u // width, u % width, v // width, v % width
            if ur != vr and uc != vc and ((p == ur * width + vc and q == vr * width + uc) or
                                          (p == vr * width + uc and q == ur * width + vc)):
                return True
    return False


@numba.njit(cache=True)
def _colliders(b: int, paths: np.ndarray, cnt: np.ndarray, mv: np.ndarray, nb: np.ndarray, width: int, moves8: bool,
               chosen: np.ndarray, cand: np.ndarray, cmark: np.ndarray, mark_box: np.ndarray) -> int:
    """The agents not yet chosen whose paths collide with b's (b in the table), into ``cand``; returns how many. Only
    the steps the table marks as shared are scanned."""
    big_t = paths.shape[1] - 1
    k = paths.shape[0]
    mark_box[0] += 1
    mark = mark_box[0]
    got = 0
    for t in range(big_t + 1):
        v = paths[b, t]
        if cnt[t, v] > 1:
            for j in range(k):
                if j != b and paths[j, t] == v and not chosen[j] and cmark[j] != mark:
                    cmark[j] = mark
                    cand[got] = j
                    got += 1
        if t == big_t:
            break
        u = paths[b, t + 1]
        if u == v:
            continue
        kb = column_of(nb, u, v)
        cross = moves8 and _crossings(t, v, u, mv, nb, width) > 0
        if (kb > 0 and mv[t, u, kb] > 0) or cross:
            for j in range(k):
                if j != b and not chosen[j] and cmark[j] != mark and _collides(b, j, paths, width, moves8):
                    cmark[j] = mark
                    cand[got] = j
                    got += 1
    return got


@numba.njit(cache=True)
def _near_collision(a: int, paths: np.ndarray, cnt: np.ndarray, nb: np.ndarray, chosen: np.ndarray, subset: np.ndarray,
                    m: int, size: int, rng: np.ndarray, queue: np.ndarray, seen: np.ndarray, mark_box: np.ndarray) -> int:
    """Adds to ``subset`` (m members so far) the agents within NEAR_CELLS cells (breadth first) of a's first vertex
    collision within NEAR_STEPS steps of it, in random order; returns the new member count."""
    big_t = paths.shape[1] - 1
    t0 = -1
    for t in range(big_t + 1):
        if cnt[t, paths[a, t]] > 1:
            t0 = t
            break
    if t0 < 0:
        return m
    mark_box[0] += 1
    mark = mark_box[0]
    queue[0] = paths[a, t0]
    seen[queue[0]] = mark
    head, tail = 0, 1
    while head < tail and tail < NEAR_CELLS:
        c = queue[head]
        head += 1
        for q in range(1, nb.shape[1]):
            u = nb[c, q]
            if u < 0:
                break
            if seen[u] != mark and tail < NEAR_CELLS:
                seen[u] = mark
                queue[tail] = u
                tail += 1
    k = paths.shape[0]
    off = rand_below(rng, k)
    for dj in range(k):
        j = (off + dj) % k
        if chosen[j]:
            continue
        for t in range(max(t0 - NEAR_STEPS, 0), min(t0 + NEAR_STEPS, big_t) + 1):
            if seen[paths[j, t]] == mark:
                chosen[j] = True
                subset[m] = j
                m += 1
                break
        if m >= size:
            break
    return m


@numba.njit(cache=True, nogil=True)  # nogil: lacam repairs in a thread beside its LNS
def repair(n_iters: int, size: int, paths: np.ndarray, total_box: np.ndarray, cnt: np.ndarray, mv: np.ndarray,
           dist: np.ndarray, nb: np.ndarray, rev: np.ndarray, starts: np.ndarray, goals: np.ndarray, width: int,
           moves8: bool, weight: int, inflate: int, rng: np.ndarray, stamp: np.ndarray, parent: np.ndarray,
           best: np.ndarray, gen_box: np.ndarray, backup: np.ndarray, counters: np.ndarray, max_expansions: int) -> None:
    """Up to ``n_iters`` repair steps (fewer once ``total_box[0]``, the collisions, reaches 0); counters:
    [iterations, accepted, collisions removed, A* expansions, A* searches]."""
    k = paths.shape[0]
    chosen = np.zeros(k, dtype=np.bool_)
    subset = np.empty(size, dtype=np.int64)
    tmp = np.empty(paths.shape[1], dtype=np.int32)
    queue = np.empty(nb.shape[0], dtype=np.int64)
    seen = np.zeros(nb.shape[0], dtype=np.int64)
    mark_box = np.zeros(1, dtype=np.int64)
    cand = np.empty(k, dtype=np.int64)
    cmark = np.zeros(k, dtype=np.int64)
    for _ in range(n_iters):
        if total_box[0] <= 0:
            break
        counters[0] += 1
        a = rand_below(rng, k)  # a colliding agent: the first of random draws, else the first colliding one
        for _try in range(4 * k):
            if path_collisions(a, paths, cnt, mv, nb, width, moves8, True) > 0:
                break
            a = (a + 1) % k if _try >= 64 else rand_below(rng, k)
        chosen[a] = True
        subset[0] = a
        m = 1
        head = 0
        if rand01(rng) < 0.5:  # the agents near a's first collision in space and time
            m = _near_collision(a, paths, cnt, nb, chosen, subset, m, size, rng, queue, seen, mark_box)
        while m < size and head < m:  # a random walk over the collision graph: colliders of the members in turn
            b = subset[head]
            head += 1
            got = _colliders(b, paths, cnt, mv, nb, width, moves8, chosen, cand, cmark, mark_box)
            while got > 0:  # in random order, each time going on with probability 1/2
                y = rand_below(rng, got)
                j = cand[y]
                cand[y] = cand[got - 1]
                got -= 1
                chosen[j] = True
                subset[m] = j
                m += 1
                if m >= size or rand01(rng) < 0.5:
                    break
        tries = 0
        while m < size and tries < 4 * size:  # fill up with random agents
            tries += 1
            j = rand_below(rng, k)
            if not chosen[j]:
                chosen[j] = True
                subset[m] = j
                m += 1
        for x in range(m - 1, 0, -1):  # a random replanning order
            y = rand_below(rng, x + 1)
            subset[x], subset[y] = subset[y], subset[x]
        old_c = 0
        old_l = 0
        for x in range(m):
            i = subset[x]
            backup[x] = paths[i]
            table_update(i, paths, cnt, mv, nb, -1)
            old_c += path_collisions(i, paths, cnt, mv, nb, width, moves8, False)
            old_l += path_loss(i, paths, goals[i])
        new_c = 0
        new_l = 0
        done = 0
        ok = True
        for x in range(m):
            i = subset[x]
            gen_box[0] += 1
            if not soft_astar(starts[i], goals[i], dist[i], nb, rev, cnt, mv, width, moves8, weight, inflate, stamp, gen_box[0],
                              parent, best, tmp, max_expansions, counters):
                ok = False
                break
            paths[i] = tmp
            new_c += path_collisions(i, paths, cnt, mv, nb, width, moves8, False)
            new_l += path_loss(i, paths, goals[i])
            table_update(i, paths, cnt, mv, nb, 1)
            done += 1
            if new_c > old_c:
                ok = False
                break
        if ok:  # collisions not up (plateau moves kept, as MAPF-LNS2)
            counters[1] += 1
            counters[2] += old_c - new_c
            total_box[0] += new_c - old_c
        else:
            for x in range(done):
                table_update(subset[x], paths, cnt, mv, nb, -1)
            for x in range(m):
                i = subset[x]
                paths[i] = backup[x]
                table_update(i, paths, cnt, mv, nb, 1)
        for x in range(m):
            chosen[subset[x]] = False

