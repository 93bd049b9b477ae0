"""Evaluation specs: a planner (``NAME[:key=value...]``) or a driver kind (``PREFIX:ARG[:key=value...]``).

A planner's options are typed and checked by its config when the spec is parsed, so a sweep with
``aco-improved:ants=abc`` or ``astar:corner_cutting=flase`` stops before its first run.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from agv_aco.planners import planner_info, planner_names
from agv_aco.specs import parse_options
from envs.eval.drivers import driver_factory, driver_kinds
from envs.local import LocalConfig, split_local


@dataclass(frozen=True)
class EvalSpec:
    """A parsed spec: a planner (``kind="planner"``, typed options) or a driver kind (``kind="driver"``, text options)."""

    text: str
    kind: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)
    arg: str = ""
    local: LocalConfig | None = None  # a planner spec's local planner (local=..., replan=..., dwa_*, window_*)


_OPTION = re.compile(r"^[A-Za-z_]\w*=")


def parse_eval_spec(spec: str) -> EvalSpec:
    """Parse and check ``NAME[:key=value...]`` or ``PREFIX:ARG[:key=value...]``; errors name the spec."""
    if not isinstance(spec, str):
        raise ValueError(f"a spec must be text NAME[:key=value...], got {spec!r}")
    text = spec.strip()
    name, *rest = text.split(":")
    if not name:
        raise ValueError(f"bad spec {spec!r}: expected NAME[:key=value...] or PREFIX:ARG[:key=value...]")
    if name in planner_names():
        info = planner_info(name)
        try:
            texts, local = split_local(parse_options(rest))
            opts = info.parse(texts)
            info.configure(opts)
        except ValueError as exc:
            raise ValueError(f"bad spec {spec!r}: {exc}") from None
        return EvalSpec(text, "planner", name, opts, local=local if local is not None and local.active else None)
    if driver_factory(name) is not None:
        n_arg = 0
        while n_arg < len(rest) and not _OPTION.match(rest[n_arg]):
            n_arg += 1
        arg = ":".join(rest[:n_arg])
        try:
            opts = parse_options(rest[n_arg:])
        except ValueError as exc:
            raise ValueError(f"bad spec {spec!r}: {exc}") from None
        return EvalSpec(text, "driver", name, opts, arg)
    kinds = sorted(driver_kinds())
    raise ValueError(f"bad spec {spec!r}: unknown planner or driver kind {name!r}; planners: "
                     f"{', '.join(planner_names())}; driver kinds: {', '.join(kinds) or 'none registered'}")


def check_specs(specs: list[str]) -> list[EvalSpec]:
    """Parse every spec (errors name the bad one) and refuse duplicates and an empty list."""
    parsed = [parse_eval_spec(s) for s in specs]
    texts = [p.text for p in parsed]
    dup = sorted({t for t in texts if texts.count(t) > 1})
    if dup:
        raise ValueError(f"spec {dup[0]!r} is given twice")
    if not parsed:
        raise ValueError("no planner spec given")
    return parsed
