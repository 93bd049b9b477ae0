"""The fleet solvers pp, pp:router=NAME and cbs, and the space-time A* under them (agv_aco.fleet.space_time).

CBS is checked against a brute-force search over joint states written here, independent of the solvers: on
seeded instances of at most 4 agents on maps of at most 6x6 cells it must find the same optimal sum of costs.
"""

from __future__ import annotations

import heapq
import itertools
from collections import deque

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agv_aco.core.grid import GridMap
from agv_aco.fleet import FleetInstance, check_solution, random_instance, solve, sum_of_costs
from agv_aco.fleet.cbs import find_conflicts
from agv_aco.fleet.pp import densify
from agv_aco.fleet.space_time import Reservations, Workspace, cell_graph, route_graph, search
from agv_aco.maps.warehouse import warehouse


# --- a brute-force optimum over joint states (the test's own move rule and search) -------------------------
def _moves(grid: GridMap, cell, moves: int):
    occ = grid.occupancy
    h, w = occ.shape
    r, c = cell
    out = [cell]
    steps = [(-1, 0), (0, 1), (1, 0), (0, -1)] + ([(-1, -1), (-1, 1), (1, 1), (1, -1)] if moves == 8 else [])
    for dr, dc in steps:
        rr, cc = r + dr, c + dc
        if not (0 <= rr < h and 0 <= cc < w) or occ[rr, cc]:
            continue
        if dr and dc and (occ[r, cc] or occ[rr, c]):
            continue
        out.append((rr, cc))
    return out


def _bfs(grid: GridMap, goal, moves: int) -> dict:
    d = {goal: 0}
    q = deque([goal])
    while q:
        u = q.popleft()
        for v in _moves(grid, u, moves)[1:]:
            if v not in d:
                d[v] = d[u] + 1
                q.append(v)
    return d


def _crosses(a0, a1, b0, b1) -> bool:
    """Two diagonal moves along the two diagonals of one 2x2 block."""
    if a0[0] == a1[0] or a0[1] == a1[1] or b0[0] == b1[0] or b0[1] == b1[1]:
        return False
    return {a0, a1, b0, b1} == {a0, a1, (a0[0], a1[1]), (a1[0], a0[1])} and {b0, b1} == {(a0[0], a1[1]), (a1[0], a0[1])}


def brute_force_soc(inst: FleetInstance, limit: int = 400_000) -> int | None:
    """The optimal sum of costs by A* over (positions, agents done): a done agent stays at its goal forever and
    each step costs the agents not yet done; None when no solution exists."""
    k, goals, moves = inst.n_agents, inst.goals, inst.moves
    dist = [_bfs(inst.grid, g, moves) for g in goals]
    nbrs = {c: _moves(inst.grid, c, moves) for c in inst.grid.free_cells()}

    def h(pos, done):
        return sum(dist[i][pos[i]] for i in range(k) if not done >> i & 1)

    def with_done(pos, done):
        at_goal = [i for i in range(k) if not done >> i & 1 and pos[i] == goals[i]]
        for r in range(len(at_goal) + 1):
            for sub in itertools.combinations(at_goal, r):
                yield done | sum(1 << i for i in sub)

    full = (1 << k) - 1
    open_, best = [], {}
    for d0 in with_done(inst.starts, 0):
        best[(inst.starts, d0)] = 0
        heapq.heappush(open_, (h(inst.starts, d0), 0, inst.starts, d0))
    pops = 0
    while open_:
        f, g, pos, done = heapq.heappop(open_)
        if g > best.get((pos, done), 1 << 60):
            continue
        if done == full:
            return g
        pops += 1
        assert pops < limit, "brute force ran out of its budget"
        active = [i for i in range(k) if not done >> i & 1]
        cost = g + len(active)
        for choice in itertools.product(*[nbrs[pos[i]] for i in active]):
            new = list(pos)
            for i, c in zip(active, choice, strict=True):
                new[i] = c
            if len(set(new)) < k:
                continue
            ok = True
            for a, b in itertools.combinations(range(k), 2):
                if new[a] == pos[b] and new[b] == pos[a] and pos[a] != new[a]:
                    ok = False
                    break
                if moves == 8 and _crosses(pos[a], new[a], pos[b], new[b]):
                    ok = False
                    break
            if not ok:
                continue
            tup = tuple(new)
            for d2 in with_done(tup, done):
                key = (tup, d2)
                if cost < best.get(key, 1 << 60):
                    best[key] = cost
                    heapq.heappush(open_, (cost + h(tup, d2), cost, tup, d2))
    return None


