"""Benchmark moving obstacles and DWA: env steps/s with and without obstacles (one process), one DWA step.

    python scripts/bench_dynamic.py [--steps 3000] [--repeats 5] [--obstacles 8]

One env on a 20x20 random map (density 0.15), random held actions. The static and the dynamic env
are timed alternately in the same process, ``--repeats`` times each, and the medians and their
ratio are printed (the target: the dynamic env at least a quarter of the static env's steps/s and
at least 5,000 steps/s). ``DWA step`` is the median time of one :class:`envs.local.dwa.DWA`
command (8 speeds incl. one reverse x 11 yaw rates = 88 samples, 2 s horizon) at the poses of a
DWA-driven run among the obstacles.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from agv_aco.planners import plan
from envs.env import AGVGridEnv
from envs.local.dwa import DWA


def _actions(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = np.empty((n, 2), dtype=np.float32)
    for k in range(0, n, 10):
        a[k:k + 10] = (rng.uniform(0.2, 1.0), rng.uniform(-1, 1))
    return a


def steps_per_s(env: AGVGridEnv, actions: np.ndarray) -> float:
    env.reset(seed=0)
    total, n = 0.0, 0
    for a in actions:
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        total += time.perf_counter() - t
        n += 1
        if term or trunc:
            env.reset()
    return n / total


def dwa_step_times(n_obstacles: int, steps: int) -> list[float]:
    env = AGVGridEnv(map={"size": 20, "density": 0.15}, dynamic_obstacles=n_obstacles, time_limit=1e6)
    env.reset(seed=0)
    res = plan(env.grid, env.start, env.goal, planner="astar")
    env.reset(seed=0, options={"map": env.grid, "waypoints": res.path})
    dwa = DWA()
    dwa.bind(env)
    dwa.reset()
    out = []
    for _ in range(steps):
        t = time.perf_counter()
        a = dwa.act()
        out.append(time.perf_counter() - t)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset(seed=len(out), options={"map": env.grid, "waypoints": res.path})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--obstacles", type=int, default=8)
    args = ap.parse_args()
    actions = _actions(args.steps, 0)
    static = AGVGridEnv(map={"size": 20, "density": 0.15}, time_limit=1e6)
    dynamic = AGVGridEnv(map={"size": 20, "density": 0.15}, dynamic_obstacles=args.obstacles, time_limit=1e6)
    steps_per_s(static, actions[:200])  # compile and warm up
    steps_per_s(dynamic, actions[:200])
    s_rates, d_rates = [], []
    for _ in range(args.repeats):
        s_rates.append(steps_per_s(static, actions))
        d_rates.append(steps_per_s(dynamic, actions))
    s_med, d_med = statistics.median(s_rates), statistics.median(d_rates)
    dwa_step_times(args.obstacles, 50)  # compile
    dwa = dwa_step_times(args.obstacles, max(500, args.steps // 3))
    print(f"static env, 20x20: {s_med:,.0f} steps/s (median of {args.repeats})")
    print(f"{args.obstacles} moving obstacles: {d_med:,.0f} steps/s, ratio {d_med / s_med:.2f} (target >= 0.25, >= 5,000/s)")
    print(f"DWA step, {args.obstacles} obstacles: median {1e3 * statistics.median(dwa):.3f} ms, "
          f"p90 {1e3 * float(np.percentile(dwa, 90)):.3f} ms over {len(dwa)} steps (target <= 1 ms median)")


if __name__ == "__main__":
    main()
