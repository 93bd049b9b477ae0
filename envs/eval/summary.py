"""The one summary of driven runs: per planner, rates with Wilson intervals and means with t intervals."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from agv_aco.stats import Estimate, mean_ci, proportion_ci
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
            "collisions": mean_ci([r.collisions for r in driven]),
            "contact_time_s": mean_ci([r.contact_time_s for r in driven]),
            "min_clearance": mean_ci(mins),
            "worst_clearance": float(min(mins)) if mins else math.nan,
            "mean_clearance": mean_ci([r.mean_clearance for r in driven]),
            "corner_cut_rate": proportion_ci(sum((r.corner_cuts or 0) > 0 for r in rs if r.plan_success),
                                             sum(r.plan_success for r in rs)),
            "planned_length": mean_ci([r.planned_length for r in rs]),
            "driven_length": mean_ci([r.driven_length for r in ok]),
            "turns": mean_ci([r.turns for r in rs]),
            "driven_turns": mean_ci([r.driven_turns for r in ok]),
            "time_to_goal_s": mean_ci([r.time_to_goal_s for r in ok]),
            "plan_time_ms": mean_ci([1000 * r.plan_time_s for r in rs]),
            "stuck_rate": proportion_ci(sum(r.stuck for r in driven), len(driven)),
        })
    return rows


SUMMARY_COLUMNS = [
    ("planner", "planner"), ("runs", "runs"), ("success", "success"), ("clean", "clean success"),
    ("collision_rate", "collision rate"),
    ("collisions", "collisions / run"), ("min_clearance", "min clearance m"), ("worst_clearance", "worst m"),
    ("planned_length", "planned length"), ("driven_length", "driven length (ok)"), ("turns", "planned turns"),
    ("time_to_goal_s", "time to goal s (ok)"), ("plan_time_ms", "plan time ms"), ("stuck_rate", "stuck"),
]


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
