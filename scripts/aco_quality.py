"""Quality of the ACO planners against the A* optimum: default map, random 20x20 maps, MovingAI 32x32 and arena.

    python scripts/aco_quality.py [--seeds 30] [--maps 20] [--scen-rows 10] [--scen-seeds 5] [--out results/quality]

1. default 20x20 map, 30 seeds, M = 50, NC_max = 50: mean best length of improved (and basic) ACO vs A*
   under the same rules (target: improved within 1 %).
2. the same over ``--maps`` random 20x20 maps (density 0.3): per-map mean gap, then mean and max over maps.
3. MovingAI maze-32-32-2, random-32-32-20, room-32-32-4 (32x32) and arena (49x49): the ``--scen-rows``
   longest scenarios of each, ``--scen-seeds`` seeds each, gap to the published optimal length, for several
   iteration budgets and settings (defaults, with backtracking, and a maze-tuned setting).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from script_paths import add_bench_dir

from agv_aco.experiments.protocols import BASELINES, ablation, aggregate, multi_map, warm_up
from agv_aco.experiments.tables import to_markdown, write_csv
from agv_aco.maps import default_map, default_task, load_map, random_maps, read_scenarios, scenario_map_path
from agv_aco.plain import jsonable
from agv_aco.planners import plan

SCEN = ["maze-32-32-2-random-1.scen", "random-32-32-20-random-1.scen", "room-32-32-4-random-1.scen", "arena.map.scen"]
#: the random maps of ``--maps``: 20x20, density 0.3, seeds 1000.. (the seeds the documented numbers used)
MAPS_SIZE, MAPS_DENSITY, MAPS_SEED = 20, 0.3, 1000
SETTINGS = {
    "improved defaults": {},
    "improved + backtrack": {"backtrack": True},
    "improved + backtrack, beta 1, no tau bounds": {"backtrack": True, "beta": 1.0, "tau_min": None, "tau_max": None},
}


def movingai(bench: Path, rows: int, seeds: int, budgets: list[int]) -> list[dict]:
    """Gap to the published optimum on the longest scenarios of each MovingAI file, per setting and budget."""
    out = []
    for name in SCEN:
        scen = bench / "movingai" / "scen" / name
        grid = load_map(scenario_map_path(scen))
        chosen = sorted(read_scenarios(scen), key=lambda r: -r.optimal_length)[:rows]
        for label, opts in SETTINGS.items():
            for it in budgets:
                gaps, fails, t0, opt_ok = [], 0, time.perf_counter(), 0
                for sc in chosen:
                    opt_ok += abs(plan(grid, sc.start, sc.goal).length - sc.optimal_length) < 1e-4
                    for seed in range(seeds):
                        r = plan(grid, sc.start, sc.goal, planner="aco-improved", seed=seed, iterations=it, **opts)
                        if r.success:
                            gaps.append(100 * (r.length / sc.optimal_length - 1))
                        else:
                            fails += 1
                runs = len(chosen) * seeds
                out.append({"map": grid.name, "size": f"{grid.height}x{grid.width}", "setting": label, "iterations": it,
                            "scenarios": len(chosen), "astar_matches": opt_ok,
                            "optimal_mean": float(np.mean([s.optimal_length for s in chosen])), "runs": runs,
                            "gap_pct_mean": float(np.mean(gaps)) if gaps else float("nan"),
                            "gap_pct_median": float(np.median(gaps)) if gaps else float("nan"),
                            "optimal_runs": float(np.mean(np.array(gaps) < 1e-3)) if gaps else 0.0,  # scen lengths are rounded
                            "failures": fails, "ms_per_run": 1000 * (time.perf_counter() - t0) / runs})
                print(to_markdown([out[-1]]).splitlines()[-1], flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--maps", type=int, default=20)
    ap.add_argument("--scen-rows", type=int, default=10)
    ap.add_argument("--scen-seeds", type=int, default=5)
    ap.add_argument("--budgets", default="50,200,500")
    add_bench_dir(ap)
    ap.add_argument("--out", default="results/quality")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    grid = default_map()
    s, e = default_task(grid)
    warm_up(grid, s, e)
    report: dict = {}
    rows = ablation(grid, s, e, args.seeds, variants=BASELINES)
    cols = ["variant", "length_mean", "length_std", "astar", "gap_pct", "optimal_runs", "turns_mean"]
    print(f"## default map, {args.seeds} seeds, M = 50, NC_max = 50\n" + to_markdown(rows, cols))
    report["default"] = rows
    mm = multi_map(random_maps(args.maps, MAPS_SIZE, MAPS_DENSITY, seed=MAPS_SEED), args.seeds, progress=True)
    agg = aggregate(mm)
    print(f"\n## {args.maps} random 20x20 maps, {args.seeds} seeds each\n" +
          to_markdown(agg, ["planner", "maps", "gap_pct", "gap_pct_max", "optimal_runs", "iterations_to_stable_mean"]))
    report["random_maps"] = agg
    write_csv(mm, out / "random_maps.csv")
    bench = Path(args.bench_dir)
    if (bench / "movingai").is_dir():
        print(f"\n## MovingAI: {args.scen_rows} longest scenarios per map, {args.scen_seeds} seeds, M = 50")
        cols = ["map", "size", "setting", "iterations", "scenarios", "astar_matches", "optimal_mean", "runs",
                "gap_pct_mean", "gap_pct_median", "optimal_runs", "failures", "ms_per_run"]
        print(to_markdown([dict.fromkeys(cols, "")], cols).splitlines()[0])
        mv = movingai(bench, args.scen_rows, args.scen_seeds, [int(b) for b in args.budgets.split(",")])
        report["movingai"] = mv
        write_csv(mv, out / "movingai.csv")
        (out / "movingai.md").write_text(to_markdown(mv, cols) + "\n")
    (out / "quality.json").write_text(json.dumps(jsonable(report), indent=1))


if __name__ == "__main__":
    main()
