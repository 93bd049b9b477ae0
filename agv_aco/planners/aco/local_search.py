"""Local search of ``aco-plus``: re-optimise a path inside a narrow corridor around it (numba).

:func:`corridor_search` marks every cell within Chebyshev distance ``radius`` of the path, then runs
Dijkstra from the path's first cell to its last over the move matrix ``D`` restricted to the marked
cells. The result is the shortest path in that corridor under the same move rules, so it is never
longer than the input (the input lies in the corridor), valid under ``D``, simple (no cell twice)
and never shorter than the unrestricted optimum. :func:`improve_path` repeats it, each round around
the previous round's result, until a round gains nothing or ``rounds`` are done: a path can slide
``radius`` cells per round towards a shorter course. With ``radius`` large enough to cover the map
the corridor is the map and the search is plain Dijkstra; the planner keeps it narrow (default 3), so
the ants still choose the corridor (the homotopy class) and the search only straightens it.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _heap_push(keys, vals, size, key, val):
    i = size
    keys[i] = key
    vals[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] <= keys[i]:
            break
        keys[p], keys[i] = keys[i], keys[p]
        vals[p], vals[i] = vals[i], vals[p]
        i = p
    return size + 1


@numba.njit(cache=True)
def _heap_pop(keys, vals, size):
    key, val = keys[0], vals[0]
    size -= 1
    keys[0], vals[0] = keys[size], vals[size]
    i = 0
    while True:
        l, r, m = 2 * i + 1, 2 * i + 2, i
        if l < size and keys[l] < keys[m]:
            m = l
        if r < size and keys[r] < keys[m]:
            m = r
        if m == i:
            break
        keys[m], keys[i] = keys[i], keys[m]
        vals[m], vals[i] = vals[i], vals[m]
        i = m
    return key, val, size


@numba.njit(cache=True)
def corridor_search(d, nb, width, path, plen, radius, mark, mark_id, dist, prev, out_path, out_dirs):
    """Shortest path from ``path[0]`` to ``path[plen - 1]`` within ``radius`` cells of ``path[:plen]``.

    ``mark`` (int64 per cell) is a scratch stamp, ``mark_id`` a value never used before on it;
    ``dist``/``prev`` scratch per cell. Writes the cells to ``out_path`` and the direction index of
    each step to ``out_dirs``; returns ``(length, n_cells)`` (``(inf, 0)`` if the goal is not reached,
    which cannot happen when ``path`` is a valid path under ``d``).
    """
    n = d.shape[0]
    height = n // width
    count = 0
    for t in range(plen):
        r0, c0 = path[t] // width, path[t] % width
        for r in range(max(0, r0 - radius), min(height, r0 + radius + 1)):
            for c in range(max(0, c0 - radius), min(width, c0 + radius + 1)):
                i = r * width + c
                if mark[i] != mark_id:
                    mark[i] = mark_id
                    dist[i] = np.inf
                    prev[i] = -1
                    count += 1
    src, dst = path[0], path[plen - 1]
    cap = 8 * count + 8
    keys = np.empty(cap)
    vals = np.empty(cap, dtype=np.int64)
    dist[src] = 0.0
    size = _heap_push(keys, vals, 0, 0.0, src)
    done_id = mark_id + 1  # cells settled: mark[i] == done_id
    while size > 0:
        du, u, size = _heap_pop(keys, vals, size)
        if mark[u] == done_id or du > dist[u]:
            continue
        mark[u] = done_id
        if u == dst:
            break
        for k in range(8):
            step = d[u, k]
            if step == np.inf:
                continue
            v = nb[u, k]
            if mark[v] != mark_id:  # outside the corridor, or settled
                continue
            nd = du + step
            if nd < dist[v]:
                dist[v] = nd
                prev[v] = u
                size = _heap_push(keys, vals, size, nd, v)
    if mark[dst] != done_id:
        return np.inf, 0
    m = 0
    v = dst
    while v != -1:
        out_path[m] = v
        m += 1
        v = prev[v]
    for a in range(m // 2):  # reverse into start -> goal order
        out_path[a], out_path[m - 1 - a] = out_path[m - 1 - a], out_path[a]
    for a in range(m - 1):
        u, v = out_path[a], out_path[a + 1]
        for k in range(8):
            if nb[u, k] == v:
                out_dirs[a] = k
                break
    return dist[dst], m


@numba.njit(cache=True)
def improve_path(d, nb, width, path, plen, length, radius, rounds, mark, mark_base, dist, prev, out_path, out_dirs):
    """Repeat :func:`corridor_search` around its own result until it gains nothing (at most ``rounds``).

    Returns ``(length, n_cells, rounds_used, next_mark_base)``; the best path is in ``out_path`` /
    ``out_dirs`` (a copy of the input when nothing is gained).
    """
    best = length
    m = plen
    for t in range(plen):
        out_path[t] = path[t]
    for t in range(plen - 1):
        u, v = path[t], path[t + 1]
        for k in range(8):
            if nb[u, k] == v:
                out_dirs[t] = k
                break
    work = out_path.copy()
    wdirs = out_dirs.copy()
    used = 0
    for _ in range(rounds):
        used += 1
        new_len, new_m = corridor_search(d, nb, width, out_path, m, radius, mark, mark_base, dist, prev, work, wdirs)
        mark_base += 2
        if new_m == 0 or new_len >= best - 1e-9:
            break
        best = new_len
        m = new_m
        for t in range(m):
            out_path[t] = work[t]
        for t in range(m - 1):
            out_dirs[t] = wdirs[t]
    return best, m, used, mark_base
