"""pibt and lacam: checked solutions, seeds, the corridor swap, completeness and LaCAM*'s optimality on tiny
instances against a brute-force joint-state search, failures as results, and resources refused up front."""

from __future__ import annotations

import heapq
import itertools

import numpy as np
import pytest
from helpers import MOVINGAI, grid_from
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_aco.core.grid import GridMap
from agv_aco.fleet import FleetInstance, check_solution, random_instance, solve, sum_of_loss, warehouse_instance
from agv_aco.fleet.lacam import LacamConfig, refine_configs
from agv_aco.fleet.result import FleetResult, trim_paths
from agv_aco.maps.warehouse import WarehouseLayout

#: generous: the first call in a fresh clone compiles the numba kernels (tens of seconds on a loaded machine)
LIMIT = 600.0
#: a 1-cell corridor with one pocket: two agents must pass each other
CORRIDOR = (["#######", ".......", "#.#####"], [(1, 0), (1, 6)], [(1, 6), (1, 0)])


def brute_force(instance: FleetInstance) -> int | None:
    """Least sum of loss over joint configurations (Dijkstra; vertex and swap conflicts barred), None if unsolvable."""
    occ = instance.grid.occupancy
    h, w = occ.shape
    moves = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]
    goals = instance.goals
    start = instance.starts
    best = {start: 0}
    heap = [(0, start)]
    while heap:
        cost, conf = heapq.heappop(heap)
        if conf == goals:
            return cost
        if cost > best[conf]:
            continue
        options = []
        for r, c in conf:
            options.append([(r + dr, c + dc) for dr, dc in moves
                            if 0 <= r + dr < h and 0 <= c + dc < w and not occ[r + dr, c + dc]])
        for nxt in itertools.product(*options):
            if len(set(nxt)) < len(nxt):
                continue
            if any(nxt[i] == conf[j] and nxt[j] == conf[i] for i in range(len(conf)) for j in range(i + 1, len(conf))):
                continue
            step = sum(1 for a, b, g in zip(conf, nxt, goals, strict=True) if not (a == g and b == g))
            if cost + step < best.get(nxt, 1 << 30):
                best[nxt] = cost + step
                heapq.heappush(heap, (cost + step, nxt))
    return None


def _valid(instance: FleetInstance, result: FleetResult) -> None:
    assert result.success, result.reason
    assert check_solution(instance, result.paths) == []
    assert [p[0] for p in result.paths] == list(instance.starts) and [p[-1] for p in result.paths] == list(instance.goals)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_lacam_is_complete_and_lacam_star_optimal_on_tiny_instances(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(1, 4)), int(rng.integers(2, 4))
    occ = rng.random((h, w)) < 0.2
    if (~occ).sum() < 2:
        occ[:] = False
    grid = GridMap(occ)
    k = int(rng.integers(1, min(3, int((~occ).sum())) + 1))
    inst = random_instance(grid, k, seed=seed)
    optimum = brute_force(inst)
    result = solve(inst, "lacam", time_limit=LIMIT, seed=seed % 1000)
    if optimum is None:
        assert not result.success and "no solution exists" in result.reason
        return
    _valid(inst, result)
    assert result.stats["optimal"], "a tiny search space is exhausted well within the limit"
    assert sum_of_loss(result.paths, inst.goals) == optimum == result.stats["sum_of_loss"]
    first = solve(inst, "lacam", time_limit=LIMIT, seed=seed % 1000, anytime=False)
    _valid(inst, first)
    assert first.stats["sum_of_loss"] >= optimum


@pytest.mark.parametrize("solver", ["lacam", "pibt"])
def test_scen_instances_are_solved_and_checked(solver: str) -> None:
    for name, k in (("random-32-32-20", 83), ("room-32-32-4", 70), ("maze-32-32-2", 68)):
        inst = FleetInstance.from_scen(MOVINGAI / "scen" / f"{name}-random-1.scen", k)
        options = {"anytime": False} if solver == "lacam" else {}
        result = solve(inst, solver, time_limit=LIMIT, seed=1, **options)
        _valid(inst, result)
        assert result.stats["sum_of_loss"] >= result.stats["sum_of_costs_lb"]


