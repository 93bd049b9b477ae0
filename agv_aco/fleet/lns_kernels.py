"""Numba kernels of the large-neighbourhood refiner lacam uses after its first solution (MAPF-LNS style).

Each iteration removes a few agents' paths from a space-time occupancy table, replans them one by one in
random order with space-time A* against everyone else (vertex, swap and, with 8 moves, crossing conflicts
barred; an agent arrives at its goal only when nobody passes it later), and keeps the new paths when their
sum of loss is not higher, restoring the old ones otherwise, so every kept state is a solution. The
neighbourhoods follow Li et al., "Anytime Multi-Agent Path Finding via Large Neighborhood Search" (IJCAI
2021): random agents, or a delayed agent with the agents on its shortest path at the times it would pass.

Arrays: ``paths`` (K, T+1) flat cells (the goal after arrival), ``arrival`` (K,) times, ``occ`` (T+1, H*W)
the agent at each (t, cell) or -1; T (the first solution's makespan) caps every path.
"""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.fleet.pibt_kernels import rand01, rand_below


def agent_losses(paths: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Each agent's loss in (K, T+1) flat paths: its steps that are not a stay on its goal (int64, (K,))."""
    at = paths == goals[:, None]
    return (~(at[:, :-1] & at[:, 1:])).sum(axis=1).astype(np.int64)


@numba.njit(cache=True)
def fill_occupancy(paths: np.ndarray, occ: np.ndarray) -> None:
    """occ[t, paths[i, t]] = i for every agent and step (occ cleared first)."""
    occ[:] = -1
    for i in range(paths.shape[0]):
        for t in range(paths.shape[1]):
            occ[t, paths[i, t]] = i


@numba.njit(cache=True)
def _remove(i: int, paths: np.ndarray, occ: np.ndarray) -> None:
    for t in range(paths.shape[1]):
        if occ[t, paths[i, t]] == i:
            occ[t, paths[i, t]] = -1


@numba.njit(cache=True)
def _add(i: int, paths: np.ndarray, occ: np.ndarray) -> None:
    for t in range(paths.shape[1]):
        occ[t, paths[i, t]] = i


@numba.njit(cache=True)
def int_heap_push(keys: np.ndarray, vals: np.ndarray, size: int, key: np.int64, val: np.int64):
    if size == keys.shape[0]:
        k2 = np.empty(2 * size, dtype=np.int64)
        v2 = np.empty(2 * size, dtype=np.int64)
        k2[:size] = keys
        v2[:size] = vals
        keys, vals = k2, v2
    j = size
    keys[j] = key
    vals[j] = val
    while j > 0:
        p = (j - 1) // 2
        if keys[p] <= keys[j]:
            break
        keys[p], keys[j] = keys[j], keys[p]
        vals[p], vals[j] = vals[j], vals[p]
        j = p
    return keys, vals, size + 1


@numba.njit(cache=True)
def int_heap_pop(keys: np.ndarray, vals: np.ndarray, size: int):
    top = vals[0]
    size -= 1
    keys[0] = keys[size]
    vals[0] = vals[size]
    j = 0
    while True:
        a, b = 2 * j + 1, 2 * j + 2
        m = j
        if a < size and keys[a] < keys[m]:
            m = a
        if b < size and keys[b] < keys[m]:
            m = b
        if m == j:
            break
        keys[m], keys[j] = keys[j], keys[m]
        vals[m], vals[j] = vals[j], vals[m]
        j = m
    return top, size


@numba.njit(cache=True)
def space_time_astar(i: int, start: int, goal: int, dist_i: np.ndarray, nb: np.ndarray, occ: np.ndarray, width: int,
                     moves8: bool, stamp: np.ndarray, gen: int, parent: np.ndarray, gbest: np.ndarray, out: np.ndarray,
                     max_expansions: int, bound: int, counters: np.ndarray) -> int:
    """Least-loss path of agent i (removed from ``occ``) to its goal by T under ``occ`` (a step costs 1 unless it
    stays on the goal); its cells go into ``out`` (the goal after arrival). Returns its loss, -1 if none by T or
    none with a loss of at most ``bound`` (states that cannot stay within it are not explored). Adds the states it
    expands to ``counters[3]`` and one search to ``counters[4]``."""
    big_t = occ.shape[0] - 1
    span = big_t + 1
    free_from = 0
    for t in range(big_t, -1, -1):
        if occ[t, goal] >= 0:
            free_from = t + 1
            break
    counters[4] += 1
    if free_from > big_t or dist_i[start] > big_t or dist_i[start] > bound:
        return -1
    keys = np.empty(1024, dtype=np.int64)
    vals = np.empty(1024, dtype=np.int64)
    s0 = start * span
    stamp[s0] = gen
    parent[s0] = -1
    gbest[s0] = 0
    keys, vals, size = int_heap_push(keys, vals, 0, np.int64(dist_i[start]) * span + big_t, np.int64(s0))
    found = -1
    expanded = 0
    while size > 0:
        key = keys[0]
        s, size = int_heap_pop(keys, vals, size)
        v = s // span
        t = s % span
        g = key // span - dist_i[v]
        if g != gbest[s]:
            continue  # a stale entry
        if v == goal and t >= free_from:
            found = s
            break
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
            if tn + dist_i[u] > big_t or occ[tn, u] >= 0:
                continue
            s2 = u * span + tn
            g2 = g if (u == v and v == goal) else g + 1
            if g2 + dist_i[u] > bound or (stamp[s2] == gen and gbest[s2] <= g2):
                continue
            if u != v:
                j = occ[t, u]
                if j >= 0 and occ[tn, v] == j:  # swap
                    continue
                if moves8:
                    ur, uc, vr, vc = u // width, u % width, v // width, v % width
                    if ur != vr and uc != vc:  # the other diagonal of the 2x2 block
                        a = vr * width + uc
                        b = ur * width + vc
                        ja, jb = occ[t, a], occ[t, b]
                        if (ja >= 0 and occ[tn, b] == ja) or (jb >= 0 and occ[tn, a] == jb):
                            continue
            stamp[s2] = gen
            parent[s2] = s
            gbest[s2] = g2
            keys, vals, size = int_heap_push(keys, vals, size, np.int64(g2 + dist_i[u]) * span + (big_t - tn), np.int64(s2))
    counters[3] += expanded
    if found < 0:
        return -1
    arrival = found % span
    s = found
    for t in range(arrival, -1, -1):
        out[t] = s // span
        s = parent[s]
    out[arrival + 1:] = goal
    return gbest[found]


@numba.njit(cache=True, nogil=True)  # nogil: lacam runs one chain per thread (lns_threads)
def lns_refine(n_iters: int, size: int, paths: np.ndarray, arrival: np.ndarray, occ: np.ndarray, dist: np.ndarray,
               nb: np.ndarray, starts: np.ndarray, goals: np.ndarray, width: int, moves8: bool, rng: np.ndarray,
               stamp: np.ndarray, parent: np.ndarray, gbest: np.ndarray, gen_box: np.ndarray, backup: np.ndarray,
               counters: np.ndarray, max_expansions: int, weights: np.ndarray) -> None:
    """``n_iters`` LNS iterations on neighbourhoods of ``size`` agents; ``arrival`` holds each agent's loss here;
    counters: [iterations, accepted, improved, A* expansions, A* searches]; ``weights`` (3,) of the neighbourhood
    kinds, adapted to the improvements each brings (adaptive LNS)."""
    k = paths.shape[0]
    big_t = occ.shape[0] - 1
    chosen = np.zeros(k, dtype=np.bool_)
    subset = np.empty(size, dtype=np.int64)
    old_arr = np.empty(size, dtype=np.int64)
    tmp = np.empty(big_t + 1, dtype=np.int32)
    queue = np.empty(nb.shape[0], dtype=np.int64)
    seen = np.zeros(nb.shape[0], dtype=np.int32)
    mark = 0
    for _ in range(n_iters):
        counters[0] += 1
        m = 0
        r = rand01(rng) * (weights[0] + weights[1] + weights[2])
        kind = 0 if r < weights[0] else (1 if r < weights[0] + weights[1] else 2)
        if kind == 2:  # map-based: the agents that pass the cells around a random cell of a random path
            a = rand_below(rng, k)
            v = paths[a, rand_below(rng, arrival[a] + 1)] if arrival[a] > 0 else paths[a, 0]
            mark += 1
            head, tail = 0, 1
            queue[0] = v
            seen[v] = mark
            while head < tail and m < size and head < 32:
                c = queue[head]
                head += 1
                off = rand_below(rng, big_t + 1)
                for dt in range(big_t + 1):
                    j = occ[(off + dt) % (big_t + 1), c]
                    if j >= 0 and not chosen[j]:
                        chosen[j] = True
                        subset[m] = j
                        m += 1
                        if m >= size:
                            break
                for q in range(1, nb.shape[1]):
                    u = nb[c, q]
                    if u < 0:
                        break
                    if seen[u] != mark:
                        seen[u] = mark
                        queue[tail] = u
                        tail += 1
        elif kind == 1:  # a delayed agent and the agents in the way of its shortest path
            a = rand_below(rng, k)
            for _try in range(16):
                if arrival[a] > dist[a, starts[a]]:
                    break
                a = rand_below(rng, k)
            chosen[a] = True
            subset[0] = a
            m = 1
            v = starts[a]
            t = 0
            while m < size and t < big_t:
                best = -1
                for c in range(1, nb.shape[1]):
                    u = nb[v, c]
                    if u < 0:
                        break
                    if dist[a, u] < dist[a, v] and (best < 0 or rand01(rng) < 0.5):
                        best = u
                if best < 0:
                    break
                v = best
                t += 1
                for tt in (t, t - 1, t + 1):
                    if 0 <= tt <= big_t and m < size:
                        j = occ[tt, v]
                        if j >= 0 and not chosen[j]:
                            chosen[j] = True
                            subset[m] = j
                            m += 1
        while m < size:  # fill up (or all of it) with random agents
            j = rand_below(rng, k)
            if not chosen[j]:
                chosen[j] = True
                subset[m] = j
                m += 1
        for x in range(m - 1, 0, -1):  # a random replanning order
            y = rand_below(rng, x + 1)
            subset[x], subset[y] = subset[y], subset[x]
        old = 0
        for x in range(m):
            i = subset[x]
            old_arr[x] = arrival[i]
            old += arrival[i]
            backup[x] = paths[i]
            _remove(i, paths, occ)
        new = 0
        ok = True
        done = 0
        rest_lb = 0  # the least loss the agents not yet replanned can have
        for x in range(m):
            rest_lb += dist[subset[x], starts[subset[x]]]
        for x in range(m):
            i = subset[x]
            rest_lb -= dist[i, starts[i]]
            gen_box[0] += 1
            got = space_time_astar(i, starts[i], goals[i], dist[i], nb, occ, width, moves8, stamp, gen_box[0], parent,
                                   gbest, tmp, max_expansions, old - new - rest_lb, counters)
            if got < 0:
                ok = False
                break
            paths[i] = tmp
            arrival[i] = got
            _add(i, paths, occ)
            done += 1
            new += got
            if new > old:
                ok = False
                break
        if not ok:  # restore the old paths
            for x in range(done):
                _remove(subset[x], paths, occ)
            for x in range(m):
                i = subset[x]
                paths[i] = backup[x]
                arrival[i] = old_arr[x]
                _add(i, paths, occ)
        else:
            counters[1] += 1
            if new < old:
                counters[2] += 1
        gain = (old - new) if ok and new < old else 0
        weights[kind] = 0.9 * weights[kind] + 0.1 * gain
        if weights[kind] < 0.01:
            weights[kind] = 0.01
        for x in range(m):
            chosen[subset[x]] = False
