"""Footprint-aware planning: the model's tables, optimality on (cell, heading) states, feasibility, safety of
the paths under an independent sampler, the tracker driving what the model checked, and the interfaces."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from agv_aco import plan
from agv_aco.core.footprint import Footprint, footprint_path_problems, footprint_tables
from agv_aco.core.grid import DIRECTION_OFFSETS, GridMap
from agv_aco.planners import parse_planner_spec

FP = (1.0, 0.7)


def patch_map(seed: int, size: int = 12, density: float = 0.2) -> tuple[GridMap, tuple, tuple]:
    rng = np.random.default_rng(seed)
    occ = rng.random((size, size)) < density
    occ[:5, :5] = False
    occ[-5:, -5:] = False
    return GridMap(occ), (2, 2), (size - 3, size - 3)


def small_map(seed: int, size: int = 7, density: float = 0.25) -> GridMap:
    occ = np.random.default_rng(seed).random((size, size)) < density
    occ[0, 0] = occ[-1, -1] = False
    return GridMap(occ)


# --- an independent geometry: numpy, sampled ------------------------------------------------------
def _box_dist(p: np.ndarray, grid: GridMap) -> np.ndarray:
    """Distance of each point (N, 2) in the (x=col, y=row) frame to the nearest obstacle square or map edge."""
    l = grid.cell_size
    h, w = grid.shape
    best = np.minimum.reduce([p[:, 0], p[:, 1], w * l - p[:, 0], h * l - p[:, 1]])
    for r, c in zip(*np.nonzero(grid.occupancy), strict=True):
        dx = np.maximum.reduce([c * l - p[:, 0], np.zeros(len(p)), p[:, 0] - (c + 1) * l])
        dy = np.maximum.reduce([r * l - p[:, 1], np.zeros(len(p)), p[:, 1] - (r + 1) * l])
        inside = (dx == 0) & (dy == 0)
        best = np.minimum(best, np.where(inside, 0.0, np.hypot(dx, dy)))
    return best


def _rect_points(cx, cy, th, length, width, n=9) -> np.ndarray:
    s, t = np.meshgrid(np.linspace(-0.5, 0.5, n), np.linspace(-0.5, 0.5, n))
    s, t = s.ravel() * length, t.ravel() * width
    return np.column_stack((cx + s * np.cos(th) - t * np.sin(th), cy + s * np.sin(th) + t * np.cos(th)))


def sampled_motion_clearance(grid: GridMap, fp: Footprint, path, headings) -> float:
    """Least clearance of the footprint sampled along every move (heading along it) and every in-place turn."""
    l = grid.cell_size
    least = np.inf
    prev = None
    for i in range(len(path) - 1):
        (r, c), (r2, c2) = path[i], path[i + 1]
        x0, y0, x1, y1 = (c + 0.5) * l, (r + 0.5) * l, (c2 + 0.5) * l, (r2 + 0.5) * l
        th = math.atan2(y1 - y0, x1 - x0)
        k = headings[i]
        if prev is not None and prev != k:  # turn in place, the shorter way, sampled every 3 degrees
            a = math.atan2(DIRECTION_OFFSETS[prev][0], DIRECTION_OFFSETS[prev][1])
            turn = math.remainder(th - a, math.tau)
            for f in np.linspace(0, 1, max(2, int(abs(math.degrees(turn)) / 3) + 2)):
                least = min(least, _box_dist(_rect_points(x0, y0, a + f * turn, fp.length, fp.width), grid).min())
        for f in np.linspace(0, 1, 7):
            pts = _rect_points(x0 + f * (x1 - x0), y0 + f * (y1 - y0), th, fp.length, fp.width)
            least = min(least, _box_dist(pts, grid).min())
        prev = k
    return least


# --- optimality and feasibility against brute force -----------------------------------------------
def brute_force(grid: GridMap, fp: Footprint, start, goal, turn_cost: float) -> float:
    """Plain Dijkstra over (cell, heading) with the model's rules: the least cost, inf when no safe path exists."""
    move_ok, turn_ok, _ = footprint_tables(grid, fp)
    s, e = grid.index(start), grid.index(goal)
    dist = {}
    heap = [(0.0, s, k) for k in range(8) if move_ok[s, k]]
    while heap:
        cost, u, k = heapq.heappop(heap)
        if (u, k) in dist:
            continue
        dist[(u, k)] = cost
        if u == e:
            return cost
        r, c = grid.cell(u)
        dr, dc = DIRECTION_OFFSETS[k]
        if move_ok[u, k]:
            heapq.heappush(heap, (cost + math.hypot(dr, dc) * grid.cell_size, grid.index((r + dr, c + dc)), k))
        if turn_ok[u]:
            for k2 in ((k + 1) % 8, (k + 7) % 8):
                heapq.heappush(heap, (cost + turn_cost, u, k2))
    return math.inf


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("turn_cost", [0.0, 0.5])
def test_astar_dijkstra_optimal_against_brute_force(seed, turn_cost):
    grid = small_map(seed)
    fp = Footprint(0.7, 0.5) if seed % 2 else Footprint(0.5, 0.3, 0.1)
    start, goal = (0, 0), (6, 6)
    best = brute_force(grid, fp, start, goal, turn_cost)
    for planner in ("astar", "dijkstra"):
        r = plan(grid, start, goal, planner=planner, footprint=(fp.length, fp.width), margin=fp.margin,
                 turn_cost=turn_cost)
        assert r.success == math.isfinite(best)
        if r.success:
            assert r.stats["cost"] == pytest.approx(best)
            assert footprint_path_problems(grid, fp, r.path, r.headings) == []


