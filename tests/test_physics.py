"""The pymunk world and the numba sensors: collisions, no tunnelling, contact time, rays and clearance."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pymunk
import pytest

from agv_aco import GridMap, default_map, random_map
from envs import AGVGridEnv
from envs.sensors import cast_rays, footprint_clearance, footprint_corners
from envs.vehicle import AGVSpec, Vehicle
from envs.world import World, merge_boxes


def one_agv(grid: GridMap, spec: AGVSpec | None = None, dt: float = 0.02,
            pose: tuple[float, float, float] = (0.5, 0.5, 0.0)) -> tuple[World, Vehicle]:
    """A world of ``grid`` with one vehicle at ``pose``."""
    world = World(grid, dt)
    return world, world.add_vehicle(Vehicle(spec), pose)


def drive(world: World, agv: Vehicle, speed: float, yaw_rate: float, n: int) -> None:
    agv.command(speed, yaw_rate)
    world.step(n)


def test_merged_boxes_cover_exactly_the_blocked_cells() -> None:
    for seed in range(5):
        occ = random_map(15, 12, 0.35, seed=seed, start=None, goal=None).occupancy
        cover = np.zeros(occ.shape, int)
        for r0, c0, r1, c1 in merge_boxes(occ):
            cover[r0:r1, c0:c1] += 1
        assert np.array_equal(cover, occ.astype(int))


def test_driving_into_a_wall_at_top_speed_collides_and_stops() -> None:
    world, agv = one_agv(GridMap(np.zeros((3, 8), bool)), AGVSpec(max_accel=100.0), dt=0.02, pose=(1.5, 1.5, 0.0))
    for _ in range(400):  # 8 s at 1 m/s, 6.2 m to the east wall: it gets there and keeps pushing
        drive(world, agv, 1.0, 0.0, 1)
    x, y, th = agv.pose
    assert agv.contacts.collisions == 1 and agv.contacts.in_contact
    assert 8.0 - 0.3 - 0.01 < x <= 8.0 - 0.3 + 0.01  # front face at the wall, barely penetrating
    assert abs(agv.velocity[0]) < 1e-3 and agv.contacts.contact_time > 0.5
    drive(world, agv, -1.0, 0.0, 25)
    assert not agv.contacts.in_contact and agv.contacts.collisions == 1


def test_no_tunnelling_through_a_thin_obstacle_at_top_speed() -> None:
    occ = np.zeros((3, 10), bool)
    occ[:, 5] = True  # a wall of obstacle cells across the map
    spec = AGVSpec(max_speed=5.0, max_accel=50.0, traction=5.0)
    world, agv = one_agv(GridMap(occ), spec, dt=0.02, pose=(1.5, 1.5, 0.0))
    for _ in range(300):  # at the tunnelling limit the env allows: 0.1 m per substep, a quarter of the width
        drive(world, agv, 5.0, 0.0, 1)
        assert agv.pose[0] < 5.0 - 0.3 + 0.1 + 1e-6  # penetrates at most one substep's travel
    assert agv.contacts.collisions >= 1 and agv.pose[0] == pytest.approx(4.7, abs=0.02)  # pushed back out


def test_random_action_soak_never_puts_the_centre_in_an_obstacle() -> None:
    env = AGVGridEnv(map={"size": 12, "density": 0.3}, time_limit=20.0)
    rng = np.random.default_rng(0)
    collisions = 0
    for ep in range(30):
        env.reset(seed=ep)
        g = env.grid
        a = rng.uniform(-1, 1, 2)
        for k in range(200):
            if k % 10 == 0:
                a = np.array([1.0, rng.uniform(-1, 1)]) if rng.random() < 0.7 else rng.uniform(-1, 1, 2)
            _, _, term, trunc, info = env.step(a)
            x, y, _ = info["pose"]
            r, c = g.cell_at(x, y)
            assert g.is_free((r, c)), (ep, k, info["pose"])
            if term or trunc:
                break
        collisions += info["collisions"]
    assert collisions > 10  # the soak really did push into obstacles


def test_contact_time_and_collision_count_per_contact_period() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((3, 6), bool)), start=(1, 2), goal=(1, 5), planner=None)
    env.reset(seed=0)
    for _ in range(40):
        _, _, _, _, info = env.step(np.array([-1.0, 0.0]))  # reverse into the west wall and keep pushing
    assert info["collisions"] == 1 and info["contact_time_s"] > 1.0 and info["min_clearance"] == 0.0


def test_world_pickles_by_rebuilding() -> None:
    world, agv = one_agv(default_map(), pose=(0.5, 19.5, -0.7))
    drive(world, agv, 1.0, 0.2, 30)
    clone = pickle.loads(pickle.dumps(world))
    twin = clone.vehicles[0]
    assert twin.pose == agv.pose and twin.velocity == agv.velocity and clone.time == world.time
    for w, v in ((world, agv), (clone, twin)):  # the clone drives on as the original (the solver's warm start aside)
        drive(w, v, 1.0, 0.0, 5)
    assert twin.pose == pytest.approx(agv.pose, abs=1e-3) and twin.v_cmd == agv.v_cmd


def _pymunk_rays(grid: GridMap, x: float, y: float, angles: np.ndarray, rng: float) -> np.ndarray:
    world, agv = one_agv(grid, pose=(x, y, 0.0))
    out = []
    filt = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ 1)
    agv.shape.filter = pymunk.ShapeFilter(categories=1)
    for a in angles:
        end = (x + rng * math.cos(a), y + rng * math.sin(a))
        hit = world.space.segment_query_first((x, y), end, 0.0, filt)
        out.append(rng if hit is None else hit.alpha * rng)
    return np.array(out)


def test_rays_match_pymunk_segment_queries() -> None:
    g = default_map()
    angles = np.linspace(0, 2 * np.pi, 37)
    rng = np.random.default_rng(1)
    free = g.free_cells()
    for _ in range(20):
        r, c = free[rng.integers(len(free))]
        x, y = g.centre((r, c)) + rng.uniform(-0.4, 0.4, 2)
        ours = cast_rays(g.occupancy, g.cell_size, x, y, 0.0, angles, 6.0)
        assert ours == pytest.approx(_pymunk_rays(g, x, y, angles, 6.0), abs=1e-6)


def test_rays_along_grid_lines_and_from_a_blocked_cell() -> None:
    g = GridMap(np.array([[0, 0, 1], [0, 0, 0]], bool))
    assert cast_rays(g.occupancy, 1.0, 0.5, 1.5, 0.0, np.array([0.0]), 5.0)[0] == pytest.approx(1.5)
    assert cast_rays(g.occupancy, 1.0, 0.5, 1.5, 0.0, np.array([np.pi / 2]), 5.0)[0] == pytest.approx(0.5)
    assert cast_rays(g.occupancy, 1.0, 2.5, 1.5, 0.0, np.array([0.0]), 5.0)[0] == 0.0
    assert cast_rays(g.occupancy, 1.0, 0.5, 0.5, 0.0, np.array([0.0]), 1.0)[0] == 1.0  # capped at the range


def _sampled_clearance(occ: np.ndarray, x: float, y: float, th: float, length: float, width: float) -> float:
    """Brute force: distance from points densely sampled on the rectangle's outline to sampled obstacle edges."""
    h, w = occ.shape
    corners = footprint_corners(x, y, th, length, width)
    t = np.linspace(0, 1, 200)[:, None]
    outline = np.concatenate([corners[k] + t * (corners[(k + 1) % 4] - corners[k]) for k in range(4)])
    best = min(outline[:, 0].min(), w - outline[:, 0].max(), outline[:, 1].min(), h - outline[:, 1].max())
    for r, c in zip(*np.nonzero(occ), strict=True):
        x0, y0 = c, h - 1 - r
        dx = np.maximum(0, np.maximum(x0 - outline[:, 0], outline[:, 0] - x0 - 1))
        dy = np.maximum(0, np.maximum(y0 - outline[:, 1], outline[:, 1] - y0 - 1))
        best = min(best, float(np.hypot(dx, dy).min()))
    return max(0.0, best)