def test_eight_moves_never_cross() -> None:
    grid = FleetInstance.from_scen(MOVINGAI / "scen" / "random-32-32-20-random-1.scen", 1).grid
    for seed in range(3):
        inst = random_instance(grid, 200, seed=seed, moves=8)
        for solver, options in (("pibt", {}), ("lacam", {"anytime": False})):
            _valid(inst, solve(inst, solver, time_limit=LIMIT, seed=seed, **options))


def test_same_seed_same_paths() -> None:
    grid = FleetInstance.from_scen(MOVINGAI / "scen" / "room-32-32-4-random-1.scen", 1).grid
    inst = random_instance(grid, 120, seed=3)
    for solver, options in (("pibt", {}), ("lacam", {"anytime": False})):
        a = solve(inst, solver, time_limit=LIMIT, seed=5, **options)
        b = solve(inst, solver, time_limit=LIMIT, seed=5, **options)
        _valid(inst, a)
        assert a.paths == b.paths
    # LaCAM* after a fixed amount of work: the anytime search is seeded too (a tiny instance exhausts its space)
    tiny = FleetInstance(grid_from(["....", ".#..", "...."]), [(0, 0), (2, 3), (0, 3)], [(2, 3), (0, 0), (2, 0)])
    assert solve(tiny, "lacam", time_limit=LIMIT, seed=2).paths == solve(tiny, "lacam", time_limit=LIMIT, seed=2).paths


def test_swap_passes_in_a_one_cell_corridor() -> None:
    inst = FleetInstance(grid_from(CORRIDOR[0]), CORRIDOR[1], CORRIDOR[2])
    plain = solve(inst, "pibt", time_limit=LIMIT, swap=False, max_steps=300)
    assert not plain.success and plain.paths == []
    assert "pibt stopped at max_steps after 300 steps: at best 0 of 2 agents" in plain.reason
    _valid(inst, solve(inst, "pibt", time_limit=LIMIT, max_steps=300))
    _valid(inst, solve(inst, "lacam", time_limit=LIMIT, anytime=False))
    _valid(inst, solve(inst, "lacam", time_limit=LIMIT, anytime=False, swap=False))  # complete even without the swap


def test_warehouse_with_one_cell_aisles() -> None:
    inst = warehouse_instance(WarehouseLayout(shelf_length=5, shelf_rows=6, shelf_cols=5, end_width=2), 150, seed=0)
    result = solve(inst, "lacam", time_limit=LIMIT, anytime=False)
    _valid(inst, result)
    assert check_solution(inst, result.paths, following=False) == []


def test_failures_are_results() -> None:
    unsolvable = FleetInstance(grid_from([".......", "######."]), [(0, 0), (0, 5)], [(0, 6), (0, 1)])
    r = solve(unsolvable, "lacam", time_limit=LIMIT)
    assert not r.success and r.paths == [] and "search space is exhausted: no solution exists" in r.reason
    assert "at best 1 of 2 agents were on their goals" in r.reason
    hard = warehouse_instance(WarehouseLayout(shelf_length=5, shelf_rows=6, shelf_cols=5, end_width=2), 150, seed=0)
    r = solve(hard, "lacam", time_limit=1e-6)  # one chunk of iterations, then the deadline
    assert not r.success and "before the time limit after 16 iterations" in r.reason
    r = solve(hard, "lacam", time_limit=LIMIT, max_memory_mb=0.6, anytime=False)  # room for ~100 configurations only
    assert not r.success and "out of memory (max_memory_mb=0.6" in r.reason, r.reason
    r = solve(hard, "pibt", time_limit=LIMIT, max_steps=5)
    assert not r.success and "pibt stopped at max_steps after 5 steps" in r.reason


