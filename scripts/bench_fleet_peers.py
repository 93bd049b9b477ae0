"""This project's lacam against the C++ state of the art (Kei18's lacam3, Jiaoyang Li's MAPF-LNS2) on the same
instances, budgets and seeds, side by side in one run; every solution judged by this project's checker and metrics.

    python scripts/bench_fleet_peers.py --bench-dir ../shared/benchmarks --lacam3 PATH/TO/lacam3/build/main \
        --lns2 PATH/TO/MAPF-LNS2/lns --agents 200 --time-limits 10 --seeds 3

The peers are not part of this project and are not built by it: build them from their own repositories
(github.com/Kei18/lacam3, github.com/Jiaoyang-Li/MAPF-LNS2) as their READMEs say, and pass the binaries. Without
them only our rows run. Each peer run is a child process given the same budget (``-t``) and killed at 3x it plus 30 s;
lacam3 runs with its defaults (its refiner threads use every core; ``--lacam3-single`` adds a row with
``--no-multi-thread``), MAPF-LNS2 as anytime LNS (its defaults, with ``--maxIterations`` unbounded; its default 0
stops at the first solution). Their solution files are read by :mod:`agv_aco.fleet.solution_io` and checked by
:func:`agv_aco.fleet.check_solution`: a conflicting or missing solution counts as a failure, and the peer's own
figures are kept beside ours for comparison. Rows: the median (min-max) of sum of loss over its lower bound per (map,
solver, budget). The record (runs, rows, manifest: command, commit, load, each binary's sha256) goes atomically to
``--out``; an existing file is never overwritten.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from script_paths import add_bench_dir, git_commit

from agv_aco.fleet import FleetInstance, check_solution, parse_solver_spec, solve
from agv_aco.fleet.metrics import lower_bounds, sum_of_loss
from agv_aco.fleet.solution_io import read_lacam_solution, read_solution
from agv_aco.fleet.warm import warm_up
from agv_aco.plain import sha256_file, write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
MAPS = "random-32-32-20,room-32-32-4,maze-32-32-2"
#: ours by default: lacam as it ships (LNS chains in 2 threads) and on one core, beside lacam3 with and without threads
OURS = "lacam,lacam:lns_threads=1"


def peer_command(kind: str, binary: str, map_file: Path, scen: Path, k: int, budget: float, seed: int,
                 out: Path, extra: list[str]) -> list[str]:
    """The command line of one peer run (its own options, as its --help gives them)."""
    if kind == "lacam3":
        return [binary, "-m", str(map_file), "-i", str(scen), "-N", str(k), "-t", f"{budget:g}", "-s", str(seed),
                "-o", str(out), *extra]
    return [binary, "-m", str(map_file), "-a", str(scen), "-k", str(k), "-t", f"{budget:g}", "--seed", str(seed),
            "--maxIterations", "2000000000", "-o", str(out.with_suffix("")), "--outputPaths", str(out), *extra]


def run_peer(kind: str, binary: str, inst: FleetInstance, map_file: Path, scen: Path, budget: float, seed: int,
             extra: list[str]) -> dict[str, Any]:
    """One peer run in a child process; its solution read and checked here."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "solution.txt"
        cmd = peer_command(kind, binary, map_file, scen, inst.n_agents, budget, seed, out, extra)
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3 * budget + 30)
        except subprocess.TimeoutExpired:
            return {"success": False, "wall_s": time.perf_counter() - t0, "reason": f"killed at {3 * budget + 30:g} s"}
        wall = time.perf_counter() - t0
        run: dict[str, Any] = {"wall_s": wall, "returncode": proc.returncode}
        if not out.is_file():
            tail = (proc.stdout + proc.stderr).strip().splitlines()[-1:] or [""]
            return {**run, "success": False, "reason": f"no solution file; last output: {tail[0][:160]}"}
        try:
            if kind == "lacam3":
                header = read_lacam_solution(out)[0]
                run["peer_sum_of_loss"] = int(header["sum_of_loss"]) if header.get("sum_of_loss") else None
                run["peer_first_s"] = float(header.get("comp_time_initial_solution", "nan")) / 1000
            paths = read_solution(out, "lacam" if kind == "lacam3" else "lns", inst.goals)
        except ValueError as exc:
            return {**run, "success": False, "reason": f"unreadable solution: {exc}"[:200]}
    conflicts = check_solution(inst, paths)
    run.update(success=not conflicts, conflicts=len(conflicts), sum_of_loss=sum_of_loss(paths, inst.goals))
    if conflicts:
        run["reason"] = f"{len(conflicts)} conflicts, first {conflicts[0].describe()}"
    return run


def run_ours(inst: FleetInstance, spec: str, budget: float, seed: int) -> dict[str, Any]:
    """One run of this project's solver ``spec`` (e.g. ``lacam``, ``lacam:lns_threads=1``) within ``budget``."""
    name, options = parse_solver_spec(spec)
    t0 = time.perf_counter()
    r = solve(inst, name, time_limit=budget, seed=seed, **options)
    run: dict[str, Any] = {"success": r.success, "wall_s": time.perf_counter() - t0, "reason": r.reason}
    if r.success:
        run.update(sum_of_loss=r.stats["sum_of_loss"], conflicts=0, lns_start=r.stats.get("lns_start"),
                   lns_iterations=r.stats.get("lns_iterations"), lns_threads=r.stats.get("lns_threads"),
                   peer_first_s=r.stats.get("first_solution_s"))
    return run


