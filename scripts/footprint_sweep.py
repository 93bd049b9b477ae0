"""Footprint sweep: rule-only vs footprint-aware A* and improved ACO, driven with AGVs of growing size.

    python scripts/footprint_sweep.py [--maps 100] [--widths 0.4,0.55,0.7,0.85,1.0] [--aspects 1.5,1] \
        [--workers 2] [--out results/evaluate/footprint] [--figure docs/images/eval_footprint.png]

Maps: ``--maps`` random 20x20 maps (density 0.2, seeds 0..N-1) with open 5x5 patches around the start
(2, 2) and the goal (17, 17), plus warehouse layouts with one-cell aisles (``maps/warehouse-24x24.map``
and a generated 29x41 one), start (1, 1) to goal (H-2, W-2). For each aspect A and width W the AGV is
``A * W`` long by ``W`` wide; four planners run on every map: ``astar`` and ``aco-improved`` (the
paper's forbidden-grid rule, footprint-blind) and the same two with ``footprint=LxW`` (margin 0.05 m).
Per planner and footprint: planning success, collision rate (driven runs with >= 1 collision),
clean success (goal without a collision) over all maps and over the maps where a safe path exists
(footprint-aware A* is complete, so: where it planned), path length over the point-robot A* optimum,
turns and time to goal, with 95% intervals (Wilson for rates, t for means). Writes one resumable
CSV per footprint, a Markdown table and a figure.

The simulator refuses a footprint that touches an obstacle or the map edge at its start pose (the
start cell's centre, facing the first waypoint of A*'s path); such maps are left out of that
footprint's sweep and the table's ``maps`` column counts the rest.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from script_paths import add_docs, figure_path  # noqa: E402

from agv_aco.core.grid import GridMap  # noqa: E402
from agv_aco.maps.generate import random_map  # noqa: E402
from agv_aco.maps.io import load_map  # noqa: E402
from agv_aco.maps.warehouse import warehouse  # noqa: E402
from agv_aco.stats import Estimate, mean_ci, proportion_ci  # noqa: E402
from envs.env import AGVGridEnv  # noqa: E402
from envs.eval.cases import MapCase  # noqa: E402
from envs.eval.rollout import rollout  # noqa: E402

DEFAULT_WIDTHS = "0.4,0.55,0.7,0.85,1.0"
KINDS = ("astar", "aco-improved", "astar+fp", "aco-improved+fp")


def _pct(e: Estimate) -> str:
    return "n/a" if e.n == 0 else f"{100 * e.value:.0f}%"


def patch_map(seed: int, size: int = 20, density: float = 0.2, patch: int = 2) -> MapCase:
    """A random map with open (2 patch + 1)^2 squares around start (patch, patch) and goal (size-1-patch, ...)."""
    s, e = (patch, patch), (size - 1 - patch, size - 1 - patch)
    g = random_map(size, size, density, seed=seed, start=s, goal=e)
    occ = g.occupancy.copy()
    occ[: 2 * patch + 1, : 2 * patch + 1] = False
    occ[size - 2 * patch - 1:, size - 2 * patch - 1:] = False
    return MapCase(f"patch-{size}x{size}-d{density:g}-s{seed}", GridMap(occ, name=f"patch-s{seed}"), s, e,
                   {"generator": {"size": [size, size], "density": density, "seed": seed, "patch": patch}})


def warehouse_cases() -> list[MapCase]:
    """The committed 24x24 warehouse and a generated larger one, (1, 1) to (H-2, W-2)."""
    out = []
    for name, g in (("warehouse-24x24", load_map(Path(__file__).resolve().parent.parent / "maps" / "warehouse-24x24.map")),
                    ("warehouse-gen-29x41", warehouse(shelf_rows=14, shelf_cols=6))):
        out.append(MapCase(name, g, (1, 1), (g.height - 2, g.width - 2), {"file": name}))
    return out


def fits_at_start(case: MapCase, footprint: tuple[float, float]) -> bool:
    """Whether the simulator accepts the footprint at the case's start pose (the env's own check, on A*'s path)."""
    env = AGVGridEnv(map=case.grid, start=case.start, goal=case.goal, footprint=footprint)
    try:
        env.reset(seed=0)
    except ValueError as exc:
        if "does not fit at the start" in str(exc):
            return False
        raise
    finally:
        env.close()
    return True


