"""Route then schedule with the paper's ACO as the fleet's router, against free prioritized planning and LaCAM.

On generated warehouse layouts (agents' starts and goals beside the shelves), for each agent count and seed:
``pp`` (space-time A*, free to leave any route), ``pp:router=astar`` and ``pp:router=aco-improved`` (each
agent keeps its single-agent route; only waits are added), the same two with ``reroute=true`` (an agent
that waits alone cannot serve is planned by free space-time A*), and ``lacam``. Rows go through
``agv-aco fleet bench``'s sweep (:mod:`envs.eval.fleet_bench`: manifest, lock, resume) into
``OUT/runs.csv``; ``OUT/summary.md`` holds the table (success rate; sum of costs over its lower bound and
over ``pp``'s on the same seed, medians over the solved runs; runtime) and
``OUT/runs-LAYOUT.png`` the figures.

    python scripts/bench_fleet_router.py                       # the docs' run (results/fleet_router)
    python scripts/bench_fleet_router.py --agents 10,20 --seeds 1 --time-limit 2 --out /tmp/quick
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from agv_aco.plain import write_text_atomic
from agv_aco.specs import split_specs
from envs.cli.fleet import parse_agent_counts, warm_up
from envs.eval.fleet_bench import bench_map, run_bench, write_figures

LAYOUTS = ("warehouse:shelf_rows=8,shelf_cols=6", "warehouse:shelf_rows=6,shelf_cols=4,aisle=2")
SOLVERS = ("pp,pp:router=astar,pp:router=aco-improved,pp:router=astar:reroute=true,pp:router=aco-improved:reroute=true,"
           "pp:router=aco-plus:reroute=true,lacam")


def _median(xs: list[float]) -> float | None:
    xs = sorted(xs)
    if not xs:
        return None
    n = len(xs)
    return xs[n // 2] if n % 2 else (xs[n // 2 - 1] + xs[n // 2]) / 2


def summary(rows: list[dict], maps: list[str], specs: list[str], counts: list[int], base: str = "pp") -> str:
    """The Markdown table: per layout and agent count, each solver's success, cost ratios and runtime."""
    lines = [f"| layout | agents | solver | success | sum of costs / bound (median, solved) | sum of costs / {base}'s "
             "(median, seeds both solved) | runtime s (median) |", "|---|---:|---|---:|---:|---:|---:|"]
    for m in maps:
        for k in counts:
            here = [r for r in rows if r["map_id"] == m and int(r["agents"]) == k]
            ref = {int(r["seed"]): r["sum_of_costs"] for r in here if r["solver"] == base and r["success"]}
            for sp in specs:
                mine = [r for r in here if r["solver"] == sp]
                if not mine:
                    continue
                ok = [r for r in mine if r["success"]]
                ratio = _median([r["sum_of_costs"] / r["sum_of_costs_lb"] for r in ok])
                vs = _median([r["sum_of_costs"] / ref[int(r["seed"])] for r in ok if int(r["seed"]) in ref])
                rt = _median([r["runtime_s"] for r in mine if r["runtime_s"] is not None])
                lines.append(f"| {m} | {k} | {sp} | {len(ok)}/{len(mine)} | {_f(ratio)} | {_f(vs)} | {_f(rt, '.2f')} |")
    return "\n".join(lines) + "\n"


def _f(v: float | None, spec: str = ".3f") -> str:
    return "-" if v is None else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--layouts", nargs="+", default=list(LAYOUTS), help="warehouse[:KEY=VALUE,...] layouts")
    p.add_argument("--agents", default="10,20,40,80", help="agent counts (default 10,20,40,80)")
    p.add_argument("--solvers", default=SOLVERS, help="solver specs")
    p.add_argument("--seeds", type=int, default=3, help="seeds per (layout, solver, agents) (default 3)")
    p.add_argument("--time-limit", type=float, default=5.0, help="seconds per run, routing included (default 5)")
    p.add_argument("--moves", type=int, default=4, choices=(4, 8), help="4 (default) or 8")
    p.add_argument("--out", default="results/fleet_router", help="output folder (default results/fleet_router)")
    p.add_argument("--overwrite", action="store_true", help="replace the CSV instead of resuming it")
    args = p.parse_args(argv)
    counts = parse_agent_counts(args.agents)
    specs = split_specs(args.solvers)
    maps = [bench_map(t, args.moves) for t in args.layouts]
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "runs.csv"
    from agv_aco.fleet import parse_solver_spec
    for sp in specs:
        name, options = parse_solver_spec(sp)
        warm_up(name, options, args.moves)
    t0 = time.perf_counter()
    outcome = run_bench(maps, specs, counts, list(range(args.seeds)), args.time_limit, args.moves, csv_path,
                        overwrite=args.overwrite,
                        progress=lambda r: print(f"{r['map_id']} {r['agents']} {r['solver']} seed {r['seed']}: "
                                                 f"{'ok' if r['success'] else 'failed'}", file=sys.stderr))
    ids = [m.map_id for m in maps]
    write_figures(outcome.rows, csv_path, ids)
    load = os.getloadavg()
    head = (f"{len(maps)} layouts x {len(specs)} solvers x {len(counts)} agent counts x {args.seeds} seeds, time limit "
            f"{args.time_limit:g} s (routing included), moves={args.moves}: {outcome.new} new runs, {outcome.skipped} "
            f"kept, {time.perf_counter() - t0:.0f} s; load average {load[0]:.1f} on {os.cpu_count()} CPUs at the end.\n"
            "Sum of costs ratios over the successful runs only; a solver that fails often is measured on the easier seeds.\n\n")
    table = summary(outcome.rows, ids, specs, counts)
    write_text_atomic(out_dir / "summary.md", head + table)
    print(head + table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