def row_of(runs: list[dict[str, Any]], lb: int) -> dict[str, Any]:
    """Solved count, median (min, max) ratio of the solved runs, median wall time."""
    ok = [r["sum_of_loss"] / lb for r in runs if r["success"]]
    return {"solved": f"{len(ok)}/{len(runs)}", "median_ratio": statistics.median(ok) if ok else None,
            "min_ratio": min(ok) if ok else None, "max_ratio": max(ok) if ok else None,
            "median_wall_s": statistics.median(r["wall_s"] for r in runs)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bench_dir(ap)
    ap.add_argument("--maps", default=MAPS, help=f"comma-separated map names (default {MAPS})")
    ap.add_argument("--agents", type=int, default=200, help="the first K rows of each map's random-1 scen (default 200)")
    ap.add_argument("--time-limits", default="10", help="comma-separated budgets in seconds (default 10)")
    ap.add_argument("--seeds", type=int, default=3, help="runs per (map, solver, budget), seeds 0..S-1 (default 3)")
    ap.add_argument("--ours", default=OURS, help=f"comma-separated specs of ours (default {OURS})")
    ap.add_argument("--lacam3", default=None, metavar="BIN", help="lacam3's built binary (build/main)")
    ap.add_argument("--lacam3-single", action="store_true", help="also run lacam3 with --no-multi-thread")
    ap.add_argument("--lns2", default=None, metavar="BIN", help="MAPF-LNS2's built binary (lns)")
    ap.add_argument("--out", default=None, help="JSON record (default results/bench_fleet_peers-<UTC time>.json)")
    args = ap.parse_args()
    try:
        budgets = [float(x) for x in args.time_limits.split(",") if x.strip()]
    except ValueError:
        budgets = []
    if not budgets or not all(0 < b <= 3600 for b in budgets) or args.seeds < 1 or args.agents < 1:
        print("--time-limits must be numbers in (0, 3600], --seeds and --agents >= 1", file=sys.stderr)
        return 2
    bench = Path(args.bench_dir) / "movingai"
    for flag, binary in (("--lacam3", args.lacam3), ("--lns2", args.lns2)):
        if binary is not None and not (Path(binary).is_file() and os.access(binary, os.X_OK)):
            print(f"{flag} {binary}: not an executable file", file=sys.stderr)
            return 2
    stamp = time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())
    out = Path(args.out) if args.out else ROOT / "results" / f"bench_fleet_peers-{stamp}.json"
    if out.exists():
        print(f"{out} exists: a record is never overwritten; pass another --out", file=sys.stderr)
        return 2
    try:
        ours = [s.strip() for s in args.ours.split(",") if s.strip()]
        for spec in ours:
            parse_solver_spec(spec)
    except ValueError as exc:
        print(f"--ours: {exc}", file=sys.stderr)
        return 2
    solvers: list[tuple[str, str | None, list[str]]] = [(f"ours {spec}", None, []) for spec in ours]
    if args.lacam3:
        solvers.append(("lacam3", args.lacam3, []))
        if args.lacam3_single:
            solvers.append(("lacam3 --no-multi-thread", args.lacam3, ["--no-multi-thread"]))
    if args.lns2:
        solvers.append(("MAPF-LNS2", args.lns2, []))
    warm_s = warm_up("lacam")
    runs: list[dict[str, Any]] = []
    rows: list[dict[str, Any]] = []
    print(f"{'map':18s} {'agents':>6s} {'solver':28s} {'budget':>6s} {'solved':>6s} {'loss/lb median (min-max)':>26s} "
          f"{'wall s':>7s}")
    for name in [m.strip() for m in args.maps.split(",") if m.strip()]:
        map_file, scen = bench / "maps" / f"{name}.map", bench / "scen" / f"{name}-random-1.scen"
        if not (map_file.is_file() and scen.is_file()):
            print(f"{name}: no {map_file} or {scen}", file=sys.stderr)
            return 2
        inst = FleetInstance.from_scen(scen, args.agents)
        lb = lower_bounds(inst)[0]
        for budget in budgets:
            for label, binary, extra in solvers:
                kind = "ours" if binary is None else ("lacam3" if label.startswith("lacam3") else "lns2")
                got = []
                for seed in range(args.seeds):
                    run = run_ours(inst, label.removeprefix("ours "), budget, seed) if binary is None else \
                        run_peer(kind, binary, inst, map_file, scen, budget, seed, extra)
                    run.update(map=name, agents=inst.n_agents, solver=label, budget_s=budget, seed=seed, sum_of_loss_lb=lb,
                               load=os.getloadavg()[0])
                    got.append(run)
                runs.extend(got)
                row = {"map": name, "agents": inst.n_agents, "solver": label, "budget_s": budget, "sum_of_loss_lb": lb,
                       **row_of(got, lb)}
                rows.append(row)
                ratio = "-" if row["median_ratio"] is None else \
                    f"{row['median_ratio']:.3f} ({row['min_ratio']:.3f}-{row['max_ratio']:.3f})"
                print(f"{name:18s} {inst.n_agents:6d} {label:28s} {budget:6g} {row['solved']:>6s} {ratio:>26s} "
                      f"{row['median_wall_s']:7.2f}", flush=True)
    binaries = {flag: {"path": str(Path(b).resolve()), "sha256": sha256_file(b)}
                for flag, b in (("lacam3", args.lacam3), ("lns2", args.lns2)) if b}
    record = {"manifest": {"command": " ".join([sys.executable, *sys.argv]), "commit": git_commit(),
                           "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "load": os.getloadavg(),
                           "cpus": os.cpu_count(), "python": platform.python_version(), "bench_dir": str(bench),
                           "agents": args.agents, "seeds": args.seeds, "time_limits_s": budgets, "peers": binaries,
                           "warm_up_s": warm_s},
              "rows": rows, "runs": runs}
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(record, indent=1, default=str) + "\n")
    print(f"record: {out} (load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
