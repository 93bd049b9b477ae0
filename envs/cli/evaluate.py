"""`agv-aco evaluate`: drive every planner's paths in the simulator over many maps; CSV rows and a summary."""

from __future__ import annotations

import argparse
import importlib
import json
import time
from pathlib import Path

from agv_aco.specs import parse_options, split_specs
from envs.cli.plan import parse_cell
from envs.config import EnvConfig
from envs.eval.cases import file_cases, generated_cases
from envs.eval.specs import check_specs
from envs.eval.summary import summarize, summary_markdown
from envs.eval.sweep import DEFAULT_PLANNERS, run_sweep
from envs.rl.drivers import register_driver_kinds


def parse_size(text: str) -> int | tuple[int, int]:
    """``"20"`` -> 20, ``"20x30"`` -> (20, 30) (rows x cols)."""
    try:
        parts = [int(p) for p in text.lower().split("x")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size N or HxW, got {text!r}") from None
    if len(parts) == 1:
        return parts[0]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise argparse.ArgumentTypeError(f"expected a size N or HxW, got {text!r}")


def parse_footprint(text: str) -> tuple[float, float]:
    """``"0.6,0.4"`` -> (0.6, 0.4): length, width in metres."""
    try:
        a, b = (float(p) for p in text.replace("x", ",").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a footprint LENGTH,WIDTH in m, got {text!r}") from None
    return a, b


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``agv-aco evaluate`` on the subcommand parsers."""
    p = sub.add_parser(
        "evaluate", help="drive planners' paths in the physics simulator and measure safety",
        description="Plan with each planner spec on each map and seed, drive the path with the pure-pursuit tracker in "
                    "the pymunk AGV simulator, write one CSV row per run (flushed as it finishes; a rerun resumes, "
                    "skipping the (map_id, planner, seed) rows already in the file) and print a per-planner summary "
                    "with 95% confidence intervals. Maps: N random maps (top-left to bottom-right cell) and/or map "
                    "files (--map-files; start and goal: the free cells nearest the top-left and bottom-right corners "
                    "in the largest connected region, or a seeded random pair with --task random).",
    )
    p.add_argument("--planners", default=DEFAULT_PLANNERS,
                   help=f"comma-separated specs NAME[:key=value...] or PREFIX:ARG[:key=value...] (default {DEFAULT_PLANNERS})")
    p.add_argument("--maps", type=int, default=None,
                   help="random maps from the generator (default 100, or 0 when --map-files is given)")
    p.add_argument("--size", type=parse_size, default=20, help="random map size N or HxW (default 20, the paper's)")
    p.add_argument("--density", type=float, default=0.3, help="random map obstacle density (default 0.3, the paper's)")
    p.add_argument("--map-files", nargs="+", default=[], metavar="PATH",
                   help="map files: maps/*.map, MovingAI .map files (read in place), 0/1 text maps")
    p.add_argument("--task", choices=["corners", "random"], default="corners",
                   help="start/goal on map files: nearest free cells to the corners (default) or a seeded random pair")
    p.add_argument("--start", type=parse_cell, help="start cell ROW,COL on every map file (overrides --task)")
    p.add_argument("--goal", type=parse_cell, help="goal cell ROW,COL on every map file (overrides --task)")
    p.add_argument("--seed", type=int, default=0, help="base seed: random maps S..S+N-1, run seeds S..S+K-1 (default 0)")
    p.add_argument("--seeds-per-map", type=int, default=1, help="runs per (map, planner), seeds S..S+K-1 (default 1)")
    p.add_argument("--footprint", type=parse_footprint, default=(0.6, 0.4), help="AGV LENGTH,WIDTH in m (default 0.6,0.4)")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                   help="extra AGVGridEnv argument, repeatable (e.g. --env max_speed=2 --env time_limit=200)")
    p.add_argument("--stuck-time", type=float, default=8.0,
                   help="end a run as stuck after this many simulated seconds without progress (default 8)")
    p.add_argument("--out", default="results/evaluate/runs.csv", help="CSV of runs (default results/evaluate/runs.csv)")
    p.add_argument("--resume", action="store_true", default=True,
                   help="resume an existing CSV: skip its (map_id, planner, seed) rows, append the rest (the default)")
    p.add_argument("--overwrite", action="store_true", help="start a new CSV instead of resuming the existing one")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                   help="import MODULE first (in every worker too): a module that registers driver kinds")
    p.add_argument("--summary", metavar="FILE", help="also write the summary (Markdown table + JSON beside it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build the map cases, run the sweep (resuming), print the per-planner summary; 1 if any run raised."""
    register_driver_kinds()
    for m in args.imports:
        importlib.import_module(m)
    specs = split_specs(args.planners)
    parsed = check_specs(specs)  # fail fast, naming the bad spec
    if args.seeds_per_map < 1 or args.workers < 1:
        raise ValueError("--seeds-per-map and --workers must be >= 1")
    n_maps = args.maps if args.maps is not None else (0 if args.map_files else 100)
    if n_maps < 0:
        raise ValueError("--maps must be >= 0")
    cases = generated_cases(n_maps, args.size, args.density, args.seed) if n_maps else []
    if args.map_files:
        cases += file_cases(args.map_files, args.task, args.seed, args.start, args.goal)
    if not cases:
        raise ValueError("no maps: give --maps N and/or --map-files")
    env_kwargs = {"footprint": tuple(args.footprint), **EnvConfig.parse(parse_options(args.env, "an env argument"))}
    seeds = list(range(args.seed, args.seed + args.seeds_per_map))
    t0 = time.perf_counter()
    res = run_sweep(cases, specs, seeds, args.out, workers=args.workers, env_kwargs=env_kwargs,
                      stuck_time_s=args.stuck_time, overwrite=args.overwrite, progress=not args.quiet,
                      modules=args.imports)
    wall = time.perf_counter() - t0
    texts = [p.text for p in parsed]
    keys = {(c.map_id, sp, s) for c in cases for sp in texts for s in seeds}
    mine = [r for r in res.records if (r.map_id, r.planner, int(r.seed)) in keys]
    rows = summarize(mine, texts)
    md = summary_markdown(rows)
    fp = args.footprint
    head = (f"{len(cases)} maps x {len(specs)} planners x {len(seeds)} seeds, footprint {fp[0]:g} x {fp[1]:g} m: "
            f"{res.new} new runs, {res.skipped} already in {args.out}, {wall:.1f} s wall with {args.workers} worker(s). "
            "Values: mean or rate [95% CI]; collision and clearance figures over driven runs; (ok) = successful runs.")
    print(head)
    print(md)
    if args.summary:
        out = Path(args.summary)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(head + "\n\n" + md + "\n", encoding="utf-8")
        plain = [{k: (v.__dict__ if hasattr(v, "low") else v) for k, v in r.items()} for r in rows]
        out.with_suffix(".json").write_text(json.dumps({"wall_time_s": wall, "rows": plain}, indent=1, default=str))
    for e in res.errors:
        print(f"error: {e}")
    return 1 if res.errors else 0
