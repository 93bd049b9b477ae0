"""Benchmark the paper-setting sweep: 100 random 20x20 maps (density 0.3) x the 4 default planners.

    python scripts/bench_evaluate.py [--repeats 3] [--workers 2] [--maps 100]

Each repeat runs ``agv-aco evaluate --maps N --seed 0 --workers K --overwrite`` as a fresh process
(interpreter start, imports, worker start-up and numba cache loads included) into a temporary CSV
and times it end to end. Prints every wall time, the median, and the median per run. The target
of issue 5 is <= 300 s for 100 maps x 4 planners with 2 workers on the project's 2-core machine.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--maps", type=int, default=100)
    args = ap.parse_args(argv)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.csv"
        cmd = [sys.executable, "-m", "envs.cli", "evaluate", "--maps", str(args.maps), "--seed", "0", "--workers",
               str(args.workers), "--overwrite", "--quiet", "--out", str(out)]
        for i in range(args.repeats):
            t0 = time.perf_counter()
            r = subprocess.run(cmd, capture_output=True, text=True)
            dt = time.perf_counter() - t0
            if r.returncode != 0:
                print(r.stdout, r.stderr)
                return 1
            times.append(dt)
            n = len(out.read_text().splitlines()) - 1
            print(f"repeat {i + 1}: {dt:.1f} s wall for {n} runs ({1000 * dt / n:.0f} ms per run)")
    med = statistics.median(times)
    runs = 4 * args.maps
    print(f"median {med:.1f} s over {args.repeats} repeats ({1000 * med / runs:.0f} ms per run, "
          f"{args.workers} workers); target <= 300 s: {'met' if med <= 300 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
