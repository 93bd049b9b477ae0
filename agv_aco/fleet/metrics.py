"""Fleet metrics: sum of costs, sum of loss (LaCAM's), makespan and their lower bounds from the goal distances."""

from __future__ import annotations

from typing import Any

import numpy as np

from agv_aco.core.grid import Cell
from agv_aco.fleet.distances import goal_distances
from agv_aco.fleet.instance import FleetInstance
from agv_aco.fleet.result import FleetResult


def sum_of_costs(paths: list[list[Cell]]) -> int:
    """Sum over agents of the time of arrival for good at the goal (``len(path) - 1``)."""
    return int(sum(len(p) - 1 for p in paths))


def makespan(paths: list[list[Cell]]) -> int:
    """The latest time any agent arrives at its goal for good."""
    return int(max((len(p) - 1 for p in paths), default=0))


def sum_of_loss(paths: list[list[Cell]], goals: tuple[Cell, ...] | list[Cell]) -> int:
    """Count of (agent, step) actions that are not "stay at the goal": waits on the goal are free (LaCAM's metric)."""
    total = 0
    for p, g in zip(paths, goals, strict=True):
        total += sum(1 for a, b in zip(p[:-1], p[1:], strict=True) if not (tuple(a) == tuple(g) and tuple(b) == tuple(g)))
    return int(total)


def lower_bounds(instance: FleetInstance) -> tuple[int, int]:
    """(sum of costs, makespan) lower bounds: the sum and the max of each agent's start-to-goal distance.

    They bound the sum of loss and sum of costs alike: no agent can arrive before its distance."""
    d = goal_distances(instance)
    w = instance.grid.width
    starts = np.array([r * w + c for r, c in instance.starts], dtype=np.int64)
    dist = d[np.arange(instance.n_agents), starts].astype(np.int64)
    return int(dist.sum()), int(dist.max())


def summarize(instance: FleetInstance, result: FleetResult) -> dict[str, Any]:
    """The metrics of a result (None where unsuccessful) with their lower bounds and ratios."""
    soc_lb, mk_lb = lower_bounds(instance)
    out: dict[str, Any] = {"agents": instance.n_agents, "sum_of_costs_lb": soc_lb, "makespan_lb": mk_lb,
                           "sum_of_costs": None, "sum_of_loss": None, "makespan": None, "loss_ratio": None}
    if result.success:
        soc, sol, mk = sum_of_costs(result.paths), sum_of_loss(result.paths, instance.goals), makespan(result.paths)
        out.update(sum_of_costs=soc, sum_of_loss=sol, makespan=mk,
                   loss_ratio=sol / soc_lb if soc_lb else 1.0)
    return out
