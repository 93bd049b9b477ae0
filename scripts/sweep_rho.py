"""Sweep the evaporation rate rho (missing from the paper's Table 1) over 0.1..0.5 for basic and improved ACO.

Usage: python scripts/sweep_rho.py [--seeds 30] [--maps 20] [--no-wide] [--out results/sweep_rho]
Prints a Markdown table of mean best length, gap to A*, stable iteration per rho on the default map
and the mean gap over random 20x20 maps; then (unless --no-wide) improved ACO's mean gap per rho on the
classic MATLAB ACO map (30 seeds) and on the 10 longest scenarios of the MovingAI random-32-32-20,
room-32-32-4 and arena maps (5 seeds each). The chosen default is agv_aco.planners.aco.config.DEFAULT_RHO.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from script_paths import SUBSET, add_bench_dir

from agv_aco.experiments.protocols import sweep_rho, warm_up
from agv_aco.experiments.tables import to_markdown, write_csv
from agv_aco.maps import default_map, default_task, load_map, random_maps, read_scenarios, scenario_map_path
from agv_aco.plain import jsonable
from agv_aco.planners import plan

BENCH = SUBSET  # --bench-dir
#: the random maps of ``--maps``: 20x20, density 0.3, seeds 1000.. (the seeds the documented numbers used)
MAPS_SIZE, MAPS_DENSITY, MAPS_SEED = 20, 0.3, 1000
WIDE_SCEN = ["random-32-32-20-random-1.scen", "room-32-32-4-random-1.scen", "arena.map.scen"]


def wide(rhos: list[float], seeds: int) -> list[dict]:
    """Improved ACO's mean gap (%) per rho on the classic ACO map and on MovingAI maps (if present)."""
    rows = []
    classic = BENCH / "classic-aco-20x20.map"
    if classic.is_file():
        g = load_map(classic)
        s, e = default_task(g)
        opt = plan(g, s, e).length
        rows.append({"map": "classic-aco-20x20", **{f"rho {r}": 100 * (np.mean(
            [plan(g, s, e, planner="aco-improved", seed=k, rho=r).length for k in range(seeds)]) / opt - 1) for r in rhos}})
    for name in WIDE_SCEN:
        scen = BENCH / "movingai" / "scen" / name
        if not scen.is_file():
            continue
        g = load_map(scenario_map_path(scen))
        chosen = sorted(read_scenarios(scen), key=lambda r: -r.optimal_length)[:10]
        rows.append({"map": g.name, **{f"rho {r}": float(np.mean(
            [100 * (plan(g, c.start, c.goal, planner="aco-improved", seed=k, rho=r).length / c.optimal_length - 1)
             for c in chosen for k in range(5)])) for r in rhos}})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--maps", type=int, default=20)
    ap.add_argument("--rhos", default="0.1,0.2,0.3,0.4,0.5")
    ap.add_argument("--no-wide", action="store_true", help="skip the classic and MovingAI maps")
    ap.add_argument("--out", default="results/sweep_rho")
    add_bench_dir(ap)
    args = ap.parse_args()
    global BENCH
    BENCH = Path(args.bench_dir)
    grid = default_map()
    start, goal = default_task(grid)
    warm_up(grid, start, goal)
    rows = sweep_rho(grid, start, goal, [float(r) for r in args.rhos.split(",")], args.seeds,
                       maps=random_maps(args.maps, MAPS_SIZE, MAPS_DENSITY, seed=MAPS_SEED), progress=True)
    cols = ["planner", "rho", "length_mean", "length_std", "gap_pct", "optimal_runs", "iterations_to_stable_mean",
            "stuck_total_mean", "maps_gap_pct", "maps_stable_mean"]
    print(to_markdown(rows, cols))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "sweep_rho.csv")
    (out / "sweep_rho.json").write_text(json.dumps(jsonable(rows), indent=1))
    if not args.no_wide:
        rhos = [float(r) for r in args.rhos.split(",")]
        wrows = wide(rhos, args.seeds)
        print("\nimproved ACO, mean gap to the optimum (%) per rho on other maps")
        print(to_markdown(wrows))
        write_csv(wrows, out / "sweep_rho_wide.csv")


if __name__ == "__main__":
    main()
