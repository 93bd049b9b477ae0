"""Memory and work estimates of a fleet run, checked before anything is allocated (as the ACO's check_resources)."""

from __future__ import annotations

from agv_aco.fleet.instance import FleetInstance

MB = 2**20
#: PIBT recurses once per pushed agent: more agents than this could overflow the native stack
MAX_PIBT_AGENTS = 20_000


def distance_bytes(instance: FleetInstance) -> int:
    """Bytes of the (K, H*W) int32 goal-distance table."""
    return 4 * instance.n_agents * instance.grid.n_cells


def check_budget(solver: str, instance: FleetInstance, parts: dict[str, float], max_memory_mb: float, max_work: float,
                 hint: str) -> None:
    """Refuse a run whose estimated memory (``parts``: name -> bytes, the distances added here) or distance-table work
    (K backward searches over H*W cells) is above its limit, naming the estimate, the limit option and ``hint``."""
    k, n = instance.n_agents, instance.grid.n_cells
    size = f"{k:,} agents on a {instance.grid.height}x{instance.grid.width} map ({n:,} cells)"
    if solver in ("pibt", "lacam") and k > MAX_PIBT_AGENTS:
        raise ValueError(f"{solver} with {size}: at most {MAX_PIBT_AGENTS:,} agents (PIBT's recursion depth)")
    work = float(k) * n
    if work > max_work:
        raise ValueError(f"{solver} with {size} needs {work:.3g} cell visits for its goal distances, above the limit "
                         f"option max_work={max_work:.3g}; use at most {int(max_work // n):,} agents (or raise max_work)")
    parts = {"goal distances": distance_bytes(instance), **parts}
    total = sum(parts.values()) / MB
    if total > max_memory_mb:
        detail = ", ".join(f"{name} {b / MB:,.1f} MB" for name, b in parts.items())
        raise ValueError(f"{solver} with {size} needs about {total:,.1f} MB ({detail}), above the limit option "
                         f"max_memory_mb={max_memory_mb:g}; {hint} (or raise max_memory_mb)")
