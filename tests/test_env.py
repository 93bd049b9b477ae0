"""AGVGridEnv: checkers for every registered id, seeding, reset options, arguments, vector envs, pickling."""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from agv_aco import GridMap, default_map, planner_names
from envs import ENV_IDS, AGVGridEnv, default_config

#: every registered id served by this package (including any registered elsewhere with our entry point)
IDS = sorted(set(ENV_IDS) | {k for k, spec in gym.registry.items() if str(spec.entry_point).startswith("envs.")})
INFO_KEYS = {"is_success", "collisions", "contact_time_s", "min_clearance", "mean_clearance", "distance_travelled",
             "waypoint_index", "turns", "pose", "clearance", "in_contact", "velocity", "time_s", "path_length"}


@pytest.mark.parametrize("obs_mode", ["flat", "dict"])
@pytest.mark.parametrize("env_id", IDS)
def test_checkers_pass(env_id: str, obs_mode: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, obs_mode=obs_mode, render_mode="rgb_array")
    check_env(env.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3 warnings mean the env may not train well
        sb3_check_env(env.unwrapped)
    env.close()


def test_module_prefixed_id_works_in_a_fresh_interpreter() -> None:
    import subprocess
    import sys

    code = "import gymnasium as gym; env = gym.make('envs:AGVGrid-v0'); print(env.reset(seed=0)[0].shape)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/")
    assert out.returncode == 0 and "(32,)" in out.stdout, out.stderr


def test_registration_is_idempotent_and_module_ids_work() -> None:
    envs.register_envs()
    import importlib

    importlib.reload(envs)
    assert all(i in gym.registry for i in IDS)
    env = gym.make("envs:AGVGrid-v0")
    assert isinstance(env.unwrapped, AGVGridEnv)


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_and_info(env_id: str) -> None:
    env = gym.make(env_id)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    assert INFO_KEYS <= set(info)
    obs, r, term, trunc, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert INFO_KEYS <= set(info) and isinstance(r, float)
    x, y, th = info["pose"]
    u = env.unwrapped
    assert 0 < x < u.grid.width * u.grid.cell_size and 0 < y < u.grid.height * u.grid.cell_size
    assert info["distance_travelled"] > 0


def _rollout(env: gym.Env, seed: int, n: int = 40) -> tuple[np.ndarray, list[np.ndarray]]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, *_ = env.step(env.action_space.sample())
        out.append(obs)
    return env.unwrapped.grid.occupancy.copy(), out


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode(env_id: str) -> None:
    a_map, a = _rollout(gym.make(env_id), 7)
    b_map, b = _rollout(gym.make(env_id), 7)
    assert np.array_equal(a_map, b_map)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_different_seeds_differ_on_random_maps() -> None:
    env = gym.make("AGVGridRandom-v0")
    maps = [_rollout(env, s, 5)[0] for s in range(4)]
    assert len({m.tobytes() for m in maps}) == 4
    env.reset(seed=1)
    again = env.unwrapped.grid.occupancy.copy()
    env.reset()  # no seed: the next map from the same generator
    assert not np.array_equal(again, env.unwrapped.grid.occupancy)


def test_different_seeds_differ_with_start_noise() -> None:
    env = gym.make("AGVGrid-v0", init_noise=(0.1, 0.3))
    poses = {env.reset(seed=s)[1]["pose"] for s in range(3)}
    assert len(poses) == 3


def test_reset_options_set_map_start_goal_waypoints() -> None:
    env = gym.make("AGVGrid-v0")
    open_map = GridMap(np.zeros((6, 8), bool), name="open")
    obs, info = env.reset(seed=0, options={"map": open_map, "start": (5, 0), "goal": (0, 7)})
    u = env.unwrapped
    assert u.grid is open_map and u.start == (5, 0) and u.goal == (0, 7)
    assert u.path[0] == (5, 0) and u.path[-1] == (0, 7)
    assert info["pose"][:2] == pytest.approx(open_map.centre((5, 0)))
    path = [(5, 0), (5, 1), (5, 2), (4, 3)]
    env.reset(options={"map": open_map, "waypoints": path})
    assert u.path == path and u.goal == (4, 3) and info["path_length"] > 0
    env2 = AGVGridEnv(map=open_map, waypoints=path)
    env2.reset(options={"map": GridMap(np.zeros((4, 4), bool))})  # the configured path is not reused
    assert env2.path[0] == (0, 0) and env2.path[-1] == (3, 3)
    env.reset()  # back to the configured default map
    assert u.grid.name == "default-20x20"
    with pytest.raises(ValueError, match="goal"):
        env.reset(options={"goal": (0, 5)})  # an obstacle cell of the default map
    with pytest.raises(ValueError, match="waypoints\\[1\\]"):
        env.reset(options={"map": GridMap(np.eye(3, dtype=bool)[::-1]), "waypoints": [(0, 0), (0, 2)], "goal": (0, 1)})
    with pytest.raises(ValueError, match="unknown"):
        env.reset(options={"maps": open_map})


