"""The independent checker: each conflict kind on hand-made paths, and a brute-force reference on random paths."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import grid_from
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_aco.core.grid import GridMap
from agv_aco.fleet import FleetInstance, check_solution

OPEN = grid_from(["....", "....", "...."])


def kinds(instance, paths, following=False):
    return [(c.kind, c.agents, c.time, c.cells) for c in check_solution(instance, paths, following)]


def test_a_valid_solution_has_no_conflicts() -> None:
    inst = FleetInstance(OPEN, [(0, 0), (2, 0)], [(0, 3), (2, 3)])
    paths = [[(0, 0), (0, 1), (0, 2), (0, 3)], [(2, 0), (2, 1), (2, 2), (2, 3)]]
    assert check_solution(inst, paths) == [] and check_solution(inst, paths, following=True) == []


def test_vertex_conflict_also_after_an_agent_ended() -> None:
    inst = FleetInstance(OPEN, [(0, 0), (0, 2)], [(0, 1), (1, 1)])
    assert kinds(inst, [[(0, 0), (0, 1)], [(0, 2), (0, 1), (1, 1)]]) == [("vertex", (0, 1), 1, ((0, 1),))]
    # agent 0 sits on its goal (0, 1) after its path ends at t=1; agent 1 passes through at t=2
    inst2 = FleetInstance(OPEN, [(0, 0), (0, 3)], [(0, 1), (1, 0)])
    late = [[(0, 0), (0, 1)], [(0, 3), (0, 2), (0, 1), (0, 0), (1, 0)]]
    assert kinds(inst2, late) == [("vertex", (0, 1), 2, ((0, 1),))]


def test_edge_conflict_is_a_swap() -> None:
    inst = FleetInstance(OPEN, [(0, 0), (0, 1)], [(0, 1), (0, 0)])
    assert kinds(inst, [[(0, 0), (0, 1)], [(0, 1), (0, 0)]]) == [("edge", (0, 1), 1, ((0, 0), (0, 1)))]


def test_crossing_diagonals_with_eight_moves() -> None:
    inst = FleetInstance(OPEN, [(0, 0), (0, 1)], [(1, 1), (1, 0)], moves=8)
    found = kinds(inst, [[(0, 0), (1, 1)], [(0, 1), (1, 0)]])
    assert found == [("crossing", (0, 1), 1, ((0, 0), (1, 1), (0, 1), (1, 0)))]
    # parallel diagonals do not cross
    inst2 = FleetInstance(OPEN, [(0, 0), (0, 1)], [(1, 1), (1, 2)], moves=8)
    assert kinds(inst2, [[(0, 0), (1, 1)], [(0, 1), (1, 2)]]) == []


def test_following_only_when_asked() -> None:
    inst = FleetInstance(OPEN, [(0, 0), (0, 1)], [(0, 1), (0, 2)])
    train = [[(0, 0), (0, 1)], [(0, 1), (0, 2)]]
    assert kinds(inst, train) == []
    assert kinds(inst, train, following=True) == [("following", (0, 1), 1, ((0, 1),))]
    # a swap is an edge conflict, not also a following one
    swap = FleetInstance(OPEN, [(0, 0), (0, 1)], [(0, 1), (0, 0)])
    assert [c[0] for c in kinds(swap, [[(0, 0), (0, 1)], [(0, 1), (0, 0)]], following=True)] == ["edge"]


def test_path_problems() -> None:
    grid = grid_from(["...", ".#.", "..."])
    inst = FleetInstance(grid, [(0, 0)], [(0, 2)])
    assert kinds(inst, [[]]) == [("empty", (0,), 0, ())]
    assert kinds(inst, [[(0, 1), (0, 2)]]) == [("start", (0,), 0, ((0, 1), (0, 0)))]
    assert kinds(inst, [[(0, 0), (0, 1)]]) == [("goal", (0,), 1, ((0, 1), (0, 2)))]
    assert kinds(inst, [[(0, 0), (0, 2)]]) == [("move", (0,), 1, ((0, 0), (0, 2)))]
    assert kinds(inst, [[(0, 0), (1, 0), (1, 1), (1, 2), (0, 2)]]) == [("obstacle", (0,), 2, ((1, 1),))]
    assert kinds(inst, [[(0, 0), (-1, 0), (-1, 1), (-1, 2), (0, 2)]]) == [
        ("off-map", (0,), 1, ((-1, 0),)), ("off-map", (0,), 2, ((-1, 1),)), ("off-map", (0,), 3, ((-1, 2),))]
    assert kinds(inst, [[(0, 0), (1, 1)][:1] + [(0, 1), (0, 2)]]) == []
    diag4 = FleetInstance(OPEN, [(0, 0)], [(1, 1)])
    assert kinds(diag4, [[(0, 0), (1, 1)]]) == [("move", (0,), 1, ((0, 0), (1, 1)))]
    corner = FleetInstance(grid, [(0, 1)], [(1, 2)], moves=8)
    assert kinds(corner, [[(0, 1), (1, 2)]]) == [("move", (0,), 1, ((0, 1), (1, 2)))]  # cuts the obstacle's corner
    assert kinds(corner, [[(0, 1), (0, 2), (1, 2)]]) == []
    with pytest.raises(ValueError, match="2 paths for 1 agents"):
        check_solution(inst, [[(0, 0)], [(0, 0)]])


# --- a brute-force reference -------------------------------------------------------------------------
def reference(instance: FleetInstance, paths, following: bool) -> set[tuple]:
    """Every conflict by the definitions, pair by pair and step by step, in plain Python."""
    occ = instance.grid.occupancy.tolist()
    h, w = len(occ), len(occ[0])
    out: set[tuple] = set()
    ok = []
    for i, p in enumerate(paths):
        if not p:
            out.add(("empty", (i,), 0))
            continue
        if p[0] != instance.starts[i]:
            out.add(("start", (i,), 0))
        if p[-1] != instance.goals[i]:
            out.add(("goal", (i,), len(p) - 1))
        if any(not (0 <= r < h and 0 <= c < w) for r, c in p):
            out |= {("off-map", (i,), t) for t, (r, c) in enumerate(p) if not (0 <= r < h and 0 <= c < w)}
            continue
        out |= {("obstacle", (i,), t) for t, (r, c) in enumerate(p) if occ[r][c]}
        for t in range(len(p) - 1):
            (r, c), (rr, cc) = p[t], p[t + 1]
            dr, dc = rr - r, cc - c
            legal = max(abs(dr), abs(dc)) <= 1 and (instance.moves == 8 or abs(dr) + abs(dc) <= 1)
            if legal and dr and dc and (occ[r][cc] or occ[rr][c]):
                legal = False
            if not legal:
                out.add(("move", (i,), t + 1))
        ok.append(i)
    horizon = max((len(paths[i]) for i in ok), default=0)

    def at(i, t):
        return paths[i][min(t, len(paths[i]) - 1)]

    for a in ok:
        for b in ok:
            if a == b:
                continue
            for t in range(horizon):
                if a < b and at(a, t) == at(b, t):
                    out.add(("vertex", t))  # the group of agents is checked separately below
                if t + 1 >= horizon:
                    continue
                a0, a1, b0, b1 = at(a, t), at(a, t + 1), at(b, t), at(b, t + 1)
                if a < b and a0 != a1 and a0 == b1 and a1 == b0:
                    out.add(("edge", (a, b), t + 1))
                if a < b and instance.moves == 8 and a0[0] != a1[0] and a0[1] != a1[1] and b0[0] != b1[0] and b0[1] != b1[1]:
                    same_block = {a0, a1} | {b0, b1} == {(min(a0[0], a1[0]) + x, min(a0[1], a1[1]) + y)
                                                         for x in (0, 1) for y in (0, 1)}
                    if same_block and {a0, a1} != {b0, b1}:
                        out.add(("crossing", (a, b), t + 1))
                if following and a1 != a0 and b1 != b0 and a1 == b0 and b1 != a0:
                    out.add(("following", (a, b), t + 1))
    return out


def _summary(conflicts) -> set[tuple]:
    return {("vertex", c.time) if c.kind == "vertex" else (c.kind, c.agents, c.time) for c in conflicts}


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([4, 8]), st.booleans())
def test_checker_matches_the_brute_force_reference(seed: int, moves: int, following: bool) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(2, 5)), int(rng.integers(2, 5))
    occ = rng.random((h, w)) < 0.15
    free = np.flatnonzero(~occ.reshape(-1))
    if free.size < 1:
        occ[0, 0] = False
        free = np.array([0])
    grid = GridMap(occ)
    k = int(rng.integers(1, min(4, free.size) + 1))
    cells = [divmod(int(f), w) for f in free]
    # random walks (often illegal: any step within two cells, sometimes off the map) from each start
    starts = [cells[int(j)] for j in rng.permutation(len(cells))[:k]]
    paths = []
    for s in starts:
        p = [s]
        for _ in range(int(rng.integers(0, 6))):
            r, c = p[-1]
            step = (int(rng.integers(-1, 2)), int(rng.integers(-1, 2))) if rng.random() < 0.9 else (2, 0)
            p.append((r + step[0], c + step[1]))
        paths.append(p)
    ends = [p[-1] for p in paths]
    goals = [e if (0 <= e[0] < h and 0 <= e[1] < w and not occ[e]) else None for e in ends]
    pool = [c for c in cells if c not in goals]
    goals = [g if g is not None and goals.index(g) == i else pool.pop() for i, g in enumerate(goals)] \
        if len(pool) >= k else None
    if goals is None or len(set(goals)) < k:
        goals = [cells[int(j)] for j in rng.permutation(len(cells))[:k]]
    try:
        inst = FleetInstance(grid, starts, goals, moves)
    except ValueError:  # an unreachable goal: not this test's subject
        return
    if rng.random() < 0.1:
        paths[0] = []
    conflicts = check_solution(inst, paths, following)
    assert _summary(conflicts) == reference(inst, paths, following)
    for c in conflicts:
        if c.kind == "vertex":  # the vertex group is every agent on that cell then
            on = [i for i, p in enumerate(paths) if p and all(0 <= r < h and 0 <= cc < w for r, cc in p)
                  and p[min(c.time, len(p) - 1)] == c.cells[0]]
            assert list(c.agents) == on and len(on) >= 2
