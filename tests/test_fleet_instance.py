"""FleetInstance validation, its three sources, goal distances, metrics and the solver registry's checks."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import pytest
from helpers import MOVINGAI, grid_from
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_aco.core.grid import GridMap
from agv_aco.fleet import (
    FleetInstance,
    FleetResult,
    goal_distances,
    lower_bounds,
    makespan,
    random_instance,
    registry,
    solve,
    sum_of_costs,
    sum_of_loss,
    warehouse_instance,
)
from agv_aco.fleet.instance import beside_shelves
from agv_aco.maps.io import MapFormatError
from agv_aco.maps.scenarios import read_scenarios
from agv_aco.maps.warehouse import WarehouseLayout, warehouse
from agv_aco.validate import Int, check_fields, option

SCEN = MOVINGAI / "scen" / "random-32-32-20-random-1.scen"
OPEN = grid_from(["....", "....", "...."])


def plain_distances(grid: GridMap, goal: tuple[int, int], moves: int) -> dict[tuple[int, int], int]:
    """BFS written out here (4 or 8 moves, no corner cutting) as the reference for goal_distances."""
    steps = [(-1, 0), (0, 1), (1, 0), (0, -1)] + ([(-1, -1), (-1, 1), (1, 1), (1, -1)] if moves == 8 else [])
    occ = grid.occupancy.tolist()
    h, w = len(occ), len(occ[0])
    dist = {goal: 0}
    queue = deque([goal])
    while queue:
        r, c = queue.popleft()
        for dr, dc in steps:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < h and 0 <= cc < w) or occ[rr][cc] or (rr, cc) in dist:
                continue
            if dr and dc and (occ[r][cc] or occ[rr][c]):
                continue
            dist[(rr, cc)] = dist[(r, c)] + 1
            queue.append((rr, cc))
    return dist


# --- validation --------------------------------------------------------------------------------
def test_valid_instance_and_its_queries() -> None:
    inst = FleetInstance(OPEN, [(0, 0), [1, 1]], ((2, 3), (0, 3)))
    assert inst.n_agents == 2 and inst.starts == ((0, 0), (1, 1)) and inst.moves == 4
    assert sorted(inst.neighbours((1, 1))) == [(0, 1), (1, 0), (1, 2), (2, 1)]
    assert inst.move_allowed((1, 1), (1, 1)) and inst.move_allowed((1, 1), (1, 2))
    assert not inst.move_allowed((1, 1), (2, 2)) and not inst.move_allowed((1, 1), (1, 3))
    nb = inst.neighbour_table()
    assert nb.shape == (12, 9) and nb.dtype == np.int32 and not nb.flags.writeable
    assert nb[5, 0] == 5 and sorted(nb[5, 1:5]) == [1, 4, 6, 9] and (nb[5, 5:] == -1).all()


def test_eight_moves_follow_the_forbidden_grid_rule() -> None:
    grid = grid_from(["...", ".#.", "..."])
    inst = FleetInstance(grid, [(0, 0)], [(2, 2)], moves=8)
    assert sorted(inst.neighbours((0, 0))) == [(0, 1), (1, 0)]  # the diagonal would cut the obstacle's corner
    assert not inst.move_allowed((0, 1), (1, 2))
    open8 = FleetInstance(OPEN, [(0, 0)], [(2, 2)], moves=8)
    assert len(open8.neighbours((1, 1))) == 8 and open8.move_allowed((1, 1), (2, 2))
    assert inst.neighbour_table()[4].tolist() == [-1] * 9  # a blocked cell has no moves


@pytest.mark.parametrize(("starts", "goals", "moves", "message"), [
    ([(0, 0), (0, 0)], [(0, 2), (2, 2)], 4, r"agent 1 has the same start \(0, 0\) as agent 0"),
    ([(0, 0), (0, 1)], [(2, 2), (2, 2)], 4, r"agent 1 has the same goal \(2, 2\) as agent 0"),
    ([(0, 0)], [(1, 1)], 4, r"agent 0 goal \(1, 1\) is on an obstacle"),
    ([(0, 9)], [(0, 0)], 4, r"agent 0 start \(0, 9\) is off the map"),
    ([(0, 0)], [(2, 4)], 4, r"agent 0: goal \(2, 4\) is unreachable from start \(0, 0\)"),
    ([], [], 4, "at least 1 agent"),
    ([(0, 0)], [], 4, "1 starts but 0 goals"),
    ([(0, 0)], [(2, 2)], 6, "moves must be 4 or 8"),
    ([(0, 0.5)], [(2, 2)], 4, "agent 0 start must be a .row, col. pair of integers"),
    ("ab", [(2, 2)], 4, "starts must be a sequence"),
])
def test_bad_instances_name_the_agent_and_cell(starts, goals, moves, message) -> None:
    grid = grid_from(["...#.", ".#.#.", "...#."])
    with pytest.raises(ValueError, match=message):
        FleetInstance(grid, starts, goals, moves)


def test_more_agents_than_free_cells() -> None:
    grid = grid_from([".#", ".."])
    with pytest.raises(ValueError, match="4 agents but the map has only 3 free cells"):
        FleetInstance(grid, [(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 0), (1, 0), (1, 1), (0, 1)])
    with pytest.raises(ValueError, match="agents=4 but the map has only 3 free cells"):
        random_instance(grid, 4, seed=0)


def test_diagonal_only_reachability_is_refused_with_four_moves() -> None:
    grid = grid_from([".#", "#."])
    with pytest.raises(ValueError, match="unreachable"):
        FleetInstance(grid, [(0, 0)], [(1, 1)], moves=8)  # corner cutting is forbidden too


# --- sources ----------------------------------------------------------------------------------
def test_from_scen_takes_the_first_rows() -> None:
    inst = FleetInstance.from_scen(SCEN, 20)
    rows = read_scenarios(SCEN)[:20]
    assert inst.starts == tuple(r.start for r in rows) and inst.goals == tuple(r.goal for r in rows)
    assert inst.grid.shape == (32, 32) and inst.name == "random-32-32-20-random-1.scen:20"
    soc_lb, mk_lb = lower_bounds(inst)
    # with 4 moves no agent beats its published 8-connected optimal length
    assert soc_lb >= sum(r.optimal_length for r in rows) - 1e-6 and mk_lb >= max(r.optimal_length for r in rows) - 1e-6


def test_from_scen_refuses_a_row_on_another_map(tmp_path) -> None:
    lines = SCEN.read_text().splitlines()
    lines[3] = lines[3].replace("random-32-32-20.map", "room-32-32-4.map")
    bad = tmp_path / "bad.scen"
    bad.write_text("\n".join(lines) + "\n")
    grid = FleetInstance.from_scen(SCEN, 1).grid
    with pytest.raises(MapFormatError, match=r"bad.scen:4: expected a row on map 'random-32-32-20.map'.*room-32-32-4"):
        FleetInstance.from_scen(bad, 5, map_grid=grid)
    FleetInstance.from_scen(bad, 2, map_grid=grid)  # the first two rows are fine
    with pytest.raises(ValueError, match="agents=500 but .* has only 83 scenario rows"):
        FleetInstance.from_scen(SCEN, 500)
    with pytest.raises(ValueError, match="agents must be"):
        FleetInstance.from_scen(SCEN, 0)
    with pytest.raises(MapFormatError, match="expected a 10x10 map"):
        FleetInstance.from_scen(SCEN, 3, map_grid=GridMap(np.zeros((10, 10), dtype=bool)))


def test_random_instance_is_seeded_and_valid() -> None:
    grid = FleetInstance.from_scen(SCEN, 1).grid
    a, b = random_instance(grid, 300, seed=4), random_instance(grid, 300, seed=4)
    c = random_instance(grid, 300, seed=5)
    assert a == b and a.starts != c.starts
    assert len(set(a.starts)) == 300 and len(set(a.goals)) == 300


def test_random_instance_keeps_goals_in_the_start_part() -> None:
    grid = grid_from(["..#...", "..#...", "..#..."])  # two parts: 6 and 9 cells
    for seed in range(10):
        inst = random_instance(grid, 6, seed=seed)
        assert all((s[1] < 2) == (g[1] < 2) for s, g in zip(inst.starts, inst.goals, strict=True))


def test_warehouse_instance_uses_cells_beside_shelves() -> None:
    layout = WarehouseLayout(shelf_length=4, shelf_rows=3, shelf_cols=2, end_width=2, border=1)
    inst = warehouse_instance(layout, 30, seed=1)
    grid = warehouse(4, 1, 3, 2, 1, 2, 1)
    occ = grid.occupancy
    h, w = occ.shape

    def beside(cell):
        r, c = cell
        return any(1 <= r + dr < h - 1 and 1 <= c + dc < w - 1 and occ[r + dr, c + dc]
                   for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)))

    assert inst.grid.shape == grid.shape and (inst.grid.occupancy == occ).all()
    assert all(beside(c) for c in inst.starts + inst.goals)
    again = warehouse_instance("shelf_length=4,shelf_rows=3,shelf_cols=2,end_width=2,border=1", 30, seed=1)
    assert (again.starts, again.goals) == (inst.starts, inst.goals)
    n = beside_shelves(grid, 1).size
    with pytest.raises(ValueError, match=f"has only {n} cells beside shelves"):
        warehouse_instance(layout, n + 1, seed=0)
    with pytest.raises(ValueError, match="expected a WarehouseLayout"):
        warehouse_instance(42, 3, seed=0)  # type: ignore[arg-type]


# --- distances and metrics -----------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([4, 8]), st.integers(2, 7), st.integers(2, 7))
def test_goal_distances_match_a_plain_bfs(seed: int, moves: int, h: int, w: int) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((h, w)) < 0.3
    occ[0, 0] = False
    grid = GridMap(occ)
    inst = random_instance(grid, 1 + int(rng.integers(0, (~occ).sum())), seed=seed, moves=moves)
    d = goal_distances(inst)
    assert d.shape == (inst.n_agents, h * w) and d.dtype == np.int32
    for i, g in enumerate(inst.goals):
        ref = plain_distances(grid, g, moves)
        assert d[i].tolist() == [ref.get((r, c), -1) for r in range(h) for c in range(w)]
    assert goal_distances(inst) is d  # cached


def test_metrics_of_hand_made_paths() -> None:
    inst = FleetInstance(OPEN, [(0, 0), (1, 0)], [(0, 2), (1, 0)])
    paths = [[(0, 0), (0, 1), (0, 1), (0, 2)], [(1, 0), (1, 0), (1, 1), (1, 0)]]  # agent 1 waits on its goal, leaves
    assert sum_of_costs(paths) == 6 and makespan(paths) == 3
    assert sum_of_loss(paths, inst.goals) == 3 + 2  # agent 1's first wait (on its goal) is free
    assert lower_bounds(inst) == (2, 2)
    assert sum_of_loss([[(0, 0), (0, 1), (0, 2)], [(1, 0)]], inst.goals) == 2


# --- the registry --------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Config:
    bad: int = option(0, Int(0, 1), "0: stay (a valid answer when starts are goals), 1: return a vertex conflict")

    def __post_init__(self) -> None:
        check_fields(self)


def _dummy(instance, config, seed, deadline):
    if config.bad:
        return FleetResult(True, "", [[instance.starts[0], instance.goals[0]], [instance.goals[0]]])
    return FleetResult(True, "", [[s] for s in instance.starts], stats={"seed_seen": seed})


def test_solve_checks_inputs_and_results(monkeypatch) -> None:
    monkeypatch.setitem(registry._REGISTRY, "dummy", registry.SolverInfo("dummy", _dummy, _Config(), True, "test"))
    still = FleetInstance(OPEN, [(0, 0), (0, 1)], [(0, 0), (0, 1)])
    ok = solve(still, "dummy", time_limit=1.0, seed=7)
    assert ok.success and ok.solver == "dummy" and ok.stats["seed_seen"] == 7 and ok.stats["sum_of_loss"] == 0
    assert ok.stats["runtime_s"] >= 0 and ok.stats["sum_of_costs_lb"] == 0
    clash = FleetInstance(OPEN, [(0, 0), (0, 1)], [(0, 1), (0, 2)])
    bad = solve(clash, "dummy", bad=1)
    assert not bad.success and bad.paths == [] and "internal error: dummy returned" in bad.reason
    assert registry.parse_solver_spec("dummy:bad=1") == ("dummy", {"bad": 1})
    for kwargs, message in [({"time_limit": 0}, "time_limit"), ({"time_limit": float("nan")}, "time_limit"),
                            ({"time_limit": -1}, "time_limit"), ({"seed": -1}, "seed"), ({"bad": 2}, "bad"),
                            ({"nope": 1}, "has no option 'nope'"), ({"solver": "zzz"}, "unknown fleet solver 'zzz'")]:
        with pytest.raises(ValueError, match=message):
            solve(still, **{"solver": "dummy", **kwargs})
    with pytest.raises(ValueError, match="bad spec 'dummy:bad=9'"):
        registry.parse_solver_spec("dummy:bad=9")
    with pytest.raises(ValueError, match="instance must be a FleetInstance"):
        solve("map.map", "dummy")  # type: ignore[arg-type]