@pytest.mark.parametrize("seed", range(10))
def test_planners_do_not_give_up_where_a_safe_path_exists(seed):
    grid, s, g = patch_map(seed)
    fp = Footprint(*FP)
    exists = math.isfinite(brute_force(grid, fp, s, g, 0.0))
    for planner in ("astar", "aco-improved", "aco-basic"):
        r = plan(grid, s, g, planner=planner, seed=0, footprint=FP)
        assert r.success == exists, (planner, r.reason)
        if not r.success:
            assert "no safe path for this footprint" in r.reason


# --- safety under an independent sampler ----------------------------------------------------------
@pytest.mark.parametrize("seed", range(16))
def test_property_swept_footprint_stays_margin_clear(seed):
    rng = np.random.default_rng(100 + seed)
    grid = small_map(seed, size=8, density=float(rng.uniform(0.05, 0.25)))
    length = float(rng.uniform(0.3, 1.2))
    width = float(rng.uniform(0.2, min(length, 0.85)))
    margin = float(rng.choice([0.0, 0.05, 0.1]))
    fp = Footprint(length, width, margin)
    free = list(zip(*np.nonzero(~grid.occupancy), strict=True))
    a, b = rng.choice(len(free), 2, replace=False)
    s, g = tuple(map(int, free[a])), tuple(map(int, free[b]))
    for planner in ("astar", "aco-improved"):
        r = plan(grid, s, g, planner=planner, seed=0, footprint=(length, width), margin=margin,
                 turn_cost=float(rng.choice([0.0, 0.3])))
        if r.success:
            assert sampled_motion_clearance(grid, fp, r.path, r.headings) >= margin - 1e-6


def test_tables_refuse_what_the_sampler_sees_colliding():
    """Where the sampler sees a move's footprint within the margin of an obstacle, the table refuses it."""
    for seed in range(6):
        grid = small_map(seed, size=6, density=0.3)
        fp = Footprint(0.8, 0.5, 0.05)
        move_ok, turn_ok, _ = footprint_tables(grid, fp)
        for u in range(grid.n_cells):
            r, c = grid.cell(u)
            if grid.occupancy[r, c]:
                continue
            for k, (dr, dc) in enumerate(DIRECTION_OFFSETS):
                if not grid.in_bounds((r + dr, c + dc)) or grid.occupancy[r + dr, c + dc]:
                    continue
                clear = sampled_motion_clearance(grid, fp, [(r, c), (r + dr, c + dc)], [k, k])
                if clear < fp.margin - 1e-6:
                    assert not move_ok[u, k]
                if move_ok[u, k]:
                    assert clear >= fp.margin - 1e-6
            if turn_ok[u]:
                pts = np.concatenate([_rect_points((c + 0.5), (r + 0.5), th, fp.length, fp.width)
                                      for th in np.linspace(0, math.tau, 73)])
                assert _box_dist(pts, grid).min() >= fp.margin - 1e-6


