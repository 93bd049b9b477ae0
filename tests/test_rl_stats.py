"""rliable aggregation of evaluate rows (envs.rl.stats) on synthetic data with known answers."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from envs.eval.rollout import COLUMNS
from envs.rl import stats


def _rows(planner: str, seed: int, outcomes: list[tuple[bool, int]]) -> list[dict[str, str]]:
    return [{"planner": planner, "seed": str(seed), "map_id": f"m{i}", "success": str(ok).lower(), "driven": "true",
             "collisions": str(c)} for i, (ok, c) in enumerate(outcomes)]


def _tasks() -> dict[str, list[dict[str, str]]]:
    """Two scenes; 'good' policy seeds 0-4 clean on 8-10 of 10 maps, 'bad' on 1-3; a planner always clean."""
    tasks: dict[str, list[dict[str, str]]] = {}
    for t, scene in enumerate(("static", "dynamic")):
        rows: list[dict[str, str]] = []
        for s in range(5):
            good = 8 + (s + t) % 3
            rows += _rows(f"ppo:m/ppo_{scene}_s{s}.zip", 0, [(i < good, 0) for i in range(10)])
            bad = 1 + (s + t) % 3
            rows += _rows(f"sac:m/sac_x_s{s}.zip", 0, [(True, 0 if i < bad else 1) for i in range(10)])
        rows += _rows("astar", 7, [(True, 0)] * 10)
        tasks[scene] = rows
    return tasks


def label(planner: str, seed: str) -> tuple[str, str]:
    algo, run = stats.algorithm_and_run(planner, seed)
    return ("ppo" if algo.startswith("ppo:") else algo), run


def test_score_matrices_group_seeds_into_runs():
    scores = stats.score_matrices(_tasks(), "clean_success", label)
    assert set(scores) == {"ppo", "sac:m/sac_x_s*.zip", "astar"}
    assert scores["ppo"].shape == (5, 2) and scores["astar"].shape == (1, 2)
    assert scores["ppo"][0].tolist() == [0.8, 0.9]  # seed 0: 8/10 static, 9/10 dynamic
    assert scores["sac:m/sac_x_s*.zip"][:, 0].tolist() == [0.1, 0.2, 0.3, 0.1, 0.2]
    assert np.all(stats.score_matrices(_tasks(), "success", label)["sac:m/sac_x_s*.zip"] == 1.0)
    with pytest.raises(ValueError, match="metric must be one of"):
        stats.score_matrices(_tasks(), "speed", label)


def test_incomplete_runs_are_an_error_or_dropped_by_name():
    tasks = _tasks()
    tasks["dynamic"] = [r for r in tasks["dynamic"] if r["planner"] != "sac:m/sac_x_s4.zip"]
    with pytest.raises(ValueError, match="run 4 has no rows in task 'dynamic'"):
        stats.score_matrices(tasks, "clean_success", label)
    dropped: list[str] = []
    scores = stats.score_matrices(tasks, "clean_success", label, dropped=dropped)
    assert dropped == ["sac:m/sac_x_s*.zip run 4"] and scores["sac:m/sac_x_s*.zip"].shape == (4, 2)


def test_aggregates_match_their_definitions():
    scores = stats.score_matrices(_tasks(), "clean_success", label)
    table = stats.aggregate_table(scores, reps=300)
    ppo = scores["ppo"].ravel()
    v, lo, hi = table["ppo"]["mean"]
    assert v == pytest.approx(ppo.mean()) and lo <= v <= hi and 0.8 <= lo and hi <= 1.0
    srt = np.sort(ppo)
    assert table["ppo"]["iqm"][0] == pytest.approx(srt[2:8].mean())  # 10 scores: the middle 50%, 25% cut each end
    assert table["ppo"]["optimality_gap"][0] == pytest.approx(np.mean(1 - ppo))
    assert table["astar"]["iqm"] == (1.0, 1.0, 1.0) and table["astar"]["optimality_gap"] == (0.0, 0.0, 0.0)
    for row in table.values():  # every interval inside [0, 1] and around its point
        for value, low, high in row.values():
            assert 0.0 <= low <= value + 1e-12 and value <= high + 1e-12 and high <= 1.0
    again = stats.aggregate_table(scores, reps=300)
    assert again == table  # seeded bootstrap
    md = stats.aggregate_markdown(table, scores)
    assert "| `ppo` | 5 x 2 |" in md and "optimality gap" in md


def test_probability_of_improvement_and_profiles():
    scores = stats.score_matrices(_tasks(), "clean_success", label)
    imp = stats.improvement_table(scores, [("ppo", "sac:m/sac_x_s*.zip"), ("ppo", "astar"), ("astar", "ppo")], reps=300)
    assert imp[("ppo", "sac:m/sac_x_s*.zip")][0] == 1.0  # every ppo score beats every sac score
    ties = np.mean(scores["ppo"] == 1.0)  # a tie counts half
    assert imp[("ppo", "astar")][0] == pytest.approx(0.5 * ties) and imp[("astar", "ppo")][0] == pytest.approx(1 - 0.5 * ties)
    assert "P(X > Y)" in stats.improvement_markdown(imp)
    taus, prof, ci = stats.performance_profiles(scores, np.array([0.0, 0.5, 0.85, 1.0]), reps=200)
    assert prof["astar"].tolist() == [1.0, 1.0, 1.0, 0.0]  # score > tau: none above 1
    assert prof["ppo"][1] == 1.0 and prof["ppo"][2] == pytest.approx(np.mean(scores["ppo"] > 0.85))
    assert ci["ppo"].shape == (2, 4) and np.all(ci["ppo"][0] <= prof["ppo"] + 1e-12)


def test_read_rows_of_an_evaluate_csv(tmp_path: Path):
    path = tmp_path / "runs.csv"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore", restval="")
        w.writeheader()
        for r in _rows("astar", 0, [(True, 0), (False, 2)]):
            w.writerow(r)
    rows = stats.read_rows([path])
    assert len(rows) == 2 and stats.METRICS["clean_success"](rows) == 0.5
    assert stats.METRICS["collision_free"](rows) == 0.5


def test_algorithm_and_run_names():
    assert stats.algorithm_and_run("ppo:models/p/ppo_dynamic_s3.best.zip", 0) == ("ppo:models/p/ppo_dynamic_s*.best.zip", "3")
    assert stats.algorithm_and_run("sac:m_s10.zip:deterministic=false", 0) == ("sac:m_s*.zip:deterministic=false", "10")
    assert stats.algorithm_and_run("aco-improved:local=dwa", 2_000_001) == ("aco-improved:local=dwa", "2000001")


def _protocol():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / "rl_protocol.py"
    spec = importlib.util.spec_from_file_location("rl_protocol", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_protocol_commands_and_labels(tmp_path):
    proto = _protocol()
    cmd = proto.train_command("sac", "dynamic", 2, tmp_path / "sac_dynamic_s2.zip", 80_000, 4, 10_000)
    assert cmd[:8] == ["agv-aco", "train", "--algo", "sac", "--seed", "2", "--timesteps", "80000"]
    assert cmd[-6:] == ["--eval-freq", "10000", "--env", "dynamic_obstacles=4", "--env", "obs_obstacles=4"]
    assert "--env" not in proto.train_command("ppo", "static", 0, tmp_path / "p.zip", 10, 4)
    goal = proto.train_command("ppo", "static", 1, tmp_path / "ppo_goal_static_s1.zip", 10, 4, obs="goal")
    assert goal[goal.index("--obs") + 1] == "goal" and "--obs" not in cmd
    assert proto._model(tmp_path, "ppo", "static", 1, "goal").name == "ppo_goal_static_s1.zip"
    assert proto._model(tmp_path, "sac", "dynamic", 0).name == "sac_dynamic_s0.zip"
    # a protocol model is its algorithm, observation and budget (trained in the scene it is evaluated in), run = its
    # training seed; a model from another folder says where it was trained
    (tmp_path / "rl_protocol").mkdir()
    (tmp_path / "rl_protocol" / "ppo_dynamic_s4.best.json").write_text(json.dumps({"config": {"timesteps": 200_000}}))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "sac_goal_static_s1.json").write_text(json.dumps({"config": {"timesteps": 70_500}}))
    assert proto.protocol_label(f"ppo:{tmp_path}/rl_protocol/ppo_dynamic_s4.best.zip", 0) == (
        "ppo waypoints 200k (best ckpt)", "4")
    assert proto.protocol_label(f"sac:{tmp_path}/other/sac_goal_static_s1.zip", 0) == (
        "sac goal 70500 (last ckpt, trained static)", "1")
    assert proto.protocol_label("ppo:models/ppo_waypoints_s1.zip", 0) == ("ppo:models/ppo_waypoints_s*.zip", "1")
    assert proto.protocol_label("astar:local=dwa", 3) == ("astar:local=dwa", "3")


def test_protocol_per_algorithm_table_and_planner_rows(tmp_path):
    proto = _protocol()
    base = {c: "" for c in COLUMNS}

    def row(planner, seed, success, collisions, static, dynamic, t):
        return {**base, "map_id": "m", "planner": planner, "seed": str(seed), "success": success,
                "collisions": str(collisions), "static_collisions": str(static), "dynamic_collisions": str(dynamic),
                "time_to_goal_s": str(t)}

    rows = [row("astar", 0, "true", 0, 0, 0, 50.0), row("astar", 1, "true", 1, 0, 1, 52.0),
            row("ppo:m/ppo_goal_static_s3.best.zip", 0, "false", 2, 2, 0, "nan")]
    table = proto.per_algorithm_markdown({"static": rows})
    astar = next(line for line in table.splitlines() if line.startswith("| `astar`"))
    # two runs: success 100 and 100, clean 100 and 0, dynamic collision 0 and 100, time 50 and 52
    assert ("| 2 x 1 | 100.0 [100.0, 100.0] | 50.0 [0.0, 100.0] | 0.0 [0.0, 0.0] | 50.0 [0.0, 100.0] | "
            "51.0 [50.0, 52.0] |") in astar
    ppo = next(line for line in table.splitlines() if "ppo goal" in line)
    assert ppo.endswith("| 1 x 1 | 0.0 | 0.0 | 100.0 | 0.0 | n/a |")
    # planner rows come from SCENE_planners.csv when it exists; model rows from SCENE.csv
    header = ",".join(COLUMNS)

    def write(path, rs):
        path.write_text(header + "\n" + "\n".join(",".join(r[c] for c in COLUMNS) for r in rs) + "\n")

    write(tmp_path / "static.csv", rows)
    assert len(proto.scene_rows(tmp_path, "static")) == 3
    write(tmp_path / "static_planners.csv", [row("astar", s, "true", 0, 0, 0, 49.0) for s in range(5)])
    got = proto.scene_rows(tmp_path, "static")
    assert sorted(r["seed"] for r in got if r["planner"] == "astar") == ["0", "1", "2", "3", "4"]
    assert sum(r["planner"].startswith("ppo:") for r in got) == 1


def test_protocol_cpu_table_from_protocol_json(tmp_path):
    proto = _protocol()
    run = {"algo": "sac", "obs": "goal", "scene": "static", "timesteps": 70_000, "best_eval": {"timesteps": 30_000}}
    runs = [{**run, "seed": 1, "cpu_s": 120.0, "process_cpu_s": 124.0},
            {**run, "seed": 0, "cpu_s": 110.0, "process_cpu_s": 116.0}]
    (tmp_path / "protocol.json").write_text(json.dumps({"runs": runs}))
    table = proto.cpu_markdown([tmp_path, tmp_path / "missing"])
    row = next(line for line in table.splitlines() if line.startswith("| SAC"))
    assert "| 0, 1 | 110-120 | 1.92 | 1.64 | 30000, 30000 |" in row
    assert table.rstrip().endswith("2 trainings: 4.0 CPU minutes (process CPU, imports included).")