def test_goal_only_and_fixed_waypoints() -> None:
    env = gym.make("AGVGridGoal-v0")
    obs, info = env.reset(seed=0)
    sl = env.unwrapped.obs_slices
    assert np.allclose(obs[sl["waypoints"]].reshape(-1, 2), obs[sl["goal"]])
    assert info["n_waypoints"] == 0
    path = [(0, 0), (0, 1), (0, 2)]
    env = gym.make("AGVGrid-v0", map=GridMap(np.zeros((3, 3), bool)), waypoints=path)
    env.reset(seed=0)
    assert env.unwrapped.path == path and env.unwrapped.goal == (0, 2)


def test_map_file_and_random_map_settings(tmp_path) -> None:
    from agv_aco import save_map

    p = tmp_path / "m.map"
    save_map(default_map(), p)
    env = gym.make("AGVGrid-v0", map=str(p))
    env.reset(seed=0)
    assert np.array_equal(env.unwrapped.grid.occupancy, default_map().occupancy)
    env = gym.make("AGVGrid-v0", map={"size": (8, 12), "density": 0.1})
    env.reset(seed=0)
    assert env.unwrapped.grid.shape == (8, 12) and env.unwrapped.goal == (7, 11)


def test_time_limit_truncates_and_step_after_end_raises() -> None:
    env = AGVGridEnv(time_limit=1.0)
    env.reset(seed=0)
    for k in range(10):
        _, _, term, trunc, _ = env.step(np.zeros(2))
        assert not term and trunc == (k == 9)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_terminate_on_collision_and_penalty() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((3, 6), bool)), start=(1, 1), goal=(1, 5), waypoints=None, planner=None,
                     terminate_on_collision=True)
    env.reset(seed=0, options={"goal": (1, 5)})
    # face the goal (east); drive backwards into the west wall
    total, term = 0.0, False
    for _ in range(50):
        _, r, term, trunc, info = env.step(np.array([-1.0, 0.0]))
        total += r
        if term:
            break
    assert term and info["collisions"] == 1 and not info["is_success"] and total < -5


def test_reward_progress_is_positive_when_driving_along_the_path() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((1, 10), bool)), start=(0, 0), goal=(0, 9))
    env.reset(seed=0)
    rewards = [env.step(np.array([1.0, 0.0]))[1] for _ in range(10)]
    assert sum(rewards) > 0.5


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"n_rays": 0}, "n_rays"), ({"ray_range": -1.0}, "ray_range"), ({"footprint": (0.6,)}, "footprint"),
    ({"footprint": (0.0, 0.4)}, "footprint\\[0\\]"), ({"max_speed": 0}, "max_speed"), ({"frame_skip": 0}, "frame_skip"),
    ({"physics_dt": 0.0}, "physics_dt"), ({"max_speed": 10.0, "physics_dt": 0.05}, "tunnel"),
    ({"obs_mode": "image"}, "obs_mode"), ({"planner": "nope"}, "planner"), ({"reward_weights": {"speed": 1}}, "reward_weights"),
    ({"start": (0, 5)}, "start"), ({"goal": (50, 50)}, "goal"), ({"map": {"density": 1.5}}, "density"),
    ({"map": 3}, "map"), ({"render_mode": "ascii"}, "render_mode"), ({"time_limit": 0}, "time_limit"),
    ({"mass": float("nan")}, "mass"), ({"init_noise": (0.1, 4.0)}, "init_noise\\[1\\]"),
    ({"waypoints": [(0, 0), (0, 5)]}, "waypoints\\[1\\]"), ({"n_waypoints": 0}, "n_waypoints"),
])
def test_bad_arguments_raise_naming_the_parameter(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AGVGridEnv(**kwargs)


def test_unknown_argument_is_a_type_error() -> None:
    with pytest.raises(ValueError, match="colour"):
        AGVGridEnv(colour="red")
    assert set(default_config()) >= {"map", "planner", "footprint", "n_rays", "frame_skip", "reward_weights"}


def test_bad_action_raises() -> None:
    env = AGVGridEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(3))


def test_rgb_array_frame_shows_the_map() -> None:
    env = gym.make("AGVGrid-v0", render_mode="rgb_array", render_cell_px=10)
    env.reset(seed=0)
    env.step(np.array([0.5, 0.2]))
    frame = env.render()
    g = env.unwrapped.grid
    assert frame.shape == (g.height * 10, g.width * 10, 3) and frame.dtype == np.uint8
    # the centre pixel of every cell far from the AGV and path is dark exactly where the map is blocked
    centres = frame[5::10, 5::10].astype(int).sum(axis=2)
    path_cells = set(env.unwrapped.path)
    for r in range(g.height):
        for c in range(g.width):
            if (r, c) in path_cells or (r < 3 and c < 3):
                continue
            assert (centres[r, c] < 300) == bool(g.occupancy[r, c]), (r, c)
    assert (frame == (220, 40, 40)).all(axis=2).sum() > 5  # the AGV is drawn