# --- reasons, interfaces, the point robot unchanged -------------------------------------------------
def test_reasons_name_the_constraint():
    corridor = np.ones((5, 9), dtype=bool)
    corridor[2, :] = False
    r = plan(GridMap(corridor), (2, 1), (2, 7), planner="astar", footprint=(0.6, 0.95))
    assert not r.success and "cannot leave start" in r.reason
    open_ = np.zeros((7, 7), dtype=bool)
    open_[3, 1:6] = True
    open_[2, 2:5] = True
    r = plan(GridMap(open_), (1, 3), (5, 3), planner="astar", footprint=FP)
    assert not r.success and "no safe path for this footprint" in r.reason
    # a corridor the footprint fits along, but it must turn where its half-diagonal disc does not fit
    bend = np.ones((6, 6), dtype=bool)
    bend[1, 0:5] = False
    bend[1:6, 4] = False
    r = plan(GridMap(bend), (1, 0), (5, 4), planner="astar", footprint=(0.5, 0.8), margin=0.05)
    assert not r.success and "turn in place" in r.reason
    for planner in ("aco-improved", "dijkstra"):
        assert "turn in place" in plan(GridMap(bend), (1, 0), (5, 4), planner=planner, seed=0, footprint=(0.5, 0.8)).reason


def test_footprint_none_keeps_point_results():
    for planner, seed in (("astar", None), ("aco-basic", 3), ("aco-improved", 3)):
        a = plan("default", (0, 0), (19, 19), planner=planner, seed=seed)
        b = plan("default", (0, 0), (19, 19), planner=planner, seed=seed, footprint=None)
        assert a.path == b.path and a.length == b.length and a.headings is None and b.turn_points is None
    assert plan("default", (0, 0), (19, 19)).length == pytest.approx(33.3137084989848)


def test_specs_and_result_carry_the_footprint():
    assert parse_planner_spec("astar:footprint=1.0x0.7") == ("astar", {"footprint": (1.0, 0.7)})
    assert parse_planner_spec("aco-improved:footprint=1.0x0.7:margin=0.1")[1] == {"footprint": (1.0, 0.7), "margin": 0.1}
    with pytest.raises(ValueError, match="footprint"):
        parse_planner_spec("astar:footprint=1.0")
    grid, s, g = patch_map(2)
    r = plan(grid, s, g, footprint=FP, turn_cost=0.3)
    d = r.to_dict()
    assert d["headings"] == r.headings and d["turn_points"] == r.turn_points and len(r.headings) == len(r.path)
    assert r.turns == len(r.turn_points)
    assert r.stats["cost"] == pytest.approx(r.length + 0.3 * r.stats["turn_units"])


def test_turn_cost_prefers_fewer_turns():
    units = []
    for tc in (0.0, 2.0):
        total = 0
        for seed in range(6):
            grid, s, g = patch_map(seed, size=16)
            r = plan(grid, s, g, footprint=(0.6, 0.4), turn_cost=tc)
            total += r.stats["turn_units"] if r.success else 0
        units.append(total)
    assert units[1] <= units[0]


