"""Tables as lists of plain dicts: Markdown, CSV and the number format they share."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from agv_aco.plain import csv_text


def fmt(v: Any, digits: int = 3) -> str:
    """A table cell: floats with ``digits`` decimals (empty when not finite), anything else as text."""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else f"{v:.{digits}f}"
    return str(v)


def to_markdown(rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None, digits: int = 3) -> str:
    """A GitHub Markdown table of ``rows`` (columns default to the first row's keys)."""
    if not rows:
        return ""
    cols = list(columns or rows[0].keys())
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r.get(c, ""), digits) for c in cols) + " |")
    return "\n".join(lines)


def write_csv(rows: Sequence[dict[str, Any]], path: str | os.PathLike) -> None:
    """Write rows as CSV (union of keys, in first-seen order; cells by :func:`agv_aco.plain.csv_text`)."""
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: csv_text(r.get(k)) for k in cols})
