"""The ablation alone: each improvement on basic ACO, all together, all but one; same seeds; Markdown to stdout.

    python scripts/ablation.py [--seeds 30] [--maps 0] [--out results/ablation]

With ``--maps N`` each ablation row is also run over N random 20x20 maps (mean gap to A* over maps).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agv_aco.experiments.protocols import ABLATION, ablation, aggregate, multi_map
from agv_aco.experiments.tables import to_markdown, write_csv
from agv_aco.maps import default_map, default_task, random_maps
from agv_aco.plain import jsonable

#: the random maps of ``--maps``: 20x20, density 0.3, seeds 1000.. (the seeds the documented numbers used)
MAPS_SIZE, MAPS_DENSITY, MAPS_SEED = 20, 0.3, 1000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--maps", type=int, default=0)
    ap.add_argument("--out", default="results/ablation")
    args = ap.parse_args()
    grid = default_map()
    s, e = default_task(grid)
    rows = ablation(grid, s, e, args.seeds, progress=True)
    if args.maps:
        maps = random_maps(args.maps, MAPS_SIZE, MAPS_DENSITY, seed=MAPS_SEED)
        for row, (planner, opts) in zip(rows, ABLATION.values(), strict=True):
            agg = aggregate(multi_map(maps, args.seeds, planners=[planner], **opts))[0]
            row["maps_gap_pct"], row["maps_stuck_mean"] = agg["gap_pct"], agg["stuck_total_mean"]
            row["maps_stable_mean"] = agg["iterations_to_stable_mean"]
    cols = ["variant", "length_mean", "length_std", "astar", "gap_pct", "optimal_runs", "turns_mean",
            "iterations_to_stable_mean", "stuck_total_mean"] + (["maps_gap_pct", "maps_stable_mean", "maps_stuck_mean"]
                                                               if args.maps else [])
    print(to_markdown(rows, cols))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "ablation.csv")
    (out / "ablation.json").write_text(json.dumps(jsonable(rows), indent=1))


if __name__ == "__main__":
    main()
