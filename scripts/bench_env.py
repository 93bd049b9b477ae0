"""Benchmark AGVGridEnv: steps/s of one env, reset time, and the split between physics, rays and the rest.

    python scripts/bench_env.py [--steps 3000] [--repeats 5] [--rays 16]

Every figure is the median over ``--repeats`` runs. The split times each part alone at the poses
of a recorded random-action run: ``physics`` is ``World.step`` for ``frame_skip`` substeps,
``rays`` the numba ray march, ``clearance`` the footprint clearance, ``rest`` the remainder of
``env.step`` (observation, reward, progress, info). ``pymunk rays`` is the same rays cast with
pymunk's ``segment_query_first``, for comparison; ``tracker`` is one call of the pure-pursuit tracker.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import gymnasium as gym
import numpy as np
import pymunk

from envs import register_envs
from envs.sensors import cast_rays_into, footprint_clearance
from envs.tracking import PurePursuit


def _actions(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = np.empty((n, 2), dtype=np.float32)
    for k in range(0, n, 10):  # hold each command for 1 s: the AGV moves around instead of jittering
        a[k:k + 10] = (rng.uniform(0.2, 1.0), rng.uniform(-1, 1))
    return a


def bench_steps(env: gym.Env, actions: np.ndarray) -> tuple[float, list[tuple[float, float, float]]]:
    """Seconds per step over ``actions`` (resets excluded) and the poses visited."""
    env.reset(seed=0)
    poses = []
    total = 0.0
    for a in actions:
        t = time.perf_counter()
        _, _, term, trunc, info = env.step(a)
        total += time.perf_counter() - t
        poses.append(info["pose"])
        if term or trunc:
            env.reset()
    return total / len(actions), poses


def bench_parts(env: gym.Env, poses: list, actions: np.ndarray) -> dict[str, float]:
    """Seconds per step of physics, rays, clearance (and pymunk rays), each timed alone at the recorded poses."""
    u = env.unwrapped
    g = u.grid
    out: dict[str, float] = {}
    u.reset(seed=0)
    w, agv = u.world, u.vehicle
    total = 0.0
    vmax, wmax = u.spec_agv.max_speed, u.spec_agv.max_yaw_rate
    for k0 in range(0, len(actions), 200):  # restart from a recorded pose every 200 steps (not timed)
        w.build(g)
        w.add_vehicle(agv, poses[k0])
        t = time.perf_counter()
        for a in actions[k0:k0 + 200]:
            agv.command(float(a[0]) * vmax, float(a[1]) * wmax)
            w.step(u.frame_skip)
        total += time.perf_counter() - t
    out["physics"] = total / len(actions)
    buf = np.empty(u.n_rays)
    t = time.perf_counter()
    for x, y, th in poses:
        cast_rays_into(g.occupancy, g.cell_size, x, y, th, u.vehicle.angles, u.ray_range, buf)
    out["rays"] = (time.perf_counter() - t) / len(poses)
    t = time.perf_counter()
    for x, y, th in poses:
        footprint_clearance(g.occupancy, g.cell_size, x, y, th, u.spec_agv.length, u.spec_agv.width)
    out["clearance"] = (time.perf_counter() - t) / len(poses)
    # pymunk segment queries for the same rays
    w.build(g)
    w.add_vehicle(agv, poses[0])
    agv.shape.filter = pymunk.ShapeFilter(categories=1)
    filt = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ 1)
    sub = poses[: max(1, len(poses) // 4)]
    t = time.perf_counter()
    for x, y, th in sub:
        for a in u.vehicle.angles:
            end = (x + u.ray_range * math.cos(th + a), y + u.ray_range * math.sin(th + a))
            w.space.segment_query_first((x, y), end, 0.0, filt)
    out["pymunk rays"] = (time.perf_counter() - t) / len(sub)
    return out


def bench_tracker(env: gym.Env, n: int) -> tuple[float, float]:
    """Seconds per ``PurePursuit`` call and per env step while the tracker drives the default A* path."""
    tracker = PurePursuit.from_env(env)
    obs, _ = env.reset(seed=0)
    tracker.reset()
    t_act = t_step = 0.0
    for _ in range(n):
        t0 = time.perf_counter()
        a = tracker(obs)
        t1 = time.perf_counter()
        obs, _, term, trunc, _ = env.step(a)
        t_step += time.perf_counter() - t1
        t_act += t1 - t0
        if term or trunc:
            obs, _ = env.reset()
            tracker.reset()
    return t_act / n, t_step / n


def bench_reset(env_id: str, n: int, **kwargs: object) -> float:
    """Seconds per ``reset()`` of ``env_id``."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(n):
        env.reset()
    return (time.perf_counter() - t) / n


