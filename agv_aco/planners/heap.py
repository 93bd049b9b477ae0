"""The numba binary heap of the best-first searches (A*, Dijkstra, the (cell, heading) search) and the octile bound.

An array-backed heap of ``(f, g)`` keys and int64 values with lazy deletion: a popped value that is already
closed is skipped by the caller. Ties on ``f`` go to the larger ``g`` (the deeper node), which keeps A*'s
expansions low on open maps; the reference frames of the render tests pin that order.
"""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.core.grid import SQRT2


@numba.njit(cache=True, inline="always")
def before(f1, g1, f2, g2):
    """Heap order: smaller f first; on equal f the larger g (deeper node) first."""
    return f1 < f2 or (f1 == f2 and g1 > g2)


@numba.njit(cache=True, inline="always")
def heap_push(keys, vals, size, f, g, val):
    """Sift (f, g, val) up into the heap of ``size`` entries; capacity is the caller's job."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if not before(f, g, keys[p, 0], keys[p, 1]):
            break
        keys[i, 0] = keys[p, 0]
        keys[i, 1] = keys[p, 1]
        vals[i] = vals[p]
        i = p
    keys[i, 0] = f
    keys[i, 1] = g
    vals[i] = val
    return size + 1


@numba.njit(cache=True, inline="always")
def push_growing(keys, vals, size, f, g, val):
    """:func:`_heap_push`, doubling the heap's arrays first when they are full; returns (keys, vals, size)."""
    if size == keys.shape[0]:
        grown_k = np.empty((2 * size, 2))
        grown_v = np.empty(2 * size, dtype=np.int64)
        grown_k[:size] = keys
        grown_v[:size] = vals
        keys, vals = grown_k, grown_v
    return keys, vals, heap_push(keys, vals, size, f, g, val)


@numba.njit(cache=True, inline="always")
def octile(dr, dc, cell_size, weight):
    """The octile distance of a (rows, cols) offset in metres, times ``weight`` (0 when the weight is 0: Dijkstra)."""
    if weight <= 0.0:
        return 0.0
    dr, dc = abs(dr), abs(dc)
    return (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)) * cell_size * weight


@numba.njit(cache=True, inline="always")
def heap_pop(keys, vals, size):
    """Remove the top entry; returns (its value, the new size)."""
    top_v = vals[0]
    size -= 1
    f, g, val = keys[size, 0], keys[size, 1], vals[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and before(keys[c + 1, 0], keys[c + 1, 1], keys[c, 0], keys[c, 1]):
            c += 1
        if not before(keys[c, 0], keys[c, 1], f, g):
            break
        keys[i, 0] = keys[c, 0]
        keys[i, 1] = keys[c, 1]
        vals[i] = vals[c]
        i = c
    if size > 0:
        keys[i, 0] = f
        keys[i, 1] = g
        vals[i] = val
    return top_v, size
