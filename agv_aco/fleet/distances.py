"""Backward breadth-first searches on a fleet instance's move graph: goal distances and connected components.

The move graph is the instance's :meth:`~agv_aco.fleet.instance.FleetInstance.neighbour_table` (flat
indices, column 0 the cell itself, -1 padding); the moves are symmetric, so a backward search from a goal
gives every cell's distance to it. Each search is O(H*W) in a numba kernel.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba
import numpy as np

if TYPE_CHECKING:
    from agv_aco.fleet.instance import FleetInstance

#: bytes of one goal-distance row per cell (int32)
DIST_BYTES_PER_CELL = 4


@numba.njit(cache=True)
def bfs_distances(nb: np.ndarray, source: int, out: np.ndarray) -> None:
    """Unit-cost distances from ``source`` over the neighbour table ``nb`` into ``out`` (-1 unreachable)."""
    out[:] = -1
    queue = np.empty(nb.shape[0], dtype=np.int32)
    head, tail = 0, 1
    queue[0] = source
    out[source] = 0
    while head < tail:
        u = queue[head]
        head += 1
        du = out[u] + 1
        for k in range(1, nb.shape[1]):
            v = nb[u, k]
            if v < 0:
                break
            if out[v] < 0:
                out[v] = du
                queue[tail] = v
                tail += 1


@numba.njit(cache=True)
def _all_goal_distances(nb: np.ndarray, goals: np.ndarray) -> np.ndarray:
    d = np.empty((goals.shape[0], nb.shape[0]), dtype=np.int32)
    for i in range(goals.shape[0]):
        bfs_distances(nb, goals[i], d[i])
    return d


def goal_distances(instance: FleetInstance) -> np.ndarray:
    """(K, H*W) int32 distances to each agent's goal (unit cost per move, -1 unreachable); cached on the instance."""
    cached = instance.__dict__.get("_goal_distances")
    if cached is not None:
        return cached
    goals = np.array([instance.grid.index(g) for g in instance.goals], dtype=np.int32)
    d = _all_goal_distances(instance.neighbour_table(), goals)
    d.setflags(write=False)
    object.__setattr__(instance, "_goal_distances", d)
    return d
