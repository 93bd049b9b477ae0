"""The one summary of driven runs: per planner, rates with Wilson intervals and means with t intervals.

Intervals of non-negative quantities (counts, lengths, times, clearances) are clipped at 0 by construction
(:func:`agv_aco.stats.mean_ci` ``support``); Wilson intervals lie in [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from agv_aco.stats import NONNEGATIVE, Estimate, mean_ci, proportion_ci
from envs.eval.rollout import RolloutRecord


def _est(e: Estimate, digits: int = 3, pct: bool = False) -> str:
    if e.n == 0 or math.isnan(e.value):
        return "n/a"
    if pct:
        return f"{100 * e.value:.0f}% [{100 * e.low:.0f}, {100 * e.high:.0f}]"
    return f"{e.value:.{digits}g} [{e.low:.{digits}g}, {e.high:.{digits}g}]"


def summarize(records: Sequence[RolloutRecord], order: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Per planner: rates (Wilson CIs) and means (t CIs); collision and clearance figures over driven runs.

    ``success``: reached the goal; ``clean``: reached it without a single collision (both over all runs).
    """
    by: dict[str, list[RolloutRecord]] = {}
    for r in records:
        by.setdefault(r.planner, []).append(r)
    names = [n for n in (order or []) if n in by] + [n for n in by if n not in (order or [])]
    rows = []
    for name in names:
        rs = by[name]
        driven = [r for r in rs if r.driven]
        ok = [r for r in driven if r.success]
        mins = [r.min_clearance for r in driven]
        rows.append({
            "planner": name, "runs": len(rs), "maps": len({r.map_id for r in rs}),
            "plan_success": proportion_ci(sum(r.plan_success for r in rs), len(rs)),
            "success": proportion_ci(len(ok), len(rs)),
            "clean": proportion_ci(sum(r.collisions == 0 for r in ok), len(rs)),
            "collision_rate": proportion_ci(sum(r.collisions >= 1 for r in driven), len(driven)),
            "collisions": mean_ci([r.collisions for r in driven], NONNEGATIVE),
            "contact_time_s": mean_ci([r.contact_time_s for r in driven], NONNEGATIVE),
            "min_clearance": mean_ci(mins, NONNEGATIVE),
            "worst_clearance": float(min(mins)) if mins else math.nan,
            "mean_clearance": mean_ci([r.mean_clearance for r in driven], NONNEGATIVE),
            "corner_cut_rate": proportion_ci(sum((r.corner_cuts or 0) > 0 for r in rs if r.plan_success),
                                             sum(r.plan_success for r in rs)),
            "planned_length": mean_ci([r.planned_length for r in rs], NONNEGATIVE),
            "driven_length": mean_ci([r.driven_length for r in ok], NONNEGATIVE),
            "turns": mean_ci([r.turns for r in rs], NONNEGATIVE),
            "driven_turns": mean_ci([r.driven_turns for r in ok], NONNEGATIVE),
            "time_to_goal_s": mean_ci([r.time_to_goal_s for r in ok], NONNEGATIVE),
            "plan_time_ms": mean_ci([1000 * r.plan_time_s for r in rs], NONNEGATIVE),
            "stuck_rate": proportion_ci(sum(r.stuck for r in driven), len(driven)),
            # moving obstacles (env dynamic_obstacles): runs with a collision of each kind, closest approach, replans
            "dynamic_collision_rate": proportion_ci(sum((r.dynamic_collisions or 0) >= 1 for r in driven), len(driven)),
            "static_collision_rate": proportion_ci(sum((r.static_collisions or 0) >= 1 for r in driven), len(driven)),
            "min_dynamic_clearance": mean_ci([r.min_dynamic_clearance for r in driven], NONNEGATIVE),
            "replans": mean_ci([r.replans for r in driven], NONNEGATIVE),
            # scenario tasks: planned length over the published optimum, minus 1, in % (planned runs with one)
            "optimal_gap_pct": mean_ci([round(100 * (r.planned_length / r.optimal_length - 1), 4) for r in rs
                                        if r.plan_success and math.isfinite(r.optimal_length) and r.optimal_length > 0]),
        })
    return rows


SUMMARY_COLUMNS = [
    ("planner", "planner"), ("runs", "runs"), ("success", "success"), ("clean", "clean success"),
    ("collision_rate", "collision rate"),
    ("collisions", "collisions / run"), ("min_clearance", "min clearance m"), ("worst_clearance", "worst m"),
    ("planned_length", "planned length"), ("driven_length", "driven length (ok)"), ("turns", "planned turns"),
    ("time_to_goal_s", "time to goal s (ok)"), ("plan_time_ms", "plan time ms"), ("stuck_rate", "stuck"),
]


#: shown when runs had moving obstacles
DYNAMIC_COLUMNS = [
    ("dynamic_collision_rate", "dynamic collision rate"), ("static_collision_rate", "static collision rate"),
    ("min_dynamic_clearance", "min dynamic clearance m"), ("replans", "replans / run"),
]


def summary_columns(records: Sequence[RolloutRecord]) -> list[tuple[str, str]]:
    """The summary's columns: :data:`SUMMARY_COLUMNS`, plus the gap to the optimum when a run has a published one."""
    cols = list(SUMMARY_COLUMNS)
    if any(math.isfinite(r.optimal_length) for r in records):
        cols.append(("optimal_gap_pct", "gap to optimum %"))
    if any(math.isfinite(r.min_dynamic_clearance) for r in records):  # runs among moving obstacles
        cols += DYNAMIC_COLUMNS
    return cols


def summary_markdown(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str]] = SUMMARY_COLUMNS) -> str:
    """The summary as a Markdown table: value [95% CI low, high]; rates in %."""
    head = "| " + " | ".join(t for _, t in columns) + " |"
    sep = "|" + "|".join("---" if k == "planner" else "---:" for k, _ in columns) + "|"
    lines = [head, sep]
    for r in rows:
        cells = []
        for k, _ in columns:
            v = r[k]
            if isinstance(v, Estimate):
                pct = k.endswith("rate") or k in ("success", "clean", "plan_success")
                cells.append(_est(v, 3, pct))
            elif isinstance(v, float):
                cells.append("n/a" if math.isnan(v) else f"{v:.3g}")
            else:
                cells.append(f"`{v}`" if k == "planner" else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def paired_collisions(records: Sequence[RolloutRecord], unsafe: str, safe: str) -> dict[str, Any]:
    """On the (map, seed) runs where ``unsafe`` collided: how often ``safe`` collided too."""
    idx = {(r.map_id, r.seed, r.planner): r for r in records}
    hit = [(m, s) for (m, s, p), r in idx.items() if p == unsafe and r.driven and r.collisions >= 1]
    both = [k for k in hit if (k[0], k[1], safe) in idx and idx[(k[0], k[1], safe)].driven]
    safe_coll = [k for k in both if idx[(k[0], k[1], safe)].collisions >= 1]
    return {"unsafe": unsafe, "safe": safe, "unsafe_collided": len(hit), "paired": len(both),
            "safe_collided": len(safe_coll), "safe_rate": proportion_ci(len(safe_coll), len(both))}
