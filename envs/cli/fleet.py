"""`agv-aco fleet`: conflict-free paths for many AGVs: ``plan`` one instance, list the ``solvers``, ``bench`` a sweep.

Every input is checked before any work (exit 2, one line naming it): the map, the scen file and its rows,
``--agents`` (1 to the map's free cells), ``--time-limit`` (a finite number above 0), ``--moves``, the
solver spec and its options, and the output paths. The checker (:func:`agv_aco.fleet.check_solution`)
runs on every solution before anything is printed. No solution within the limit: exit 1 with the
solver's reason, which says how far it got.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agv_aco.fleet import FleetInstance, check_solution, parse_solver_spec, solve, solver_info, solver_names
from agv_aco.fleet.warm import warm_up as fleet_warm_up
from agv_aco.specs import split_specs
from agv_aco.validate import check_int, output_file
from envs.cli import fleet_check, fleet_exec, fleet_train
from envs.cli.fleet_common import (  # noqa: F401
    DEFAULT_SOLVER,
    _fmt,
    build_instance,
    check_moves,
    check_spec,
    check_time_limit,
    load_grid,
    parse_agent_counts,
)
from envs.cli.plan import FIGURE_SUFFIXES, seed_arg


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``agv-aco fleet`` and its subcommands."""
    p = sub.add_parser("fleet", help="conflict-free paths for a fleet of AGVs (MAPF): plan, solvers, bench; evaluate and "
                                     "drive them in physics",
                       description="Multi-agent path finding on grid maps: plan an instance, list the solvers, run a "
                                   "benchmark sweep. Exit codes: 0 solved; 1 no solution within the limit; 2 bad input; "
                                   "3 internal error.")
    fleet_sub = p.add_subparsers(dest="fleet_command", metavar="SUBCOMMAND", required=True, parser_class=type(p))
    _add_plan(fleet_sub)
    s = fleet_sub.add_parser("solvers", help="list the fleet solvers and their options",
                             description="List every registered fleet solver with its options, defaults and what they do.")
    s.set_defaults(func=run_solvers)
    _add_bench(fleet_sub)
    w = fleet_sub.add_parser("warm", help="compile (fresh clone) or load the fleet solvers' numba kernels once",
                             description="Solve a tiny instance with each fleet solver so its numba kernels are compiled "
                                         "and cached (cache=True, in __pycache__ or NUMBA_CACHE_DIR): minutes in a fresh "
                                         "clone on a loaded 2-core machine, a few seconds in later processes. Run it once "
                                         "before timing anything; `fleet plan` and `fleet bench` warm their own solver up "
                                         "too.")
    w.add_argument("--solvers", default="", metavar="NAMES", help="comma-separated solver names (default: all)")
    w.add_argument("--moves", type=int, default=4, help="4 (default) or 8")
    w.set_defaults(func=run_warm)
    fleet_train.add_parser(fleet_sub)  # `fleet train` (issue 26): shared-policy PPO
    fleet_exec.add_parsers(fleet_sub)  # fleet evaluate, fleet drive (physics)
    fleet_check.add_parser(fleet_sub)  # fleet check: another solver's solution file
    for command in fleet_sub.choices.values():
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show the Python traceback of an error")


def _add_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan", help="solve one fleet instance",
        description="Solve one MAPF instance on MAP (a MovingAI .map or 0/1 text file, 'default', or "
                    "'warehouse[:KEY=VALUE,...]' for a generated warehouse with agents beside its shelves): K seeded random "
                    "start/goal pairs (--agents K --seed S) or the first K rows of a MovingAI .scen file (--scen FILE "
                    "--agents K). Solver specs: NAME[:key=value...] (see `agv-aco fleet solvers`), e.g. lacam, pibt, cbs, "
                    "pp, pp:router=aco-improved.")
    p.add_argument("map", metavar="MAP", help="map file, 'default', or 'warehouse[:KEY=VALUE,...]'")
    p.add_argument("--agents", type=int, required=True, metavar="K", help="number of agents")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the random starts and goals and of the solver (default 0)")
    p.add_argument("--scen", metavar="FILE", help="take the first K rows of this MovingAI .scen file (its map must be MAP)")
    p.add_argument("--solver", default=DEFAULT_SOLVER, metavar="SPEC", help=f"solver spec (default {DEFAULT_SOLVER})")
    p.add_argument("--time-limit", type=float, default=10.0, metavar="SEC", help="time limit in seconds (default 10)")
    p.add_argument("--moves", type=int, default=4, help="4 (the MAPF benchmark's, default) or 8 (forbidden-grid diagonals)")
    p.add_argument("--following", action="store_true", help="also count following conflicts in the check (pp can avoid them "
                                                            "with pp:following=true)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="OUT.png", help="write a figure of the map and the paths")
    p.add_argument("--cold", action="store_true", help="do not warm the solver up on a tiny instance first (the time then "
                                                       "includes loading or compiling numba's kernels)")
    p.set_defaults(func=run_plan)


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench", help="sweep solvers over maps, agent counts and seeds; CSV rows and figures",
        description="One CSV row per (map, solver, agents, seed), flushed as it finishes. A rerun resumes, skipping the "
                    "rows already there, only when the manifest beside it (OUT.manifest.json) records the same settings; "
                    "new maps, solvers, agent counts and seeds may join. One bench per --out at a time (OUT.lock). "
                    "Figures beside the CSV, one per map (OUT-MAP.png): success rate and sum of loss over its lower bound "
                    "against agents.")
    p.add_argument("--maps", nargs="+", required=True, metavar="MAP",
                   help="map files, 'default', 'warehouse[:KEY=VALUE,...]' or .scen files (their first K rows)")
    p.add_argument("--agents", required=True, metavar="K,K,...", help="agent counts, comma-separated (e.g. 50,100,200)")
    p.add_argument("--solvers", default=DEFAULT_SOLVER, metavar="SPEC,...", help=f"solver specs (default {DEFAULT_SOLVER})")
    p.add_argument("--seeds", type=int, default=1, metavar="K", help="seeds S..S+K-1 per (map, solver, agents) (default 1)")
    p.add_argument("--seed", type=seed_arg, default=0, help="first seed (default 0)")
    p.add_argument("--time-limit", type=float, default=10.0, metavar="SEC", help="time limit per run in seconds (default 10)")
    p.add_argument("--moves", type=int, default=4, help="4 (default) or 8")
    p.add_argument("--out", default="results/fleet/bench.csv", help="CSV of runs (default results/fleet/bench.csv)")
    p.add_argument("--overwrite", action="store_true", help="replace the CSV and its manifest instead of resuming")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--quiet", action="store_true", help="no line per run on stderr")
    p.set_defaults(func=run_bench_command)


