"""Driver kinds: learned policies and other non-planner drivers behind ``PREFIX:ARG[:key=value...]`` specs.

A driver kind is registered explicitly by the package that provides it (the RL package registers
``ppo``; the CLI calls that before a sweep)::

    register_driver_kind(prefix: str, factory: Callable[[str, dict[str, str]], Driver]) -> None

``factory(arg, options)`` gets ``ARG`` (everything between the prefix and the first ``key=value``
part; it may itself contain ``:``) and the options as text (the factory types and checks them), and
returns a driver with

* ``needs_plan: bool``: whether the env needs waypoints from a planner;
* ``planner: str`` (optional, default ``"astar"``): the planner spec that makes them;
* ``env_kwargs: dict`` (optional, default ``{}``): env arguments the driver requires (e.g.
  ``{"obs_mode": "dict"}``); they override the sweep's own env arguments;
* ``bind(env)`` (optional): called once after the env is built, before the first reset;
* ``reset()``: called at the start of the episode;
* ``act(obs) -> action``: a normalised ``[speed, yaw_rate]`` action for ``env.step``.

Factories must be module-level functions (picklable by reference) so that sweep worker processes can
use them; :func:`driver_kinds` returns the registry, and the sweep hands it to its workers.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any, Protocol

from agv_aco.planners import planner_names


class Driver(Protocol):
    """What a driver-kind factory returns (``planner``, ``env_kwargs`` and ``bind`` are optional)."""

    needs_plan: bool

    def reset(self) -> None: ...

    def act(self, obs: Any) -> Any: ...


DriverFactory = Callable[[str, dict[str, str]], Driver]
_DRIVER_KINDS: dict[str, DriverFactory] = {}


def register_driver_kind(prefix: str, factory: DriverFactory) -> None:
    """Register ``factory(arg, options) -> driver`` for specs ``PREFIX:ARG[:key=value...]`` (replaces a prefix)."""
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z][\w.-]*", prefix):
        raise ValueError(f"a driver kind prefix must be a name like 'ppo', got {prefix!r}")
    if prefix in planner_names():
        raise ValueError(f"driver kind prefix {prefix!r} is already a planner name")
    _DRIVER_KINDS[prefix] = factory


def driver_kinds() -> dict[str, DriverFactory]:
    """A copy of the registry: prefix -> factory."""
    return dict(_DRIVER_KINDS)


def driver_factory(prefix: str) -> DriverFactory | None:
    """The factory registered for ``prefix``, or None."""
    return _DRIVER_KINDS.get(prefix)
