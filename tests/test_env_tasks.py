"""Task sampling in the env: 'corners' and 'random' starts and goals, reset(options={"task": ...}), scenarios, errors."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from agv_aco import GridMap, default_map
from agv_aco.maps import corner_task, corners_or_nearest, load_map, random_partner, random_task, read_scenarios
from agv_aco.maps.tasks import check_task
from envs.env import AGVGridEnv

ROOT = Path(__file__).resolve().parents[1]
MAPS = sorted((ROOT / "maps").glob("*.map"))
SCEN = ROOT / "tests" / "data" / "movingai" / "scen" / "room-32-32-4-random-1.scen"
ROOM = ROOT / "tests" / "data" / "movingai" / "maps" / "room-32-32-4.map"


def _walled() -> GridMap:
    """5x6: the top-left corner cell blocked, an isolated free cell at (4, 0)."""
    occ = np.zeros((5, 6), bool)
    occ[0, 0] = True
    occ[3, 0] = occ[4, 1] = occ[3, 1] = True
    return GridMap(occ, 1.0, "walled")


# --- the planning core -----------------------------------------------------------------------------
@pytest.mark.parametrize("path", MAPS, ids=lambda p: p.stem)
def test_core_tasks_match_evaluates_cases(path: Path) -> None:
    from envs.eval import cases

    g = load_map(path)
    assert corner_task(g) == cases.corner_task(g)
    for seed in range(10):
        assert random_task(g, seed) == cases.random_task(g, seed)
    # a Generator is drawn from: the same stream as the seed it was made from
    assert random_task(g, np.random.default_rng(3)) == random_task(g, 3)


def test_random_task_is_far_apart_connected_and_checked() -> None:
    g = default_map()
    for seed in range(20):
        s, e = random_task(g, seed)
        check_task(g, s, e)
        assert np.hypot(s[0] - e[0], s[1] - e[1]) >= 0.4 * np.hypot(*g.shape)
    cell = random_partner(g, (0, 0), 5)
    check_task(g, (0, 0), cell)
    with pytest.raises(ValueError, match="rng_or_seed"):
        random_task(g, -1)
    with pytest.raises(ValueError, match=r"start \(4, 0\) and goal \(0, 5\) are not connected"):
        check_task(_walled(), (4, 0), (0, 5))


def test_corners_keep_the_corner_cells_when_they_work() -> None:
    g = default_map()
    assert corners_or_nearest(g) == ((0, 0), (19, 19)) == corner_task(g)
    assert corners_or_nearest(_walled()) == corner_task(_walled()) == ((0, 1), (4, 5))


# --- the env ---------------------------------------------------------------------------------------
def test_default_task_is_unchanged_corner_to_corner() -> None:
    env = gym.make("AGVGrid-v0")
    env.reset(seed=0)
    assert (env.unwrapped.start, env.unwrapped.goal) == ((0, 0), (19, 19))
    assert AGVGridEnv().config.start == "corners"


def test_random_start_and_goal_differ_by_seed_and_repeat_with_it() -> None:
    env = gym.make("AGVGrid-v0", start="random", goal="random")
    tasks = set()
    for seed in range(6):
        env.reset(seed=seed)
        u = env.unwrapped
        tasks.add((u.start, u.goal))
        assert u.path[0] == u.start and u.path[-1] == u.goal
        assert np.hypot(u.start[0] - u.goal[0], u.start[1] - u.goal[1]) >= 0.4 * np.hypot(20, 20)
    assert len(tasks) >= 5
    env.reset(seed=2)
    first = (env.unwrapped.start, env.unwrapped.goal)
    env.reset(seed=2)
    assert (env.unwrapped.start, env.unwrapped.goal) == first
    env.reset()  # an unseeded reset draws a new task from np_random
    one_fixed = gym.make("AGVGrid-v0", start=(0, 0), goal="random")
    one_fixed.reset(seed=0)
    assert one_fixed.unwrapped.start == (0, 0) and one_fixed.unwrapped.goal != (0, 0)


def test_random_tasks_on_random_maps() -> None:
    env = gym.make("AGVGridRandom-v0", start="random", goal="random")
    for seed in range(3):
        env.reset(seed=seed)
        u = env.unwrapped
        check_task(u.grid, u.start, u.goal)


def test_corridor_map_works_with_the_default_start() -> None:
    env = gym.make("AGVGrid-v0", map=str(ROOT / "maps" / "corridor-5x30.map"))
    env.reset(seed=0)
    g = env.unwrapped.grid
    assert not g.is_free((0, 0)) and (env.unwrapped.start, env.unwrapped.goal) == corner_task(g)
    env.step(np.zeros(2, np.float32))


def test_blocked_corner_map_picks_the_nearest_free_cells() -> None:
    env = AGVGridEnv(map=_walled())
    env.reset(seed=0)
    assert (env.start, env.goal) == ((0, 1), (4, 5))


def test_reset_task_option() -> None:
    env = AGVGridEnv()
    env.reset(seed=0, options={"task": ((0, 0), (10, 9))})
    assert (env.start, env.goal) == ((0, 0), (10, 9)) and env.path[-1] == (10, 9)
    env.reset(seed=0, options={"task": "random"})
    assert (env.start, env.goal) != ((0, 0), (19, 19))
    env.reset(seed=0)  # options last one episode only
    assert (env.start, env.goal) == ((0, 0), (19, 19))
    with pytest.raises(ValueError, match="either 'task' or 'start'"):
        env.reset(options={"task": "random", "start": (0, 0)})
    with pytest.raises(ValueError, match=r"options\['task'\]"):
        env.reset(options={"task": "anywhere"})


@pytest.mark.parametrize("planner", ["astar", None])
def test_unreachable_task_in_reset_options_names_the_cells(planner) -> None:
    env = AGVGridEnv(map=_walled(), planner=planner)
    with pytest.raises(ValueError, match=r"start \(4, 0\) and goal \(2, 5\) are not connected"):
        env.reset(seed=0, options={"task": ((4, 0), (2, 5))})
    with pytest.raises(ValueError, match=r"\(0, 0\) is on an obstacle"):
        env.reset(seed=0, options={"start": (0, 0)})


def test_vector_env_reports_the_failing_workers_message() -> None:
    from gymnasium.vector import AsyncVectorEnv

    venv = AsyncVectorEnv([lambda: AGVGridEnv(map=_walled()) for _ in range(2)])
    try:  # gymnasium logs the worker's traceback as warnings: expected here, so caught and checked, not printed
        with pytest.warns(UserWarning, match="ERROR: (Received the following error from Worker|Traceback|Raising)"), \
                pytest.raises(ValueError, match=r"start \(4, 0\) and goal \(2, 5\) are not connected"):
            venv.reset(seed=0, options={"task": ((4, 0), (2, 5))})
    finally:
        venv.close(terminate=True)


def test_task_words_on_the_command_line_and_bad_words() -> None:
    from envs.config import EnvConfig

    assert EnvConfig.parse({"start": "random", "goal": "corners"}) == {"start": "random", "goal": "corners"}
    assert EnvConfig.parse({"start": "2,3"}) == {"start": (2, 3)}
    with pytest.raises(ValueError, match="start"):
        AGVGridEnv(start="middle")
    with pytest.raises(ValueError, match="waypoints"):
        AGVGridEnv(start="random", waypoints=[(0, 0), (0, 1)])


# --- scenarios -------------------------------------------------------------------------------------
def test_scenario_list_cycles_and_restarts_on_a_seed() -> None:
    tasks = [((0, 0), (19, 19)), ((0, 0), (10, 9)), ((19, 19), (0, 0))]
    env = AGVGridEnv(scenarios=tasks)
    seen = []
    env.reset(seed=0)
    seen.append((env.start, env.goal))
    for _ in range(3):
        env.reset()
        seen.append((env.start, env.goal))
    assert seen == [*tasks, tasks[0]]
    env.reset(seed=5)
    assert (env.start, env.goal) == tasks[0]
    env.reset(options={"task": ((0, 0), (5, 5))})  # options win over the scenarios
    assert (env.start, env.goal) == ((0, 0), (5, 5))


def test_scenario_file_samples_its_tasks() -> None:
    rows = read_scenarios(SCEN)
    env = AGVGridEnv(map=str(ROOM), scenarios=str(SCEN), scenario_order="sample", planner=None)
    tasks = {(sc.start, sc.goal) for sc in rows}
    seen = set()
    for seed in range(8):
        env.reset(seed=seed)
        assert (env.start, env.goal) in tasks
        seen.add((env.start, env.goal))
    assert len(seen) > 1
    with pytest.raises(ValueError, match="32x32 map"):
        AGVGridEnv(scenarios=str(SCEN))  # the default 20x20 map
    with pytest.raises(ValueError, match=r"scenarios\[0\] start"):
        AGVGridEnv(scenarios=[((0, 5), (19, 19))])
    with pytest.raises(ValueError, match=r"scenarios\[1\]"):
        AGVGridEnv(scenarios=[((0, 0), (19, 19)), (0, 0)])


def test_unconnected_scenario_is_an_error_naming_it() -> None:
    env = AGVGridEnv(map=_walled(), scenarios=[((0, 1), (4, 5)), ((4, 0), (0, 5))])
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"scenarios\[1\]: start \(4, 0\)"):
        env.reset()


ONE_FREE = GridMap(np.array([[0, 1, 1], [1, 1, 1]], bool), name="onefree")


@pytest.mark.parametrize("grid", [ONE_FREE, GridMap(np.zeros((1, 1), bool), name="1x1")], ids=["one-free", "1x1"])
def test_drawn_tasks_on_a_map_with_one_free_cell_are_refused(grid: GridMap) -> None:
    """Issue 20 item 19: a drawn task with start == goal would score as an instant success; every drawer refuses it."""
    for draw in (lambda: random_task(grid, 0), lambda: random_partner(grid, (0, 0), 0), lambda: corner_task(grid),
                 lambda: corners_or_nearest(grid)):
        with pytest.raises(ValueError, match=f"map {grid.name} .* has 1 free cell.*, so every task would start on its goal"):
            draw()
    for kwargs in ({"start": "random", "goal": "random"}, {"start": "random", "goal": (0, 0)}, {"goal": "random"}, {}):
        with pytest.raises(ValueError, match="so every task would start on its goal"):
            AGVGridEnv(map=grid, planner=None, footprint=(0.3, 0.2), **kwargs)
    env = AGVGridEnv(map=grid, start=(0, 0), goal=(0, 0), planner=None, footprint=(0.3, 0.2))  # given cells: as asked
    assert env.reset(seed=0)[1]["pose"][:2] == grid.centre((0, 0))
    with pytest.raises(ValueError, match="so every task would start on its goal"):
        env.reset(seed=0, options={"task": "random"})


def test_corner_task_never_gives_one_cell_twice() -> None:
    # a region whose one cell (1, 2) is nearest both corners: the goal becomes the region's farthest cell
    g = GridMap(np.array([[1, 1, 1, 1, 1], [1, 1, 0, 1, 1], [1, 1, 0, 1, 1], [1, 1, 0, 1, 1]], bool))
    start, goal = corner_task(g)
    assert start != goal and {start, goal} <= {(1, 2), (2, 2), (3, 2)}
