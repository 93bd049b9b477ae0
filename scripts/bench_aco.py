"""Speed of the ACO planners: median wall time per run after warm-up, and the one-time numba compile cost.

    python scripts/bench_aco.py [--repeats 50] [--no-compile] [--against COMMIT]

Cases: improved and basic ACO (M = 50, NC_max = 50) on the default 20x20 map, a random 64x64 map and a
random 256x256 map (corner to corner); A* on the same task in the same process gives a ratio. The
compile cost is measured in fresh subprocesses with an empty NUMBA_CACHE_DIR (cold: compile) and
again with the filled cache (warm: load from cache). Target: improved ACO 20x20 <= 10 ms median.

``--against COMMIT`` instead compares this tree's planners with those of a git commit in one process: the
commit's ``agv_aco`` is extracted (``git archive``) under the name ``agv_aco_ref``, and each case runs the
two alternately on the same seeds (first one, then the other, swapping every repeat), timed by CPU time
(``time.process_time``, less sensitive to other load than wall time); it prints the median of the paired
new/ref ratios. Both must give the same path lengths (checked).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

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


def reference_package(commit: str, folder: str) -> str:
    """Extract ``agv_aco`` of ``commit`` into ``folder`` as the package ``agv_aco_ref`` (its imports renamed)."""
    root = Path(__file__).resolve().parents[1]
    archive = subprocess.run(["git", "-C", str(root), "archive", commit, "agv_aco"], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", folder], input=archive.stdout, check=True)
    (Path(folder) / "agv_aco").rename(Path(folder) / "agv_aco_ref")
    for path in (Path(folder) / "agv_aco_ref").rglob("*.py"):
        path.write_text(re.sub(r"\bagv_aco\b", "agv_aco_ref", path.read_text()))
    sys.path.insert(0, folder)
    return "agv_aco_ref"


def compare(commit: str, repeats: int) -> None:
    """Paired CPU-time ratios of this tree's planners against ``commit``'s, case by case (see the module docstring)."""
    with tempfile.TemporaryDirectory() as folder:
        name = reference_package(commit, folder)
        ref_maps, ref_planners = importlib.import_module(f"{name}.maps"), importlib.import_module(f"{name}.planners")
        sides = {"ref": (ref_maps, ref_planners.plan), "new": (importlib.import_module("agv_aco.maps"), plan)}
        cases = [("default 20x20", lambda m: m.default_map(), repeats),
                 ("random 64x64 (density 0.25)", lambda m: m.random_map(64, 64, 0.25, seed=64), max(5, repeats // 3)),
                 ("random 256x256 (density 0.2)", lambda m: m.random_map(256, 256, 0.2, seed=256), max(3, repeats // 8))]
        print(f"this tree against {commit}: CPU ms per run (median), median of paired new/ref ratios; "
              f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
        print(f"{'case':30s} {'planner':14s} {'runs':>5s} {'ref ms':>9s} {'new ms':>9s} {'new/ref':>8s}")
        for label, make, reps in cases:
            tasks = {}
            for side, (maps, _) in sides.items():
                grid = make(maps)
                tasks[side] = (grid, *maps.default_task(grid))
            for planner in ("aco-improved", "aco-basic"):
                times: dict[str, list[float]] = {"ref": [], "new": []}
                for side, (_, run) in sides.items():
                    run(*tasks[side], planner=planner, seed=12345)  # warm-up: load the kernels
                for k in range(reps):
                    lengths = {}
                    for side in (("ref", "new") if k % 2 == 0 else ("new", "ref")):
                        t0 = time.process_time()
                        lengths[side] = sides[side][1](*tasks[side], planner=planner, seed=k).length
                        times[side].append(time.process_time() - t0)
                    assert lengths["ref"] == lengths["new"], f"{label} {planner} seed {k}: {lengths}"
                ratio = statistics.median(n / r for n, r in zip(times["new"], times["ref"], strict=True))
                print(f"{label:30s} {planner:14s} {reps:5d} {1e3 * statistics.median(times['ref']):9.2f} "
                      f"{1e3 * statistics.median(times['new']):9.2f} {ratio:8.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--no-compile", action="store_true", help="skip the subprocess compile-cost measurement")
    ap.add_argument("--against", metavar="COMMIT", help="compare with a git commit's planners in this process instead")
    args = ap.parse_args()
    if args.against:
        compare(args.against, args.repeats)
        return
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
