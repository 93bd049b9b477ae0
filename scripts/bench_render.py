"""Benchmark: the cost of one rgb_array frame against one env step, measured in the same process.

    python scripts/bench_render.py [--repeats 7] [--steps 2000] [--frames 200] [--px 24]

Drives the default map with the pure-pursuit tracker to a mid-episode state (a trajectory of a few
hundred points, the AGV between obstacles), then times, per repeat, ``--steps`` env steps (the
unwrapped env, the tracker's actions replayed) and ``--frames`` frames of ``env.render()`` (the
cached static layer) and of :func:`envs.render.draw_scene` (the reference that redraws the whole
scene, as every frame did before the static layer was cached). Prints the medians over the
repeats and the ratios frame cost / step cost; the issue's target is at most 20 steps per frame.
"""

from __future__ import annotations

import argparse
import pickle
import statistics
import time

import numpy as np

from envs.env import AGVGridEnv
from envs.render import draw_scene
from envs.tracking import PurePursuit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--px", type=int, default=24, help="pixels per cell (default 24, the env's)")
    ap.add_argument("--warm", type=int, default=300, help="tracker steps before timing (default 300)")
    args = ap.parse_args()

    env = AGVGridEnv(render_mode="rgb_array", render_cell_px=args.px, time_limit=1e6)
    tracker = PurePursuit.from_env(env)
    obs, _ = env.reset(seed=0)
    tracker.reset()
    actions = []
    for _ in range(args.warm):
        a = tracker(obs)
        actions.append(a)
        obs, *_ = env.step(a)
    env.render()  # the static layer and the trace so far
    snapshot = pickle.dumps(env)

    def reference() -> np.ndarray:
        u = env
        rays = u._last_obs[u.obs_slices["rays"]].astype(np.float64)
        return draw_scene(u.grid, u.start, u.goal_xy, u.path_xy, u.waypoint_index, u.n_waypoints, u.trajectory,
                          u.pose, rays, u.vehicle.angles, (u.spec_agv.length, u.spec_agv.width), u.render_cell_px)

    assert np.array_equal(env.render(), reference()), "the cached frame differs from the reference drawing"
    step_t, frame_t, ref_t = [], [], []
    replay = [actions[k % len(actions)] for k in range(args.steps)]
    for _ in range(args.repeats):
        clone = pickle.loads(snapshot)  # steps run on a copy, so the rendered state stays fixed
        t = time.perf_counter()
        for a in replay:
            clone.step(a)
        step_t.append((time.perf_counter() - t) / len(replay))
        t = time.perf_counter()
        for _ in range(args.frames):
            env.render()
        frame_t.append((time.perf_counter() - t) / args.frames)
        n_ref = max(5, args.frames // 10)
        t = time.perf_counter()
        for _ in range(n_ref):
            reference()
        ref_t.append((time.perf_counter() - t) / n_ref)
    step, frame, ref = (statistics.median(v) for v in (step_t, frame_t, ref_t))
    h, w = env.grid.shape
    print(f"default map {h}x{w}, {args.px} px per cell ({h * args.px}x{w * args.px} frames), trace of "
          f"{len(env.trajectory)} points, medians of {args.repeats} repeats")
    print(f"env.step (unwrapped)           {step * 1e6:9.1f} us")
    print(f"env.render() (static cached)   {frame * 1e6:9.1f} us = {frame / step:6.1f} steps")
    print(f"draw_scene (full redraw)       {ref * 1e6:9.1f} us = {ref / step:6.1f} steps")
    print(f"speed-up {ref / frame:.1f}x; target <= 20 steps per frame: {'met' if frame / step <= 20 else 'NOT met'}")


if __name__ == "__main__":
    main()
