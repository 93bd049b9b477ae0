"""Run A* (or Dijkstra) on every row of the MovingAI scenario files: match rate and median query time.

    python scripts/bench_astar.py [--planner astar] [--limit N] [--bench-dir ../shared/benchmarks]

By default on the committed subset in tests/data (3 MovingAI 32x32 maps, 221 rows: runs in a fresh clone);
the documented figures (12 files, 21,717 rows, the 512x512 maps) need ``--bench-dir ../shared/benchmarks``.

Times are per query after a warm-up query on the same map (the move matrix is built once per map
and cached), median over the rows; the ratio column compares with Dijkstra run in the same process.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from script_paths import add_bench_dir, bench_folder

from agv_aco.experiments.movingai import run_scenarios
from agv_aco.maps import load_map, read_scenarios, scenario_map_path
from agv_aco.planners import plan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bench_dir(ap)
    ap.add_argument("--planner", default="astar")
    ap.add_argument("--limit", type=int, default=None, help="rows per file (default: all)")
    ap.add_argument("--baseline", default="dijkstra", help="planner timed on a sample for the ratio ('' for none)")
    args = ap.parse_args()
    scen_dir = bench_folder(args.bench_dir, "movingai/scen")
    print(f"scenario files of {scen_dir}")
    print(f"{'scenario file':34s} {'size':>9s} {'rows':>6s} {'skip':>5s} {'match':>8s} {'median ms':>10s} "
          f"{'p90 ms':>8s} {'vs ' + args.baseline:>12s}")
    all_ok = True
    for scen in sorted(scen_dir.glob("*.scen")):
        grid = load_map(scenario_map_path(scen))
        n = len(read_scenarios(scen))
        rows = list(range(n if args.limit is None else min(n, args.limit)))
        first = read_scenarios(scen)[0]
        plan(grid, first.start, first.goal, planner=args.planner)  # warm-up: compile + move matrix
        t0 = time.perf_counter()
        runs = run_scenarios(scen, rows, planner=args.planner)
        wall = time.perf_counter() - t0
        done = [r for r in runs if r.skipped is None]
        matched = sum(r.match for r in done)
        times = sorted(r.time_s * 1000 for r in done)
        med = statistics.median(times)
        p90 = times[int(0.9 * (len(times) - 1))]
        ratio = ""
        if args.baseline:
            sample = rows[:: max(1, len(rows) // 50)]
            base = [r.time_s * 1000 for r in run_scenarios(scen, sample, planner=args.baseline) if r.skipped is None]
            ours = [r.time_s * 1000 for r in runs if r.row in set(sample) and r.skipped is None]
            ratio = f"{statistics.median(ours) / statistics.median(base):.2f}x"
        all_ok &= matched == len(done)
        print(f"{scen.name:34s} {grid.height:>4d}x{grid.width:<4d} {len(runs):6d} {len(runs) - len(done):5d} "
              f"{matched / len(done):8.2%} {med:10.3f} {p90:8.3f} {ratio:>12s}   ({wall:.1f} s)")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
