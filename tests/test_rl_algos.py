"""PPO and SAC (envs.rl): --algo, --env, best checkpoints, same seed same weights, ppo:/sac: driver kinds."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agv_aco.maps import random_maps
from envs.cli.train import train_env_overrides
from envs.dynamic import DynamicSpec
from envs.rl import VAL_SEED_BASE, TrainConfig, episode_summary, evaluate_driver, load_driver, register_driver_kinds, train
from envs.rl.drivers import algo_class, best_path
from envs.rl.train import eval_score

register_driver_kinds()
ROOT = Path(__file__).resolve().parents[1]


def tiny(algo: str = "ppo", **kw) -> TrainConfig:
    """A config that trains in a second or two (SAC: 100 random steps, then one update per 2 env steps)."""
    base = dict(timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=1, map_sizes=(6, 8), eval_freq=128,
                eval_episodes=2, eval_size=6, eval_time_limit=10.0, time_limit=10.0, learning_starts=100)
    base.update(kw)
    return TrainConfig.for_algo(algo, **base)


def _params(path: Path, algo: str) -> np.ndarray:
    m = algo_class(algo).load(str(path), device="cpu")
    return np.concatenate([p.detach().numpy().ravel() for p in m.policy.parameters()])


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_same_seed_same_weights_with_evaluations_and_moving_obstacles(tmp_path, algo):
    """train() twice with one seed (evaluations and best checkpoints included): identical last and best weights."""
    env = train_env_overrides(["dynamic_obstacles=2", "obs_obstacles=2"])  # as `--env`: a DynamicSpec
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        train(tiny(algo, seed=seed, env_overrides=env), tmp_path / f"{name}.zip")
    a, b, c = (_params(tmp_path / f"{n}.zip", algo) for n in "abc")
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.array_equal(_params(best_path(tmp_path / "a.zip"), algo), _params(best_path(tmp_path / "b.zip"), algo))
    meta = json.loads((tmp_path / "a.json").read_text())
    assert meta["config"]["algo"] == algo and meta["torch_threads"] == 1 and meta["version"] == 2
    assert meta["config"]["env_overrides"]["dynamic_obstacles"]["count"] == 2  # a DynamicSpec, as JSON
    assert TrainConfig.from_dict(meta["config"]).validate().algo == algo


def test_best_checkpoint_is_the_best_evaluation_and_reloads_as_it(tmp_path):
    cfg = tiny("ppo", timesteps=512, eval_freq=128, eval_episodes=3, seed=1)
    result = train(cfg, tmp_path / "m.zip")
    rows = [r for r in csv.DictReader((tmp_path / "m.csv").open()) if r["eval_success_rate"] != ""]
    assert len(rows) == result["evaluations"] == 4
    evals = [{k: float(r[k]) for k in ("eval_clean_success_rate", "eval_success_rate", "eval_collisions")} for r in rows]
    best = result["best_eval"]
    first_best = max(range(len(evals)), key=lambda i: (eval_score(evals[i]), -i))  # the earliest of the best
    assert best["evaluation"] == first_best + 1 and best["timesteps"] == int(rows[first_best]["timesteps"])
    assert result["best_model"] == "m.best.zip"
    meta = json.loads((tmp_path / "m.best.json").read_text())
    assert meta["model"] == "m.best.zip" and meta["last_model"] == "m.zip"
    maps = random_maps(cfg.eval_episodes, cfg.eval_size, cfg.density, VAL_SEED_BASE)
    again = episode_summary(evaluate_driver(load_driver(tmp_path / "m.best.zip"), maps, cfg.eval_time_limit))
    assert again["clean_success_rate"] == best["eval_clean_success_rate"]
    assert again["success_rate"] == best["eval_success_rate"] and again["collisions"] == best["eval_collisions"]


def test_eval_score_orders_clean_success_then_success_then_fewer_collisions():
    def ev(clean, ok, coll):
        return {"eval_clean_success_rate": clean, "eval_success_rate": ok, "eval_collisions": coll}

    assert eval_score(ev(0.5, 0.5, 3)) > eval_score(ev(0.4, 1.0, 0))
    assert eval_score(ev(0.5, 0.9, 3)) > eval_score(ev(0.5, 0.6, 0))
    assert eval_score(ev(0.5, 0.6, 1)) > eval_score(ev(0.5, 0.6, 2))
    assert eval_score(ev(0.0, 0.0, float("nan"))) < eval_score(ev(0.0, 0.0, 5))


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> dict[str, Path]:
    """A tiny PPO and SAC model trained among moving obstacles (with obstacles in the observation)."""
    d = tmp_path_factory.mktemp("algos")
    out = {}
    for algo in ("ppo", "sac"):
        out[algo] = d / f"{algo}.zip"
        train(tiny(algo, env_overrides={"dynamic_obstacles": 2, "obs_obstacles": 2, "max_speed": 0.8}), out[algo])
    return out


def test_driver_pins_the_observation_and_body_not_the_scene(pair):
    for algo, path in pair.items():
        d = load_driver(path, algo=algo)
        assert d.name == f"{algo}:{path}"
        assert d.env_kwargs["obs_obstacles"] == 2 and d.env_kwargs["max_speed"] == 0.8 and d.env_kwargs["n_rays"] == 16
        assert "dynamic_obstacles" not in d.env_kwargs and "time_limit" not in d.env_kwargs
        assert d.scale.shape == (32 + 4 * 2,)
    with pytest.raises(ValueError, match="is a SAC model"):
        load_driver(pair["sac"], algo="ppo")
    with pytest.raises(ValueError, match="is a PPO model"):
        load_driver(pair["ppo"], algo="sac")


def test_old_ppo_configs_load_as_ppo():
    meta = json.loads((ROOT / "models" / "ppo_waypoints_s0.json").read_text())
    assert "algo" not in meta["config"]
    assert TrainConfig.from_dict(meta["config"]).validate().algo == "ppo"


@pytest.mark.parametrize("texts, match", [
    (["map=default"], "training sets it itself"),
    (["time_limit=5"], "training sets it itself"),
    (["obs_mode=dict"], "training sets it itself"),
    (["max_speed=abc"], "max_speed"),
    (["no_such_arg=1"], "no_such_arg"),
    (["dynamic_obstacles"], "key=value"),
])
def test_train_env_overrides_are_typed_and_checked(texts, match):
    with pytest.raises(ValueError, match=match):
        train_env_overrides(texts)


def test_train_env_overrides_typed_by_the_env_rules():
    kw = train_env_overrides(["dynamic_obstacles=4", "obs_obstacles=4"])
    assert kw["dynamic_obstacles"] == DynamicSpec(count=4) and kw["obs_obstacles"] == 4


@pytest.mark.parametrize("kw, match", [
    ({"algo": "td3"}, "algo must be one of"),
    ({"env_overrides": {"planner": "astar"}}, "may not set"),
    ({"env_overrides": {"max_speed": -1.0}}, "max_speed"),
    ({"sac_ent_coef": "often"}, "sac_ent_coef"),
    ({"tau": 0.0}, "tau"),
])
def test_bad_algo_config_is_a_clear_error(kw, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig(**{"timesteps": 10, **kw}).validate()


def test_sac_batch_size_need_not_divide_a_rollout():
    TrainConfig.for_algo("sac", batch_size=100).validate()
    with pytest.raises(ValueError, match="must divide"):
        TrainConfig.for_algo("ppo", batch_size=100).validate()


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "envs.cli", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def test_issue_commands_train_sac_and_ppo_then_evaluate_one_row_per_run(tmp_path):
    """The issue's commands as written: train SAC and PPO among 4 moving obstacles, evaluate with DWA on 3 maps."""
    for algo in ("sac", "ppo"):
        r = _cli("train", "--algo", algo, "--timesteps", "2048", "--seed", "3", "--env", "dynamic_obstacles=4",
                 "--out", f"{algo}.zip", "--quiet", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        msg = json.loads(r.stdout.strip().splitlines()[-1])
        assert msg["algo"] == algo and msg["timesteps"] == 2048 and msg["best_model"] == f"{algo}.best.zip"
        for suffix in (".zip", ".json", ".csv", ".best.zip", ".best.json"):
            assert (tmp_path / f"{algo}{suffix}").is_file(), suffix
    r = _cli("evaluate", "--planners", "ppo:ppo.zip,sac:sac.zip,aco-improved:local=dwa", "--maps", "3", "--dynamic", "4",
             "--out", "runs.csv", "--workers", "1", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert len(rows) == 9
    assert sorted({row["planner"] for row in rows}) == ["aco-improved:local=dwa", "ppo:ppo.zip", "sac:sac.zip"]
    assert all(row["driven"] == "true" and row["min_dynamic_clearance"] not in ("", "nan") for row in rows)
    again = _cli("train", "--algo", "sac", "--timesteps", "2048", "--seed", "3", "--out", "sac.zip", cwd=tmp_path)
    assert again.returncode == 2 and "--overwrite" in again.stderr  # never replaced silently
    bad = _cli("evaluate", "--planners", "sac:ppo.zip", "--maps", "1", "--out", "bad.csv", cwd=tmp_path)
    assert bad.returncode == 2 and "is a PPO model" in bad.stderr


def test_cli_algo_and_env_errors_exit_2(tmp_path, capsys):
    from envs.cli import main

    for args, match in ((["--algo", "td3"], "invalid choice"), (["--env", "map=default"], "training sets it itself"),
                        (["--env", "dynamic_obstacles=-1"], "dynamic_obstacles")):
        try:
            code = main(["train", "--timesteps", "10", "--out", str(tmp_path / "m.zip"), *args])
        except SystemExit as exc:
            code = exc.code
        assert code == 2, args
        assert match in capsys.readouterr().err
    assert not (tmp_path / "m.zip").exists()
