"""PPO baselines (envs.rl): tiny trainings, save/load, evaluation through the rollout/sweep, the `train` CLI."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import envs.eval.rollout as rollout_module
from agv_aco.maps import random_map, random_maps
from envs.eval import summary, sweep
from envs.eval.cases import generated_cases
from envs.rl import (
    LOG_COLUMNS,
    TEST_SEED_BASE,
    VAL_SEED_BASE,
    RandomMaps,
    TrainConfig,
    build_model,
    episode_summary,
    evaluate_driver,
    load_driver,
    make_train_env,
    register_driver_kinds,
    train,
)

register_driver_kinds()

ROOT = Path(__file__).resolve().parents[1]


def tiny(obs: str = "waypoints", **kw) -> TrainConfig:
    """A config that trains in about a second."""
    base = dict(obs=obs, timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=1, map_sizes=(6, 8),
                eval_freq=128, eval_episodes=1, eval_size=6, eval_time_limit=10.0, time_limit=10.0)
    base.update(kw)
    return TrainConfig(**base)


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> dict[str, Path]:
    """One tiny trained model per setting."""
    d = tmp_path_factory.mktemp("ppo")
    out = {}
    for obs in ("waypoints", "goal"):
        out[obs] = d / f"{obs}.zip"
        train(tiny(obs), out[obs])
    return out


@pytest.mark.parametrize("obs", ["waypoints", "goal"])
def test_train_writes_model_config_and_log(models, obs):
    path = models[obs]
    assert path.is_file()
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["config"]["obs"] == obs and meta["timesteps"] >= 256 and meta["wall_s"] > 0
    assert meta["torch_threads"] == 1 and meta["cpu_s"] > 0
    rows = list(csv.DictReader(path.with_suffix(".csv").open()))
    assert rows and set(rows[0]) == set(LOG_COLUMNS)
    assert [int(r["timesteps"]) for r in rows] == sorted(int(r["timesteps"]) for r in rows)
    evals = [r for r in rows if r["eval_success_rate"] != ""]
    assert [int(r["timesteps"]) for r in evals] == [128, 256]  # every eval_freq timesteps
    final = meta["final_eval"]
    assert final["timesteps"] == meta["timesteps"] == 256
    for key in ("eval_success_rate", "eval_collisions", "eval_min_clearance"):  # the log and the JSON agree
        assert float(evals[-1][key]) == pytest.approx(final[key], rel=1e-3), key


def test_final_eval_describes_the_saved_model(tmp_path):
    """The JSON's final evaluation is what the saved model does on the validation maps, re-run here.

    ``eval_freq`` divides ``timesteps``: the evaluation due at the last rollout's end waits for PPO's
    last update (it once ran before it and described the policy one update before the saved one).
    """
    cfg = tiny(eval_freq=128, eval_episodes=2)
    train(cfg, tmp_path / "m.zip")
    final = json.loads((tmp_path / "m.json").read_text())["final_eval"]
    maps = random_maps(cfg.eval_episodes, cfg.eval_size, cfg.density, VAL_SEED_BASE)
    again = episode_summary(evaluate_driver(load_driver(tmp_path / "m.zip"), maps, cfg.eval_time_limit))
    assert final["timesteps"] == 256
    assert final["eval_success_rate"] == again["success_rate"] and final["eval_collisions"] == again["collisions"]
    assert final["eval_min_clearance"] == pytest.approx(again["min_clearance"], abs=1e-12)


@pytest.mark.parametrize("obs", ["waypoints", "goal"])
def test_load_and_evaluate_on_held_out_maps(models, obs):
    driver = load_driver(models[obs])
    assert driver.needs_plan == (obs == "waypoints")
    assert "planner" not in driver.env_kwargs and "time_limit" not in driver.env_kwargs
    maps = random_maps(2, 6, 0.2, TEST_SEED_BASE)
    recs = evaluate_driver(driver, maps, time_limit=5.0)
    assert len(recs) == 2 and [r.map_id for r in recs] == [g.name for g in maps] and all(r.driven for r in recs)
    s = episode_summary(recs)  # the means of the records
    assert s["episodes"] == 2 and s["success_rate"] == np.mean([r.success for r in recs])
    assert s["collisions"] == np.mean([r.collisions for r in recs])
    assert s["min_clearance"] == pytest.approx(np.mean([r.min_clearance for r in recs]))
    assert s["collision_free_rate"] == np.mean([r.collisions == 0 for r in recs])
    again = evaluate_driver(load_driver(models[obs]), maps, time_limit=5.0)  # deterministic policy, seeded episodes
    assert [_sim_row(r) for r in again] == [_sim_row(r) for r in recs]
    a = driver.act(np.zeros(driver.scale.shape, np.float32))
    assert a.shape == (2,) and np.all(np.abs(a) <= 1.0)
    with pytest.raises(ValueError, match="does not match"):
        driver.act(np.zeros(3, np.float32))


@pytest.mark.parametrize("obs", ["waypoints", "goal"])
def test_evaluate_through_rollout_and_sweep(models, obs, tmp_path):
    rollout = rollout_module
    spec = f"ppo:{models[obs]}"
    grid = random_maps(1, 6, 0.2, TEST_SEED_BASE)[0]
    rec = rollout.rollout(grid, (0, 0), (5, 5), spec, seed=0, env_kwargs={"time_limit": 5.0})
    assert rec.driven and rec.planner == spec and rec.plan_success
    assert rec.driven_length > 0 and math.isfinite(rec.min_clearance)
    if obs == "waypoints":  # drive another planner's path
        aco = rollout.rollout(grid, (0, 0), (5, 5), f"{spec}:planner=aco-improved", seed=0, env_kwargs={"time_limit": 5.0})
        assert aco.plan_success and aco.driven and aco.planned_length >= rec.planned_length - 1e-9
    else:
        with pytest.raises(ValueError, match="goal-only"):
            rollout.rollout(grid, (0, 0), (5, 5), f"{spec}:planner=astar", seed=0)
    cases = generated_cases(2, size=6, density=0.2, seed=TEST_SEED_BASE)
    res = sweep.run_sweep(cases, ["astar", spec], [0], tmp_path / "runs.csv", workers=1, progress=False,
                          env_kwargs={"time_limit": 5.0})
    assert not res.errors and res.new == 4
    assert {r.planner for r in res.records} == {"astar", spec}
    rows = {r["planner"]: r for r in summary.summarize(res.records)}
    assert rows[spec]["runs"] == 2 and rows[spec]["maps"] == 2
    case = cases[0]  # the sweep's row is the rollout of that case, run here directly
    swept = next(r for r in res.records if r.planner == spec and r.map_id == case.map_id)
    direct = rollout.rollout(case.grid, case.start, case.goal, spec, 0, map_id=case.map_id, env_kwargs={"time_limit": 5.0})
    assert _sim_row(swept) == _sim_row(direct)


def _sim_row(rec) -> dict:
    """A record's CSV row without the wall-clock timings (the rest is fixed by the seed); NaN as None."""
    row = {k: v for k, v in rec.to_row().items() if k not in ("plan_time_s", "wall_time_s")}
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}