def test_footprint_clearance_matches_brute_force() -> None:
    g = default_map()
    rng = np.random.default_rng(2)
    free = g.free_cells()
    for _ in range(30):
        r, c = free[rng.integers(len(free))]
        x, y = g.centre((r, c)) + rng.uniform(-0.3, 0.3, 2)
        th = rng.uniform(-np.pi, np.pi)
        ours = footprint_clearance(g.occupancy, 1.0, x, y, th, 0.6, 0.4)
        assert ours == pytest.approx(_sampled_clearance(g.occupancy, x, y, th, 0.6, 0.4), abs=0.01)
    # overlapping an obstacle square: 0
    assert footprint_clearance(g.occupancy, 1.0, *g.centre((0, 4)), 0.0, 1.5, 0.4) == 0.0


def test_a_world_pickled_in_contact_does_not_count_a_new_collision() -> None:
    world, agv = one_agv(GridMap(np.zeros((3, 4), bool)), pose=(2.0, 1.5, 0.0))
    drive(world, agv, 1.0, 0.0, 150)
    assert agv.contacts.in_contact and agv.contacts.collisions == 1
    clone = pickle.loads(pickle.dumps(world))
    twin = clone.vehicles[0]
    drive(clone, twin, 1.0, 0.0, 10)
    assert twin.contacts.in_contact and twin.contacts.collisions == 1
    assert twin.contacts.contact_time > agv.contacts.contact_time
