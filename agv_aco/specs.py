"""Planner specs on the command line: ``NAME`` or ``NAME:key=value[:key=value...]``."""

from __future__ import annotations

from typing import Any


def parse_value(text: str) -> Any:
    """``true``/``false`` -> bool, ints and floats as numbers, ``none`` -> None, else the string."""
    low = text.strip().lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("none", "null"):
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def parse_options(items: list[str]) -> dict[str, Any]:
    """``["ants=80", "corner_cutting=true"]`` -> ``{"ants": 80, "corner_cutting": True}``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"expected an option as key=value, got {item!r}")
        out[key.strip()] = parse_value(value)
    return out


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"aco-improved:ants=80:iterations=100"`` -> ``("aco-improved", {"ants": 80, "iterations": 100})``."""
    name, *rest = spec.strip().split(":")
    if not name:
        raise ValueError(f"expected a planner spec NAME[:key=value...], got {spec!r}")
    return name, parse_options(rest)


def split_specs(text: str) -> list[str]:
    """Comma-separated specs -> list (``"astar,aco-basic:ants=20"``)."""
    return [s.strip() for s in text.split(",") if s.strip()]
