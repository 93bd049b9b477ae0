"""Fast rendering: the cached static layer gives the same pixels as the full redraw and as frames saved before it."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.env import AGVGridEnv
from envs.render import draw_scene
from envs.tracking import PurePursuit

#: frames drawn by the env before the static layer was cached (saved from the old code on these states)
REFERENCE = Path(__file__).parent / "data" / "render_reference.npz"


def _reference_frame(u: AGVGridEnv) -> np.ndarray:
    rays = u._last_obs[u.obs_slices["rays"]].astype(np.float64)
    return draw_scene(u.grid, u.start, u.goal_xy, u.path_xy if u.path is not None else None, u.waypoint_index,
                      u.n_waypoints, u.trajectory, u.pose, rays, u.vehicle.angles,
                      (u.spec_agv.length, u.spec_agv.width), u.render_cell_px)


@pytest.mark.parametrize(("px", "steps"), [(24, 150), (12, 330), (5, 60)])
def test_frames_equal_the_frames_of_the_old_drawing(px: int, steps: int) -> None:
    ref = np.load(REFERENCE)
    env = gym.make("AGVGrid-v0", render_mode="rgb_array", render_cell_px=px)
    tracker = PurePursuit.from_env(env)
    obs, _ = env.reset(seed=0)
    tracker.reset()
    if px == 5:
        assert np.array_equal(env.render(), ref["px5_reset"])
    for k in range(steps):
        obs, *_ = env.step(tracker(obs))
        if k % 37 == 0:  # frames taken now and then: the trace is added in pieces
            env.render()
    frame = env.render()
    assert np.array_equal(frame, ref[f"px{px}_step{steps}"])
    assert np.array_equal(frame, _reference_frame(env.unwrapped))


def test_goal_only_random_map_frame_equals_the_old_one() -> None:
    ref = np.load(REFERENCE)
    env = gym.make("AGVGridRandom-v0", render_mode="rgb_array", render_cell_px=8)
    env.reset(seed=3)
    for _ in range(40):
        env.step(np.array([0.8, 0.5], np.float32))
    assert np.array_equal(env.render(), ref["random_px8_seed3_step40"])


def test_static_layer_is_redrawn_per_episode_and_frames_are_fresh_arrays() -> None:
    env = AGVGridEnv(map={"size": 12, "density": 0.2}, render_mode="rgb_array", render_cell_px=6)
    env.reset(seed=1)
    a = env.render()
    b = env.render()
    assert a is not b and np.array_equal(a, b)
    a[:] = 0  # a caller may keep or change a frame
    assert env.render().any()
    env.reset(seed=2)  # a new map: the cached layer must not leak into it
    assert np.array_equal(env.render(), _reference_frame(env))
    for _ in range(20):
        env.step(np.array([1.0, 0.4]))
    assert np.array_equal(env.render(), _reference_frame(env))


def test_a_frame_costs_at_most_20_steps() -> None:
    env = AGVGridEnv(render_mode="rgb_array")
    tracker = PurePursuit.from_env(env)
    obs, _ = env.reset(seed=0)
    tracker.reset()
    for _ in range(200):
        obs, *_ = env.step(tracker(obs))
    env.render()
    clone = AGVGridEnv(render_mode="rgb_array")
    clone.reset(seed=0)

    def best(fn, n: int) -> float:  # best of 5 medians-ish: robust to a loaded machine
        out = []
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(n):
                fn()
            out.append((time.perf_counter() - t) / n)
        return min(out)

    action = np.array([0.5, 0.1])

    def step() -> None:
        _, _, term, trunc, _ = clone.step(action)
        if term or trunc:
            clone.reset()

    ratio = best(env.render, 40) / best(step, 400)
    assert ratio <= 20, f"one frame costs {ratio:.1f} env steps"


def test_human_mode_warns_without_a_display(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        AGVGridEnv(render_mode="human")
    assert any("no display" in str(w.message) for w in caught)
    monkeypatch.setenv("DISPLAY", ":0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        AGVGridEnv(render_mode="human")
    assert not any("no display" in str(w.message) for w in caught)
