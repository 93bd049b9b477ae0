"""Where the scripts read benchmarks and write figures, so every script runs from a fresh clone.

* ``--bench-dir``: the MovingAI/classic-map benchmark folder. Default: the committed subset in
  ``tests/data`` (3 MovingAI 32x32 maps with 221 scenario rows, and the classic 20x20 ACO map); the
  full set is ``--bench-dir ../shared/benchmarks`` (12 scenario files, 21,717 rows, the 512x512 maps),
  which the documented full-benchmark figures need.
* ``--docs``: write figures and reports into the tracked ``docs/`` (``docs/images``); without it they
  go under ``results/``, so a rerun never changes the repository by accident.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUBSET = ROOT / "tests" / "data"
FULL = ROOT.parent / "shared" / "benchmarks"


def add_bench_dir(ap: argparse.ArgumentParser) -> None:
    """``--bench-dir DIR`` (default the tests/data subset)."""
    ap.add_argument("--bench-dir", default=str(SUBSET),
                    help=f"benchmark folder with movingai/ (default {SUBSET.relative_to(ROOT)}: the committed subset; "
                         "../shared/benchmarks: the full set the documented figures use)")


def add_docs(ap: argparse.ArgumentParser) -> None:
    """``--docs``: figures and reports into docs/ instead of results/."""
    ap.add_argument("--docs", action="store_true",
                    help="write the figures (and reports) into docs/ as the documentation shows them; default: under results/")


def figure_path(given: str | Path | None, docs: bool, name: str, results: str) -> Path:
    """An explicit path as given; else ``docs/images/NAME`` with ``--docs``, ``results/RESULTS/NAME`` without."""
    if given is not None:
        return Path(given)
    return ROOT / "docs" / "images" / name if docs else ROOT / "results" / results / name


def bench_folder(path: str | Path, sub: str = "movingai") -> Path:
    """The benchmark folder's ``sub`` folder, or a SystemExit(2) message saying where it looked and what to pass."""
    p = Path(path) / sub if sub else Path(path)
    if not p.is_dir():
        sys.stderr.write(f"no benchmark folder at {p}: pass --bench-dir DIR (the tests/data subset is the default; "
                         "../shared/benchmarks for the full set)\n")
        raise SystemExit(2)
    return p


def git_commit() -> str:
    """The checked-out commit (a record's manifest names the code that made it), or "unknown" outside git."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def export_commit(commit: str, folder: str | Path) -> Path:
    """The tree of a git commit, exported (``git archive``) into ``folder/ref``: a tree to run beside this one."""
    archive = Path(folder) / "ref.tar"
    subprocess.run(["git", "archive", "-o", str(archive), commit], cwd=ROOT, check=True)
    ref = Path(folder) / "ref"
    with tarfile.open(archive) as t:
        t.extractall(ref, filter="data")
    return ref
