"""The RL protocol: train PPO and SAC over seeds in static and dynamic scenes, evaluate them with the planners on
held-out maps, aggregate over seeds with rliable.

    python scripts/rl_protocol.py train    --seeds 0 1 2 --ppo-timesteps 300000 --sac-timesteps 100000
    python scripts/rl_protocol.py evaluate --maps 100
    python scripts/rl_protocol.py analyse

``train`` runs ``agv-aco train --algo ALGO --seed S --out DIR/ALGO[_goal]_SCENE_sS.zip [--obs goal] [--env
dynamic_obstacles=N --env obs_obstacles=N]`` for every observation setting (``--obs``), algorithm, scene and
seed, ``--jobs`` at a time (one torch thread each),
skipping models that exist (never overwriting), and records each command with its wall and CPU seconds in
``DIR/protocol.json``. ``evaluate`` runs one ``agv-aco evaluate`` per scene over ``--maps`` held-out random
maps (map seeds from ``envs.rl.config.TEST_SEED_BASE``, never used in training or validation): the planners
(``--planners``) over ``--planner-seeds`` run seeds into ``SCENE_planners.csv``, and every trained model's best
checkpoint (``ALGO:DIR/..._SCENE_sS.best.zip``) in the scene it was trained in, plus ``--extra-models`` in every
scene, into ``SCENE.csv``; a rerun resumes the CSVs. ``analyse`` reads the CSVs
and writes ``--report`` (per-spec summaries, the rliable tables: IQM, mean, median, optimality gap,
probability of improvement, with stratified-bootstrap 95% intervals over runs) and the figures (performance
profiles; learning curves with bands over seeds).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))  # script_paths, also when a test loads this file by its path

from script_paths import add_docs, figure_path  # noqa: E402

from agv_aco.plain import write_text_atomic  # noqa: E402
from envs.rl.config import TEST_SEED_BASE  # noqa: E402

SCENES = ("static", "dynamic")
OBS = ("waypoints", "goal")
_MODEL = re.compile(r"^(ppo|sac):(.*/)?(ppo|sac)(_goal)?_(static|dynamic)_s(\d+)(\.best)?\.zip$")


def _model(out_dir: Path, algo: str, scene: str, seed: int, obs: str = "waypoints") -> Path:
    """``ALGO_SCENE_sS.zip`` for the waypoints observation (the first protocol run's names), ``ALGO_goal_SCENE_sS.zip``
    for the goal observation."""
    return out_dir / f"{algo}{'_goal' if obs == 'goal' else ''}_{scene}_s{seed}.zip"


def train_command(algo: str, scene: str, seed: int, out: Path, timesteps: int, dynamic: int,
                  eval_freq: int | None = None, obs: str = "waypoints") -> list[str]:
    """The ``agv-aco train`` command of one protocol run."""
    cmd = ["agv-aco", "train", "--algo", algo, "--seed", str(seed), "--timesteps", str(timesteps), "--out", _rel(out),
           "--quiet"]
    if obs != "waypoints":
        cmd += ["--obs", obs]
    if eval_freq is not None:
        cmd += ["--eval-freq", str(eval_freq)]
    if scene == "dynamic":
        cmd += ["--env", f"dynamic_obstacles={dynamic}", "--env", f"obs_obstacles={dynamic}"]
    return cmd


def cmd_train(args: argparse.Namespace) -> int:
    """Train every (algo, scene, seed) not yet trained, ``--jobs`` at a time."""
    args.out_dir.mkdir(parents=True, exist_ok=True)
    jobs = []
    for seed in args.seeds:
        for obs in args.obs:
            for scene in args.scenes:
                for algo in args.algos:
                    out = _model(args.out_dir, algo, scene, seed, obs)
                    steps = args.ppo_timesteps if algo == "ppo" else args.sac_timesteps
                    freq = args.ppo_eval_freq if algo == "ppo" else args.sac_eval_freq
                    if out.exists() or out.with_suffix(".json").exists():
                        print(f"exists, skipped: {out}", flush=True)
                        continue
                    cmd = train_command(algo, scene, seed, out, steps, args.dynamic, freq, obs)
                    jobs.append((algo, obs, scene, seed, out, cmd))
    log = args.out_dir / "protocol.json"
    record = json.loads(log.read_text()) if log.exists() else {"runs": []}

    def run(job: tuple) -> dict:
        algo, obs, scene, seed, out, cmd = job
        t0 = time.perf_counter()
        log_file = out.with_suffix(".log")
        with log_file.open("w") as fh:
            proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT)
            _, status, ru = os.wait4(proc.pid, 0)  # this child's own CPU time (imports and evaluations included)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            return {"command": " ".join(cmd), "returncode": proc.returncode, "stderr": log_file.read_text()[-2000:]}
        meta = json.loads(out.with_suffix(".json").read_text())
        row = {"algo": algo, "obs": obs, "scene": scene, "seed": seed, "model": _portable(out, args.out_dir),
               "command": " ".join(cmd),
               "timesteps": meta["timesteps"], "cpu_s": meta["cpu_s"], "wall_s": meta["wall_s"],
               "process_wall_s": round(time.perf_counter() - t0, 1), "process_cpu_s": round(ru.ru_utime + ru.ru_stime, 1),
               "eval_wall_s": meta["eval_wall_s"],
               "best_eval": meta["best_eval"], "final_eval": meta["final_eval"]}
        print(json.dumps({k: row[k] for k in ("model", "timesteps", "cpu_s", "wall_s", "process_cpu_s")}), flush=True)
        return row

    failed = 0
    with ThreadPoolExecutor(args.jobs) as pool:
        for row in pool.map(run, jobs):
            if "returncode" in row:
                failed += 1
                print(f"FAILED: {row['command']}\n{row['stderr']}", file=sys.stderr)
            else:
                record["runs"].append(row)
                log.write_text(json.dumps(record, indent=2) + "\n")
    return 1 if failed else 0


def _evaluate_command(specs: list[str], scene: str, out: Path, summary: Path, seeds_per_map: int,
                      args: argparse.Namespace) -> list[str]:
    cmd = ["agv-aco", "evaluate", "--planners", ",".join(specs), "--maps", str(args.maps), "--size", str(args.size),
           "--density", str(args.density), "--seed", str(TEST_SEED_BASE), "--workers", str(args.workers),
           "--out", str(out), "--summary", str(summary), "--quiet"]
    if seeds_per_map > 1:
        cmd += ["--seeds-per-map", str(seeds_per_map)]
    if scene == "dynamic":
        cmd += ["--dynamic", str(args.dynamic)]
    return cmd


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Per scene: the planners over ``--planner-seeds`` run seeds (``SCENE_planners.csv``), then every best
    checkpoint of the scene and the extra models, one run seed (``SCENE.csv``)."""
    args.results.mkdir(parents=True, exist_ok=True)
    code = 0
    for scene in args.scenes:
        models = sorted(args.out_dir.glob(f"*_{scene}_s*.best.zip"))
        specs = [f"{m.name.split('_')[0]}:{_rel(m)}" for m in models]
        specs += [f"{json.loads(Path(m).with_suffix('.json').read_text())['config'].get('algo', 'ppo')}:{_rel(m)}"
                  for m in args.extra_models]
        planners = [s for s in args.planners.split(",") if s]
        jobs = [(planners, args.results / f"{scene}_planners.csv", args.results / f"{scene}_planners_summary.md",
                 args.planner_seeds), (specs, args.results / f"{scene}.csv", args.results / f"{scene}_summary.md", 1)]
        for (job_specs, out, summary, seeds), part in zip(jobs, ("planners", "models"), strict=True):
            if not job_specs or args.part not in (part, "both"):
                continue
            cmd = _evaluate_command(job_specs, scene, out, summary, seeds, args)
            print(" ".join(cmd), flush=True)
            t0 = time.perf_counter()
            r = subprocess.run(cmd)
            # the sweep's workers are not this process's children (forkserver), so their CPU is summed from the
            # rows: each run's wall_time_s, measured in a one-threaded worker
            with out.open(newline="") as fh:
                run_s = sum(float(row["wall_time_s"]) for row in csv.DictReader(fh)
                            if row["wall_time_s"] not in ("", "nan"))
            print(json.dumps({"scene": scene, "csv": str(out), "wall_s": round(time.perf_counter() - t0, 1),
                              "sum_run_s": round(run_s, 1)}), flush=True)
            code = code or r.returncode
    return code


def scene_rows(results: Path, scene: str) -> list[dict[str, str]]:
    """A scene's evaluate rows: the planners from ``SCENE_planners.csv`` when it exists (their run seeds), else
    from ``SCENE.csv`` (one seed, the first protocol run), and every model row from ``SCENE.csv``."""
    from envs.rl import stats

    main = stats.read_rows([results / f"{scene}.csv"])
    planners_csv = results / f"{scene}_planners.csv"
    if not planners_csv.exists():
        return main
    return stats.read_rows([planners_csv]) + [r for r in main if r["planner"].startswith(("ppo:", "sac:"))]


def _rel(p: Path) -> str:
    """A path relative to the working directory when it is below it (shorter spec names in the CSV)."""
    r = os.path.relpath(p)
    return p.as_posix() if r.startswith("..") else Path(r).as_posix()


def _portable(p: Path, out_dir: Path) -> str:
    """A path for protocol.json that holds on any machine: relative to the repository root when below it, else to
    the protocol's folder (never the absolute path of the machine that trained)."""
    full = Path(os.path.abspath(p))
    try:
        return full.relative_to(ROOT).as_posix()
    except ValueError:
        return Path(os.path.relpath(full, os.path.abspath(out_dir))).as_posix()


def _budget(model: str) -> str:
    """The training budget of a model from its JSON sidecar, e.g. ``200k`` (``?`` when there is none)."""
    meta = Path(model).with_suffix(".json")
    if not meta.is_file():
        return "?"
    steps = json.loads(meta.read_text())["config"]["timesteps"]
    return f"{steps // 1000}k" if steps % 1000 == 0 else str(steps)


def protocol_label(planner: str, seed: int | str) -> tuple[str, str]:
    """An evaluate row's (algorithm, run): a protocol model ``ALGO[_goal]_SCENE_sS`` is ``ALGO OBS BUDGET (best|last
    ckpt)`` (trained in the scene it is evaluated in, budget from its sidecar; ``, trained SCENE`` is added for a
    model from another folder, which ``--extra-models`` runs in every scene), run ``S``; other models by
    :func:`envs.rl.stats.algorithm_and_run`; a planner is its spec."""
    from envs.rl.stats import algorithm_and_run

    m = _MODEL.match(planner)
    if m:
        obs = "goal" if m.group(4) else "waypoints"
        where = "" if Path(m.group(2) or ".").name == "rl_protocol" else f", trained {m.group(5)}"
        label = f"{m.group(1)} {obs} {_budget(planner.split(':', 1)[1])} ({'best' if m.group(7) else 'last'} ckpt{where})"
        return label, m.group(6)
    algo, run = algorithm_and_run(planner, seed)
    return algo, run


_PER_RUN: tuple[tuple[str, str], ...] = (
    ("success", "success %"), ("clean", "clean success %"), ("static", "runs with a static collision %"),
    ("dynamic", "runs with a dynamic collision %"), ("time", "time to goal s (ok)"))


def _run_values(rows: list[dict[str, str]]) -> dict[str, float]:
    """One run's rates over its maps (in %) and its mean time to goal over the successful runs (s)."""
    def num(v: str) -> float:
        return float(v) if v not in ("", "nan", None) else 0.0

    ok = [r for r in rows if r["success"].strip().lower() in ("true", "1")]
    return {"success": 100 * len(ok) / len(rows),
            "clean": 100 * sum(num(r["collisions"]) == 0 for r in ok) / len(rows),
            "static": 100 * sum(num(r["static_collisions"]) >= 1 for r in rows) / len(rows),
            "dynamic": 100 * sum(num(r["dynamic_collisions"]) >= 1 for r in rows) / len(rows),
            "time": float(np.mean([float(r["time_to_goal_s"]) for r in ok])) if ok else float("nan")}


def per_algorithm_markdown(tasks: dict[str, list[dict[str, str]]]) -> str:
    """Per scene and algorithm: each column's mean over runs with the range over runs [min, max]."""
    lines = []
    for scene, rows in tasks.items():
        by: dict[str, dict[str, list[dict[str, str]]]] = {}
        for r in rows:
            algo, run = protocol_label(r["planner"], r["seed"])
            by.setdefault(algo, {}).setdefault(run, []).append(r)
        lines += [f"**{scene} scene**\n", "| algorithm | runs x maps | " + " | ".join(h for _, h in _PER_RUN) + " |",
                  "|---|---:|" + "---:|" * len(_PER_RUN)]
        for algo, runs in by.items():
            vals = [_run_values(rs) for rs in runs.values()]
            maps = {len(rs) for rs in runs.values()}
            cells = []
            for key, _ in _PER_RUN:
                v = np.array([x[key] for x in vals])
                v = v[np.isfinite(v)]
                if not v.size:
                    cells.append("n/a")
                elif len(vals) == 1:
                    cells.append(f"{v[0]:.1f}")
                else:
                    cells.append(f"{v.mean():.1f} [{v.min():.1f}, {v.max():.1f}]")
            lines.append(f"| `{algo}` | {len(vals)} x {'/'.join(map(str, sorted(maps)))} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def cpu_markdown(out_dirs: list[Path]) -> str:
    """The CPU time of every training recorded in the folders' ``protocol.json``, per (algorithm, observation,
    scene, budget): seeds, CPU s per run (min-max), mean CPU min, ms per step, best-checkpoint steps per seed."""
    groups: dict[tuple, list[dict]] = {}
    for out_dir in out_dirs:
        log = out_dir / "protocol.json"
        for r in json.loads(log.read_text())["runs"] if log.is_file() else []:
            key = (r["algo"].upper(), r.get("obs", "waypoints"), r["scene"], r["timesteps"], _rel(out_dir))
            groups.setdefault(key, []).append(r)
    lines = ["| algorithm | observation | scene | timesteps | folder | seeds | CPU s per run (min-max) | mean CPU min "
             "| ms CPU per step | best checkpoint at (steps, per seed) |", "|---|---|---|---:|---|---|---:|---:|---:|---|"]
    total = 0.0
    for (algo, obs, scene, steps, folder), runs in sorted(groups.items()):
        runs = sorted(runs, key=lambda r: r["seed"])
        cpu = [r["cpu_s"] for r in runs]
        total += sum(r["process_cpu_s"] for r in runs)
        lines.append(f"| {algo} | {obs} | {scene} | {steps:,} | `{folder}` | {', '.join(str(r['seed']) for r in runs)} "
                     f"| {min(cpu):.0f}-{max(cpu):.0f} | {np.mean(cpu) / 60:.2f} | {1000 * np.mean(cpu) / steps:.2f} "
                     f"| {', '.join(str(r['best_eval']['timesteps']) for r in runs)} |")
    n = sum(len(v) for v in groups.values())
    return "\n".join(lines) + f"\n\n{n} trainings: {total / 60:.1f} CPU minutes (process CPU, imports included).\n"


def cmd_analyse(args: argparse.Namespace) -> int:
    """rliable tables, per-spec summaries, the profile and learning-curve figures."""
    from envs.eval.store import read_records
    from envs.eval.summary import summarize, summary_markdown
    from envs.rl import stats

    tasks = {scene: scene_rows(args.results, scene) for scene in args.scenes}
    csvs = [_rel(p) for s in tasks for p in (args.results / f"{s}_planners.csv", args.results / f"{s}.csv") if p.exists()]
    out = [f"# RL protocol report\n\nGenerated by `python scripts/rl_protocol.py analyse` (do not edit) over the "
           f"scenes {', '.join(tasks)} from {', '.join(f'`{c}`' for c in csvs)}.\n"]
    cols = [("planner", "spec"), ("runs", "runs"), ("success", "success"), ("clean", "clean success"),
            ("collision_rate", "collision rate"), ("static_collision_rate", "static collision"),
            ("dynamic_collision_rate", "dynamic collision"), ("time_to_goal_s", "time to goal s (ok)"),
            ("stuck_rate", "stuck")]
    out.append("## Per algorithm: mean over runs [min, max over runs]\n\nA run is a training seed (a learned policy) or "
               "a run seed (a planner); its value is its rate over the scene's maps, or its mean time to goal over "
               "its successful runs.\n\n" + per_algorithm_markdown(tasks))
    for scene in tasks:
        recs = read_records(args.results / f"{scene}.csv")
        if (args.results / f"{scene}_planners.csv").exists():
            recs = read_records(args.results / f"{scene}_planners.csv") + [
                r for r in recs if r.planner.startswith(("ppo:", "sac:"))]
        out.append(f"## Per spec: {scene} scene (Wilson / t 95% intervals over maps and run seeds)\n\n"
                   f"{summary_markdown(summarize(recs), cols)}\n")
    pairs_of = []
    for metric in args.metrics:
        dropped: list[str] = []
        scores = stats.score_matrices(tasks, metric, protocol_label, dropped=dropped)
        if dropped and metric == args.metrics[0]:
            out.append(f"Left out (no rows in every scene): {', '.join(dropped)}.\n")
        table = stats.aggregate_table(scores, reps=args.reps, seed=0)
        out.append(f"## rliable: {metric} (score per run and task in %, tasks: {', '.join(tasks)})\n\n"
                   f"{stats.aggregate_markdown(table, scores)}\n")
        rl = [a for a in scores if a.startswith(("ppo", "sac"))]
        planners = [a for a in scores if a not in rl]
        pairs = [(a, b) for a in rl for b in planners] + [(a, b) for i, a in enumerate(rl) for b in rl[i + 1:]]
        imp = stats.improvement_table(scores, pairs, reps=args.reps, seed=0)
        out.append(f"Probability of improvement ({metric}):\n\n{stats.improvement_markdown(imp)}\n")
        pairs_of.append((metric, scores))
    runs = {a: m[:, 0].size for a, m in pairs_of[0][1].items()}
    out.append("Runs per algorithm: " + ", ".join(f"`{a}` {n}" for a, n in runs.items()) + ".\n")
    out.append("## CPU time per training (`cpu_s` of `train`; from the folders' protocol.json)\n\n"
               + cpu_markdown([args.out_dir, *args.curve_dirs]))
    report = args.report or (ROOT / "docs" if args.docs else ROOT / "results" / "rl_protocol") / "rl_protocol_report.md"
    report.parent.mkdir(parents=True, exist_ok=True)
    args.profile_figure = figure_path(args.profile_figure, args.docs, "rl_profiles.png", "rl_protocol")
    args.curves_figure = figure_path(args.curves_figure, args.docs, "rl_protocol_curves.png", "rl_protocol")
    args.profile_figure.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(report, "\n".join(out))
    print("\n".join(out))
    plot_profiles(pairs_of[0][1], pairs_of[0][0], args.profile_figure, args.reps)
    plot_curves([args.out_dir, *args.curve_dirs], args.curves_figure)
    return 0


def plot_profiles(scores: dict[str, np.ndarray], metric: str, out: Path, reps: int) -> None:
    """Performance profiles (fraction of run-task scores > tau) with 95% bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from envs.rl import stats

    taus, prof, ci = stats.performance_profiles(scores, reps=reps, seed=0)
    fig, ax = plt.subplots(figsize=(9, 4.4))
    for a in scores:
        (line,) = ax.plot(100 * taus, prof[a], label=a, lw=1.5)
        ax.fill_between(100 * taus, ci[a][0], ci[a][1], color=line.get_color(), alpha=0.15)
    ax.set_xlabel(f"{metric} score tau (%)")
    ax.set_ylabel("fraction of runs x scenes with score > tau")
    ax.set_title(f"performance profiles ({metric}), 95% stratified-bootstrap bands", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_curves(out_dirs: list[Path], out: Path) -> None:
    """Held-out clean-success learning curves per (algo, obs, budget) and scene: mean over seeds, band min to max."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, scene in zip(axes, SCENES, strict=True):
        for out_dir in out_dirs:
            for algo, obs in ((a, o) for o in OBS for a in ("ppo", "sac")):
                logs = sorted(out_dir.glob(f"{_model(out_dir, algo, scene, 0, obs).name[:-5]}*.csv"))
                curves = []
                for p in logs:
                    rows = [r for r in csv.DictReader(p.open()) if r["eval_clean_success_rate"] not in ("", None)]
                    curves.append({int(r["timesteps"]): 100 * float(r["eval_clean_success_rate"]) for r in rows})
                if not curves:
                    continue
                steps = sorted(set.intersection(*(set(c) for c in curves)))
                y = np.array([[c[t] for t in steps] for c in curves])
                label = f"{algo} {obs} {_budget(str(logs[0].with_suffix('.zip')))} ({len(curves)} seeds)"
                (line,) = ax.plot(steps, y.mean(0), marker="o", ms=3, label=label)
                ax.fill_between(steps, y.min(0), y.max(0), color=line.get_color(), alpha=0.2)
        ax.set_title(f"{scene} scene: held-out clean success % (10 validation maps)", fontsize=9)
        ax.set_xlabel("timesteps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylim(-3, 103)
    axes[0].set_ylabel("mean over seeds; band: min to max")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Parse and run one step of the protocol."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--out-dir", type=Path, default=ROOT / "models" / "rl_protocol", help="the models")
    common.add_argument("--results", type=Path, default=ROOT / "results" / "rl_protocol", help="CSVs and report")
    common.add_argument("--scenes", nargs="+", choices=SCENES, default=list(SCENES))
    common.add_argument("--dynamic", type=int, default=4, help="moving obstacles of the dynamic scene (default 4)")
    common.add_argument("--obs", nargs="+", choices=OBS, default=list(OBS), help="observation settings (train)")
    t = sub.add_parser("train", parents=[common])
    t.add_argument("--algos", nargs="+", choices=("ppo", "sac"), default=["ppo", "sac"])
    t.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    t.add_argument("--ppo-timesteps", type=int, default=1_000_000)
    t.add_argument("--sac-timesteps", type=int, default=200_000)
    t.add_argument("--ppo-eval-freq", type=int, default=None, help="held-out evaluation every N steps (train's default)")
    t.add_argument("--sac-eval-freq", type=int, default=None, help="held-out evaluation every N steps (train's default)")
    t.add_argument("--jobs", type=int, default=2, help="trainings at a time (default 2: one per core)")
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("evaluate", parents=[common])
    e.add_argument("--planners", default="astar,aco-improved,aco-improved:local=dwa,aco-improved:local=window")
    e.add_argument("--extra-models", nargs="*", type=Path, default=[], help="more models, evaluated in every scene")
    e.add_argument("--planner-seeds", type=int, default=5, help="run seeds per map for the planners (default 5)")
    e.add_argument("--part", choices=("planners", "models", "both"), default="both",
                   help="evaluate only the planners or only the models (default both)")
    e.add_argument("--maps", type=int, default=100)
    e.add_argument("--size", type=int, default=20)
    e.add_argument("--density", type=float, default=0.2)
    e.add_argument("--workers", type=int, default=2)
    e.set_defaults(func=cmd_evaluate)
    a = sub.add_parser("analyse", parents=[common])
    a.add_argument("--metrics", nargs="+", default=["clean_success", "success", "collision_free"])
    a.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    a.add_argument("--curve-dirs", nargs="*", type=Path, default=[], help="more model folders for the curves figure")
    a.add_argument("--report", type=Path, default=None,
                   help="the report (markdown; default docs/rl_protocol_report.md with --docs, else results/rl_protocol/)")
    a.add_argument("--profile-figure", type=Path, default=None)
    a.add_argument("--curves-figure", type=Path, default=None)
    add_docs(a)
    a.set_defaults(func=cmd_analyse)
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
