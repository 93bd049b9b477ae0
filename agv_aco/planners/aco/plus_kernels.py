"""The numba kernels of ``aco-plus``: the ants' walk, the deposit with lazy evaporation, the greedy walk.

:mod:`agv_aco.planners.aco.plus` builds their tables and runs the colony; these functions only take
arrays, so they can be timed and tested on captured inputs. The ants' arrays travel in NamedTuples
(:class:`PlusTables`, :class:`PlusWalk`, :class:`PlusParams`), which numba unpacks for free.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np


class PlusTables(NamedTuple):
    """What aco-plus's ants read and write: pheromone with its lazy-evaporation stamps, the move words, the caches."""

    tau: np.ndarray  # (H*W, 8) float64
    tstamp: np.ndarray  # (H*W,) int32: the iteration a cell's tau is up to date with
    powk: np.ndarray  # (1 - rho)^k for k = 0..NC_max + 1
    etab: np.ndarray  # (H*W, 8) eta^beta, 0 on forbidden moves
    meta: np.ndarray  # (H*W,) uint16 move words (:func:`agv_aco.planners.aco.plus.compact_moves`)
    steplen: np.ndarray  # (8,) step length per direction
    offs: np.ndarray  # (8,) flat neighbour offset per direction
    wcache: np.ndarray  # (H*W * 8,) float32 tau^alpha * eta^beta
    wstamp: np.ndarray  # (H*W,) int32
    tabu: np.ndarray  # uint64 bit set, padded by ``pad`` cells on both sides
    marked: np.ndarray  # (H*W,) int32: the cells the current ant set in ``tabu``
    hgoal: np.ndarray  # octile distance to the goal per cell (read only with a bound)


class PlusWalk(NamedTuple):
    """The current ant's walk and the iteration-best one."""

    cur_path: np.ndarray  # (H*W,) int32
    cur_dirs: np.ndarray  # (H*W,) int8
    best_path: np.ndarray  # (H*W,) int32
    best_dirs: np.ndarray  # (H*W,) int8


class PlusParams(NamedTuple):
    """The run's scalars the ants read."""

    tmin: float
    pad: int
    start: int
    goal: int
    ants: int
    goal_greedy: bool
    backtrack: bool


@numba.njit(cache=True)
def _refresh(tau, tstamp, cell, upto, powk, tmin):
    """Bring the 8 edges of ``cell`` up to date after the evaporation of iteration ``upto``."""
    dt = upto - tstamp[cell]
    if dt > 0:
        f = powk[dt]
        for k in range(8):
            v = tau[cell, k] * f
            tau[cell, k] = v if v > tmin else tmin
        tstamp[cell] = upto


