"""Compare trained PPO/SAC baselines with pure pursuit on planned paths, on held-out random maps; plot learning curves.

    python scripts/compare_rl.py                       # the default models in models/
    python scripts/compare_rl.py --maps 20 --models a.zip b.zip --out /tmp/cmp.csv

Runs the evaluation sweep (:func:`envs.eval.sweep.run_sweep`, the same rows as ``agv-aco evaluate``) over
``--maps`` random ``--size`` maps of density ``--density`` with seeds from ``envs.rl.config.TEST_SEED_BASE``
(never used in training or in the periodic evaluation), corner to corner, for the planners
(``--planners``, driven by pure pursuit) and ``ppo:MODEL`` (or ``sac:MODEL``) for every model. Writes the CSV of runs
(``--out``; reruns resume), a Markdown summary beside it (``.md``), the learning-curve figure
(``--figure``) from the models' ``.csv`` logs and a figure of the trajectories on one map (``--trajectories``).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from script_paths import add_docs, figure_path  # noqa: E402

from agv_aco.maps import random_map  # noqa: E402
from envs.eval.cases import generated_cases  # noqa: E402
from envs.eval.plotting import draw_rollout  # noqa: E402
from envs.eval.rollout import rollout  # noqa: E402
from envs.eval.summary import summarize, summary_markdown  # noqa: E402
from envs.eval.sweep import run_sweep  # noqa: E402
from envs.rl.config import TEST_SEED_BASE  # noqa: E402
from envs.rl.drivers import config_path, log_path, register_driver_kinds  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

DEFAULT_MODELS = [Path(f"models/ppo_{o}_s{s}.zip") for s in (0, 1) for o in ("waypoints", "goal")]  # run from the repo root
COLUMNS = [
    ("planner", "planner"), ("runs", "runs"), ("success", "success"), ("clean", "clean success"),
    ("collision_rate", "collision rate"), ("collisions", "collisions / run"), ("time_to_goal_s", "time to goal s (ok)"),
    ("min_clearance", "min clearance m"), ("mean_clearance", "mean clearance m"), ("stuck_rate", "stuck"),
]


def _algo(model: Path) -> str:
    """The driver-kind prefix of a model: its config's algo (``ppo`` for configs that predate SAC)."""
    return json.loads(config_path(model).read_text())["config"].get("algo", "ppo")


def _float(v: str) -> float:
    return float(v) if v not in ("", None) else float("nan")