class Runs:
    def __init__(self, records: list, errors: list[str]):
        self.records, self.errors, self.new = records, errors, len(records)


def _one(job: tuple) -> tuple:
    case, spec, seed, fp = job
    try:
        return rollout(case.grid, case.start, case.goal, spec, seed, map_id=case.map_id,
                       env_kwargs={"footprint": fp}), None
    except Exception as exc:  # noqa: BLE001 - reported, the sweep goes on
        return None, f"{case.map_id} {spec}: {exc!r}"


def run_all(cases: list[MapCase], specs: list[str], seed: int, fp: tuple, workers: int, csv_path: Path) -> Runs:
    """Every (case, spec) once, with ``workers`` processes; the rows go to ``csv_path`` (rewritten)."""
    import csv
    from multiprocessing import get_context

    jobs = [(c, s, seed, fp) for c in cases for s in specs]
    if workers > 1:
        with get_context("spawn").Pool(workers) as pool:
            out = pool.map(_one, jobs, chunksize=4)
    else:
        out = [_one(j) for j in jobs]
    records = [r for r, _ in out if r is not None]
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        rows = [r.to_row() for r in records]
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return Runs(records, [e for _, e in out if e is not None])


def _rows(records, spec: str) -> list:
    return [r for r in records if r.planner == spec]


def summarize_kind(records, spec: str, optimum: dict[str, float], exists: set[str]) -> dict[str, Estimate]:
    rows = _rows(records, spec)
    driven = [r for r in rows if r.driven]
    clean = [r for r in rows if r.success and r.collisions == 0]
    safe = [r for r in rows if r.map_id in exists]
    ratios = [r.planned_length / optimum[r.map_id] for r in rows if r.plan_success and optimum.get(r.map_id)]
    return {
        "planned": proportion_ci(sum(r.plan_success for r in rows), len(rows)),
        "collision": proportion_ci(sum(r.collisions > 0 for r in driven), len(driven)),
        "clean": proportion_ci(len(clean), len(rows)),
        "clean_safe": proportion_ci(sum(r.success and r.collisions == 0 for r in safe), len(safe)),
        "length_ratio": mean_ci(ratios),
        "turns": mean_ci([r.turns for r in rows if r.plan_success]),
        "time": mean_ci([r.time_to_goal_s for r in rows if r.success]),
    }


def _mean(e: Estimate, digits: int = 2) -> str:
    return "n/a" if e.n == 0 or not math.isfinite(e.value) else f"{e.value:.{digits}f}"


def _ci(e: Estimate) -> str:
    return "n/a" if e.n == 0 else f"{100 * e.value:.0f}% [{100 * e.low:.0f}, {100 * e.high:.0f}]"


