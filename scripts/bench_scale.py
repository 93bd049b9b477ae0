"""ACO at scale: gap, success and time of ``aco-improved`` and ``aco-plus`` vs map size and on MovingAI rows.

    python scripts/bench_scale.py [--out results/scale] [--maps 5] [--seeds 3] [--sizes 20,32,64,128,256,512]
                                  [--overwrite] [--figure docs/images/scale.png]

Everything is measured in one process, both planners on the same maps, tasks and seeds, at the same
M and NC_max (the defaults, 50 x 50), so the time ratios are like for like:

1. random maps (density 0.2, corner to corner, ``--maps`` fresh maps per size from ``--map-seed``, not
   used while developing), ``--seeds`` seeds each: success, mean and median gap to A*, median time;
2. MovingAI rows (read in place from ``--bench-dir``): the 10 longest rows of maze-32-32-2, and the
   ``--big-rows`` longest of 8room_000 and maze512-1-0 (``--big-seeds`` seeds), gap to A*;
3. the ablation of ``aco-plus`` (each component off, :data:`PLUS_ABLATION`) and the local search
   alone from the heuristic's greedy path (no ants), at 128x128, 256x256 and on maze-32-32-2;
4. ns per ant step of both planners at 256x256 vs a tight roulette loop (sum 8 weights, draw, pick,
   move; no tabu list, no pheromone) over the same map's weight table, and vs the same loop with a
   tabu list (walks restart from the start at the goal), the least an ant step needs.

Writes ``scale.csv`` (one row per measured case), ``summary.json`` and the figure. A results folder
that already holds ``scale.csv`` is refused unless ``--overwrite``; an existing figure likewise.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np
from script_paths import add_bench_dir, add_docs, bench_folder, figure_path

from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.maps import default_task, random_map
from agv_aco.maps.io import load_map
from agv_aco.maps.scenarios import read_scenarios, scenario_map_path
from agv_aco.plain import write_text_atomic
from agv_aco.planners import plan, warm_up
from agv_aco.planners.aco.heuristics import heuristic_matrix
from agv_aco.planners.aco.plus import PLUS, PLUS_ABLATION, greedy_local_search
from agv_aco.planners.registry import planner_info

PLANNERS = ("aco-improved", "aco-plus")
MOVINGAI = (("maze-32-32-2-random-1.scen", "rows"), ("8room_000.map.scen", "big"), ("maze512-1-0.map.scen", "big"))


@numba.njit(cache=True)
def roulette_loop(weights, nb, start, steps, seed):
    """The tight loop an ant step is compared with: sum a cell's 8 weights, draw, pick, move."""
    np.random.seed(seed)
    cur = start
    acc_total = 0.0
    for _ in range(steps):
        total = 0.0
        for k in range(8):
            total += weights[cur, k]
        r = np.random.random() * total
        acc = 0.0
        nxt = 0
        for k in range(8):
            acc += weights[cur, k]
            if weights[cur, k] > 0.0:
                nxt = k
            if acc > r:
                break
        cur = nb[cur, nxt]
        acc_total += total
    return acc_total


