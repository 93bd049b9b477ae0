"""Figures and claim-by-claim numbers from an `agv-aco evaluate` CSV (docs/evaluation.md is built from them).

    python scripts/evaluate_report.py --csv results/evaluate/paper-20x20.csv \
        [--images docs/images] [--prefix eval_] [--report results/evaluate/report.md]

Writes ``<prefix>clearance.png`` (footprint clearance per planner), ``<prefix>collisions.png``
(collision rate and collisions per run), ``<prefix>trajectories.png`` (one map, each planner's
planned path and driven trajectory, collisions marked; the map is the first on which the
corner-cutting A* collides and every other planner's run exists, re-driven here) and a Markdown
report: the summary table, paired per-map comparisons (with 95% CIs) and the claim checks.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from script_paths import ROOT, add_docs  # noqa: E402

from agv_aco.maps import random_map  # noqa: E402
from agv_aco.specs import split_specs  # noqa: E402
from agv_aco.stats import mean_ci, proportion_ci  # noqa: E402
from envs.eval.plotting import draw_rollout  # noqa: E402
from envs.eval.rollout import RolloutRecord, rollout  # noqa: E402
from envs.eval.store import read_records  # noqa: E402
from envs.eval.summary import paired_collisions, summarize, summary_markdown  # noqa: E402
from envs.eval.sweep import DEFAULT_PLANNERS  # noqa: E402

UNSAFE, BASIC, IMPROVED, OPT = "astar:corner_cutting=true", "aco-basic", "aco-improved", "astar"


def _planners(recs: Sequence[RolloutRecord]) -> list[str]:
    """The planners in the records: the default four in their order first, then the others as they appear."""
    seen: list[str] = []
    for r in recs:
        if r.planner not in seen:
            seen.append(r.planner)
    first = [p for p in split_specs(DEFAULT_PLANNERS) if p in seen]
    return first + [p for p in seen if p not in first]


def clearance_figure(recs: Sequence[RolloutRecord], out: Path) -> None:
    """Box plots plus points of the per-run minimum and mean footprint clearance, per planner."""
    names = _planners(recs)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=False)
    rng = np.random.default_rng(0)
    for ax, key, title in ((axes[0], "min_clearance", "minimum footprint clearance per run (m)"),
                           (axes[1], "mean_clearance", "mean footprint clearance per run (m)")):
        data = [[getattr(r, key) for r in recs if r.planner == n and r.driven] for n in names]
        ax.boxplot(data, showfliers=False, widths=0.5)
        for i, d in enumerate(data, 1):
            ax.plot(i + rng.uniform(-0.18, 0.18, len(d)), d, ".", alpha=0.35, markersize=4)
        ax.set_xticks(range(1, len(names) + 1), [n.replace(":", ":\n") for n in names], fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.axhline(0.0, color="tab:red", linewidth=0.8)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def collisions_figure(recs: Sequence[RolloutRecord], out: Path) -> None:
    """Collision rate (Wilson 95% CI) and the distribution of collisions per run, per planner."""
    names = _planners(recs)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    est = [proportion_ci(sum(r.collisions >= 1 for r in recs if r.planner == n and r.driven),
                         sum(r.driven for r in recs if r.planner == n)) for n in names]
    x = np.arange(len(names))
    v = np.array([e.value for e in est])
    err = np.clip(np.array([[e.value - e.low for e in est], [e.high - e.value for e in est]]), 0.0, None)
    axes[0].bar(x, 100 * v, yerr=100 * err, capsize=4, color="tab:red", alpha=0.7)
    axes[0].set_xticks(x, [n.replace(":", ":\n") for n in names], fontsize=8)
    axes[0].set_ylabel("runs with >= 1 collision (%)")
    axes[0].set_ylim(0, 105)
    axes[0].set_title("collision rate, 95% Wilson interval", fontsize=10)
    bins = np.arange(0, 12)
    width = 0.8 / len(names)
    for i, n in enumerate(names):
        c = np.array([min(r.collisions, 10) for r in recs if r.planner == n and r.driven])
        counts = np.array([(c == b).sum() for b in bins[:-1]])
        axes[1].bar(bins[:-1] + (i - (len(names) - 1) / 2) * width, counts, width, label=n)
    axes[1].set_xticks(bins[:-1], [str(b) for b in bins[:-2]] + ["10+"])
    axes[1].set_xlabel("collisions in the run")
    axes[1].set_ylabel("runs")
    axes[1].set_title("collisions per run", fontsize=10)
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def _grid_of(map_id: str):
    """Rebuild a generated map from its id ``random-HxW-dD-sS``."""
    _, hw, d, s = map_id.split("-")
    h, w = (int(v) for v in hw.split("x"))
    return random_map(h, w, float(d[1:]), seed=int(s[1:]))


def example_map(recs: Sequence[RolloutRecord]) -> str | None:
    """The first map where the corner-cutting A* collides and aco-improved reaches the goal."""
    by = {(r.map_id, r.planner): r for r in recs if r.seed == 0}
    for (m, p), r in by.items():
        if p == UNSAFE and r.collisions >= 1 and (m, IMPROVED) in by and by[(m, IMPROVED)].success \
                and (m, BASIC) in by and by[(m, BASIC)].collisions >= 1:
            return m
    return None


def trajectories_figure(map_id: str, names: Sequence[str], out: Path, env_kwargs: dict | None = None) -> list[RolloutRecord]:
    """Re-drive each planner on one generated map; panels with the planned path, the trajectory and collisions."""
    grid = _grid_of(map_id)
    start, goal = (0, 0), (grid.height - 1, grid.width - 1)
    n = len(names)
    cols = min(n, 2)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 5.4 * rows), squeeze=False)
    recs = []
    for ax, name in zip(axes.flat, names, strict=False):
        rec = rollout(grid, start, goal, name, 0, map_id=map_id, env_kwargs=env_kwargs, keep_trajectory=True)
        recs.append(rec)
        draw_rollout(ax, grid, rec, start, goal)
        outcome = "goal" if rec.success else ("stuck" if rec.stuck else "timed out")
        ax.set_title(f"{name}\nplanned {rec.planned_length:.1f} m, {int(rec.turns)} turns, {int(rec.corner_cuts)} cut corners\n"
                     f"{outcome}, {int(rec.collisions)} collisions, min clearance {rec.min_clearance:.2f} m", fontsize=8)
        ax.legend(loc="lower left", fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return recs


def paired(recs: Sequence[RolloutRecord], a: str, b: str, key: str, only_success: bool = False) -> str:
    """Mean of b - a over the (map, seed) pairs where both have a finite value (95% CI), and how often b < a."""
    ia = {(r.map_id, r.seed): r for r in recs if r.planner == a}
    diffs = []
    for r in recs:
        if r.planner != b or (r.map_id, r.seed) not in ia:
            continue
        o = ia[(r.map_id, r.seed)]
        if only_success and not (r.success and o.success):
            continue
        x, y = getattr(o, key), getattr(r, key)
        if np.isfinite(x) and np.isfinite(y):
            diffs.append(y - x)
    if not diffs:
        return f"{b} - {a} ({key}): no pairs"
    e = mean_ci(diffs)
    d = np.array(diffs)
    return (f"{b} - {a} ({key}): {e.value:+.3f} [{e.low:+.3f}, {e.high:+.3f}] over {e.n} pairs; "
            f"{b} lower in {(d < -1e-9).sum()}, equal in {(abs(d) <= 1e-9).sum()}, higher in {(d > 1e-9).sum()}")


def _pct(e) -> str:
    return "n/a" if e.n == 0 else f"{100 * e.value:.0f}% [{100 * e.low:.0f}, {100 * e.high:.0f}]"


def per_map_table(recs: Sequence[RolloutRecord]) -> str:
    """Markdown: per map and planner, goal / clean / collided runs out of the runs (for a few named maps)."""
    names = _planners(recs)
    maps = list(dict.fromkeys(r.map_id for r in recs))
    lines = ["| map | task | " + " | ".join(f"`{n}`" for n in names) + " |", "|---|---|" + "---:|" * len(names)]
    for m in maps:
        rs = [r for r in recs if r.map_id == m]
        cells = []
        for n in names:
            x = [r for r in rs if r.planner == n]
            nf = sum(not r.plan_success for r in x)
            cells.append(f"{sum(r.success for r in x)} / {sum(r.success and r.collisions == 0 for r in x)} / "
                         f"{sum(r.driven and r.collisions >= 1 for r in x)} of {len(x)}" + (f" ({nf} no plan)" if nf else ""))
        lines.append(f"| `{m}` | {rs[0].start} -> {rs[0].goal} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def claims(recs: Sequence[RolloutRecord]) -> list[str]:
    """The claim checks as Markdown bullets."""
    out = []
    names = _planners(recs)
    if UNSAFE in names and IMPROVED in names:
        p = paired_collisions(recs, UNSAFE, IMPROVED)
        out.append(f"- Where `{UNSAFE}` collided ({p['unsafe_collided']} runs), `{IMPROVED}` collided in "
                   f"{p['safe_collided']} of the {p['paired']} paired runs ({_pct(p['safe_rate'])}).")
    if BASIC in names and IMPROVED in names:
        p = paired_collisions(recs, BASIC, IMPROVED)
        out.append(f"- Where `{BASIC}` collided ({p['unsafe_collided']} runs), `{IMPROVED}` collided in "
                   f"{p['safe_collided']} of the {p['paired']} paired runs.")
    driven = [r for r in recs if r.driven]
    cut = [r for r in driven if r.corner_cuts > 0]
    clean = [r for r in driven if r.corner_cuts == 0]
    k_cut, k_clean = sum(r.collisions >= 1 for r in cut), sum(r.collisions >= 1 for r in clean)
    out.append(f"- Paths with >= 1 cut corner: {len(cut)} runs, {k_cut} collided ({_pct(proportion_ci(k_cut, len(cut)))}); "
               f"paths without: {len(clean)} runs, {k_clean} collided ({_pct(proportion_ci(k_clean, len(clean)))}).")
    for n in names:
        rs = [r for r in recs if r.planner == n and r.plan_success]
        if rs:
            valid, failed = sum(r.plan_valid for r in rs), sum(not r.plan_success for r in recs if r.planner == n)
            out.append(f"- `{n}` ({rs[0].rules}): dead-corner steps per path {mean_ci([r.dead_corner_steps for r in rs])}, "
                       f"paths with one {sum(r.dead_corner_steps > 0 for r in rs)}/{len(rs)}; dead-end steps (fixpoint) "
                       f"{mean_ci([r.dead_end_steps for r in rs])}; cut corners per path "
                       f"{mean_ci([r.corner_cuts for r in rs])}; plans valid under their own rules {valid}/{len(rs)}; "
                       f"plan failures {failed}.")
    if BASIC in names and IMPROVED in names:
        for key, ok in (("turns", False), ("planned_length", False), ("driven_turns", True), ("driven_length", True),
                        ("time_to_goal_s", True)):
            out.append(f"- {paired(recs, BASIC, IMPROVED, key, ok)}" + (" (both reached the goal)" if ok else ""))
    if OPT in names and IMPROVED in names:
        for key, ok in (("planned_length", False), ("turns", False), ("time_to_goal_s", True)):
            out.append(f"- {paired(recs, OPT, IMPROVED, key, ok)}" + (" (both reached the goal)" if ok else ""))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--csv", default="results/evaluate/paper-20x20.csv")
    ap.add_argument("--images", default=None, help="figure folder (default: docs/images with --docs)")
    add_docs(ap)
    ap.add_argument("--prefix", default="eval_")
    ap.add_argument("--report", default="results/evaluate/report.md")
    ap.add_argument("--example", help="map id for the trajectory figure (default: chosen as in the docstring)")
    ap.add_argument("--no-trajectories", action="store_true")
    args = ap.parse_args(argv)
    recs = read_records(args.csv)
    if not recs:
        raise SystemExit(f"no rows in {args.csv}")
    default = ROOT / "docs" / "images" if args.docs else ROOT / "results" / "evaluate" / "images"
    img = Path(args.images) if args.images else default
    img.mkdir(parents=True, exist_ok=True)
    names = _planners(recs)
    clearance_figure(recs, img / f"{args.prefix}clearance.png")
    collisions_figure(recs, img / f"{args.prefix}collisions.png")
    lines = [f"# Evaluation report: {args.csv}", "", summary_markdown(summarize(recs, names)), "", "## Claims", ""]
    lines += claims(recs)
    if len({r.map_id for r in recs}) <= 20:
        lines += ["", "Per map: reached the goal / without a collision / collided, of the runs", "", per_map_table(recs)]
    if not args.no_trajectories:
        ex = args.example or example_map(recs)
        if ex is not None:
            fp = recs[0].footprint_length, recs[0].footprint_width
            tr = trajectories_figure(ex, names, img / f"{args.prefix}trajectories.png", {"footprint": fp})
            lines += ["", f"Trajectory figure: map `{ex}`: " + "; ".join(
                f"`{r.planner}` {'goal' if r.success else 'no goal'}, {int(r.collisions)} collisions" for r in tr)]
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
