"""`agv-aco reproduce`: the project's main job -- the paper's Table 2 protocol, figures, multi-map run, ablation.

Runs basic and improved ACO with the same seeds on the default 20x20 map (30 seeds, M = 50,
NC_max = 50), prints Table 2 beside the paper's numbers, runs the same comparison across random maps,
optionally the ablation, and writes CSV / JSON / Markdown tables and PNG figures to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agv_aco.core.moves import move_matrix
from agv_aco.experiments import protocols
from agv_aco.experiments.tables import fmt, to_markdown, write_csv
from agv_aco.maps import default_task, random_maps, resolve_map
from agv_aco.plain import jsonable
from agv_aco.planners import parse_planner_spec
from agv_aco.planners.aco.pheromone import initial_pheromone
from agv_aco.plotting import plot_convergence, plot_initial_pheromone, plot_path_panels
from envs.cli.plan import parse_cell


def add_parser(sub) -> None:
    """Register the ``reproduce`` subcommand on an argparse subparsers object."""
    p = sub.add_parser(
        "reproduce", help="reproduce the paper's Table 2 (the main job)",
        description="Reproduce the paper's Table 2: basic vs improved ACO over SEEDS runs on one map (default: the "
                    "built-in 20x20 map, corner to corner), the same across random 20x20 maps, and optionally the "
                    "ablation. Prints the tables and writes CSV/JSON/Markdown and figures to --out.",
    )
    p.add_argument("--map", default="default", help="map file or 'default' (the built-in 20x20 map)")
    p.add_argument("--start", type=parse_cell, help="start cell ROW,COL (default: top-left)")
    p.add_argument("--goal", type=parse_cell, help="goal cell ROW,COL (default: bottom-right)")
    p.add_argument("--seeds", type=int, default=30, help="runs per planner, seeds 0..N-1 (default 30, as the paper)")
    p.add_argument("--ants", type=int, default=50, help="ants M (default 50)")
    p.add_argument("--iterations", type=int, default=50, help="iterations NC_max (default 50)")
    p.add_argument("--maps", type=int, default=20, help="random 20x20 maps for the multi-map run (default 20; 0 = skip)")
    p.add_argument("--ablation", action="store_true", help="also run the ablation (each improvement alone, all, all but one)")
    p.add_argument("--basic", default="aco-basic", help="basic planner spec NAME[:key=value...] (default aco-basic)")
    p.add_argument("--improved", default="aco-improved", help="improved planner spec (default aco-improved)")
    p.add_argument("--out", default="results/reproduce", help="output folder (default results/reproduce)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _pm(mean: float, std: float, digits: int = 3) -> str:
    return "" if not np.isfinite(mean) else f"{mean:.{digits}f} +- {std:.{digits}f}"


def format_table2(rows: list[dict[str, Any]]) -> list[dict[str, str]]:
    """Table 2 as display strings: mean +- std, ratio, the paper's values and ratio, the A* optima."""
    out = []
    for r in rows:
        digits = 4 if r["key"].endswith("_s") else 3
        opt = ""
        if np.isfinite(r["astar_basic_rules"]):
            opt = f"{r['astar_basic_rules']:.3f} / {r['astar_improved_rules']:.3f}"
        out.append({
            "indicator": r["indicator"], "basic ACO": _pm(r["basic_mean"], r["basic_std"], digits),
            "improved ACO": _pm(r["improved_mean"], r["improved_std"], digits),
            "ratio impr/basic": fmt(r["ratio"]), "paper basic": fmt(r["paper_basic"]),
            "paper improved": fmt(r["paper_improved"]), "paper ratio": fmt(r["paper_ratio"]),
            "A* optimum (basic / improved rules)": opt,
            "medians basic / improved": f"{fmt(r['basic_median'], digits)} / {fmt(r['improved_median'], digits)}",
        })
    return out


def _save(rows: list[dict[str, Any]], out: Path, stem: str, md: str) -> None:
    write_csv(rows, out / f"{stem}.csv")
    (out / f"{stem}.json").write_text(json.dumps(jsonable(rows), indent=1))
    (out / f"{stem}.md").write_text(md + "\n", encoding="utf-8")


