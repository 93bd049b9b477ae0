"""The one episode loop: reset, act until the episode ends (or a stop rule fires), return how it ended.

The tracker's :func:`envs.tracking.drive`, the evaluation's rollout and the RL evaluation all drive
through :func:`run_episode`, so an episode means the same thing everywhere.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym


@dataclass
class Episode:
    """How an episode ended: the last info, the flags of the last step, whether ``stop`` ended it, and its steps."""

    info: dict[str, Any]
    terminated: bool
    truncated: bool
    stopped: bool
    steps: int


def run_episode(env: gym.Env, act: Callable[[Any], Any], *, seed: int | None = None, options: dict | None = None,
                on_reset: Callable[[], None] | None = None, stop: Callable[[dict[str, Any]], bool] | None = None) -> Episode:
    """Reset ``env`` (``seed``, ``options``), call ``on_reset``, then step with ``act(obs)`` until it ends.

    ``stop(info)`` is called with the reset info and after every step that did not end the episode;
    when it returns True the episode is cut there (``stopped``), e.g. a run that makes no progress.
    """
    obs, info = env.reset(seed=seed, options=options)
    if on_reset is not None:
        on_reset()
    if stop is not None:
        stop(info)
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(act(obs))
        steps += 1
        if terminated or truncated:
            return Episode(info, bool(terminated), bool(truncated), False, steps)
        if stop is not None and stop(info):
            return Episode(info, False, False, True, steps)