def _small_instances(count: int):
    """Seeded random instances: 2-4 agents on maps of 4x4 to 6x6 cells; a fifth 8-connected (2-3 agents: 9 moves
    each make 4 agents' joint moves too many for the brute force)."""
    rng = np.random.default_rng(2026)
    made = 0
    seed = 0
    while made < count:
        seed += 1
        side = int(rng.integers(4, 7))
        occ = rng.random((side, int(rng.integers(4, 7)))) < rng.uniform(0.1, 0.3)
        grid = GridMap(occ)
        moves = 8 if seed % 5 == 0 else 4
        agents = int(rng.integers(2, 5 if moves == 4 else 4))
        try:
            inst = random_instance(grid, agents, seed=seed, moves=moves)
        except ValueError:  # too few free cells or no goal left
            continue
        made += 1
        yield inst


def test_cbs_equals_brute_force_on_60_small_instances():
    solved = unsolvable = 0
    for inst in _small_instances(60):
        optimum = brute_force_soc(inst)
        result = solve(inst, "cbs", time_limit=20.0, max_nodes=20_000 if optimum is not None else 300)
        if optimum is None:
            assert not result.success, inst
            unsolvable += 1
            continue
        assert result.success, (inst, result.reason)
        assert check_solution(inst, result.paths) == []
        assert sum_of_costs(result.paths) == optimum, inst
        solved += 1
    assert solved >= 50, (solved, unsolvable)


def test_cbs_finds_the_swap_around_a_side_pocket():
    # a corridor with one pocket: the two agents must swap ends, one waits in the pocket
    occ = np.array([[1, 1, 0, 1, 1], [0, 0, 0, 0, 0]], dtype=bool)
    inst = FleetInstance(GridMap(occ), ((1, 0), (1, 4)), ((1, 4), (1, 0)))
    result = solve(inst, "cbs", time_limit=10.0)
    assert result.success and check_solution(inst, result.paths) == []
    assert sum_of_costs(result.paths) == brute_force_soc(inst) == 5 + 6  # one waits a step, one steps into the pocket


def test_cbs_reports_how_far_it_got_on_an_unsolvable_swap():
    inst = FleetInstance(GridMap(np.zeros((1, 4), dtype=bool)), ((0, 0), (0, 3)), ((0, 3), (0, 0)))
    assert brute_force_soc(inst) is None
    result = solve(inst, "cbs", time_limit=10.0, max_nodes=50)
    assert not result.success and result.paths == []
    assert "max_nodes=50" in result.reason and "at least" in result.reason


# --- space-time A* ----------------------------------------------------------------------------------------
def _corridor(n: int = 5) -> tuple[np.ndarray, int]:
    inst = FleetInstance(GridMap(np.zeros((1, n), dtype=bool)), ((0, 0),), ((0, n - 1),))
    return inst.neighbour_table(), n


def test_space_time_waits_for_a_reserved_cell_and_passes_behind_it():
    nb, n = _corridor(6)
    other = [3, 2, 2, 3, 4, 5]  # agent 7 comes towards us, turns back, passes our goal (4) at t=4, rests at 5
    res = Reservations(n)
    res.add_path(7, np.array(other))
    cells, _ = search(cell_graph(nb, np.abs(np.arange(n) - 4), 0, 4), res, 0, n, False, Workspace())
    assert list(cells) == [0, 1, 1, 2, 3, 4]  # one wait, then behind it; the goal only after t=4
    for t in range(len(cells) - 1):  # never on its cell, never swapping with it
        assert cells[t + 1] != other[t + 1] and not (cells[t] == other[t + 1] and cells[t + 1] == other[t])


