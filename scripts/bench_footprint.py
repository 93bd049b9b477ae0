"""Speed of footprint-aware planning against the point robot, in one process: medians and ratios.

    python scripts/bench_footprint.py [--rows 20] [--aco-maps 10] [--bench-dir ../shared/benchmarks]

* A* on the 512x512 MovingAI maps (``movingai/maps``, their ``.scen`` rows, the last ``--rows`` = the
  longest queries): point A* (forbidden grid) vs footprint-aware A* for each footprint, median query
  time with the footprint tables already cached (warm; the two planners alternate query by query), the
  ratio of the medians, and the one-off
  precompute time of the tables per map and footprint (numba kernels compiled before timing).
* Improved ACO (M = 50, NC_max = 50) on 20x20 maps with open patches at start and goal
  (``scripts/footprint_sweep.py``'s ``patch_map``): point vs footprint-aware, median run time and ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from footprint_sweep import patch_map  # noqa: E402
from script_paths import add_bench_dir, bench_folder  # noqa: E402

from agv_aco.core.footprint import Footprint, footprint_tables  # noqa: E402
from agv_aco.maps import load_map, read_scenarios, scenario_map_path  # noqa: E402
from agv_aco.planners import plan, warm_up  # noqa: E402
from envs.vehicle import BODY_SIZE  # noqa: E402

FOOTPRINTS = (BODY_SIZE, (1.0, 0.7))  # the simulator's default body and a larger one


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bench_dir(ap)
    ap.add_argument("--rows", type=int, default=20)
    ap.add_argument("--aco-maps", type=int, default=10)
    args = ap.parse_args()
    root = bench_folder(args.bench_dir)
    for fp in FOOTPRINTS:
        warm_up("astar", footprint=fp)
        warm_up("aco-improved", footprint=fp)
    warm_up("astar")
    warm_up("aco-improved")
    print(f"{'map':22s} {'footprint':>9s} {'queries':>7s} {'point ms':>9s} {'fp ms':>8s} {'ratio':>6s} "
          f"{'precompute s':>12s} {'fp ok':>6s}")
    ratios = []
    scens = sorted((root / "scen").glob("*.scen"))
    grids = {s: load_map(scenario_map_path(s)) for s in scens}
    size = max((g.shape for g in grids.values()), default=None)  # the 512x512 maps of the full set
    print(f"A* on the {size[0]}x{size[1]} maps of {root}" if size else f"no scenario files in {root}")
    for scen in scens:
        grid = grids[scen]
        if grid.shape != size:
            continue
        rows = [r for r in read_scenarios(scen) if grid.is_free(r.start) and grid.is_free(r.goal)][-args.rows:]
        queries = [(r.start, r.goal) for r in rows]
        if not queries:
            continue
        for fp in FOOTPRINTS:
            pre = _time(lambda fp=fp, grid=grid: footprint_tables(grid, Footprint(*fp)))
            ok = 0
            times, point = [], []
            for s, g in queries:  # interleaved, so a change of the machine's load hits both alike
                point.append(_time(lambda s=s, g=g, grid=grid: plan(grid, s, g, planner="astar")))
                t0 = time.perf_counter()
                r = plan(grid, s, g, planner="astar", footprint=fp)
                times.append(time.perf_counter() - t0)
                ok += r.success
            ratio = statistics.median(times) / statistics.median(point)
            ratios.append(ratio)
            name = scenario_map_path(scen).stem
            print(f"{name:22s} {fp[0]:g}x{fp[1]:g}{'':>2s} {len(queries):7d} {1e3 * statistics.median(point):9.1f} "
                  f"{1e3 * statistics.median(times):8.1f} {ratio:6.2f} {pre:12.2f} {ok:3d}/{len(queries)}")
    if ratios:
        print(f"A*: largest ratio of medians {max(ratios):.2f} (target <= 3)")
    print(f"\n{'ACO 20x20':22s} {'footprint':>9s} {'maps':>7s} {'point ms':>9s} {'fp ms':>8s} {'ratio':>6s} "
          f"{'fp ok':>6s}")
    cases = [patch_map(i) for i in range(args.aco_maps)]
    for fp in FOOTPRINTS:
        times, ok, point = [], 0, []
        for c in cases:
            point.append(_time(lambda c=c: plan(c.grid, c.start, c.goal, planner="aco-improved", seed=0)))
            t0 = time.perf_counter()
            r = plan(c.grid, c.start, c.goal, planner="aco-improved", seed=0, footprint=fp)
            times.append(time.perf_counter() - t0)
            ok += r.success
        ratio = statistics.median(times) / statistics.median(point)
        print(f"{'aco-improved':22s} {fp[0]:g}x{fp[1]:g}{'':>2s} {len(cases):7d} {1e3 * statistics.median(point):9.2f} "
              f"{1e3 * statistics.median(times):8.2f} {ratio:6.2f} {ok:3d}/{len(cases)}  (target ratio <= 2)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
