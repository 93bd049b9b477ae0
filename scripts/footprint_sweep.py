"""Footprint sweep: the same planners' paths driven with AGVs from small to near one cell wide.

    python scripts/footprint_sweep.py [--maps 100] [--widths 0.3,0.4,...] [--aspect 1.5] \
        [--workers 2] [--out results/evaluate/footprint] [--figure docs/images/eval_footprint.png]

For each width W the footprint is ``aspect * W`` long by ``W`` wide (the default 0.6 x 0.4 m AGV has
aspect 1.5) and the sweep of ``agv-aco evaluate`` runs on the paper's random 20x20 maps (density
0.3, seeds 0..N-1, corner to corner), one resumable CSV per width. The plans do not depend on the
footprint (same seeds), so the curves show where each planner's paths stop being drivable. Prints
and writes a Markdown table (success, clean success = goal without a collision, and collision
rate per planner and width) and a figure (the same with 95% Wilson CIs). The dotted line marks
the width at which the footprint's half diagonal reaches half a cell, ``W = 1 / sqrt(1 + aspect^2)``
(in cell units): beyond it, turning in place in a cell next to an obstacle sweeps the corners of
the footprint into the obstacle.

The simulator refuses a footprint that touches an obstacle or the map edge at its start pose (the
start cell's centre, facing the first waypoint). Such maps are left out of that width's sweep and
counted in the table's ``maps`` column: the footprint cannot start there, so a run would measure
nothing but the start.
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

from agv_aco.specs import split_specs  # noqa: E402
from agv_aco.stats import Estimate, proportion_ci  # noqa: E402
from envs.env import AGVGridEnv  # noqa: E402
from envs.eval.cases import MapCase, generated_cases  # noqa: E402
from envs.eval.summary import summarize  # noqa: E402
from envs.eval.sweep import DEFAULT_PLANNERS, run_sweep  # noqa: E402

DEFAULT_WIDTHS = "0.3,0.4,0.5,0.55,0.6,0.7,0.8,0.9,0.95"
KEYS = ("success", "clean", "collision_rate")
#: the row of a planner without a single recorded run at a width (every run failed): n/a everywhere
NO_RUNS = dict.fromkeys(KEYS, proportion_ci(0, 0))


def _pct(e: Estimate) -> str:
    return "n/a" if e.n == 0 else f"{100 * e.value:.0f}%"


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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maps", type=int, default=100)
    ap.add_argument("--size", type=int, default=20)
    ap.add_argument("--density", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--widths", default=DEFAULT_WIDTHS, help=f"footprint widths in m (default {DEFAULT_WIDTHS})")
    ap.add_argument("--aspect", type=float, default=1.5, help="length / width (default 1.5, the default AGV's)")
    ap.add_argument("--planners", default=DEFAULT_PLANNERS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/evaluate/footprint", help="folder of the per-width CSVs and the table")
    ap.add_argument("--figure", default="docs/images/eval_footprint.png")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    widths = [float(w) for w in args.widths.split(",")]
    specs = split_specs(args.planners)
    cases = generated_cases(args.maps, args.size, args.density, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table: dict[float, dict[str, dict]] = {}
    n_maps: dict[float, int] = {}
    failed = 0
    t0 = time.perf_counter()
    for w in widths:
        fp = (round(args.aspect * w, 4), w)
        fitting = [c for c in cases if fits_at_start(c, fp)]
        n_maps[w] = len(fitting)
        if not fitting:
            table[w] = {}
            print(f"width {w:g} m (footprint {fp[0]:g} x {fp[1]:g}): fits at the start of none of the {len(cases)} maps")
            continue
        res = run_sweep(fitting, specs, [args.seed], out / f"w{w:g}-a{args.aspect:g}.csv", workers=args.workers,
                        env_kwargs={"footprint": fp}, progress=not args.quiet)
        table[w] = {r["planner"]: r for r in summarize(res.records, specs)}
        print(f"width {w:g} m (footprint {fp[0]:g} x {fp[1]:g}): {res.new} new runs, {time.perf_counter() - t0:.0f} s so far")
        if res.errors:
            failed += len(res.errors)
            print(f"width {w:g} m: {len(res.errors)} runs failed (not in the CSV); the first:\n{res.errors[0]}", file=sys.stderr)
    wall = time.perf_counter() - t0

    head = "| width m | length m | maps | " + " | ".join(f"`{s}` success / clean / collision rate" for s in specs) + " |"
    lines = [head, "|" + "---:|" * (3 + len(specs))]
    for w in widths:
        cells = []
        for s in specs:
            r = table[w].get(s, NO_RUNS)
            cells.append(" / ".join(_pct(r[k]) for k in KEYS))
        lines.append(f"| {w:g} | {args.aspect * w:.3g} | {n_maps[w]} | " + " | ".join(cells) + " |")
    md = "\n".join(lines)
    w_turn = 1.0 / math.sqrt(1.0 + args.aspect ** 2)
    note = (f"{args.maps} random {args.size}x{args.size} maps (density {args.density:g}), aspect {args.aspect:g}, "
            f"{wall:.0f} s wall with {args.workers} workers; half diagonal = half a cell at W = {w_turn:.3f} m; "
            "maps = the maps at whose start the footprint fits (the others cannot start and are left out).")
    print(note)
    print(md)
    (out / f"table-a{args.aspect:g}.md").write_text(note + "\n\n" + md + "\n", encoding="utf-8")

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharex=True)
    for s in specs:
        for ax, key in zip(axes, KEYS, strict=True):
            e = [table[w].get(s, NO_RUNS)[key] for w in widths]
            v = np.array([x.value for x in e]) * 100
            lo = np.array([x.low for x in e]) * 100
            hi = np.array([x.high for x in e]) * 100
            (line,) = ax.plot(widths, v, "o-", label=s, markersize=4)
            ax.fill_between(widths, lo, hi, color=line.get_color(), alpha=0.15)
    for ax, title in ((axes[0], "reached the goal (%)"), (axes[1], "reached the goal without a collision (%)"),
                      (axes[2], "runs with >= 1 collision (%)")):
        ax.axvline(w_turn, color="0.4", linestyle=":", linewidth=1)
        ax.set_xlabel(f"footprint width (m; length = {args.aspect:g} x width; cell = 1 m)")
        ax.set_title(title, fontsize=10)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=120)
    plt.close(fig)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