def bench_reset_planning(n: int) -> float:
    """Seconds per ``reset()`` of AGVGrid-v0 when A* runs every time (plan cache cleared)."""
    env = gym.make("AGVGrid-v0")
    env.reset(seed=0)
    total = 0.0
    for _ in range(n):
        env.unwrapped.tasks.plan_cache.clear()
        t = time.perf_counter()
        env.reset()
        total += time.perf_counter() - t
    return total / n


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--rays", type=int, default=16)
    args = p.parse_args(argv)
    register_envs()  # the AGVGrid-v0 ids (already done by importing envs; idempotent)
    actions = _actions(args.steps, 1)
    rows: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        """Record one repeat's figure."""
        rows.setdefault(key, []).append(value)

    raw = gym.make("AGVGrid-v0", n_rays=args.rays).unwrapped
    wrapped = gym.make("AGVGrid-v0", n_rays=args.rays)
    bench_steps(raw, actions[:200])  # warm up (numba, caches)
    for _ in range(args.repeats):
        step_s, poses = bench_steps(raw, actions)
        add("env.step, unwrapped", step_s)
        add("env.step, gym.make (checker + order wrappers)", bench_steps(wrapped, actions)[0])
        for k, v in bench_parts(raw, poses, actions).items():
            add(k, v)
        act_s, _ = bench_tracker(raw, args.steps)
        add("PurePursuit tracker(obs)", act_s)
        add("reset, fixed map (A* path cached)", bench_reset("AGVGrid-v0", 200, n_rays=args.rays))
        add("reset, fixed map, planning A* each time", bench_reset_planning(100))
        add("reset, new random 20x20 map + A*", bench_reset("AGVGridRandom-v0", 50, n_rays=args.rays))
    med = {k: statistics.median(v) for k, v in rows.items()}
    step = med["env.step, unwrapped"]
    med["rest (obs, reward, progress, info)"] = step - med["physics"] - med["rays"] - med["clearance"]
    print(f"AGVGrid-v0, 20x20 default map, {args.rays} rays, frame_skip 5 (0.1 s/step); "
          f"median of {args.repeats} x {args.steps} steps\n")
    made = med["env.step, gym.make (checker + order wrappers)"]
    print(f"steps/s (unwrapped): {1.0 / step:,.0f}    steps/s (gym.make): {1.0 / made:,.0f}\n")
    print("| part | us per step / ms per reset | share of step |")
    print("|---|---:|---:|")
    for key in ("env.step, unwrapped", "env.step, gym.make (checker + order wrappers)", "physics", "rays", "clearance",
                "rest (obs, reward, progress, info)", "pymunk rays", "PurePursuit tracker(obs)"):
        share = f"{100 * med[key] / step:.0f}%" if key in ("physics", "rays", "clearance", "rest (obs, reward, progress, info)") \
            else ""
        print(f"| {key} | {med[key] * 1e6:.1f} us | {share} |")
    for key in rows:
        if key.startswith("reset"):
            print(f"| {key} | {med[key] * 1e3:.2f} ms | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