def run(args: argparse.Namespace) -> int:
    """Run the protocol, print the tables and write tables and figures to ``args.out``; 0 on success."""
    t0 = time.perf_counter()
    if args.seeds < 1 or args.maps < 0:
        raise ValueError("--seeds must be >= 1 and --maps >= 0")
    grid = resolve_map(args.map)
    d_start, d_goal = default_task(grid)
    start, goal = args.start or d_start, args.goal or d_goal
    bname, bopts = parse_planner_spec(args.basic)
    iname, iopts = parse_planner_spec(args.improved)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = not args.quiet
    command = "agv-aco reproduce " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "agv-aco reproduce"

    t2 = protocols.table2(grid, start, goal, args.seeds, args.ants, args.iterations, bname, iname, bopts, iopts, progress)
    shown = format_table2(t2.rows)
    md = to_markdown(shown)
    header = (f"Table 2 on {grid.name or args.map} ({grid.height}x{grid.width}), {start} -> {goal}: {args.seeds} seeds, "
              f"M = {args.ants}, NC_max = {args.iterations}; basic = {args.basic}, improved = {args.improved}. "
              "Times are this machine's seconds (the paper's are MATLAB's): compare ratios; "
              "the medians are robust to other load on the machine.")
    print(header)
    print(md)
    _save(t2.rows, out, "table2", f"{header}\n\n{md}\n\nReproduce: `{command}`")
    summary: dict[str, Any] = {"command": command, "map": grid.name, "start": start, "goal": goal, "seeds": args.seeds,
                               "ants": args.ants, "iterations": args.iterations, "astar": t2.astar,
                               "basic_best": t2.basic.best().to_dict(), "improved_best": t2.improved.best().to_dict()}
    if not args.no_plots:
        b, i = t2.basic.best(), t2.improved.best()
        plot_path_panels(grid, {
            f"(a) {bname}: best of {args.seeds} runs, length {b.length:.3f}, {b.turns} turns": b.path,
            f"(b) {iname}: best of {args.seeds} runs, length {i.length:.3f}, {i.turns} turns": i.path,
        }, start, goal, out=out / "figure7_paths.png")
        plot_convergence({bname: t2.basic.history(), iname: t2.improved.history()},
                         title=f"best-so-far length, mean +- std over {args.seeds} seeds ({grid.name})",
                         optimum={f"A* ({bname} rules)": t2.astar["basic_rules"],
                                  f"A* ({iname} rules)": t2.astar["improved_rules"]},
                         out=out / "convergence.png")
        d = move_matrix(grid, False, "single", grid.index(goal))
        tau0, info = initial_pheromone(grid, d, start, goal, 20.0)
        plot_initial_pheromone(grid, tau0, info["suboptimal_vertices"], start, goal,
                               title=f"eq. 6 initial pheromone ({info['init_mode']}), sub-optimal "
                                     f"path length {fmt(info['suboptimal_length'])}",
                               out=out / "initial_pheromone.png")
    rows = protocols.ablation(grid, start, goal, args.seeds, args.ants, args.iterations,
                              variants=protocols.BASELINES, progress=progress)
    variant_cols = ["variant", "length_mean", "length_std", "astar", "gap_pct", "optimal_runs", "turns_mean",
                    "iterations_to_stable_mean", "stuck_total_mean", "clearance_min_mean", "run_time_s_mean"]
    md = to_markdown(rows, variant_cols)
    print(f"\nBasic ACO readings beside the improved one ({args.seeds} seeds; A* under each row's rules)")
    print(md)
    _save(rows, out, "baselines", md)
    summary["baselines"] = rows
    if args.maps:
        maps = random_maps(args.maps, 20, 0.3, seed=1000)
        rows = protocols.multi_map(maps, args.seeds, args.ants, args.iterations, [bname, iname], progress)
        agg = protocols.aggregate(rows)
        cols = ["planner", "maps", "gap_pct", "gap_pct_max", "optimal_runs", "turns_mean", "iterations_to_stable_mean",
                "stuck_total_mean", "success_mean"]
        md = to_markdown(agg, cols)
        print(f"\nAcross {args.maps} random 20x20 maps (density 0.3, seeds 1000..), {args.seeds} seeds each: "
              "gap = mean best length over A* optimum (same rules), in %")
        print(md)
        _save(rows, out, "multimap", to_markdown(rows, ["map", "planner", "length_mean", "astar", "gap_pct",
                                                         "optimal_runs", "turns_mean", "iterations_to_stable_mean"]))
        _save(agg, out, "multimap_summary", md)
        ratios = protocols.paired_ratios(rows, bname, iname)
        md = to_markdown(ratios)
        print(f"\nPaired ratios {iname}/{bname} per map (mean, min, max over maps; maps where improved is lower)")
        print(md)
        _save(ratios, out, "multimap_ratios", md)
        summary["multimap"] = agg
        summary["multimap_ratios"] = ratios
    if args.ablation:
        rows = protocols.ablation(grid, start, goal, args.seeds, args.ants, args.iterations, progress=progress)
        md = to_markdown(rows, variant_cols)
        print(f"\nAblation ({args.seeds} seeds, same seeds for every row)")
        print(md)
        _save(rows, out, "ablation", md)
        summary["ablation"] = rows
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(jsonable(summary), indent=1))
    print(f"\nwrote {out}/ in {summary['wall_time_s']:.1f} s")
    return 0
