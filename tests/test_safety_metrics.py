"""Safety metrics and driven-run bookkeeping of the env, each checked against a hand-made scene (issue 20's survivors).

Every test drives the public env (``AGVGridEnv`` reset/step/info, ``obstacle_positions``) on a small map whose
answer is worked out by hand in the docstring, so a mutation of the counter, the reward or the obstacle logic
changes an asserted number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv_aco import GridMap
from envs import AGVGridEnv
from envs.dynamic import DynamicObstaclesRule


def _open(h: int, w: int, cell: float = 1.0) -> GridMap:
    return GridMap(np.zeros((h, w), bool), cell_size=cell)


def _turn_to(env: AGVGridEnv, target: float, info: dict) -> dict:
    """Turn in place until the heading is within 0.02 rad of ``target``; return the last info."""
    for _ in range(200):
        err = math.remainder(target - info["pose"][2], math.tau)
        if abs(err) < 0.02 and abs(info["velocity"][1]) < 0.05:
            return info
        _, _, _, _, info = env.step([0.0, float(np.clip(2.0 * err, -1.0, 1.0))])
    raise AssertionError(f"could not turn to {target}")


def _drive(env: AGVGridEnv, metres: float, info: dict) -> dict:
    """Drive forward ``metres`` (by the distance travelled) then brake to a stop; return the last info."""
    goal = info["distance_travelled"] + metres
    for _ in range(400):
        if info["distance_travelled"] >= goal - 0.01:
            break
        _, _, _, _, info = env.step([0.3, 0.0])
    for _ in range(50):
        if abs(info["velocity"][0]) < 1e-3:
            break
        _, _, _, _, info = env.step([0.0, 0.0])
    return info


# --- collisions and clearance ---------------------------------------------------------------------
def test_driving_into_a_corner_touches_two_walls_but_is_one_collision():
    """A 3x3 open map, the AGV at the centre cell facing the bottom-left corner (first waypoint (2, 0)), full speed:
    it hits the corner with its front and touches the west and the south wall at once (two contact begins).
    One period of continuous contact is one collision: ``collisions == 1`` while it keeps pushing."""
    env = AGVGridEnv(map=_open(3, 3), waypoints=[(1, 1), (2, 0), (1, 0), (0, 0)], time_limit=10.0)
    _, info = env.reset(seed=0)
    assert info["pose"][2] == pytest.approx(-3 * math.pi / 4)
    contact_steps = 0
    penalty = []
    for _ in range(40):
        _, _, term, trunc, info = env.step([1.0, 0.0])
        contact_steps += info["in_contact"]
        penalty.append(info["rewards"]["collision"])
        assert not (term or trunc)
    # the collision weight (-10) is charged once, on the step the collision began; contact costs per second after
    assert sorted(penalty) == [-10.0] + [0.0] * 39
    x, y, _ = info["pose"]
    assert contact_steps > 20 and x < 0.4 and y < 0.4  # pushed into the corner for most of the run
    assert info["collisions"] == 1 and info["static_collisions"] == 1
    assert info["clearance"] == 0.0 and info["min_clearance"] == 0.0  # touching: no clearance


def test_the_time_cost_is_charged_per_env_step_not_per_physics_substep():
    """reward_weights time -0.1 per second; one env step is frame_skip (5) x physics_dt (0.02 s) = 0.1 s, so
    info["rewards"]["time"] = -0.1 * 0.1 = -0.01 on every step (per substep it would be -0.002)."""
    env = AGVGridEnv(map=_open(3, 8), start=(1, 1), goal=(1, 6), time_limit=10.0)
    _, info = env.reset(seed=0)
    t0 = info["time_s"]
    _, _, _, _, info = env.step([0.5, 0.0])
    assert info["time_s"] - t0 == pytest.approx(0.1)
    assert info["rewards"]["time"] == pytest.approx(-0.01)
    env2 = AGVGridEnv(map=_open(3, 8), start=(1, 1), goal=(1, 6), time_limit=10.0, frame_skip=2,
                      reward_weights={"time": -1.0})
    env2.reset(seed=0)
    _, _, _, _, info2 = env2.step([0.5, 0.0])
    assert info2["rewards"]["time"] == pytest.approx(-1.0 * 2 * 0.02)


def test_success_comes_at_goal_tolerance_from_the_goal_centre():
    """An open 3x4 map, start (1, 0), goal (1, 3), driving east at 0.2 m/s (0.02 m per 0.1 s step): the episode ends
    with is_success on the first step within goal_tolerance of the goal's centre (3.5, 1.5), so the distance then
    lies in (tolerance - 0.021, tolerance]."""
    env = AGVGridEnv(map=_open(3, 4), start=(1, 0), goal=(1, 3), time_limit=60.0)
    _, info = env.reset(seed=0)
    tol = env.unwrapped.goal_tolerance
    for _ in range(600):
        _, _, term, trunc, info = env.step([0.2, 0.0])
        if term or trunc:
            break
    x, y, _ = info["pose"]
    assert term and info["is_success"]
    assert tol - 0.021 < math.hypot(3.5 - x, 1.5 - y) <= tol


def test_driven_turns_need_a_leg_of_three_tenths_of_a_cell():
    """Cells of 0.5 m: the turn hysteresis is 0.3 cells = 0.15 m. Drive 0.5 m east, turn in place to 45 degrees,
    drive 0.25 m north-east, turn back to 0 and drive 0.5 m east: the 0.25 m leg is longer than 0.15 m, so the
    driven course turns twice (east -> north-east -> east). Measured in metres (0.3 m) the leg would not count."""
    env = AGVGridEnv(map=_open(12, 12, 0.5), waypoints=[(6, c) for c in range(1, 12)], time_limit=60.0)
    _, info = env.reset(seed=0)
    assert info["pose"][2] == pytest.approx(0.0)
    info = _drive(env, 0.5, info)
    info = _turn_to(env, math.pi / 4, info)
    info = _drive(env, 0.25, info)
    info = _turn_to(env, 0.0, info)
    info = _drive(env, 0.5, info)
    assert info["collisions"] == 0
    assert info["turns"] == 2


def test_start_heading_faces_the_first_waypoint_and_east_when_start_is_the_goal():
    """The AGV starts facing its first move: from (1, 1) to (0, 2) is north-east, atan2(1, 1) = pi / 4. With the
    start on the goal there is no move: it faces east, heading 0 (x axis of the paper's frame)."""
    env = AGVGridEnv(map=_open(3, 3), start=(1, 1), goal=(0, 2))
    _, info = env.reset(seed=0)
    assert info["pose"][2] == pytest.approx(math.pi / 4)
    env = AGVGridEnv(map=_open(3, 3), start=(1, 1), goal=(1, 1))
    _, info = env.reset(seed=0)
    assert info["pose"] == (1.5, 1.5, 0.0)


def test_clearance_finds_an_obstacle_two_rings_away():
    """A 3x8 map, one blocked cell (1, 4); the AGV (0.6 x 0.4 m) at the centre of (1, 2), (2.5, 1.5), facing east.
    Its front is at x = 2.8, the box's west face at x = 4: 1.2 m. The walls: north and south 1.5 - 0.2 = 1.3 m,
    west 2.5 - 0.3 = 2.2 m. So the clearance is 1.2, found in the second ring of cells around the AGV's cell."""
    occ = np.zeros((3, 8), bool)
    occ[1, 4] = True
    env = AGVGridEnv(map=GridMap(occ), waypoints=[(1, 2), (1, 3), (0, 3)])
    _, info = env.reset(seed=0)
    assert info["pose"] == (2.5, 1.5, 0.0)
    assert info["clearance"] == pytest.approx(1.2)
    assert info["min_clearance"] == pytest.approx(1.2)


# --- moving obstacles -----------------------------------------------------------------------------
def test_moving_obstacles_differ_between_seeds_and_repeat_with_one():
    """The obstacles' spawn cells and routes come from the env's seeded generator: two seeds give two scenes,
    one seed the same scene again (the same positions after 20 steps)."""
    env = AGVGridEnv(map=_open(12, 12), start=(0, 0), goal=(11, 11), dynamic_obstacles=4, time_limit=30.0)

    def scene(seed: int) -> np.ndarray:
        env.reset(seed=seed)
        first = env.obstacle_positions()
        for _ in range(20):
            env.step([0.0, 0.0])
        return np.concatenate([first, env.obstacle_positions()])

    a, b, a2 = scene(1), scene(2), scene(1)
    assert np.array_equal(a, a2)
    assert not np.allclose(a[:4], b[:4])


def _head_on(margin: float, reroute_after: float = 2.0) -> AGVGridEnv:
    """Two people (discs of 0.25 m) patrolling row 1 of a 5x12 map towards each other; the AGV parked in row 4."""
    routes = [[(1, c) for c in range(1, 11)], [(1, c) for c in range(10, 0, -1)]]
    return AGVGridEnv(map=_open(5, 12), start=(4, 0), goal=(4, 11), time_limit=60.0,
                      dynamic_obstacles={"routes": routes, "kinds": ["person"], "speed": (0.5, 0.5), "margin": margin,
                                         "reroute_after": reroute_after})


def test_moving_obstacles_keep_their_margin_from_each_other():
    """Head-on at 0.5 m/s each with margin 0.6 m: each obstacle pauses rather than come closer than the two radii
    plus the margin, 0.25 + 0.25 + 0.6 = 1.1 m (they start 9 m apart). Without the margin they would close to 0.5 m."""
    env = _head_on(0.6)
    env.reset(seed=0)
    closest = np.inf
    for _ in range(120):
        env.step([0.0, 0.0])
        p = env.obstacle_positions()
        closest = min(closest, float(np.hypot(*(p[0] - p[1]))))
    assert 1.1 - 1e-6 <= closest < 1.3  # they did meet, and stopped at the margin


def test_a_blocked_obstacle_turns_back_after_reroute_after_seconds():
    """Head-on as above with reroute_after = 1 s: once they meet, both stand still (speed 0) and turn back after
    1 s blocked. One env step is 0.1 s, so the longest run of still steps is about 10 (waiting 2 s would be 20)."""
    env = _head_on(0.3, reroute_after=1.0)
    env.reset(seed=0)
    still = run = 0
    for _ in range(200):
        env.step([0.0, 0.0])
        v = env.obstacle_velocities()
        if np.all(np.hypot(v[:, 0], v[:, 1]) < 1e-9):
            run += 1
            still = max(still, run)
        else:
            run = 0
    assert 9 <= still <= 11


def test_yield_to_agv_takes_true_or_false_and_refuses_a_typo():
    """yield_to_agv is a yes/no option: true/false (and yes/no, 1/0) pass, a misspelt "flase" is an error naming it."""
    rule = DynamicObstaclesRule()
    assert rule.parse("dynamic_obstacles", "count:2,yield_to_agv:false").yield_to_agv is False
    assert rule.parse("dynamic_obstacles", "count:2,yield_to_agv:TRUE").yield_to_agv is True
    with pytest.raises(ValueError, match="yield_to_agv.*flase"):
        rule.parse("dynamic_obstacles", "count:2,yield_to_agv:flase")
    with pytest.raises(ValueError, match="yield_to_agv"):
        AGVGridEnv(map=_open(8, 8), dynamic_obstacles={"count": 2, "yield_to_agv": "flase"})


def test_whenever_the_physics_reports_contact_the_footprint_geometry_touches():
    """The physics (pymunk contacts) and the sensors (footprint_clearance) agree: on random 12x12 maps of density
    0.3 driven by random commands, every step in static contact has a geometric clearance of 0. This is why
    forcing info["clearance"] to 0 in contact changes no number (issue 20's survivor S2, an equivalent mutation)."""
    from envs.sensors import footprint_clearance

    env = AGVGridEnv(map={"size": 12, "density": 0.3}, time_limit=20.0)
    rng = np.random.default_rng(0)
    contact = 0
    for ep in range(8):
        env.reset(seed=ep)
        g, a = env.grid, np.zeros(2)
        for k in range(150):
            if k % 10 == 0:
                a = np.array([1.0, rng.uniform(-1, 1)]) if rng.random() < 0.7 else rng.uniform(-1, 1, 2)
            _, _, term, trunc, info = env.step(a)
            if info["in_contact"]:
                contact += 1
                x, y, th = info["pose"]
                assert footprint_clearance(g.occupancy, g.cell_size, x, y, th, 0.6, 0.4) == 0.0
                assert info["clearance"] == 0.0
            if term or trunc:
                break
    assert contact > 100  # the random drive does hit things