def warm_up(name: str, options: dict[str, Any], moves: int) -> None:
    """Solve a 2-agent instance on an empty 4x4 map with this solver, so numba's kernels are loaded or compiled."""
    fleet_warm_up(name, moves, **options)


def run_warm(args: argparse.Namespace) -> int:
    """Warm every named solver up (default all) and print the seconds each took."""
    moves = check_moves(args.moves)
    names = [check_spec(n.strip())[0] for n in args.solvers.split(",") if n.strip()] or solver_names()
    total = 0.0
    for name in names:
        seconds = fleet_warm_up(name, moves)
        total += seconds
        print(f"{name}: {seconds:.1f} s")
    print(f"numba kernels ready in {total:.1f} s (cached by numba in __pycache__ or NUMBA_CACHE_DIR: later processes "
          "only load them)")
    return 0


# --- plan ---------------------------------------------------------------------------------------------------
def run_plan(args: argparse.Namespace) -> int:
    """Check everything, solve, check the solution, print it (text or JSON), plot it; 0 solved, 1 not."""
    limit = check_time_limit(args.time_limit)
    moves = check_moves(args.moves)
    name, options = check_spec(args.solver)
    plot = output_file(args.plot, "--plot", suffix=FIGURE_SUFFIXES) if args.plot else None
    inst = build_instance(args.map, args.agents, args.seed, moves, args.scen)
    solver_info(name).configure(options)
    if not args.cold:
        warm_up(name, options, moves)
    result = solve(inst, name, time_limit=limit, seed=args.seed, **options)
    conflicts = check_solution(inst, result.paths, following=args.following) if result.success else []
    if conflicts:  # solve() checks without following; with --following a solution may still conflict
        result.success = False
        result.reason = f"{len(conflicts)} following conflicts, first {conflicts[0].describe()}"
    st = result.stats
    out = {"success": result.success, "solver": args.solver, "agents": inst.n_agents,
           "paths": [[[int(r), int(c)] for r, c in p] for p in result.paths],
           **{k: st.get(k) for k in ("sum_of_costs", "sum_of_loss", "makespan", "sum_of_costs_lb", "makespan_lb",
                                     "runtime_s")},
           "conflicts": len(conflicts) if result.paths else None, "reason": result.reason}
    if plot:
        plot_fleet(inst, result.paths, plot, f"{args.solver}: {inst.n_agents} agents, " +
                   (f"sum of costs {st['sum_of_costs']}" if result.success else "no solution"))
    if args.json:
        print(json.dumps(out))
    elif result.success:
        print(f"{args.solver}: {inst.n_agents} agents solved in {st['runtime_s']:.3f} s; sum of costs {st['sum_of_costs']} "
              f"(lower bound {st['sum_of_costs_lb']}), sum of loss {st['sum_of_loss']}, makespan {st['makespan']} "
              f"(lower bound {st['makespan_lb']}); {len(conflicts)} conflicts")
    else:
        print(f"{args.solver}: no solution for {inst.n_agents} agents within {limit:g} s: {result.reason}")
    return 0 if result.success else 1


