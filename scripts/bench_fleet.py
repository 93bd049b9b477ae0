"""Fleet benchmark: lacam (and pibt) against pymapf 0.9.0 on the same instances and budgets, side by side in one run.

    python scripts/bench_fleet.py                                  # the committed subset in tests/data (a clean clone)
    python scripts/bench_fleet.py --bench-dir ../shared/benchmarks # the full random-1 scen files (409/341/333/1000 agents)
    python scripts/bench_fleet.py --repeats 3 --time-limit 10 --out results/fleet.json

Sections (each row: median over ``--repeats`` runs with seeds 0, 1, ...; every solution is checked by
agv_aco.fleet.check_solution, and a conflicting one counts as a failure):

* ``scen``: every ``*-random-1.scen`` under ``BENCH/movingai/scen`` with all its rows as agents. Ours: lacam with
  ``anytime=False`` (time to its first solution) and pibt; the peer: pymapf ``lacam`` (its default, not anytime).
* ``warehouse``: ``--warehouse-agents`` agents (1000) on a generated 63x161 warehouse with 1-cell aisles
  (``shelf_length=5,shelf_rows=31,shelf_cols=26``), starts and goals beside shelves; the same solvers.
* ``quality``: ``--quality-agents`` (200) of the random/room/maze scen files within the whole ``--time-limit``: lacam
  (LaCAM*, the repair's second start, then LNS) and its first solution (``anytime=False``) against pymapf ``lacam``
  (first solution), ``lacam``
  with ``anytime=True`` and ``lns`` (initial lacam); the figure is sum of loss over its lower bound (target <= 1.3).

The peer is optional: ``pip install pymapf==0.9.0`` (not a project dependency). Without it the peer rows say
"pymapf not installed". Each peer run is a child process killed at 3x the budget (pymapf is pure Python). numba
compile time is paid once by a warm-up before the timed runs. The record (rows, manifest: command, commit, load,
versions) goes atomically to ``--out`` (default ``results/bench_fleet-<UTC time>.json``); an existing file is
never overwritten.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from script_paths import git_commit

from agv_aco.fleet import FleetInstance, check_solution, solve, sum_of_loss, warehouse_instance
from agv_aco.fleet.metrics import lower_bounds
from agv_aco.fleet.result import trim_paths
from agv_aco.fleet.warm import warm_all
from agv_aco.maps.warehouse import WarehouseLayout
from agv_aco.plain import write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
WAREHOUSE = WarehouseLayout(shelf_length=5, shelf_depth=1, shelf_rows=31, shelf_cols=26, aisle=1, end_width=3)
QUALITY_MAPS = ("random-32-32-20", "room-32-32-4", "maze-32-32-2")
PEER_INSTALL = "pip install pymapf==0.9.0"


# --- the peer (pymapf) in a child process -------------------------------------------------------------------
def _peer_child(conn, occupancy, starts, goals, solver: str, kwargs: dict) -> None:
    """Solve with pymapf and send back (runtime, paths or None, error text)."""
    try:
        import pymapf
        grid = pymapf.GridMap(occupancy)
        problem = pymapf.MAPFProblem(grid, [pymapf.Agent(f"a{i}", tuple(s), tuple(g))
                                            for i, (s, g) in enumerate(zip(starts, goals, strict=True))])
        t0 = time.perf_counter()
        sol = pymapf.get_solver(solver, **kwargs).solve(problem)
        runtime = time.perf_counter() - t0
        paths = None if sol is None else [[tuple(map(int, c)) for c in sol.paths[f"a{i}"]] for i in range(len(starts))]
        conn.send((runtime, paths, "" if sol is not None else "no solution returned"))
    except Exception as exc:  # noqa: BLE001 - the peer's failure is a row, not a crash of the benchmark
        conn.send((None, None, f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def peer_available() -> str | None:
    """pymapf's version, or None when it is not installed."""
    try:
        import pymapf
    except ImportError:
        return None
    return str(getattr(pymapf, "__version__", "?"))