def test_human_render_draws_each_step_into_one_figure(monkeypatch) -> None:
    """Human mode draws on reset and every step (Gymnasium's rule) the frame rgb_array would return, in one figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pauses: list[float] = []
    monkeypatch.setattr(plt, "pause", pauses.append)
    before = set(plt.get_fignums())
    human = gym.make("AGVGrid-v0", render_mode="human").unwrapped
    twin = gym.make("AGVGrid-v0", render_mode="rgb_array").unwrapped
    human.reset(seed=0)
    twin.reset(seed=0)
    new = set(plt.get_fignums()) - before
    assert len(new) == 1 and len(pauses) == 1  # one window, drawn once by reset
    fig = plt.figure(new.pop())

    def shown() -> np.ndarray:
        (image,) = [im for ax in fig.axes for im in ax.get_images()]
        return np.array(image.get_array())

    first = shown()
    assert np.array_equal(first, twin.render())
    for _ in range(5):
        human.step(np.array([1.0, 0.0]))
        twin.step(np.array([1.0, 0.0]))
    assert set(plt.get_fignums()) - before == {fig.number} and len(pauses) == 6  # the same figure, once per step
    assert np.array_equal(shown(), twin.render()) and not np.array_equal(shown(), first)  # the AGV moved on screen
    assert human.render() is None
    human.close()
    assert set(plt.get_fignums()) == before  # close() closes the window
    twin.close()


def test_make_vec_and_sb3_make_vec_env() -> None:
    from stable_baselines3.common.env_util import make_vec_env

    venv = gym.make_vec("AGVGrid-v0", num_envs=2)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, *venv.single_observation_space.shape)
    obs, r, term, trunc, _ = venv.step(np.zeros((2, 2), np.float32))
    assert r.shape == (2,)
    venv.close()
    sb3 = make_vec_env("AGVGridRandom-v0", n_envs=2, seed=0)
    obs = sb3.reset()
    obs, r, done, infos = sb3.step(np.zeros((2, 2), np.float32))
    assert obs.shape == (2, 32) and "is_success" in infos[0]
    sb3.close()


@pytest.mark.parametrize("planner", planner_names())
def test_every_planner_plans_on_reset_reproducibly(planner: str) -> None:
    env = AGVGridEnv(planner=planner)
    _, info = env.reset(seed=0)
    path = list(env.path)
    assert path[0] == env.start and path[-1] == env.goal and info["n_waypoints"] == len(path)
    env.reset(seed=0)
    assert env.path == path


def test_async_vector_env_pickles_the_env_factory() -> None:
    venv = gym.make_vec("AGVGridRandom-v0", num_envs=2, vectorization_mode="async")
    obs, infos = venv.reset(seed=[1, 2])
    assert obs.shape == (2, 32) and not np.array_equal(obs[0], obs[1])
    venv.step(np.zeros((2, 2), np.float32))
    venv.close()


def test_pickle_and_deepcopy() -> None:
    env = gym.make("AGVGridRandom-v0", render_mode="rgb_array")
    env.reset(seed=5)
    for _ in range(5):
        env.step(np.array([1.0, 0.3]))
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert clone.unwrapped.pose == pytest.approx(env.unwrapped.pose)
        clone.step(np.array([1.0, 0.0]))
        assert clone.render().shape == env.render().shape
    a = [env.reset(seed=9)[0]] + [env.step(np.array([0.7, -0.2]))[0] for _ in range(5)]
    fresh = pickle.loads(pickle.dumps(env))
    b = [fresh.reset(seed=9)[0]] + [fresh.step(np.array([0.7, -0.2]))[0] for _ in range(5)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize(("obs_mode", "policy"), [("flat", "MlpPolicy"), ("dict", "MultiInputPolicy")])
def test_sb3_ppo_trains_on_it(obs_mode: str, policy: str) -> None:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env("AGVGridRandom-v0", n_envs=2, seed=0, env_kwargs={"obs_mode": obs_mode})
    model = PPO(policy, venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 2)
    venv.close()


def test_observation_content_in_the_body_frame() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((1, 10), bool)), start=(0, 0), goal=(0, 9), n_rays=4, n_waypoints=3,
                     obs_distance_clip=8.0)
    obs, info = env.reset(seed=0)
    sl = env.obs_slices
    assert info["pose"] == pytest.approx((0.5, 0.5, 0.0))
    assert obs[sl["goal"]] == pytest.approx([8.0, 0.0])  # 9 m ahead, clipped to 8 m, direction kept
    assert obs[sl["waypoints"]] == pytest.approx([1, 0, 2, 0, 3, 0])
    assert obs[sl["velocity"]] == pytest.approx([0, 0]) and obs[sl["heading"]] == pytest.approx([1, 0])
    assert obs[sl["rays"]] == pytest.approx([5.0, 0.5, 0.5, 0.5])  # ahead (capped), left, behind, right
    env = AGVGridEnv(map=GridMap(np.zeros((1, 10), bool)), start=(0, 9), goal=(0, 0), obs_mode="dict", n_waypoints=2)
    obs, _ = env.reset(seed=0)  # facing west now: the goal is still straight ahead
    assert obs["goal"] == pytest.approx([9.0, 0.0]) and obs["waypoints"] == pytest.approx([1, 0, 2, 0])
    assert obs["heading"] == pytest.approx([-1, 0], abs=1e-6)
