"""Spec text of the command line: ``NAME`` or ``NAME:key=value[:key=value...]`` and ``KEY=VALUE`` options.

These functions only split text; the values stay strings until their owner types them by its own
rules (a planner by its config, the simulator by its env config), so ``corner_cutting=flase`` is
refused by the option it was meant for instead of being guessed into a truthy string.
"""

from __future__ import annotations


def parse_options(items: list[str], what: str = "an option") -> dict[str, str]:
    """``["ants=80", "corner_cutting=true"]`` -> ``{"ants": "80", "corner_cutting": "true"}``; repeats are refused."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"expected {what} as key=value, got {item!r}")
        if key in out:
            raise ValueError(f"option {key} is given twice")
        out[key] = value.strip()
    return out


def parse_spec(spec: str) -> tuple[str, dict[str, str]]:
    """``"aco-improved:ants=80:iterations=100"`` -> ``("aco-improved", {"ants": "80", "iterations": "100"})``."""
    name, *rest = spec.strip().split(":")
    if not name:
        raise ValueError(f"expected a planner spec NAME[:key=value...], got {spec!r}")
    try:
        return name, parse_options(rest)
    except ValueError as exc:
        raise ValueError(f"bad spec {spec!r}: {exc}") from None


def split_specs(text: str) -> list[str]:
    """Comma-separated specs -> list (``"astar,aco-basic:ants=20"``)."""
    return [s.strip() for s in text.split(",") if s.strip()]