def plot_fleet(inst: FleetInstance, paths: list[list[tuple[int, int]]], out: Path, title: str) -> None:
    """The map, each agent's path (a line), start (circle) and goal (cross)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agv_aco.plain import replace_atomically
    from agv_aco.plotting import draw_map

    grid = inst.grid
    fig, ax = plt.subplots(figsize=(min(14, 3 + grid.width / 6), min(10, 2 + grid.height / 6)))
    draw_map(ax, grid, grid_lines=grid.n_cells <= 2500)
    colours = plt.cm.tab20(np.linspace(0, 1, max(inst.n_agents, 2)))
    for i in range(inst.n_agents):
        xy = np.array([grid.centre(c) for c in (paths[i] if paths else [])]) if paths else np.zeros((0, 2))
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], color=colours[i], lw=1.2, alpha=0.8)
        s, g = grid.centre(inst.starts[i]), grid.centre(inst.goals[i])
        ax.plot(*s, "o", color=colours[i], ms=4)
        ax.plot(*g, "x", color=colours[i], ms=5)
    ax.set_title(title)
    replace_atomically(out, lambda tmp: fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".").lower() or "png"))
    plt.close(fig)


# --- solvers ------------------------------------------------------------------------------------------------
def run_solvers(args: argparse.Namespace) -> int:
    """Print every fleet solver, its options, their defaults and what they do."""
    for name in solver_names():
        info = solver_info(name)
        print(f"{name}: {info.description}")
        for key, value in info.defaults.items():
            doc = info.docs.get(key, "")
            print(f"    {key} = {value!r}" + (f"  # {doc}" if doc else ""))
    return 0


# --- bench --------------------------------------------------------------------------------------------------
def run_bench_command(args: argparse.Namespace) -> int:
    """Check everything, run the sweep (resuming), write the figures, print a table; 1 if every run failed."""
    from envs.eval.fleet_bench import aggregate, bench_map, figure_paths, run_bench, write_figures
    from envs.eval.manifest import manifest_path
    from envs.eval.store import lock_path

    limit = check_time_limit(args.time_limit)
    moves = check_moves(args.moves)
    counts = parse_agent_counts(args.agents)
    seeds_n = check_int("--seeds", args.seeds, 1, 1_000_000)
    specs = split_specs(args.solvers)
    if not specs:
        raise ValueError("--solvers: give at least one solver spec")
    if len(set(specs)) < len(specs):
        raise ValueError("--solvers: a spec is given twice")
    for spec in specs:
        check_spec(spec)
    maps = [bench_map(m, moves) for m in args.maps]
    ids = [m.map_id for m in maps]
    if len(set(ids)) < len(ids):
        raise ValueError(f"--maps: two maps have the id {next(i for i in ids if ids.count(i) > 1)!r}; rename one")
    for m in maps:  # more agents than the map can hold, a scen file too short: refused before any run
        free = int((~m.grid.occupancy).sum())
        if max(counts) > free:
            raise ValueError(f"--agents {max(counts)} is more than the {free} free cells of map {m.map_id}")
        if "scen" in m.source:
            m.make(max(counts), args.seed)
    out = output_file(args.out, "--out", suffix=".csv", create_parent=True)
    output_file(manifest_path(out), "the manifest of --out")
    output_file(lock_path(out), "the lock file of --out")
    if not args.no_figures:
        for path in figure_paths(out, ids).values():
            output_file(path, "a figure of --out")
    seeds = list(range(args.seed, args.seed + seeds_n))
    for spec in specs:
        name, options = parse_solver_spec(spec)
        warm_up(name, options, moves)

    def say(row: dict[str, Any]) -> None:
        if not args.quiet:
            what = f"sum of loss / bound {row['loss_ratio']:.3f}" if row["success"] and row.get("loss_ratio") else \
                (row.get("reason") or "")[:100]
            print(f"{row['map_id']} {row['solver']} {row['agents']} agents seed {row['seed']}: "
                  f"{'ok' if row['success'] else 'FAILED'} {what}", file=sys.stderr)

    t0 = time.perf_counter()
    outcome = run_bench(maps, specs, counts, seeds, limit, moves, out, overwrite=args.overwrite, progress=say)
    keys = {(m, s, k) for m in ids for s in specs for k in counts}
    mine = [r for r in outcome.rows if (r["map_id"], r["solver"], int(r["agents"])) in keys and int(r["seed"]) in seeds]
    if not args.no_figures:
        write_figures(mine, out, ids)
    print(f"{len(maps)} maps x {len(specs)} solvers x {len(counts)} agent counts x {len(seeds)} seeds: {outcome.new} new "
          f"runs, {outcome.skipped} already in {out}, {time.perf_counter() - t0:.1f} s")
    print("| map | solver | agents | runs | success | sum of loss / bound | sum of costs | runtime s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for (m, s, k), a in aggregate(mine).items():
        print(f"| {m} | {s} | {k} | {a['runs']} | {a['success_rate']:.2f} | {_fmt(a['loss_ratio'], '.3f')} | "
              f"{_fmt(a['sum_of_costs'], '.0f')} | {_fmt(a['runtime_s'], '.2f')} |")
    return 0 if any(r["success"] for r in mine) else 1
