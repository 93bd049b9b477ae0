"""Numba kernels of PIBT with the swap operation: one configuration step, and the iterated PIBT solver.

PIBT (Okumura et al., "Priority inheritance with backtracking for iterative multi-agent path finding",
AIJ 2022): agents in priority order each reserve the free candidate cell nearest their goal; an agent that
wants a cell still occupied asks its occupant to move first (priority inheritance), and takes the next
candidate if the occupant cannot (backtracking). Plain PIBT deadlocks when two agents meet head-on in a
1-cell corridor. The swap operation (Okumura, "Improving LaCAM for scalable eventually optimal multi-agent
pathfinding", IJCAI 2023) detects that case by simulating the pull along the corridor up to a cell with a
way round, and then reverses the agent's candidate order: it backs away and pulls the other agent behind
it into its cell, so the two pass each other at the next junction.

Arrays: ``nb`` the (H*W, 9) neighbour table (column 0 the cell itself), ``deg`` moves per cell, ``dist``
(K, H*W) goal distances, ``q_from``/``q_to`` cells per agent (-1 unset), ``width8`` the map width with 8 moves (crossing diagonals
barred) or 0, ``occ_now``/``occ_next`` agent per
cell (-1 none), ``cand``/``keys`` (K, 9) scratch, ``rng`` a 1-element uint64 xorshift state.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def rand01(rng: np.ndarray) -> float:
    """A uniform float in [0, 1) from the xorshift64* state ``rng[0]`` (advanced in place)."""
    x = rng[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[0] = x
    return float((x * np.uint64(2685821657736338717)) >> np.uint64(11)) / 9007199254740992.0


@numba.njit(cache=True)
def rand_below(rng: np.ndarray, n: int) -> int:
    """A uniform integer in [0, n)."""
    return min(int(rand01(rng) * n), n - 1)


@numba.njit(cache=True)
def seed_state(seed: int) -> np.ndarray:
    """A non-zero xorshift state from ``seed`` (splitmix64 of it)."""
    z = np.uint64(seed) + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    out = np.empty(1, dtype=np.uint64)
    out[0] = z if z != np.uint64(0) else np.uint64(1)
    return out


@numba.njit(cache=True)
def degrees(nb: np.ndarray) -> np.ndarray:
    """Allowed moves (waiting aside) per cell."""
    d = np.zeros(nb.shape[0], dtype=np.int32)
    for v in range(nb.shape[0]):
        for k in range(1, nb.shape[1]):
            if nb[v, k] < 0:
                break
            d[v] += 1
    return d


@numba.njit(cache=True)
def _blocked_dead_end(u: int, deg: np.ndarray, occ_now: np.ndarray, goals: np.ndarray) -> bool:
    """A dead-end cell held by an agent on its own goal: the pull cannot use it."""
    a = occ_now[u]
    return deg[u] == 1 and a >= 0 and goals[a] == u


@numba.njit(cache=True, inline="always")
def _ways_on(v_puller: int, v_pusher: int, nb: np.ndarray, deg: np.ndarray, occ_now: np.ndarray,
             goals: np.ndarray) -> tuple[int, int]:
    """How many ways lead on from ``v_puller`` (not back to ``v_pusher``, not into a blocked dead end), and the last."""
    n = deg[v_puller]
    tmp = -1
    for k in range(1, nb.shape[1]):
        u = nb[v_puller, k]
        if u < 0:
            break
        if u == v_pusher or _blocked_dead_end(u, deg, occ_now, goals):
            n -= 1
        else:
            tmp = u
    return n, tmp


@numba.njit(cache=True)
def _swap_required(pusher: int, puller: int, v_pusher0: int, v_puller0: int, nb: np.ndarray, deg: np.ndarray,
                   dist: np.ndarray, occ_now: np.ndarray, goals: np.ndarray) -> bool:
    """Whether ``pusher`` (at v_pusher0, wanting v_puller0) and ``puller`` must pass each other in a corridor."""
    v_pusher, v_puller = v_pusher0, v_puller0
    steps = 0
    while dist[pusher, v_puller] < dist[pusher, v_pusher] and steps < nb.shape[0]:
        steps += 1
        n, tmp = _ways_on(v_puller, v_pusher, nb, deg, occ_now, goals)
        if n >= 2:
            return False  # a way round: no swap needed
        if n <= 0:
            break
        v_pusher, v_puller = v_puller, tmp
    return dist[puller, v_pusher] < dist[puller, v_puller] and (
        dist[pusher, v_pusher] == 0 or dist[pusher, v_puller] < dist[pusher, v_pusher])


@numba.njit(cache=True)
def _swap_possible(v_pusher0: int, v_puller0: int, nb: np.ndarray, deg: np.ndarray, occ_now: np.ndarray,
                   goals: np.ndarray) -> bool:
    """Whether pulling from v_puller0 away from v_pusher0 reaches a cell with two ways out (room to pass)."""
    v_pusher, v_puller = v_pusher0, v_puller0
    steps = 0
    while v_puller != v_pusher0 and steps < nb.shape[0]:
        steps += 1
        n, tmp = _ways_on(v_puller, v_pusher, nb, deg, occ_now, goals)
        if n >= 2:
            return True
        if n <= 0:
            return False
        v_pusher, v_puller = v_puller, tmp
    return False


@numba.njit(cache=True)
def _swap_partner(i: int, best: int, nb: np.ndarray, deg: np.ndarray, dist: np.ndarray, q_from: np.ndarray,
                  q_to: np.ndarray, occ_now: np.ndarray, goals: np.ndarray) -> int:
    """The agent ``i`` should swap with (-1 none): the one on its best cell, or one behind it (the clearing case)."""
    v = q_from[i]
    if best == v:
        return -1
    j = occ_now[best]
    if j >= 0 and q_to[j] == -1 and _swap_required(i, j, v, best, nb, deg, dist, occ_now, goals) \
            and _swap_possible(best, v, nb, deg, occ_now, goals):
        return j
    for k in range(1, nb.shape[1]):
        u = nb[v, k]
        if u < 0:
            break
        a = occ_now[u]
        if a < 0 or best == u:
            continue
        if _swap_required(a, i, v, best, nb, deg, dist, occ_now, goals) and _swap_possible(best, v, nb, deg, occ_now, goals):
            return a
    return -1


@numba.njit(cache=True)
def crosses(v: int, u: int, width8: int, occ_now: np.ndarray, q_to: np.ndarray) -> bool:
    """With 8 moves (``width8`` the map width, 0 for 4 moves): would the diagonal v -> u cross a planned move?"""
    if width8 == 0:
        return False
    vr, vc, ur, uc = v // width8, v % width8, u // width8, u % width8
    if vr == ur or vc == uc:
        return False
    a, b = vr * width8 + uc, ur * width8 + vc
    ja, jb = occ_now[a], occ_now[b]
    return (ja >= 0 and q_to[ja] == b) or (jb >= 0 and q_to[jb] == a)


@numba.njit(cache=True)
def func_pibt(i: int, nb: np.ndarray, deg: np.ndarray, dist: np.ndarray, goals: np.ndarray, q_from: np.ndarray,
              q_to: np.ndarray, occ_now: np.ndarray, occ_next: np.ndarray, cand: np.ndarray, keys: np.ndarray,
              rng: np.ndarray, swap: bool, width8: int) -> bool:
    """Reserve agent i's next cell (recursing into the occupants it pushes); False when it has to stay put."""
    v = q_from[i]
    n = 0
    for k in range(nb.shape[1]):
        u = nb[v, k]
        if u < 0:
            break
        key = dist[i, u] + rand01(rng)
        m = n
        while m > 0 and keys[i, m - 1] > key:  # insertion sort by distance to go, random ties
            keys[i, m] = keys[i, m - 1]
            cand[i, m] = cand[i, m - 1]
            m -= 1
        keys[i, m] = key
        cand[i, m] = u
        n += 1
    partner = -1
    if swap:
        partner = _swap_partner(i, cand[i, 0], nb, deg, dist, q_from, q_to, occ_now, goals)
        if partner >= 0:
            for m in range(n // 2):
                t = cand[i, m]
                cand[i, m] = cand[i, n - 1 - m]
                cand[i, n - 1 - m] = t
    for k in range(n):
        u = cand[i, k]
        if occ_next[u] >= 0:
            continue
        j = occ_now[u]
        if j >= 0 and q_to[j] == v:  # j already moves into i's cell: a swap
            continue
        if crosses(v, u, width8, occ_now, q_to):  # 8 moves: the other diagonal of the block is taken
            continue
        occ_next[u] = i
        q_to[i] = u
        if j >= 0 and j != i and q_to[j] == -1:
            if not func_pibt(j, nb, deg, dist, goals, q_from, q_to, occ_now, occ_next, cand, keys, rng, swap, width8):
                continue
        if k == 0 and partner >= 0 and q_to[partner] == -1 and occ_next[v] == -1 \
                and not crosses(q_from[partner], v, width8, occ_now, q_to):
            q_to[partner] = v  # pull the partner into the cell i leaves
            occ_next[v] = partner
        return True
    occ_next[v] = i
    q_to[i] = v
    return False


@numba.njit(cache=True)
def pibt_step(order: np.ndarray, nb: np.ndarray, deg: np.ndarray, dist: np.ndarray, goals: np.ndarray,
              q_from: np.ndarray, q_to: np.ndarray, occ_now: np.ndarray, occ_next: np.ndarray, cand: np.ndarray,
              keys: np.ndarray, rng: np.ndarray, swap: bool, width8: int) -> bool:
    """One PIBT step for the agents still unset in ``q_to`` (in ``order``); ``occ_now`` must hold q_from.

    Returns False when the step failed (an agent could not keep its cell). The caller clears ``occ_next``."""
    for idx in range(order.shape[0]):
        i = order[idx]
        if q_to[i] == -1:
            held = occ_next[q_from[i]]  # a constraint may have given i's cell to another agent already
            if not func_pibt(i, nb, deg, dist, goals, q_from, q_to, occ_now, occ_next, cand, keys, rng, swap, width8) \
                    and held >= 0 and held != i:
                return False
    return True


@numba.njit(cache=True)
def run_pibt(nb: np.ndarray, deg: np.ndarray, dist: np.ndarray, goals: np.ndarray, swap: bool, width8: int,
             prio: np.ndarray, rng: np.ndarray, history: np.ndarray, t_from: int, t_to: int) -> int:
    """Iterated PIBT steps ``t_from+1 .. t_to`` from ``history[t_from]``, each configuration into ``history[t]``.

    Returns the first t whose configuration has every agent on its goal, or -1 if none up to ``t_to``.
    Priorities ``prio`` (updated in place) grow by one per step off the goal and drop to their fraction on it."""
    k = goals.shape[0]
    n_cells = nb.shape[0]
    occ_now = np.full(n_cells, -1, dtype=np.int32)
    occ_next = np.full(n_cells, -1, dtype=np.int32)
    cand = np.empty((k, nb.shape[1]), dtype=np.int32)
    keys = np.empty((k, nb.shape[1]))
    q_from = history[t_from].copy()
    q_to = np.full(k, -1, dtype=np.int32)
    for t in range(t_from, t_to + 1):
        done = True
        for i in range(k):
            if q_from[i] != goals[i]:
                done = False
                break
        if done:
            return t
        if t == t_to:
            break
        order = np.argsort(-prio, kind="mergesort").astype(np.int32)
        for i in range(k):
            occ_now[q_from[i]] = i
            q_to[i] = -1
        pibt_step(order, nb, deg, dist, goals, q_from, q_to, occ_now, occ_next, cand, keys, rng, swap, width8)
        for i in range(k):
            occ_now[q_from[i]] = -1
            occ_next[q_to[i]] = -1
            q_from[i] = q_to[i]
            if q_from[i] == goals[i]:
                prio[i] -= np.floor(prio[i])
            else:
                prio[i] += 1.0
        history[t + 1] = q_from
    return -1
