"""MovingAI scenario runs: does a planner reproduce the published optimal lengths, and how fast."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from agv_aco.maps.io import load_map
from agv_aco.maps.scenarios import Scenario, read_scenarios, scenario_map_path
from agv_aco.planners import plan


@dataclass(frozen=True)
class ScenarioRun:
    """One scenario row planned: the printed optimum, ours, whether they match, the query time."""

    scen: str
    row: int
    optimal_length: float
    length: float
    match: bool
    time_s: float
    skipped: str | None = None


def run_scenarios(scen_path: str | os.PathLike, rows: list[int] | None = None, planner: str = "astar",
                  maps_dir: str | os.PathLike | None = None, **options) -> list[ScenarioRun]:
    """Plan the chosen rows (all by default) of a .scen file and compare with its optimal lengths.

    Rows whose start or goal is blocked are skipped (nighthaven's terrain rows), not failed.
    """
    scens: list[Scenario] = read_scenarios(scen_path)
    grid = load_map(scenario_map_path(scen_path, maps_dir))
    out = []
    for i in rows if rows is not None else range(len(scens)):
        sc = scens[i]
        name = Path(scen_path).name
        if not (grid.is_free(sc.start) and grid.is_free(sc.goal)):
            out.append(ScenarioRun(name, i, sc.optimal_length, float("nan"), False, 0.0, "start or goal blocked"))
            continue
        res = plan(grid, sc.start, sc.goal, planner=planner, **options)
        match = res.success and abs(res.length - sc.optimal_length) <= sc.tolerance
        out.append(ScenarioRun(name, i, sc.optimal_length, res.length, match, res.stats["time_s"]))
    return out