@numba.njit(cache=True)
def roulette_tabu_loop(weights, nb, start, goal, steps, seed):
    """The same loop with the least an ant needs on top: a tabu list (a bit set, cleared after each walk; the masked
    weights are computed once per step); a walk restarts from ``start`` at the goal or when every neighbour is taboo.
    Shows what the tabu list alone costs."""
    np.random.seed(seed)
    n = weights.shape[0]
    seen = np.zeros(n // 64 + 1, dtype=np.uint64)
    walk = np.zeros(n, dtype=np.int64)
    w = np.zeros(8)
    one = np.uint64(1)
    m = 1
    cur = start
    seen[cur >> 6] |= one << np.uint64(cur & 63)
    walk[0] = cur
    acc_total = 0.0
    for _ in range(steps):
        total = 0.0
        for k in range(8):
            j = nb[cur, k]
            free = ((seen[j >> 6] >> np.uint64(j & 63)) & one) == 0
            w[k] = weights[cur, k] if free else 0.0
            total += w[k]
        if cur == goal or total <= 0.0 or m == n:
            for t in range(m):
                seen[walk[t] >> 6] = 0
            m = 1
            cur = start
            seen[cur >> 6] |= one << np.uint64(cur & 63)
            walk[0] = cur
            continue
        r = np.random.random() * total
        acc = 0.0
        nxt = 0
        for k in range(8):
            acc += w[k]
            if w[k] > 0.0:
                nxt = k
            if acc > r:
                break
        cur = nb[cur, nxt]
        seen[cur >> 6] |= one << np.uint64(cur & 63)
        walk[m] = cur
        m += 1
        acc_total += total
    return acc_total


def run_case(grid, start, goal, planner: str, seed: int, opt: float, **options) -> dict:
    t0 = time.perf_counter()
    r = plan(grid, start, goal, planner=planner, seed=seed, **options)
    t = time.perf_counter() - t0
    return {"planner": planner, "seed": seed, "success": bool(r.success), "length": r.length, "astar": opt,
            "gap_pct": 100 * (r.length / opt - 1) if r.success else float("nan"), "time_s": t,
            "ant_steps": r.stats.get("ant_steps", 0), "setup_s": r.stats.get("setup_time_s", float("nan")),
            "local_search_s": r.stats.get("local_search_time_s", 0.0)}


def summarise(rows: list[dict]) -> dict:
    gaps = [r["gap_pct"] for r in rows if r["success"]]
    return {"runs": len(rows), "found": sum(r["success"] for r in rows),
            "gap_mean": float(np.mean(gaps)) if gaps else float("nan"),
            "gap_median": float(np.median(gaps)) if gaps else float("nan"),
            "time_median_s": statistics.median(r["time_s"] for r in rows)}


def ratio_line(rows: list[dict]) -> float:
    """Median over cases of aco-plus time / aco-improved time on the same case (map, task, seed)."""
    by = {}
    for r in rows:
        by.setdefault((r["case"], r["seed"]), {})[r["planner"]] = r["time_s"]
    ratios = [v["aco-plus"] / v["aco-improved"] for v in by.values() if len(v) == 2]
    return statistics.median(ratios) if ratios else float("nan")


def scale(args, csv_rows: list[dict], summary: dict) -> None:
    print("## random maps, density 0.2, corner to corner "
          f"({args.maps} maps x {args.seeds} seeds per size, M = 50, NC_max = 50)")
    print("| size | planner | found | gap mean % | gap median % | time median s | plus/improved time (median ratio) |")
    print("|---|---|---|---|---|---|---|")
    for size in args.sizes:
        rows = []
        for m in range(args.maps):
            grid = random_map(size, size, 0.2, seed=args.map_seed + 100 * size + m)
            s, e = default_task(grid)
            opt = plan(grid, s, e, planner="astar").length
            for seed in range(args.seeds):
                for p in PLANNERS:
                    rows.append({**run_case(grid, s, e, p, seed, opt), "group": "random", "size": size,
                                 "case": f"random{size}-{m}", "variant": p})
        ratio = ratio_line(rows)
        for p in PLANNERS:
            sm = summarise([r for r in rows if r["planner"] == p])
            summary.setdefault("random", {}).setdefault(str(size), {})[p] = sm
            print(f"| {size} | {p} | {sm['found']}/{sm['runs']} | {sm['gap_mean']:.2f} | {sm['gap_median']:.2f} | "
                  f"{sm['time_median_s']:.3f} | {ratio:.2f} |" if p == "aco-plus" else
                  f"| {size} | {p} | {sm['found']}/{sm['runs']} | {sm['gap_mean']:.2f} | {sm['gap_median']:.2f} | "
                  f"{sm['time_median_s']:.3f} | |", flush=True)
        summary["random"][str(size)]["time_ratio_median"] = ratio
        csv_rows.extend(rows)


def movingai(args, csv_rows: list[dict], summary: dict) -> None:
    bench = Path(args.bench_dir) / "scen"
    print("\n## MovingAI rows (gap to A*, which matches the published optimum)")
    print("| map | rows x seeds | planner | found | gap mean % | gap median % | time median s | time ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for scen_name, kind in MOVINGAI:
        scen = bench / scen_name
        if not scen.is_file():
            print(f"| {scen_name} | missing | | | | | | |")
            continue
        grid = load_map(scenario_map_path(scen))
        n_rows, seeds = (10, args.seeds) if kind == "rows" else (args.big_rows, args.big_seeds)
        chosen = sorted(read_scenarios(scen), key=lambda r: -r.optimal_length)[:n_rows]
        rows = []
        for i, sc in enumerate(chosen):
            opt = plan(grid, sc.start, sc.goal, planner="astar").length
            for seed in range(seeds):
                for p in PLANNERS:
                    rows.append({**run_case(grid, sc.start, sc.goal, p, seed, opt), "group": "movingai",
                                 "size": grid.height, "case": f"{grid.name}-{i}", "variant": p})
        ratio = ratio_line(rows)
        for p in PLANNERS:
            sm = summarise([r for r in rows if r["planner"] == p])
            summary.setdefault("movingai", {}).setdefault(grid.name, {})[p] = sm
            print(f"| {grid.name} ({grid.height}x{grid.width}) | {len(chosen)} x {seeds} | {p} | {sm['found']}/{sm['runs']} | "
                  f"{sm['gap_mean']:.2f} | {sm['gap_median']:.2f} | {sm['time_median_s']:.3f} | "
                  f"{ratio:.2f} |" if p == "aco-plus" else
                  f"| {grid.name} ({grid.height}x{grid.width}) | {len(chosen)} x {seeds} | {p} | {sm['found']}/{sm['runs']} | "
                  f"{sm['gap_mean']:.2f} | {sm['gap_median']:.2f} | {sm['time_median_s']:.3f} | |", flush=True)
        summary["movingai"][grid.name]["time_ratio_median"] = ratio
        csv_rows.extend(rows)


def ablation(args, csv_rows: list[dict], summary: dict) -> None:
    print(f"\n## ablation of aco-plus ({args.maps} maps x {args.seeds} seeds; maze: 10 rows x {args.seeds} seeds)")
    print("| variant | random 128 gap % (found) | random 256 gap % (found) | maze-32-32-2 gap % (found) | time median s (256) "
          "| time median s (maze) | ant steps per run (maze) |")
    print("|---|---|---|---|---|---|---|")
    cases = []
    for size in (128, 256):
        for m in range(args.maps):
            grid = random_map(size, size, 0.2, seed=args.map_seed + 100 * size + m)
            s, e = default_task(grid)
            cases.append((f"random{size}", grid, s, e))
    scen = Path(args.bench_dir) / "scen" / MOVINGAI[0][0]
    if scen.is_file():
        grid = load_map(scenario_map_path(scen))
        for sc in sorted(read_scenarios(scen), key=lambda r: -r.optimal_length)[:10]:
            cases.append(("maze32", grid, sc.start, sc.goal))
    opts = {id(c): plan(c[1], c[2], c[3], planner="astar").length for c in cases}
    groups = ("random128", "random256", "maze32")
    variants = [(name, ch) for name, ch in PLUS_ABLATION.items()] + [("improved (reference)", None),
                                                                    ("local search alone (no ants)", "ls")]
    for label, changes in variants:
        cells, t256, maze = [], [], ["-", "-"]
        for g in groups:
            rows = []
            for c in (c for c in cases if c[0] == g):
                opt = opts[id(c)]
                if changes == "ls":
                    t0 = time.perf_counter()
                    _, length = greedy_local_search(c[1], c[2], c[3], PLUS)
                    t = time.perf_counter() - t0
                    rows.append({"planner": "ls-only", "seed": 0, "success": bool(np.isfinite(length)), "length": length,
                                 "astar": opt, "gap_pct": 100 * (length / opt - 1), "time_s": t})
                else:
                    planner = "aco-improved" if changes is None else "aco-plus"
                    for seed in range(args.seeds):
                        rows.append(run_case(c[1], c[2], c[3], planner, seed, opt, **(changes or {})))
            for r in rows:
                csv_rows.append({**r, "group": "ablation", "size": g, "case": g, "variant": label})
            sm = summarise(rows)
            summary.setdefault("ablation", {}).setdefault(label, {})[g] = sm
            cells.append(f"{sm['gap_mean']:.2f} ({sm['found']}/{sm['runs']})")
            if g == "random256":
                t256.append(sm["time_median_s"])
            if g == "maze32" and rows:
                steps = [r["ant_steps"] for r in rows if r.get("ant_steps") not in (None, "")]
                maze = [f"{sm['time_median_s']:.4f}", f"{statistics.mean(steps):,.0f}" if steps else "-"]
        print(f"| {label} | " + " | ".join(cells) + f" | {t256[0]:.3f} | {maze[0]} | {maze[1]} |", flush=True)


def ns_per_step(args, summary: dict) -> None:
    grid = random_map(256, 256, 0.2, seed=args.map_seed + 100 * 256)
    s, e = default_task(grid)
    out = {}
    for p in PLANNERS:
        runs = [plan(grid, s, e, planner=p, seed=k) for k in range(args.seeds)]
        per = [(r.stats["time_s"] - r.stats["setup_time_s"] - r.stats.get("local_search_time_s", 0.0))
               / r.stats["ant_steps"] * 1e9 for r in runs]
        out[p] = statistics.median(per)
    cfg = planner_info("aco-plus").config
    d = move_matrix(grid, cfg.corner_cutting, cfg.dead_corners, grid.index(e))
    weights = np.ascontiguousarray(heuristic_matrix(grid, d, s, e, cfg.heuristic) ** cfg.beta)
    nb = np.where(neighbour_table(grid) >= 0, neighbour_table(grid), 0)
    steps = 3_000_000
    roulette_loop(weights, nb, grid.index(s), 10, 0)
    times = []
    for k in range(5):
        t0 = time.perf_counter()
        roulette_loop(weights, nb, grid.index(s), steps, k)
        times.append((time.perf_counter() - t0) / steps * 1e9)
    out["roulette_loop"] = statistics.median(times)
    roulette_tabu_loop(weights, nb, grid.index(s), grid.index(e), 10, 0)
    times = []
    for k in range(5):
        t0 = time.perf_counter()
        roulette_tabu_loop(weights, nb, grid.index(s), grid.index(e), steps, k)
        times.append((time.perf_counter() - t0) / steps * 1e9)
    out["roulette_tabu_loop"] = statistics.median(times)
    out.update({f"{p}_ratio": out[p] / out["roulette_loop"] for p in PLANNERS})
    out.update({f"{p}_ratio_tabu": out[p] / out["roulette_tabu_loop"] for p in PLANNERS})
    summary["ns_per_step_256"] = out
    print(f"\n## ns per ant step at 256x256 (median of {args.seeds} runs; setup and local search excluded)")
    print(f"tight roulette loop {out['roulette_loop']:.1f} ns; with a tabu list {out['roulette_tabu_loop']:.1f} ns; " +
          "; ".join(f"{p} {out[p]:.1f} ns ({out[p + '_ratio']:.2f}x, {out[p + '_ratio_tabu']:.2f}x)" for p in PLANNERS))


def figure(summary: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sizes = sorted(int(k) for k in summary.get("random", {}))
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for p, style in zip(PLANNERS, ("o-", "s-"), strict=True):
        ax[0].plot(sizes, [summary["random"][str(n)][p]["gap_mean"] for n in sizes], style, label=p)
        ax[1].plot(sizes, [summary["random"][str(n)][p]["time_median_s"] for n in sizes], style, label=p)
    for a, lab in zip(ax, ("mean gap to A* (%)", "median time per run (s)"), strict=True):
        a.set_xscale("log", base=2)
        a.set_xticks(sizes, [str(n) for n in sizes])
        a.set_xlabel("map side (cells), density 0.2, corner to corner")
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
        a.legend()
    ax[1].set_yscale("log")
    fig.suptitle("aco-improved vs aco-plus, M = 50, NC_max = 50 (same maps, seeds, process)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/scale")
    ap.add_argument("--figure", default=None, help="default docs/images/scale.png with --docs, else results/scale/")
    ap.add_argument("--overwrite", action="store_true")
    ap.add_argument("--maps", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--sizes", default="20,32,64,128,256,512")
    ap.add_argument("--map-seed", type=int, default=2026)
    ap.add_argument("--big-rows", type=int, default=5)
    ap.add_argument("--big-seeds", type=int, default=1)
    ap.add_argument("--skip", default="", help="comma list of parts to skip: scale,movingai,ablation,ns")
    add_bench_dir(ap)
    add_docs(ap)
    args = ap.parse_args()
    args.sizes = [int(x) for x in args.sizes.split(",") if x]
    skip = set(filter(None, args.skip.split(",")))
    out, fig_path = Path(args.out), figure_path(args.figure, args.docs, "scale.png", "scale")
    args.bench_dir = str(bench_folder(args.bench_dir))
    for f in (out / "scale.csv", fig_path):
        if f.exists() and not args.overwrite:
            print(f"refusing to overwrite {f} (pass --overwrite)", file=sys.stderr)
            return 2
    out.mkdir(parents=True, exist_ok=True)
    for p in PLANNERS:
        warm_up(p)
    shown = ("heuristic", "beta", "backtrack", "local_search", "deposit", "restart_after", "prune", "bound")
    print(f"load average before: {os.getloadavg()}, {os.cpu_count()} cores; plus defaults: "
          f"{ {k: getattr(PLUS, k) for k in shown} }")
    t0 = time.perf_counter()
    csv_rows: list[dict] = []
    summary: dict = {"args": {k: v for k, v in vars(args).items()}}
    if "scale" not in skip:
        scale(args, csv_rows, summary)
    if "movingai" not in skip:
        movingai(args, csv_rows, summary)
    if "ablation" not in skip:
        ablation(args, csv_rows, summary)
    if "ns" not in skip:
        ns_per_step(args, summary)
    summary["load_after"] = os.getloadavg()
    summary["wall_s"] = time.perf_counter() - t0
    print(f"\nload average after: {summary['load_after']}; wall {summary['wall_s']:.0f} s")
    keys = ["group", "size", "case", "variant", "planner", "seed", "success", "length", "astar", "gap_pct", "time_s",
            "ant_steps", "setup_s", "local_search_s"]
    lines = [",".join(keys)] + [",".join(str(r.get(k, "")) for k in keys) for r in csv_rows]
    write_text_atomic(out / "scale.csv", "\n".join(lines) + "\n")  # a killed run leaves the old record whole
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=1, default=str))
    if "random" in summary:
        figure(summary, fig_path)
        print(f"wrote {out / 'scale.csv'}, {out / 'summary.json'}, {fig_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
