"""Sweep the evaporation rate rho (missing from the paper's Table 1) over 0.1..0.5 for basic and improved ACO.

Usage: python scripts/sweep_rho.py [--seeds 30] [--maps 20] [--out results/sweep_rho]
Prints a Markdown table of mean best length, gap to A*, stable iteration per rho on the default map
and the mean gap over random 20x20 maps; the chosen default is in agv_aco.planners.aco.DEFAULT_RHO.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agv_aco import experiments as X
from agv_aco.maps import default_map, default_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--maps", type=int, default=20)
    ap.add_argument("--rhos", default="0.1,0.2,0.3,0.4,0.5")
    ap.add_argument("--out", default="results/sweep_rho")
    args = ap.parse_args()
    grid = default_map()
    start, goal = default_task(grid)
    X.warm_up(grid, start, goal)
    rows = X.sweep_rho(grid, start, goal, [float(r) for r in args.rhos.split(",")], args.seeds,
                       maps=X.random_maps(args.maps), progress=True)
    cols = ["planner", "rho", "length_mean", "length_std", "gap_pct", "optimal_runs", "iterations_to_stable_mean",
            "stuck_total_mean", "maps_gap_pct", "maps_stable_mean"]
    print(X.to_markdown(rows, cols))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    X.write_csv(rows, out / "sweep_rho.csv")
    (out / "sweep_rho.json").write_text(json.dumps(rows, indent=1, default=str))


if __name__ == "__main__":
    main()