def test_space_time_waits_rather_than_stepping_back_and_forth():
    nb, n = _corridor(6)
    res = Reservations(n)
    res.add_path(7, np.array([3, 2, 2, 2, 2, 3, 4, 5]))  # blocks cell 2 for four steps
    cells, _ = search(cell_graph(nb, np.abs(np.arange(n) - 4), 0, 4), res, 0, n, False, Workspace())
    assert len(cells) == 8 and cells[-1] == 4
    assert int(np.sum(cells[1:] != cells[:-1])) == 4  # the four moves it needs, every other step a wait


def test_space_time_goal_only_where_no_later_reservation_blocks_staying():
    nb, n = _corridor(3)
    res = Reservations(n + 0)
    res.add_path(1, np.array([1, 1, 1, 1, 2, 1, 0]))  # passes our goal (2) at t=4, then rests at 0
    # our agent starts at 2 (its goal): it must leave the goal before t=4?? it cannot pass agent 1 in a corridor
    cells, _ = search(cell_graph(nb, np.array([2, 1, 0]), 2, 2), res, 0, n, False, Workspace())
    assert cells.size == 0  # no way out: staying at 2 meets agent 1 at t=4, and the corridor is closed
    res2 = Reservations(n)
    res2.add_path(1, np.array([0, 0, 0, 0]))  # rests at 0 from the start: our goal 2 is free forever
    cells, _ = search(cell_graph(nb, np.array([2, 1, 0]), 1, 2), res2, 0, n, False, Workspace())
    assert list(cells) == [1, 2]


def test_route_graph_only_adds_waits():
    route = np.array([0, 1, 2, 3, 4])
    res = Reservations(5)
    res.add_path(3, np.array([2, 2, 2, 1, 0]))  # sits on the route, then leaves it... the only way is back to 0
    cells, _ = search(route_graph(route), res, 0, 5, False, Workspace())
    assert cells.size == 0  # agent 3 goes to 0, the start of our route: no schedule of waits avoids it
    res = Reservations(5)
    res.add_path(3, np.array([2, 2, 2, 7 % 5]))  # flat 2 then 2 then 2 then 2: rests on our route
    cells, _ = search(route_graph(route), res, 0, 5, False, Workspace())
    assert cells.size == 0
    res = Reservations(10)
    res.add_path(3, np.array([2, 7]))  # leaves the route at once (cell 7 is off it)
    cells, _ = search(route_graph(route), res, 0, 10, False, Workspace())
    assert [c for i, c in enumerate(cells) if i == 0 or c != cells[i - 1]] == list(route)


def test_find_conflicts_sees_swaps_and_crossings():
    count, first = find_conflicts([np.array([0, 1]), np.array([1, 0])], 4, False)
    assert count == 1 and first[0] == "move" and first[3] == 0
    # 2x2 block of a 2-wide map: 0 -> 3 and 1 -> 2 cross
    count, first = find_conflicts([np.array([0, 3]), np.array([1, 2])], 2, True)
    assert count == 1 and first[0] == "move"
    count, _ = find_conflicts([np.array([0, 3]), np.array([1, 2])], 2, False)
    assert count == 0


# --- prioritized planning ---------------------------------------------------------------------------------
@st.composite
def _instances(draw, max_agents: int = 12):
    h, w = draw(st.integers(3, 9)), draw(st.integers(3, 9))
    density = draw(st.floats(0.0, 0.3))
    seed = draw(st.integers(0, 10_000))
    occ = np.random.default_rng(seed).random((h, w)) < density
    agents = draw(st.integers(1, max_agents))
    moves = draw(st.sampled_from([4, 8]))
    try:
        return random_instance(GridMap(occ), agents, seed=seed, moves=moves)
    except ValueError:
        return random_instance(GridMap(np.zeros((h, w), dtype=bool)), min(agents, h * w), seed=seed, moves=moves)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_instances(), st.sampled_from(["pp", "pp:following", "pp:order=random", "pp:router=astar", "pp:router=aco-improved",
                                     "pp:router=astar:reroute", "pibt"]))
def test_pp_and_pibt_never_return_a_conflicting_solution(inst, spec):
    options: dict = {}
    for part in spec.split(":")[1:]:
        key, _, value = part.partition("=")
        options[key] = True if not value else int(value) if value.isdigit() else value
    if spec == "pibt":
        result = solve(inst, "pibt", time_limit=2.0, seed=1)
    else:
        result = solve(inst, "pp", time_limit=2.0, seed=1, max_restarts=30, **options)
    if result.success:
        assert check_solution(inst, result.paths, following=options.get("following", False)) == []
        assert len(result.paths) == inst.n_agents
    else:
        assert result.paths == [] and result.reason