@numba.njit(cache=True)
def plus_ants(tables, walk, params, it, alpha, bound):
    """Let ``ants`` ants walk (roulette over tau^alpha * eta^beta, tabu list, lazy evaporation); keep the best.

    Iteration ``it`` (1-based) reads tau as of the end of iteration ``it - 1``. What keeps a step near
    a bare roulette loop on 256x256 maps (:func:`compact_moves` builds the tables):

    * ``meta`` (uint16 per cell): bits 0-7 the allowed directions, bits 8-11 the direction of an
      allowed step into the goal plus one (0: none), so a step reads one small word of move rules;
    * neighbours are ``cell + offs[k]`` (flat offsets), not a table; a forbidden move never needs its
      neighbour, and the tabu test of one is harmless because the tabu bit set is padded by ``pad``
      (= width + 1) cells on both sides;
    * the tabu list is a bit set (uint64 words, all zero between ants: 8 kB at 256x256, in the L1
      cache where an int32 mark per cell is not), cleared after each ant from ``marked``, the cells it
      set; the candidate test has no branch, and the candidates are only counted when every weight is 0;
    * ``wcache`` (flat float32, 8 per cell) holds tau^alpha * eta^beta, computed at a cell's first
      visit in an iteration; unsigned indices spare numba's negative-index checks.

    ``steplen`` is the length of a step per direction. An ant stops (``bounded``) when its length plus
    ``hgoal`` (the octile distance left, a lower bound) exceeds ``bound``. Returns ``(arrivals, stuck,
    best_length, best_cells, sum_length, backtracks, steps, bounded)``.
    """
    tau, tstamp, powk, etab, meta, steplen, offs, wcache, wstamp, tabu, marked, hgoal = tables
    cur_path, cur_dirs, best_path, best_dirs = walk
    tmin, pad, start, goal, ants, goal_greedy, backtrack = params
    arrivals = 0
    stuck = 0
    best_len = np.inf
    best_m = 0
    sum_len = 0.0
    backtracks = 0
    total_steps = 0
    bounded = 0
    check_bound = bound < np.inf
    w = np.zeros(8, dtype=np.float32)
    one = np.uint64(1)
    six = np.uint64(6)
    m63 = np.uint64(63)
    ugoal = np.uint64(goal)
    upad = np.uint64(pad)
    upto = it - 1
    uoffs = np.empty(8, dtype=np.uint64)
    for k in range(8):
        uoffs[k] = np.uint64(offs[k] + pad)  # tabu index of the neighbour = cur + offs[k] + pad
    for _ in range(ants):
        cur = np.uint64(start)
        t0 = cur + upad
        tabu[t0 >> six] |= one << (t0 & m63)
        marked[0] = cur
        n_marked = 1
        cur_path[0] = cur
        steps = 1
        length = 0.0
        ok = False
        while True:
            if cur == ugoal:
                ok = True
                break
            if check_bound and length + hgoal[cur] > bound:
                bounded += 1
                break
            total_steps += 1
            base = cur * np.uint64(8)
            mt = meta[cur]
            if wstamp[cur] != it:
                _refresh(tau, tstamp, cur, upto, powk, tmin)
                if alpha == 1.0:  # eta^beta is 0 on a forbidden move, so is its weight: no branch per direction
                    for k in range(8):
                        wcache[base + k] = tau[cur, k] * etab[cur, k]
                else:
                    for k in range(8):
                        wcache[base + k] = tau[cur, k] ** alpha * etab[cur, k]
                wstamp[cur] = it
            nxt = -1
            gd = (mt >> 8) - 1
            if goal_greedy and gd >= 0:
                nxt = gd
            else:
                # a forbidden move has weight 0 (eta^beta is 0 there), so only the tabu bit masks a weight;
                # the candidates are counted only when every weight is 0 (all taboo, or underflowed)
                for k in range(8):
                    tj = cur + uoffs[k]
                    vis = (tabu[tj >> six] >> (tj & m63)) & one
                    w[k] = wcache[base + k] if vis == 0 else np.float32(0.0)
                total = ((w[0] + w[1]) + (w[2] + w[3])) + ((w[4] + w[5]) + (w[6] + w[7]))
                if total > 0.0:
                    r = np.float32(np.random.random()) * total
                    acc = np.float32(0.0)
                    for k in range(8):
                        if w[k] > 0.0:
                            nxt = k
                            acc += w[k]
                            if acc > r:
                                break
                else:
                    bits = mt & 255
                    count = 0
                    for k in range(8):
                        tj = cur + uoffs[k]
                        if ((bits >> k) & 1) and ((tabu[tj >> six] >> (tj & m63)) & one) == 0:
                            count += 1
                    if count == 0:
                        if backtrack and steps > 1:
                            steps -= 1
                            length -= steplen[cur_dirs[steps - 1]]
                            cur = np.uint64(cur_path[steps - 1])
                            backtracks += 1
                            continue
                        break
                    pick = int(np.random.random() * count)  # every candidate's weight underflowed: uniform
                    for k in range(8):
                        tj = cur + uoffs[k]
                        if ((bits >> k) & 1) and ((tabu[tj >> six] >> (tj & m63)) & one) == 0:
                            nxt = k
                            if pick == 0:
                                break
                            pick -= 1
            j = np.uint64(np.int64(cur) + offs[nxt])
            cur_dirs[steps - 1] = nxt
            length += steplen[nxt]
            cur_path[steps] = j
            steps += 1
            tj = j + upad
            tabu[tj >> six] |= one << (tj & m63)
            marked[n_marked] = j
            n_marked += 1
            cur = j
        for t in range(n_marked):
            c = np.uint64(marked[t]) + upad
            tabu[c >> six] = 0
        if ok:
            arrivals += 1
            sum_len += length
            if length < best_len:
                best_len = length
                best_m = steps
                for t in range(steps):
                    best_path[t] = cur_path[t]
                for t in range(steps - 1):
                    best_dirs[t] = cur_dirs[t]
        elif not (check_bound and length + hgoal[cur] > bound):
            stuck += 1
    return arrivals, stuck, best_len, best_m, sum_len, backtracks, total_steps, bounded


@numba.njit(cache=True)
def plus_deposit(tau, tstamp, powk, it, tmin, tmax, path, dirs, m, amount):
    """The update of iteration ``it`` on one path's edges: evaporate (lazily), add ``amount``, cap at ``tmax``."""
    for t in range(m - 1):
        c = path[t]
        _refresh(tau, tstamp, c, it, powk, tmin)
        v = tau[c, dirs[t]] + amount
        tau[c, dirs[t]] = v if v < tmax else tmax


@numba.njit(cache=True)
def greedy_walk(etab, d, nb, start, goal):
    """The greedy path of largest eta^beta (ties: the lowest direction), stepping back from dead ends like a
    backtracking ant: ``(length, cells, path)``, ``(inf, 0, path)`` when there is none."""
    n = d.shape[0]
    seen = np.zeros(n, dtype=np.bool_)
    path = np.zeros(n, dtype=np.int64)
    dirs = np.zeros(n, dtype=np.int64)
    path[0] = start
    seen[start] = True
    m = 1
    length = 0.0
    while m > 0:
        cur = path[m - 1]
        if cur == goal:
            return length, m, path
        nxt, bw = -1, -1.0
        for k in range(8):
            if d[cur, k] == np.inf or seen[nb[cur, k]]:
                continue
            if nb[cur, k] == goal:
                nxt = k
                break
            if etab[cur, k] > bw:
                bw, nxt = etab[cur, k], k
        if nxt < 0:
            m -= 1
            if m > 0:
                length -= d[path[m - 1], dirs[m - 1]]
            continue
        j = nb[cur, nxt]
        seen[j] = True
        dirs[m - 1] = nxt
        length += d[cur, nxt]
        path[m] = j
        m += 1
    return np.inf, 0, path
