"""Speed of the ACO planners: median wall time per run after warm-up, and the one-time numba compile cost.

    python scripts/bench_aco.py [--repeats 50] [--no-compile]

Cases: improved and basic ACO (M = 50, NC_max = 50) on the default 20x20 map, a random 64x64 map and a
random 256x256 map (corner to corner); A* on the same task in the same process gives a ratio. The
compile cost is measured in fresh subprocesses with an empty NUMBA_CACHE_DIR (cold: compile) and
again with the filled cache (warm: load from cache). Target: improved ACO 20x20 <= 10 ms median.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from agv_aco.maps import default_map, default_task, random_map
from agv_aco.planners import plan

FIRST_CALL = """
import time
t0 = time.perf_counter()
from agv_aco.maps import default_map, default_task
from agv_aco.planners import plan
g = default_map(); s, e = default_task(g)
t1 = time.perf_counter()
plan(g, s, e, planner="aco-improved", seed=0, ants=2, iterations=2)
plan(g, s, e, planner="aco-basic", seed=0, ants=2, iterations=2)
t2 = time.perf_counter()
plan(g, s, e, planner="aco-improved", seed=0)
t3 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t2:.4f}")
"""


def median_ms(grid, start, goal, planner: str, repeats: int, **options) -> float:
    """Median wall time (ms) of ``repeats`` runs with seeds 0..repeats-1, after one warm-up run."""
    plan(grid, start, goal, planner=planner, seed=12345, **options)
    times = []
    for k in range(repeats):
        t0 = time.perf_counter()
        plan(grid, start, goal, planner=planner, seed=k, **options)
        times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


def compile_cost() -> None:
    """Time imports, the first (compiling) calls and a full run in fresh processes: cold then warm numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold cache (compile)", "warm cache (load)"):
            out = subprocess.run([sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True)
            imp, first, full = out.stdout.split()
            print(f"  {label:22s} import+map {imp} s, first calls (all kernels) {first} s, then one full run {full} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--no-compile", action="store_true", help="skip the subprocess compile-cost measurement")
    args = ap.parse_args()
    cases = [
        ("default 20x20", default_map(), args.repeats),
        ("random 64x64 (density 0.25)", random_map(64, 64, 0.25, seed=64), max(5, args.repeats // 5)),
        ("random 256x256 (density 0.2)", random_map(256, 256, 0.2, seed=256), 5),
    ]
    print(f"ACO M = 50, NC_max = 50; median ms per run after warm-up (single thread, {os.cpu_count()} cores)")
    print(f"{'case':30s} {'runs':>5s} {'improved':>10s} {'basic':>10s} {'A*':>9s} {'impr/A*':>9s} {'impr/basic':>10s}")
    for label, grid, reps in cases:
        s, e = default_task(grid)
        imp = median_ms(grid, s, e, "aco-improved", reps)
        bas = median_ms(grid, s, e, "aco-basic", reps)
        ast = median_ms(grid, s, e, "astar", max(reps, 20))
        print(f"{label:30s} {reps:5d} {imp:10.2f} {bas:10.2f} {ast:9.3f} {imp / ast:9.0f} {imp / bas:10.2f}")
    if not args.no_compile:
        print("one-time cost in a fresh process:")
        compile_cost()


if __name__ == "__main__":
    main()