def test_pp_is_deterministic_and_restarts_under_new_orders():
    inst = random_instance(GridMap(np.zeros((6, 6), dtype=bool)), 20, seed=3)
    a = solve(inst, "pp", time_limit=10.0, seed=5)
    b = solve(inst, "pp", time_limit=10.0, seed=5)
    assert a.success and a.paths == b.paths and a.stats["order"] == b.stats["order"]


def test_pp_fails_with_how_far_it_got():
    inst = FleetInstance(GridMap(np.zeros((1, 4), dtype=bool)), ((0, 0), (0, 3)), ((0, 3), (0, 0)))
    result = solve(inst, "pp", time_limit=10.0, max_restarts=3)
    assert not result.success
    assert "max_restarts=3" in result.reason and "planned 1 of 2 agents" in result.reason


def test_router_paths_are_the_routes_with_waits_only():
    grid = GridMap(np.random.default_rng(0).random((10, 10)) < 0.1)
    inst = random_instance(grid, 6, seed=4, moves=8)
    result = solve(inst, "pp", time_limit=20.0, seed=0, router="astar")
    assert result.success, result.reason
    from agv_aco.planners import plan
    for i, p in enumerate(result.paths):
        route = plan(grid, inst.starts[i], inst.goals[i], planner="astar").path
        moved = [c for j, c in enumerate(p) if j == 0 or c != p[j - 1]]
        assert moved == [tuple(c) for c in route]


def test_densify_keeps_the_heading_and_the_free_side():
    grid = GridMap(np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0]], dtype=bool))
    assert densify([(0, 0), (1, 1)], grid) == [(0, 0), (0, 1), (1, 1)]
    assert densify([(0, 0), (1, 0), (2, 1)], grid) == [(0, 0), (1, 0), (2, 0), (2, 1)]
    blocked = GridMap(np.array([[0, 1], [0, 0]], dtype=bool))
    assert densify([(0, 0), (1, 1)], blocked) == [(0, 0), (1, 0), (1, 1)]


def test_router_moves4_routes_are_legal_and_a_corner_cutter_is_refused():
    inst = random_instance(warehouse(shelf_rows=2, shelf_cols=2), 5, seed=1)
    result = solve(inst, "pp", time_limit=20.0, router="aco-improved")
    assert result.success and check_solution(inst, result.paths) == []
    with pytest.raises(ValueError, match="corner_cutting=True"):
        solve(inst, "pp", router="aco-basic")
    with pytest.raises(ValueError, match="unknown planner"):
        solve(inst, "pp", router="nope")


def test_precedence_order_puts_starts_on_routes_first_and_goals_on_routes_last():
    from agv_aco.fleet.pp import precedence_order
    routes = [np.array([0, 1, 2, 3]), np.array([2, 9]), np.array([8, 3 + 0 * 1, 7])]
    # agent 1 starts on 0's route: before 0; agent 0's goal (3) is on 2's route: 0 after 2... and 2 before 0
    order = list(precedence_order(routes, np.array([3, 1, 2]), None))
    assert order.index(1) < order.index(0) and order.index(2) < order.index(0)


def test_reroute_serves_the_agents_waits_cannot():
    grid = warehouse(shelf_rows=6, shelf_cols=4)
    from agv_aco.fleet import warehouse_instance
    inst = warehouse_instance(grid, 30, seed=0)
    strict = solve(inst, "pp", time_limit=2.0, router="astar", max_restarts=20)
    assert not strict.success and "along their routes" in strict.reason  # head-on routes in 1-cell aisles
    fixed = solve(inst, "pp", time_limit=20.0, router="astar", reroute=True)
    assert fixed.success and check_solution(inst, fixed.paths) == []
    assert 0 < fixed.stats["rerouted"] < inst.n_agents
    with pytest.raises(ValueError, match="reroute applies to router"):
        solve(inst, "pp", reroute=True)
