"""Goal-conditioned observations and HER, the safe-RL cost and reward breakdown, Gymnasium metadata, domain randomisation."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from agv_aco import GridMap
from envs.env import REWARD_TERMS, AGVGridEnv


# --- obs_mode="goal" -------------------------------------------------------------------------------
def test_goal_mode_spaces_checkers_and_vectorised_reward() -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = AGVGridEnv(obs_mode="goal")
    space = env.observation_space
    assert set(space.spaces) == {"observation", "achieved_goal", "desired_goal"}
    assert space["observation"].shape == (2 + 2 + env.n_rays,) and space["achieved_goal"].shape == (2,)
    check_env(env)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(AGVGridEnv(obs_mode="goal"))
    obs, _ = env.reset(seed=0)
    assert np.allclose(obs["achieved_goal"], env.pose[:2]) and np.allclose(obs["desired_goal"], env.grid.centre(env.goal))
    obs, r, *_, info = env.step(np.zeros(2, np.float32))
    assert r == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == -1.0
    a = np.zeros((4, 3, 2))
    d = np.zeros((4, 3, 2))
    d[0, 0] = (0.1, 0.0)
    d[1, 1] = (5.0, 5.0)
    out = env.compute_reward(a, d, [info] * 12)
    assert out.shape == (4, 3) and out[0, 0] == 0.0 and out[1, 1] == -1.0 and out.sum() == -1.0
    assert not hasattr(AGVGridEnv(), "compute_reward")  # flat/dict envs are no goal envs to checkers


def test_goal_mode_reaches_the_goal_with_zero_reward() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((1, 6), bool)), start=(0, 0), goal=(0, 3), obs_mode="goal")
    env.reset(seed=0)
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        if term:
            break
    assert term and info["is_success"] and r == 0.0


def test_sac_with_her_learns_a_few_hundred_steps() -> None:
    import torch
    from stable_baselines3 import SAC, HerReplayBuffer

    torch.set_num_threads(1)
    env = gym.make("AGVGrid-v0", obs_mode="goal", time_limit=5.0)
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
                learning_starts=100, batch_size=32, buffer_size=2000, policy_kwargs={"net_arch": [32, 32]},
                train_freq=4, gradient_steps=1, seed=0, verbose=0)
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300 and model.replay_buffer.size() > 0


# --- cost and reward breakdown ---------------------------------------------------------------------
def test_cost_and_reward_terms_when_driving_into_a_wall() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((3, 6), bool)), start=(1, 1), goal=(1, 5), planner=None)
    _, info = env.reset(seed=0)
    assert info["cost"] == 0.0 and set(info["rewards"]) == set(REWARD_TERMS)
    costs, total = [], 0.0
    for _ in range(40):  # backwards (west) into the wall
        _, r, term, trunc, info = env.step(np.array([-1.0, 0.0]))
        costs.append(info["cost"])
        assert r == pytest.approx(sum(info["rewards"].values()), abs=1e-12)
        total += info["cost"]
    assert info["collisions"] == 1 and costs[0] == 0.0
    first = next(i for i, c in enumerate(costs) if c > 0)
    assert costs[first] >= 1.0  # a new collision
    assert all(0.0 < c <= env.step_dt + 1e-9 for c in costs[first + 1:])  # seconds in contact
    assert total == pytest.approx(1 + info["contact_time_s"])


def test_cost_is_zero_on_a_clean_drive() -> None:
    from envs.tracking import PurePursuit

    env = gym.make("AGVGrid-v0")
    tracker = PurePursuit.from_env(env)
    obs, _ = env.reset(seed=0)
    tracker.reset()
    for _ in range(200):
        obs, r, term, trunc, info = env.step(tracker(obs))
        assert info["cost"] == 0.0 and info["rewards"]["collision"] == 0.0


# --- metadata --------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", sorted(envs.ENV_IDS))
def test_registered_max_episode_steps_matches_the_time_limit(env_id: str) -> None:
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps == 1000
    assert env.unwrapped.metadata["render_fps"] == pytest.approx(10.0)


def test_time_limit_ends_on_the_same_step_as_the_wrapper() -> None:
    env = gym.make("AGVGrid-v0", time_limit=1.0, max_episode_steps=10)
    env.reset(seed=0)
    for k in range(10):
        *_, term, trunc, _ = env.step(np.zeros(2, np.float32))
        assert trunc == (k == 9) and not term


def test_render_fps_follows_the_step_per_instance() -> None:
    env = AGVGridEnv(physics_dt=0.01, frame_skip=4)
    assert env.metadata["render_fps"] == pytest.approx(25.0) and AGVGridEnv.metadata["render_fps"] == 10
    assert env.max_episode_steps == 2500


def test_longer_time_limit_through_make_warns_about_the_outer_time_limit() -> None:
    env = gym.make("AGVGrid-v0", time_limit=200.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env.reset(seed=0)
    assert any("max_episode_steps=2000" in str(w.message) for w in caught)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym.make("AGVGrid-v0").reset(seed=0)
    assert not any("max_episode_steps" in str(w.message) for w in caught)


# --- domain randomisation --------------------------------------------------------------------------
def test_domain_randomisation_is_seeded_and_per_episode() -> None:
    rz = {"footprint": (0.8, 1.1), "mass": (10.0, 30.0), "traction": (0.5, 1.5), "start_noise": (0.1, 0.3)}
    env = AGVGridEnv(randomize=rz)
    specs = []
    for seed in (0, 1, 0):
        env.reset(seed=seed)
        specs.append(env.spec_agv)
        assert env.vehicle.spec is env.spec_agv
    assert specs[0] == specs[2] != specs[1]
    s = specs[0]
    assert 0.6 * 0.8 <= s.length <= 0.6 * 1.1 and math.isclose(s.length / 0.6, s.width / 0.4)
    assert 10 <= s.mass <= 30 and 0.5 <= s.traction <= 1.5
    assert env.pose[:2] != env.grid.centre(env.start)  # start noise
    env.reset(seed=0, options={"randomize": {}})  # off for one episode
    assert env.spec_agv == AGVGridEnv().spec_agv and env.pose[:2] == env.grid.centre(env.start)
    env.reset(seed=0, options={"randomize": {"mass": (50.0, 50.0)}})
    assert env.spec_agv.mass == 50.0


def test_bad_randomisation_is_refused_naming_it() -> None:
    with pytest.raises(ValueError, match="randomize"):
        AGVGridEnv(randomize={"colour": (1, 2)})
    with pytest.raises(ValueError, match="low <= high"):
        AGVGridEnv(randomize={"mass": (3.0, 1.0)})
    with pytest.raises(ValueError, match="tunnel"):
        AGVGridEnv(randomize={"footprint": (0.05, 1.0)})
    with pytest.raises(ValueError, match="start_noise"):
        AGVGridEnv(randomize={"start_noise": (0.6, 0.0)})
    env = AGVGridEnv()
    with pytest.raises(ValueError, match=r"options\['randomize'\]"):
        env.reset(options={"randomize": {"traction": (-1.0, 1.0)}})
    from envs.config import EnvConfig

    assert EnvConfig.parse({"randomize": "mass:10..30,footprint:0.9..1.1"}) == {
        "randomize": {"mass": (10.0, 30.0), "footprint": (0.9, 1.1)}}


def test_default_episodes_draw_nothing_from_np_random() -> None:
    from gymnasium.utils import seeding

    env = AGVGridEnv()  # fixed map, corner task, A*, no noise, no randomisation: nothing to draw
    env.reset(seed=0)
    assert env.np_random.bit_generator.state == seeding.np_random(0)[0].bit_generator.state


@pytest.mark.parametrize(("achieved", "desired", "words"), [
    (None, (1.0, 2.0), r"shapes \(\) and \(2,\)"),
    ((np.nan, 1.0), (1.0, 1.0), "got a NaN, an infinity or None"),
    ((None, 1.0), (1.0, 1.0), "got a NaN, an infinity or None"),
    ((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), r"shapes \(3,\) and \(3,\)"),
    ((1.0, 2.0, 3.0, 4.0), (1.0, 2.0, 3.0, 4.0), r"shapes \(4,\) and \(4,\)"),
    (np.zeros((3, 2)), np.zeros((2, 2)), r"shapes \(3, 2\) and \(2, 2\)"),
    ("xy", (1.0, 2.0), "of shape"),
])
def test_compute_reward_refuses_goals_it_cannot_score(achieved, desired, words) -> None:
    """Issue 20 item 18: a NaN or None scored as reached and any last axis was taken; now a ValueError naming the shapes."""
    env = AGVGridEnv(obs_mode="goal", planner=None)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=words):
        env.compute_reward(achieved, desired, {})
    assert env.compute_reward(np.zeros((3, 2)), np.array([0.1, 0.0]), [{}] * 3).tolist() == [0.0, 0.0, 0.0]