def test_same_seed_same_model_other_seed_differs():
    def params(seed: int) -> np.ndarray:
        m = build_model(tiny(seed=seed))
        m.learn(128)
        out = np.concatenate([p.detach().numpy().ravel() for p in m.policy.parameters()])
        m.get_env().close()
        return out

    a, b, c = params(3), params(3), params(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_seed_reaches_envs_and_maps():
    m = build_model(tiny(seed=7))
    venv = m.get_env()
    venv.reset()
    seeds = [venv.envs[i].get_wrapper_attr("map_seed") for i in range(2)]

    def expected(env_seed: int) -> int:  # make_vec_env seeds env i with seed + i; RandomMaps draws the map from it
        rng = np.random.default_rng([env_seed, 0x5EED])
        rng.integers(6, 9)  # the map size
        return int(rng.integers(0, VAL_SEED_BASE))

    assert seeds == [expected(7), expected(8)]
    m2 = build_model(tiny(seed=7))
    m2.get_env().reset()
    assert [m2.get_env().envs[i].get_wrapper_attr("map_seed") for i in range(2)] == seeds
    venv.close()
    m2.get_env().close()


def test_training_maps_come_from_the_training_seed_range():
    env = make_train_env(tiny())
    wrapper = env.env
    assert isinstance(wrapper, RandomMaps)
    drawn = set()
    for s in range(5):
        obs, _ = env.reset(seed=s)
        assert np.all(np.abs(obs) <= 1.0 + 1e-6)  # scaled observations
        drawn.add(wrapper.map_seed)
        grid = env.unwrapped.grid
        assert 6 <= grid.height <= 8 and grid.width == grid.height
        # the map is the random map of its seed: regenerated here from map_seed alone
        again = random_map(grid.height, grid.width, wrapper.density, seed=wrapper.map_seed)
        assert np.array_equal(grid.occupancy, again.occupancy)
    assert len(drawn) == 5
    assert all(0 <= s < VAL_SEED_BASE for s in drawn)
    assert all(s < TEST_SEED_BASE for s in drawn)


@pytest.mark.parametrize("kw, match", [
    ({"obs": "lidar"}, "obs must be one of"),
    ({"timesteps": 0}, "timesteps must be"),
    ({"seed": -1}, "seed must be"),
    ({"batch_size": 100}, "batch_size .* must divide"),
    ({"map_sizes": (9, 5)}, "map_sizes"),
    ({"gamma": 1.5}, "gamma"),
])
def test_bad_config_is_a_clear_error(kw, match):
    with pytest.raises(ValueError, match=match):
        tiny(**kw).validate()


def test_bad_paths(tmp_path, models):
    with pytest.raises(ValueError, match=r"\.zip"):
        train(tiny(), tmp_path / "model.pt")
    with pytest.raises(FileNotFoundError, match="no PPO model"):
        load_driver(tmp_path / "missing.zip")
    lone = tmp_path / "lone.zip"
    lone.write_bytes(models["goal"].read_bytes())
    with pytest.raises(FileNotFoundError, match="no config"):
        load_driver(lone)
    with pytest.raises(ValueError, match="has no option 'temperature'"):
        load_driver(models["goal"], {"temperature": 2})


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "envs.cli", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def test_cli_train_end_to_end(tmp_path):
    r = _cli("train", "--timesteps", "2000", "--out", "tmp/model.zip", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["timesteps"] >= 2000 and summary["obs"] == "waypoints"
    for suffix in (".zip", ".json", ".csv"):
        assert (tmp_path / "tmp" / f"model{suffix}").is_file()
    assert load_driver(tmp_path / "tmp" / "model.zip").needs_plan


@pytest.mark.parametrize("args, match", [
    (["--timesteps", "0", "--out", "m.zip"], "positive integer"),
    (["--timesteps", "abc", "--out", "m.zip"], "positive integer"),
    (["--obs", "lidar", "--out", "m.zip"], "invalid choice"),
    (["--seed", "-3", "--out", "m.zip"], "seed"),
    (["--out", "m.txt", "--timesteps", "10"], r"\.zip"),
    (["--timesteps", "10"], "--out"),
])
def test_cli_bad_args(tmp_path, args, match, capsys):
    from envs.cli import main

    try:
        code = main(["train", *args])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    assert __import__("re").search(match, capsys.readouterr().err)


def test_random_tasks_draw_connected_start_goal_pairs():
    env = make_train_env(tiny(random_tasks=1.0))
    tasks = set()
    for s in range(6):
        env.reset(seed=s)
        u = env.unwrapped
        tasks.add((u.start, u.goal))
        assert u.start != u.goal and u.path is not None and u.path[0] == u.start and u.path[-1] == u.goal
    assert len(tasks) > 1 and any(t != ((0, 0), (u.grid.height - 1, u.grid.width - 1)) for t in tasks)