def test_resources_are_refused_before_allocating() -> None:
    inst = warehouse_instance(WarehouseLayout(shelf_length=5, shelf_rows=6, shelf_cols=5, end_width=2), 150, seed=0)
    with pytest.raises(ValueError, match=r"lacam with 150 agents on a 13x33 map .* above the limit option max_memory_mb=0.2"):
        solve(inst, "lacam", max_memory_mb=0.2)
    with pytest.raises(ValueError, match=r"pibt with 150 agents .*history .* above the limit option max_memory_mb=1;"):
        solve(inst, "pibt", max_memory_mb=1, max_steps=10_000)
    with pytest.raises(ValueError, match=r"6.44e\+04 cell visits .* limit option max_work=1e\+03; use at most 2 agents"):
        solve(inst, "lacam", max_work=1000)
    crowd = random_instance(GridMap(np.zeros((150, 150), dtype=bool)), 20_001, seed=0)
    for solver in ("pibt", "lacam"):
        with pytest.raises(ValueError, match=f"{solver} with 20,001 agents .* at most 20,000 agents"):
            solve(crowd, solver)
    for bad, message in (({"restart_rate": 2}, "restart_rate"), ({"anytime": "yes"}, "anytime"),
                         ({"max_steps": 0}, "max_steps")):
        solver = "pibt" if "max_steps" in bad else "lacam"
        with pytest.raises(ValueError, match=message):
            solve(inst, solver, **bad)


@pytest.mark.parametrize("moves", [4, 8])
def test_lns_refinement_keeps_solutions_valid_and_never_worse(moves: int) -> None:
    grid = FleetInstance.from_scen(MOVINGAI / "scen" / "room-32-32-4-random-1.scen", 1).grid
    inst = random_instance(grid, 150, seed=11, moves=moves)
    first = solve(inst, "lacam", time_limit=LIMIT, anytime=False, seed=3)
    _valid(inst, first)
    horizon = max(len(p) for p in first.paths)
    w = grid.width
    configs = np.array([[p[min(t, len(p) - 1)][0] * w + p[min(t, len(p) - 1)][1] for p in first.paths]
                        for t in range(horizon)], dtype=np.int32)
    refined, stats = refine_configs(inst, configs, seed=4, iterations=150)
    again, _ = refine_configs(inst, configs, seed=4, iterations=150)
    assert (refined == again).all()  # seeded
    assert stats["lns_iterations"] == 150 and stats["lns_improved"] > 0
    # every iteration replans at least one agent (a failed search ends it), at most lns_size; each search expands states
    assert 150 <= stats["lns_searches"] <= 150 * LacamConfig().lns_size and stats["lns_expansions"] >= stats["lns_searches"] // 2
    paths = trim_paths([[grid.cell(int(v)) for v in refined[:, i]] for i in range(inst.n_agents)], inst.goals)
    assert check_solution(inst, paths) == []
    assert sum_of_loss(paths, inst.goals) == stats["lns_sum_of_loss"]
    assert stats["lns_sum_of_loss"] < first.stats["sum_of_loss"] == stats["lns_start_sum_of_loss"]


def test_lns_chains_in_threads_keep_solutions_valid_and_never_worse() -> None:
    grid = FleetInstance.from_scen(MOVINGAI / "scen" / "room-32-32-4-random-1.scen", 1).grid
    inst = random_instance(grid, 150, seed=11)
    r = solve(inst, "lacam", time_limit=1.5, seed=3, lns_threads=3)
    _valid(inst, r)  # solve() ran the checker too
    st = r.stats
    assert st["lns_threads"] == 3 and st["lns_start"] in ("lacam", "repair") and st["lns_iterations"] > 0
    assert st["sum_of_loss"] == st["lns_sum_of_loss"] <= st["lns_start_sum_of_loss"]
    assert st["lns_sum_of_loss"] <= st["first_sum_of_loss"]
    with pytest.raises(ValueError, match="lns_threads"):
        solve(inst, "lacam", time_limit=1.0, lns_threads=0)


def test_lns_chains_are_cut_to_the_memory_budget_not_dropped() -> None:
    inst = FleetInstance.from_scen(MOVINGAI / "scen" / "room-32-32-4-random-1.scen", 60)
    roomy = solve(inst, "lacam", time_limit=1.0, seed=0, lns_threads=8)
    tight = solve(inst, "lacam", time_limit=1.0, seed=0, lns_threads=8, max_memory_mb=3.0)
    _valid(inst, roomy)
    _valid(inst, tight)
    assert roomy.stats["lns_threads"] == 8
    assert 1 <= tight.stats["lns_threads"] < 8 and "lns" not in tight.stats  # fewer chains, but the LNS ran
    assert tight.stats["lns_sum_of_loss"] <= tight.stats["first_sum_of_loss"]