def plot_learning_curves(models: list[Path], out: Path) -> None:
    """Training success rate, episode reward and held-out success rate against timesteps, one line per model."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    colours = {"waypoints": ["tab:blue", "tab:cyan", "navy"], "goal": ["tab:orange", "tab:red", "gold"]}
    for m in models:
        rows = list(csv.DictReader(log_path(m).open()))
        meta = json.loads(config_path(m).read_text())
        c = meta["config"]
        label = f"{c['obs']} seed {c['seed']} ({meta['timesteps'] / 1e6:.2g}M steps, {meta['wall_s'] / 60:.1f} min)"
        tr = [r for r in rows if r["success_rate"] != ""]
        ev = [r for r in rows if r["eval_success_rate"] != ""]
        t = [int(r["timesteps"]) for r in tr]
        col = colours.get(c["obs"], ["k"]).pop(0) if colours.get(c["obs"]) else None
        axes[0].plot(t, [100 * _float(r["success_rate"]) for r in tr], label=label, color=col, lw=1.2)
        axes[1].plot(t, [_float(r["ep_reward"]) for r in tr], label=label, color=col, lw=1.2)
        axes[2].plot([int(r["timesteps"]) for r in ev], [100 * _float(r["eval_success_rate"]) for r in ev], marker="o",
                     ms=3, label=label, color=col, lw=1.2)
    axes[0].set_title("training episodes: success % (last 100)")
    axes[1].set_title("training episodes: return (last 100)")
    n_eval = json.loads(config_path(models[0]).read_text())["config"]["eval_episodes"]
    axes[2].set_title(f"held-out 20x20 maps: success % ({n_eval} maps)")
    for ax in axes:
        ax.set_xlabel("timesteps")
        ax.grid(alpha=0.3)
    axes[0].set_ylim(-3, 103)
    axes[2].set_ylim(-3, 103)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_trajectories(map_seed: int, specs: list[str], out: Path, size: int = 20, density: float = 0.2) -> None:
    """One held-out map: each spec's planned path (if any), driven trajectory and collisions, one panel per spec."""
    grid = random_map(size, size, density, seed=map_seed)
    start, goal = (0, 0), (size - 1, size - 1)
    fig, axes = plt.subplots(1, len(specs), figsize=(4.6 * len(specs), 5.0), squeeze=False)
    for ax, spec in zip(axes.flat, specs, strict=True):
        rec = rollout(grid, start, goal, spec, 0, keep_trajectory=True)
        draw_rollout(ax, grid, rec, start, goal, path_label="planned path (A*)")
        outcome = f"goal in {rec.time_to_goal_s:.1f} s" if rec.success else ("stuck" if rec.stuck else "timed out")
        driver = "pure pursuit on A*" if spec == "astar" else spec
        ax.set_title(f"{driver}\n{outcome}, {rec.collisions} collision(s), min clearance {rec.min_clearance:.2f} m",
                     fontsize=8)
        ax.legend(loc="lower left", fontsize=7)
    fig.suptitle(f"held-out map: random {size}x{size}, density {density:g}, seed {map_seed}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Sweep, summarise, plot."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", nargs="+", type=Path, default=DEFAULT_MODELS)
    p.add_argument("--planners", default="astar,aco-improved", help="comma-separated planner specs (pure pursuit)")
    p.add_argument("--ppo-planners", default="aco-improved",
                   help="extra planners whose paths the waypoints models also drive (comma-separated, '' for none)")
    p.add_argument("--maps", type=int, default=100)
    p.add_argument("--size", type=int, default=20)
    p.add_argument("--density", type=float, default=0.2)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=ROOT / "results" / "rl_comparison.csv")
    p.add_argument("--figure", type=Path, default=None, help="default: docs/images with --docs, else results/rl")
    p.add_argument("--trajectories", type=Path, default=None, help="default: docs/images with --docs, else results/rl")
    add_docs(p)
    p.add_argument("--trajectory-map", type=int, default=TEST_SEED_BASE + 16,
                   help="map seed of the trajectory figure (default: one where the goal-only agent gets stuck)")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args(argv)
    args.figure = figure_path(args.figure, args.docs, "rl_learning_curves.png", "rl")
    args.trajectories = figure_path(args.trajectories, args.docs, "rl_trajectories.png", "rl")
    register_driver_kinds()  # the ppo:PATH specs (the sweep hands the kind on to its workers)
    for m in args.models:
        if not m.is_file():
            raise SystemExit(f"compare_rl: no model {m}; train it with scripts/train_ppo.py")
    plot_learning_curves(args.models, args.figure)
    traj_specs = ["astar"] + [f"{_algo(m)}:{os.path.relpath(m)}" for m in args.models[:2]]  # the first two models
    plot_trajectories(args.trajectory_map, traj_specs, args.trajectories, args.size, args.density)
    cases = generated_cases(args.maps, size=args.size, density=args.density, seed=TEST_SEED_BASE)
    specs = [s for s in args.planners.split(",") if s] + [f"{_algo(m)}:{os.path.relpath(m)}" for m in args.models]
    specs += [f"{_algo(m)}:{os.path.relpath(m)}:planner={p}" for m in args.models for p in args.ppo_planners.split(",") if p
              and json.loads(config_path(m).read_text())["config"]["obs"] == "waypoints"]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    res = run_sweep(cases, specs, [0], args.out, workers=args.workers, overwrite=args.overwrite, progress=True)
    for e in res.errors:
        print(e, file=sys.stderr)
    table = summary_markdown(summarize(res.records, order=specs), COLUMNS)
    args.out.with_suffix(".md").write_text(
        f"{args.maps} held-out random {args.size}x{args.size} maps, density {args.density:g}, seeds "
        f"{TEST_SEED_BASE}..{TEST_SEED_BASE + args.maps - 1}, corner to corner, sweep seed 0\n\n{table}\n")
    print(table)
    return 1 if res.errors else 0


if __name__ == "__main__":
    sys.exit(main())
