"""Benchmark the paper-setting sweep: 100 random 20x20 maps (density 0.3) x the 4 default planners, per backend.

    python scripts/bench_evaluate.py [--repeats 1] [--maps 100] [--modes local:1,local:2,ray:2] [--workers K]

Each mode ``BACKEND:WORKERS`` runs ``agv-aco evaluate --maps N --seed 0 --backend B --workers K
--overwrite`` as a fresh process (interpreter start, imports, pool or Ray start, numba cache loads
included) into a temporary CSV and times it end to end; the modes take turns within each repeat so
they see the same machine load. Prints every wall time, the median per mode, its ratio to the first
mode (the speed-up: first mode's time / this mode's time), and how loaded the machine was: the load
average and the share of CPU time other processes used while the benchmark ran (from /proc/stat and
this process tree's own CPU time). Checks that every mode wrote the same rows (wall times aside).
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TIMES = ("wall_time_s", "plan_time_s")


def _cpu_ticks() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine since boot, from /proc/stat."""
    with open("/proc/stat") as f:
        parts = [float(x) for x in f.readline().split()[1:]]
    hz = os.sysconf("SC_CLK_TCK")
    idle = parts[3] + (parts[4] if len(parts) > 4 else 0.0)
    return (sum(parts) - idle) / hz, sum(parts) / hz


def _busy_cpus(seconds: float = 3.0) -> float:
    """How many CPUs other processes kept busy over ``seconds`` while this benchmark ran nothing (from /proc/stat)."""
    b0, t0 = _cpu_ticks()
    time.sleep(seconds)
    b1, t1 = _cpu_ticks()
    return (b1 - b0) / max(t1 - t0, 1e-9) * (os.cpu_count() or 1)


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: (r["map_id"], r["planner"], r["seed"]))
    return [{k: v for k, v in r.items() if k not in TIMES} for r in rows]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--maps", type=int, default=100)
    ap.add_argument("--modes", default="local:1,local:2,ray:2", help="BACKEND:WORKERS,... (the first is the baseline)")
    ap.add_argument("--workers", type=int, help="only the local pool with this many workers (--modes local:K)")
    args = ap.parse_args(argv)
    if args.workers is not None:
        args.modes = f"local:{args.workers}"
    modes = [(m.split(":")[0], int(m.split(":")[1])) for m in args.modes.split(",")]
    times: dict[tuple[str, int], list[float]] = {m: [] for m in modes}
    rows: dict[tuple[str, int], list[dict[str, str]]] = {}
    n_cpu = os.cpu_count() or 1
    load0 = os.getloadavg()
    idle_before = _busy_cpus()
    busy0, total0 = _cpu_ticks()
    own = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for backend, workers in modes:
                out = Path(tmp) / f"{backend}-{workers}.csv"
                cmd = [sys.executable, "-m", "envs.cli", "evaluate", "--maps", str(args.maps), "--seed", "0",
                       "--backend", backend, "--workers", str(workers), "--overwrite", "--quiet", "--out", str(out)]
                c0 = os.times()
                t0 = time.perf_counter()
                r = subprocess.run(cmd, capture_output=True, text=True)
                dt = time.perf_counter() - t0
                c1 = os.times()
                own += (c1.children_user - c0.children_user) + (c1.children_system - c0.children_system)
                if r.returncode != 0:
                    print(r.stdout, r.stderr)
                    return 1
                times[(backend, workers)].append(dt)
                rows[(backend, workers)] = _rows(out)
                n = len(rows[(backend, workers)])
                print(f"repeat {i + 1} {backend}:{workers}: {dt:.1f} s wall for {n} runs ({1000 * dt / n:.0f} ms per run)",
                      flush=True)
    busy1, total1 = _cpu_ticks()
    load1 = os.getloadavg()
    idle_after = _busy_cpus()
    base = statistics.median(times[modes[0]])
    print(f"\n{args.maps} maps x 4 planners, {args.repeats} repeat(s), median wall time per mode:")
    for m in modes:
        med = statistics.median(times[m])
        print(f"  {m[0]}:{m[1]:<3} {med:7.1f} s   speed-up vs {modes[0][0]}:{modes[0][1]}: {base / med:.2f}x")
    # during the runs: the machine's busy CPU time less the evaluate processes' own (Ray's daemons and workers,
    # and pool workers not reaped through this process, count as "others": an upper bound)
    others = max(0.0, (busy1 - busy0) - own)
    span = total1 - total0
    print(f"machine: {n_cpu} CPUs; load average {load0[0]:.2f} before, {load1[0]:.2f} after; other processes kept "
          f"{idle_before:.2f} CPUs busy in the 3 s before and {idle_after:.2f} in the 3 s after (nothing of this "
          f"benchmark running); during the runs at most {others / max(span, 1e-9) * n_cpu:.2f} CPUs on average")
    same = all(rows[m] == rows[modes[0]] for m in modes)
    print(f"rows identical across modes (wall and plan times aside): {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