def turn_cost_study(cases: list[MapCase], args: argparse.Namespace, out: Path) -> int:
    """Footprint-aware A* and improved ACO at several turn costs: turns, 45-degree turn units, length, time to goal."""
    fl, fw = (float(v) for v in args.extra.split(",")[0].split("x"))
    costs = [float(v) for v in args.turn_costs.split(",")]
    lines = ["| planner | turn_cost m | planned | turns | 45-degree turns | length m | time to goal s | collisions |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    t0 = time.perf_counter()
    fitting = [c for c in cases if fits_at_start(c, (fl, fw))]
    for base in ("astar", "aco-improved"):
        for tc in costs:
            spec = f"{base}:footprint={fl:g}x{fw:g}:turn_cost={tc:g}"
            res = run_all(fitting, [spec], args.seed, (fl, fw), args.workers, out / f"turn-cost-{base}-{tc:g}.csv")
            rows = res.records
            ok = [r for r in rows if r.plan_success]
            from agv_aco import plan

            units = [plan(c.grid, c.start, c.goal, planner=base, seed=args.seed, footprint=(fl, fw),
                          turn_cost=tc).stats.get("turn_units", 0) for c in fitting]
            lines.append(f"| `{base}` | {tc:g} | {len(ok)}/{len(rows)} | {_mean(mean_ci([r.turns for r in ok]), 2)} | "
                         f"{_mean(mean_ci([u for u in units if u]), 2)} | "
                         f"{_mean(mean_ci([r.planned_length for r in ok]), 2)} | "
                         f"{_mean(mean_ci([r.time_to_goal_s for r in rows if r.success]), 1)} | "
                         f"{sum(r.collisions > 0 for r in rows if r.driven)} |")
    note = (f"turn_cost study, footprint {fl:g} x {fw:g} m, {len(fitting)} maps, {time.perf_counter() - t0:.0f} s wall "
            f"with {args.workers} workers (means over planned / successful runs)")
    print(note)
    print("\n".join(lines))
    (out / "turn_cost.md").write_text(note + "\n\n" + "\n".join(lines) + "\n", encoding="utf-8")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maps", type=int, default=100)
    ap.add_argument("--density", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--widths", default=DEFAULT_WIDTHS, help=f"footprint widths in m (default {DEFAULT_WIDTHS})")
    ap.add_argument("--aspects", default="1.5,1", help="length / width ratios (default 1.5,1)")
    ap.add_argument("--extra", default="1.0x0.7", help="more LxW footprints for the table (default 1.0x0.7)")
    ap.add_argument("--turn-costs", default="",
                    help="instead of the sweep: the effect of turn_cost (e.g. 0,0.5,2) at the first --extra footprint")
    ap.add_argument("--no-warehouse", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/evaluate/footprint", help="folder of the per-footprint CSVs and the table")
    ap.add_argument("--figure", default=None, help="default docs/images/eval_footprint.png with --docs, else in --out")
    add_docs(ap)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    widths = [float(w) for w in args.widths.split(",")]
    aspects = [float(a) for a in args.aspects.split(",")]
    cases = [patch_map(args.seed + i, density=args.density) for i in range(args.maps)]
    if not args.no_warehouse:
        cases += warehouse_cases()
    out = Path(args.out)
    args.figure = figure_path(args.figure, args.docs, "eval_footprint.png", "evaluate/footprint") \
        if args.figure or args.docs else out / "eval_footprint.png"
    out.mkdir(parents=True, exist_ok=True)
    if args.turn_costs:
        return turn_cost_study(cases, args, out)
    from agv_aco import plan

    optimum = {c.map_id: plan(c.grid, c.start, c.goal, planner="astar").length for c in cases}
    table: dict[tuple[float, float], dict] = {}
    failed = 0
    t0 = time.perf_counter()
    todo = [(aspect, w, (round(aspect * w, 4), w)) for aspect in aspects for w in widths]
    for text in filter(None, args.extra.split(",")):
        fl, fw = (float(v) for v in text.split("x"))
        todo.append((round(fl / fw, 4), fw, (fl, fw)))
    if True:
        for aspect, w, fp in todo:
            tag = f"{fp[0]:g}x{fp[1]:g}"
            specs = ["astar", "aco-improved", f"astar:footprint={tag}", f"aco-improved:footprint={tag}"]
            fitting = [c for c in cases if fits_at_start(c, fp)]
            key = (aspect, w)
            if not fitting:
                table[key] = {"maps": 0, "warehouse": 0}
                print(f"footprint {tag}: fits at the start of none of the {len(cases)} maps")
                continue
            res = run_all(fitting, specs, args.seed, fp, args.workers, out / f"fp-{tag}.csv")
            exists = {r.map_id for r in _rows(res.records, specs[2]) if r.plan_success}
            row: dict = {"maps": len(fitting), "warehouse": sum(c.map_id.startswith("warehouse") for c in fitting),
                         "exists": len(exists)}
            for kind, spec in zip(KINDS, specs, strict=True):
                row[kind] = summarize_kind(res.records, spec, optimum, exists)
                row[kind + ":wh"] = summarize_kind([r for r in res.records if r.map_id.startswith("warehouse")],
                                                   spec, optimum, exists)
            table[key] = row
            print(f"footprint {tag}: {res.new} new runs, {time.perf_counter() - t0:.0f} s so far")
            if res.errors:
                failed += len(res.errors)
                print(f"footprint {tag}: {len(res.errors)} runs failed (not in the CSV); the first:\n{res.errors[0]}",
                      file=sys.stderr)
    wall = time.perf_counter() - t0
    head = ("| aspect | L x W m | maps (safe path) | planner | planned | collision rate | clean success "
            "| clean where safe | length / optimum | turns | time to goal s |")
    lines = [head, "|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for (aspect, w), row in table.items():
        if not row.get("maps"):
            lines.append(f"| {aspect:g} | {aspect * w:.3g} x {w:g} | 0 | (fits at no start) | | | | | | | |")
            continue
        for kind in KINDS:
            e = row[kind]
            lines.append(f"| {aspect:g} | {aspect * w:.3g} x {w:g} | {row['maps']} ({row['exists']}) | `{kind}` | "
                         f"{_pct(e['planned'])} | {_ci(e['collision'])} | {_ci(e['clean'])} | {_ci(e['clean_safe'])} | "
                         f"{_mean(e['length_ratio'], 3)} | {_mean(e['turns'], 1)} | {_mean(e['time'], 1)} |")
    md = "\n".join(lines)
    wh = ["| L x W m | planner | warehouse runs planned | collisions | clean |", "|---|---|---:|---:|---:|"]
    for (aspect, w), row in table.items():
        if row.get("warehouse"):
            for kind in KINDS:
                e = row[kind + ":wh"]
                wh.append(f"| {aspect * w:.3g} x {w:g} | `{kind}` | {e['planned'].value * e['planned'].n:.0f}/"
                          f"{e['planned'].n} | {e['collision'].value * e['collision'].n:.0f}/{e['collision'].n} | "
                          f"{e['clean'].value * e['clean'].n:.0f}/{e['clean'].n} |")
    note = (f"{args.maps} random 20x20 maps (density {args.density:g}, open 5x5 patches at start and goal) + "
            f"{0 if args.no_warehouse else 2} warehouse maps; {wall:.0f} s wall with {args.workers} workers; "
            "maps = maps where the footprint fits at the start, (safe path) = of those, where footprint-aware A* "
            "found one; intervals 95% (Wilson).")
    print(note)
    print(md)
    print("\n".join(wh))
    (out / "table.md").write_text(note + "\n\n" + md + "\n\nWarehouse maps only:\n\n" + "\n".join(wh) + "\n",
                                  encoding="utf-8")

    fig, axes = plt.subplots(len(aspects), 3, figsize=(15, 4.0 * len(aspects)), squeeze=False)
    for ai, aspect in enumerate(aspects):
        for kind in KINDS:
            for ax, key in zip(axes[ai], ("planned", "collision", "clean"), strict=True):
                es = [table[(aspect, w)][kind][key] if table[(aspect, w)].get("maps") else proportion_ci(0, 0)
                      for w in widths]
                v = np.array([e.value if e.n else np.nan for e in es]) * 100
                lo = np.array([e.low if e.n else np.nan for e in es]) * 100
                hi = np.array([e.high if e.n else np.nan for e in es]) * 100
                (line,) = ax.plot(widths, v, "o-" if "+fp" in kind else "s--", label=kind, markersize=4)
                ax.fill_between(widths, lo, hi, color=line.get_color(), alpha=0.15)
        for ax, title in zip(axes[ai], ("planned (%)", "driven runs with >= 1 collision (%)",
                                        "clean success: goal, no collision (%)"), strict=True):
            ax.axvline(1.0 / math.sqrt(1.0 + aspect ** 2), color="0.4", linestyle=":", linewidth=1)
            ax.set_xlabel(f"footprint width (m; length = {aspect:g} x width; cell = 1 m)")
            ax.set_title(title, fontsize=10)
            ax.set_ylim(-3, 103)
            ax.grid(alpha=0.3)
        axes[ai][0].legend(fontsize=8)
    fig.tight_layout()
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=110)
    plt.close(fig)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