# --- the tracker drives what the model checked ---------------------------------------------------
@pytest.mark.parametrize("seed", [0, 3])
def test_tracker_motion_stays_inside_the_checked_region(seed):
    from envs.env import AGVGridEnv
    from envs.sensors import footprint_corners
    from envs.tracking import TURN_TOLERANCE, PurePursuit

    grid, s, g = patch_map(seed, size=14)
    fp = Footprint(*FP)
    r = plan(grid, s, g, footprint=FP)
    assert r.success
    env = AGVGridEnv(map=grid, start=s, goal=g, waypoints=r.path, planner=None, footprint=FP,
                     waypoint_tolerance=TURN_TOLERANCE)
    tracker = PurePursuit.from_env(env, turn_in_place=True)
    obs, info = env.reset(seed=0)
    tracker.reset()
    h, l = grid.height, grid.cell_size
    centres = [((c + 0.5) * l, (r_ + 0.5) * l) for r_, c in r.path]
    turn_cells = [centres[i] for i in r.turn_points]
    radius = fp.half_diagonal + fp.margin
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(tracker(obs))
        done = term or trunc
        x, y, th = env.unwrapped.pose
        corners = np.asarray(footprint_corners(x, y, th, fp.length, fp.width))
        edge = np.concatenate([corners + f * (np.roll(corners, -1, axis=0) - corners) for f in np.linspace(0, 1, 6)])
        pts = np.column_stack((edge[:, 0], h * l - edge[:, 1]))  # the simulator's frame -> x = col, y = row
        inside = np.zeros(len(pts), dtype=bool)
        for (x0, y0), (x1, y1) in zip(centres[:-1], centres[1:], strict=True):  # swept move rectangles + margin
            ux, uy = (x1 - x0), (y1 - y0)
            n = math.hypot(ux, uy)
            ux, uy = ux / n, uy / n
            dx, dy = pts[:, 0] - 0.5 * (x0 + x1), pts[:, 1] - 0.5 * (y0 + y1)
            sa = np.maximum(np.abs(dx * ux + dy * uy) - (0.5 * n + 0.5 * fp.length), 0)
            sb = np.maximum(np.abs(-dx * uy + dy * ux) - 0.5 * fp.width, 0)
            inside |= np.hypot(sa, sb) <= fp.margin + 1e-9
        for cx, cy in turn_cells:
            inside |= np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) <= radius
        assert inside.all(), f"pose {(x, y, th)} leaves the region the planner checked"
    assert info["is_success"] and info["collisions"] == 0


def test_a_planner_that_ignores_the_footprint_is_checked_after():
    """plan() re-checks the path of a planner that takes the option but plans for a point: safe or refused."""
    from agv_aco.planners import register_planner
    from agv_aco.planners.astar import SearchConfig
    from agv_aco.planners.registry import _REGISTRY

    def point_only(grid, start, goal, config, seed):
        return plan(grid, start, goal, planner="astar")

    register_planner("test-point-only", point_only, SearchConfig())
    try:
        grid, s, g = patch_map(1)
        r = plan(grid, s, g, planner="test-point-only", footprint=FP)
        if r.success:
            assert footprint_path_problems(grid, Footprint(*FP), r.path, r.headings) == []
        else:
            assert "does not plan for the footprint" in r.reason
        r = plan(GridMap(np.zeros((6, 6), dtype=bool)), (1, 1), (4, 4), planner="test-point-only", footprint=(0.3, 0.2))
        assert r.success and r.headings is not None and r.stats["footprint_checked_after"]
    finally:
        _REGISTRY.pop("test-point-only")


def test_env_planning_with_a_footprint_gives_a_turn_in_place_tracker():
    from envs.env import AGVGridEnv
    from envs.tracking import PurePursuit

    grid, s, g = patch_map(2)
    env = AGVGridEnv(map=grid, start=s, goal=g, planner="astar", planner_options={"footprint": FP}, footprint=FP)
    assert PurePursuit.from_env(env).turn_in_place
    assert not PurePursuit.from_env(AGVGridEnv(map=grid, start=s, goal=g)).turn_in_place


def test_env_planning_with_a_footprint_passes_waypoints_at_the_cell_centres() -> None:
    """An env that plans with a footprint caps its waypoint tolerance at 0.02 m, so the tracker turns where the
    footprint model checked the turn; without a footprint the tolerance is what was given."""
    from envs.config import FOOTPRINT_WAYPOINT_TOLERANCE
    from envs.env import AGVGridEnv

    fp = AGVGridEnv(planner="astar", planner_options={"footprint": (0.6, 0.4)})
    assert fp.waypoint_tolerance == FOOTPRINT_WAYPOINT_TOLERANCE == 0.02
    assert AGVGridEnv(planner="astar").waypoint_tolerance == 0.15
    assert AGVGridEnv(planner="astar", waypoint_tolerance=0.01,
                      planner_options={"footprint": (0.6, 0.4)}).waypoint_tolerance == 0.01