def run_peer(instance: FleetInstance, solver: str, kwargs: dict, budget: float) -> dict[str, Any]:
    """One pymapf run: success (checked by our checker), time, sum of loss; killed at 3x ``budget``."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_peer_child, args=(child, instance.grid.occupancy.astype(int).tolist(),
                                                 list(instance.starts), list(instance.goals), solver, kwargs))
    t0 = time.perf_counter()
    proc.start()
    child.close()
    msg = None
    if parent.poll(3 * budget + 5):
        msg = parent.recv()
    proc.join(timeout=5)
    if proc.is_alive():
        proc.kill()
        proc.join()
    if msg is None:
        return {"success": False, "time_s": time.perf_counter() - t0, "reason": f"killed after {3 * budget + 5:.0f} s"}
    runtime, paths, error = msg
    if paths is None:
        return {"success": False, "time_s": runtime, "reason": error}
    paths = trim_paths(paths, instance.goals)
    conflicts = check_solution(instance, paths)
    if conflicts:
        return {"success": False, "time_s": runtime, "reason": f"{len(conflicts)} conflicts: {conflicts[0].describe()}"}
    if runtime > budget * 1.05:
        return {"success": False, "time_s": runtime, "reason": f"solved after {runtime:.1f} s, over the {budget:g} s budget",
                "sum_of_loss": sum_of_loss(paths, instance.goals)}
    return {"success": True, "time_s": runtime, "sum_of_loss": sum_of_loss(paths, instance.goals)}


# --- ours ------------------------------------------------------------------------------------------------
def run_ours(instance: FleetInstance, solver: str, options: dict, budget: float, seed: int) -> dict[str, Any]:
    """One run of our solver; ``time_s`` is the time to the first solution (lacam) or the runtime."""
    r = solve(instance, solver, time_limit=budget, seed=seed, **options)
    out: dict[str, Any] = {"success": r.success, "runtime_s": r.stats["runtime_s"], "reason": r.reason}
    first = r.stats.get("first_solution_s")
    out["time_s"] = first if first is not None and options.get("anytime") is False else r.stats["runtime_s"]
    if r.success:
        out["sum_of_loss"] = r.stats["sum_of_loss"]
        out["conflicts"] = len(check_solution(instance, r.paths))
        for key in ("first_solution_s", "first_sum_of_loss", "lacam_star_s", "lns_iterations", "lns_searches",
                    "lns_expansions", "iterations", "nodes", "lns_start", "repair_s", "repair_collisions",
                    "repair_sum_of_loss"):
            if key in r.stats:
                out[key] = r.stats[key]
    return out


def summarize_runs(runs: list[dict[str, Any]], lb: int) -> dict[str, Any]:
    """Median time and loss ratio over the runs (successful ones for the ratio)."""
    ok = [r for r in runs if r["success"]]
    row: dict[str, Any] = {"solved": f"{len(ok)}/{len(runs)}",
                           "median_time_s": statistics.median(r["time_s"] for r in runs if r.get("time_s") is not None)
                           if any(r.get("time_s") is not None for r in runs) else None}
    row["median_loss_ratio"] = statistics.median(r["sum_of_loss"] / lb for r in ok) if ok and lb else None
    if ok and "first_sum_of_loss" in ok[0] and ok[0]["first_sum_of_loss"] is not None:
        row["median_first_loss_ratio"] = statistics.median(r["first_sum_of_loss"] / lb for r in ok)
    if ok and ok[0].get("lns_iterations") is not None:  # the refinement's work: less load-sensitive than time
        row["median_lns_iterations"] = statistics.median(r["lns_iterations"] for r in ok)
        row["median_lns_expansions"] = statistics.median(r["lns_expansions"] for r in ok)
    if ok and any("lns_start" in r for r in ok):  # how often the repair's start (MAPF-LNS2 style) beat LaCAM's
        row["lns_from_repair"] = f"{sum(r.get('lns_start') == 'repair' for r in ok)}/{len(ok)}"
    fails = [r.get("reason", "") for r in runs if not r["success"]]
    if fails:
        row["failure"] = fails[0][:160]
    row["runs"] = runs
    return row


def instances(bench: Path, quality_agents: int, warehouse_agents: int) -> list[tuple[str, str, FleetInstance]]:
    """(section, label, instance) for every benchmark instance found under ``bench``."""
    out = []
    scen_dir = bench / "movingai" / "scen"
    files = sorted(scen_dir.glob("*-random-1.scen"))
    for scen in files:
        rows = sum(1 for line in scen.read_text().splitlines()[1:] if line.strip())
        out.append(("scen", scen.name, FleetInstance.from_scen(scen, rows)))
    out.append(("warehouse", "warehouse 63x161, seed 0", warehouse_instance(WAREHOUSE, warehouse_agents, seed=0)))
    for name in QUALITY_MAPS:
        scen = scen_dir / f"{name}-random-1.scen"
        if scen.is_file():
            rows = sum(1 for line in scen.read_text().splitlines()[1:] if line.strip())
            out.append(("quality", scen.name, FleetInstance.from_scen(scen, min(quality_agents, rows))))
    return out


def solvers_for(section: str) -> tuple[list[tuple[str, dict]], list[tuple[str, dict]]]:
    """(ours, peer) solver specs of a section."""
    if section == "quality":
        return [("lacam", {}), ("lacam", {"anytime": False})], \
            [("lacam", {}), ("lacam", {"anytime": True}), ("lns", {"initial": "lacam"})]
    return [("lacam", {"anytime": False}), ("pibt", {})], [("lacam", {})]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench-dir", default=str(ROOT / "tests" / "data"), help="folder with movingai/scen and movingai/maps "
                    "(default: the committed subset tests/data; ../shared/benchmarks for the full benchmark)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per (instance, solver), seeds 0..R-1 (default 3)")
    ap.add_argument("--peer-repeats", type=int, default=1, help="pymapf runs per (instance, solver) (default 1)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="budget per run in seconds (default 10)")
    ap.add_argument("--quality-agents", type=int, default=200)
    ap.add_argument("--warehouse-agents", type=int, default=1000)
    ap.add_argument("--no-peer", action="store_true", help="skip pymapf")
    ap.add_argument("--only", default="", help="comma-separated sections to run (scen, warehouse, quality)")
    ap.add_argument("--out", default=None, help="JSON record (default results/bench_fleet-<UTC time>.json; never overwritten)")
    args = ap.parse_args()
    if args.repeats < 1 or args.peer_repeats < 0 or not 0 < args.time_limit <= 3600:
        print("--repeats must be >= 1, --peer-repeats >= 0 and --time-limit in (0, 3600]", file=sys.stderr)
        return 2
    bench = Path(args.bench_dir)
    if not (bench / "movingai" / "scen").is_dir():
        print(f"no movingai/scen folder under {bench}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else ROOT / "results" / f"bench_fleet-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}.json"
    if out.exists():
        print(f"{out} exists: a record is never overwritten; pass another --out", file=sys.stderr)
        return 2
    out.parent.mkdir(parents=True, exist_ok=True)
    peer = None if args.no_peer else peer_available()
    if peer is None and not args.no_peer:
        print(f"pymapf is not installed: its rows are skipped (install the peer with: {PEER_INSTALL})")
    sections = {s.strip() for s in args.only.split(",") if s.strip()}

    warm_s = sum(warm_all(["lacam", "pibt"]).values())  # numba kernels: load (or compile) once, outside the timed runs

    rows: list[dict[str, Any]] = []
    print(f"{'section':9s} {'instance':34s} {'agents':>6s} {'solver':22s} {'solved':>6s} {'time s':>8s} {'loss/lb':>8s}  note")
    for section, label, inst in instances(bench, args.quality_agents, args.warehouse_agents):
        if sections and section not in sections:
            continue
        lb = lower_bounds(inst)[0]
        ours, peers = solvers_for(section)
        specs = [("ours", s, o) for s, o in ours] + [("pymapf", s, o) for s, o in peers]
        for who, solver, options in specs:
            name = f"{solver}{':' + ','.join(f'{k}={v}' for k, v in options.items()) if options else ''}"
            name = name if who == "ours" else f"pymapf {name}"
            if who == "pymapf" and peer is None:
                row = {"solved": "0/0", "median_time_s": None, "median_loss_ratio": None,
                       "failure": "pymapf not installed" if not args.no_peer else "skipped (--no-peer)", "runs": []}
            elif who == "pymapf":
                runs = [run_peer(inst, solver, {**options, "time_limit": args.time_limit, "seed": s}, args.time_limit)
                        for s in range(args.peer_repeats)]
                row = summarize_runs(runs, lb) if runs else {"solved": "0/0", "runs": []}
            else:
                row = summarize_runs([run_ours(inst, solver, options, args.time_limit, s) for s in range(args.repeats)], lb)
            row.update(section=section, instance=label, agents=inst.n_agents, solver=name, sum_of_loss_lb=lb,
                       time_limit_s=args.time_limit)
            rows.append(row)
            t = row.get("median_time_s")
            ratio = row.get("median_loss_ratio")
            first = row.get("median_first_loss_ratio")
            note = row.get("failure", "")
            if first is not None and section != "quality":
                note = note or f"first solution {first:.2f}x"
            if row.get("median_lns_iterations") is not None:
                note = note or (f"LNS: {row['median_lns_iterations']:,.0f} neighbourhoods, "
                                f"{row['median_lns_expansions'] / 1e6:.1f} M A* expansions")
            if row.get("lns_from_repair"):
                note += f"; from the repair's start in {row['lns_from_repair']}"
            print(f"{section:9s} {label:34s} {inst.n_agents:6d} {name:22s} {row['solved']:>6s} "
                  f"{'-' if t is None else f'{t:.3f}':>8s} {'-' if ratio is None else f'{ratio:.3f}':>8s}  {note}", flush=True)

    record = {"manifest": {"command": " ".join([sys.executable, *sys.argv]), "commit": git_commit(),
                           "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "load": os.getloadavg(),
                           "cpus": os.cpu_count(), "python": platform.python_version(), "pymapf": peer,
                           "bench_dir": str(bench), "repeats": args.repeats, "peer_repeats": args.peer_repeats,
                           "time_limit_s": args.time_limit, "warm_up_s": warm_s},
              "rows": rows}
    write_text_atomic(out, json.dumps(record, indent=1, default=str) + "\n")
    print(f"record: {out} (warm-up {warm_s:.1f} s; load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
