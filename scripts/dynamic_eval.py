"""Dynamic scenes: the table, the trajectory figure and the crossing GIF of docs/dynamic.md.

    agv-aco evaluate --maps 100 --density 0.15 --dynamic 6 --workers 2 --out results/dynamic/runs.csv \\
        --planners astar,astar:local=dwa,astar:local=window,astar:local=dwa:replan=true,aco-improved,\\
aco-improved:local=dwa,aco-improved:local=window,aco-improved:local=dwa:replan=true
    python scripts/dynamic_eval.py [--csv results/dynamic/runs.csv] [--figures docs/images]

From the evaluate CSV: per spec, the rate of runs with a dynamic collision, with a static
collision, success and time to goal (successful runs), each with its 95% interval
(:mod:`agv_aco.stats`: Wilson for rates, t for means), replans per run; then, per global planner,
the paired ratio of dynamic-collision runs of each local planner to pure pursuit's on the same maps
and seeds, with a paired bootstrap interval. ``--figures`` also draws ``dynamic_trajectories.png``
(pure pursuit and DWA on one map among the same obstacles) and ``dynamic_crossing.gif`` (the head-on
crossing of ``tests/test_dwa.py``).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from agv_aco.stats import mean_ci, proportion_ci


def _f(v: str) -> float:
    try:
        return float(v)
    except ValueError:
        return math.nan


def _pct(e) -> str:
    return "n/a" if e.n == 0 else f"{100 * e.value:.0f}% [{100 * e.low:.0f}, {100 * e.high:.0f}]"


def _boot(pp: dict, other: dict, keys: list, n: int = 4000) -> str:
    """Percentile interval of the paired ratio (runs with a dynamic collision, spec / pure pursuit), (map, seed) resampled."""
    if not keys:
        return "n/a"
    x = np.array([pp[k] for k in keys], dtype=float)
    y = np.array([other[k] for k in keys], dtype=float)
    idx = np.random.default_rng(0).integers(0, len(keys), size=(n, len(keys)))
    a, b = x[idx].sum(axis=1), y[idx].sum(axis=1)
    r = b[a > 0] / a[a > 0]
    return f"[{np.percentile(r, 2.5):.2f}, {np.percentile(r, 97.5):.2f}]"


def table(rows: list[dict[str, str]]) -> str:
    by: dict[str, list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        by[r["planner"]].append(r)
    out = ["| spec | runs | dynamic collision | static collision | success | time to goal s (ok) | replans / run |",
           "|---|---:|---:|---:|---:|---:|---:|"]
    for spec, rs in by.items():
        n = len(rs)
        dyn = proportion_ci(sum(_f(r["dynamic_collisions"]) > 0 for r in rs), n)
        sta = proportion_ci(sum(_f(r["static_collisions"]) > 0 for r in rs), n)
        ok = proportion_ci(sum(r["success"] == "true" for r in rs), n)
        ttg = mean_ci([_f(r["time_to_goal_s"]) for r in rs if r["success"] == "true"])
        rep = mean_ci([_f(r["replans"]) for r in rs])
        out.append(f"| `{spec}` | {n} | {_pct(dyn)} | {_pct(sta)} | {_pct(ok)} | {ttg} | {rep.value:.2f} |")
    out.append("")
    out.append("| global planner | local planner | paired runs | dynamic-collision runs vs pure pursuit | 95% bootstrap |")
    out.append("|---|---|---:|---:|---:|")
    for base in sorted({s.split(":")[0] for s in by}):
        pp = {(r["map_id"], r["seed"]): _f(r["dynamic_collisions"]) > 0 for r in by.get(base, [])}
        for spec in by:
            if spec == base or spec.split(":")[0] != base:
                continue
            other = {(r["map_id"], r["seed"]): _f(r["dynamic_collisions"]) > 0 for r in by[spec]}
            keys = sorted(set(pp) & set(other))
            a, b = sum(pp[k] for k in keys), sum(other[k] for k in keys)
            ratio = f"{b}/{a} = {b / a:.2f}" if a else f"{b}/0"
            out.append(f"| `{base}` | `{spec[len(base) + 1:]}` | {len(keys)} | {ratio} | {_boot(pp, other, keys)} |")
    return "\n".join(out)


def trajectory_figure(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agv_aco.planners import plan
    from envs.env import AGVGridEnv
    from envs.episode import run_episode
    from envs.eval.cases import generated_cases
    from envs.local import LocalConfig, LocalDriver
    from envs.tracking import PurePursuit

    case = generated_cases(4, (20, 20), 0.15, 0)[3]
    res = plan(case.grid, case.start, case.goal, planner="astar")
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    for ax, name in zip(axes, ("pure pursuit", "DWA"), strict=True):
        env = AGVGridEnv(map=case.grid, start=case.start, goal=case.goal, waypoints=res.path, planner=None,
                         dynamic_obstacles=6, time_limit=80)
        if name == "DWA":
            d = LocalDriver(LocalConfig(local="dwa"), "astar")
            d.bind(env)
            act = d.act
        else:
            d = PurePursuit.from_env(env)
            act = d
        traces: list[np.ndarray] = []
        env.reset(seed=0)
        d.reset()
        steps = [0]

        def stop(info, env=env, traces=traces, steps=steps) -> bool:
            traces.append(env.obstacle_positions())
            steps[0] += 1
            return steps[0] > 800

        ep = run_episode(env, act, seed=0, on_reset=d.reset, stop=stop)
        g = case.grid
        ax.imshow(g.occupancy, cmap="Greys", extent=(0, g.width, 0, g.height), origin="upper")
        wp = g.centres(res.path)
        ax.plot(wp[:, 0], wp[:, 1], "--", color="tab:blue", lw=1, label="A* path")
        ob = np.array(traces)
        for j in range(ob.shape[1]):
            ax.plot(ob[:, j, 0], ob[:, j, 1], color="tab:orange", lw=0.6, alpha=0.7, label="obstacles" if j == 0 else None)
        tr = env.trajectory
        ax.plot(tr[:, 0], tr[:, 1], color="tab:purple", lw=1.6, label="AGV")
        for _t, x, y in env.collision_log:
            ax.plot(x, y, "rx", ms=8, mew=2)
        info = ep.info
        ax.set_title(f"{name}: {'goal' if info['is_success'] else 'no goal'}, {info['dynamic_collisions']} dynamic / "
                     f"{info['static_collisions']} static collisions", fontsize=9)
        ax.set_xlim(0, g.width)
        ax.set_ylim(0, g.height)
        ax.set_aspect("equal")
        ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def crossing_gif(path: Path) -> None:
    from PIL import Image

    from agv_aco.core.grid import GridMap
    from envs.env import AGVGridEnv
    from envs.local import LocalConfig, LocalDriver
    from envs.tracking import PurePursuit

    g = GridMap(np.zeros((5, 14), bool))
    line = [(2, c) for c in range(14)]
    dyn = {"routes": [[(2, 12), (2, 1)]], "kinds": ["person"], "speed": (0.6, 0.6)}
    runs = []
    for name in ("pure pursuit", "dwa"):
        env = AGVGridEnv(map=g, start=(2, 0), goal=(2, 13), waypoints=line, planner=None, dynamic_obstacles=dyn,
                         time_limit=30, render_mode="rgb_array", render_cell_px=14)
        d = PurePursuit.from_env(env) if name == "pure pursuit" else LocalDriver(LocalConfig(local="dwa"), "astar")
        if name == "dwa":
            d.bind(env)
        obs, _ = env.reset(seed=0)
        d.reset()
        frames = [env.render()]
        for _ in range(160):
            obs, _, term, trunc, _ = env.step(d.act(obs))
            frames.append(env.render())
            if term or trunc:
                break
        runs.append(frames)
    n = max(len(r) for r in runs)
    images = []
    for k in range(0, n, 3):
        top, bottom = runs[0][min(k, len(runs[0]) - 1)], runs[1][min(k, len(runs[1]) - 1)]
        gap = np.full((6, top.shape[1], 3), 255, np.uint8)
        images.append(Image.fromarray(np.vstack((top, gap, bottom))).convert("P", palette=Image.ADAPTIVE, colors=32))
    images[0].save(path, save_all=True, append_images=images[1:], duration=150, loop=0, optimize=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", default="results/dynamic/runs.csv")
    ap.add_argument("--figures", metavar="DIR", help="also draw the trajectory figure and the crossing GIF here")
    args = ap.parse_args()
    with open(args.csv, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    print(table(rows))
    if args.figures:
        out = Path(args.figures)
        out.mkdir(parents=True, exist_ok=True)
        trajectory_figure(out / "dynamic_trajectories.png")
        crossing_gif(out / "dynamic_crossing.gif")
        print(f"wrote {out / 'dynamic_trajectories.png'} and {out / 'dynamic_crossing.gif'}")


if __name__ == "__main__":
    main()
