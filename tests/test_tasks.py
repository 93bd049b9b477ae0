"""Task sets (issue 14): N seeded tasks per map, MovingAI scenario rows with their optimum, the same tasks in the env."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from helpers import ROOT

from agv_aco.core.connectivity import largest_region
from agv_aco.core.grid import GridMap
from agv_aco.maps import load_map, random_task, random_tasks, read_scenarios
from envs.cli import main
from envs.env import AGVGridEnv
from envs.eval.cases import file_cases, scen_cases, task_seed
from envs.eval.manifest import manifest_path, read_manifest

WAREHOUSE = ROOT / "maps" / "warehouse-24x24.map"
SCEN = ROOT / "tests" / "data" / "movingai" / "scen" / "room-32-32-4-random-1.scen"


def _run(capsys, argv):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_random_tasks_are_distinct_far_apart_seeded_and_start_with_random_task():
    g = load_map(WAREHOUSE)
    tasks = random_tasks(g, 6, 11)
    assert len({frozenset(t) for t in tasks}) == 6 and tasks == random_tasks(g, 6, 11)
    assert tasks[0] == random_task(g, 11) and tasks != random_tasks(g, 6, 12)
    region = largest_region(g)
    for s, e in tasks:
        assert region[s] and region[e] and math.dist(s, e) >= 0.4 * math.hypot(*g.shape)


def test_random_tasks_refuses_more_than_the_map_holds():
    g = GridMap(np.array([[0, 0, 0], [1, 1, 1]], dtype=bool))  # 3 free cells: 3 distinct pairs
    assert len(random_tasks(g, 3, 0, min_fraction=0.0)) == 3
    with pytest.raises(ValueError, match="only 3 distinct tasks"):
        random_tasks(g, 4, 0, min_fraction=0.0)


def test_tasks_on_a_warehouse_map_cli(capsys, tmp_path):
    out = tmp_path / "runs.csv"
    rc, text, _ = _run(capsys, ["evaluate", "--map-files", str(WAREHOUSE), "--tasks", "4", "--seed", "2",
                                "--planners", "astar", "--quiet", "--workers", "1", "--out", str(out)])
    assert rc == 0, text
    rows = _rows(out)
    assert len(rows) == 4 and len({(r["start"], r["goal"]) for r in rows}) == 4
    assert [r["task"] for r in rows] == [f"random:{k}" for k in range(4)]
    assert [r["map_id"] for r in rows] == [f"warehouse-24x24-task2-{k}" for k in range(4)]
    assert all(r["success"] == "true" for r in rows)
    # the task column is one of the CSV's columns recorded in the manifest, and each map entry has its task
    m = read_manifest(manifest_path(out))
    assert "task" in m["columns"] and "optimal_length" in m["columns"]
    assert m["maps"]["warehouse-24x24-task2-3"]["task"] == "random:3"


def test_scen_rows_astar_matches_the_published_optimum(capsys, tmp_path):
    out, summary = tmp_path / "scen.csv", tmp_path / "scen.md"
    rc, text, _ = _run(capsys, ["evaluate", "--scen", str(SCEN), "--rows", "3", "--planners", "astar", "--quiet",
                                "--workers", "1", "--out", str(out), "--summary", str(summary)])
    assert rc == 0, text
    rows = _rows(out)
    published = read_scenarios(SCEN)[:3]
    assert [r["task"] for r in rows] == ["scen:0", "scen:1", "scen:2"]
    for r, sc in zip(rows, published, strict=True):
        assert float(r["optimal_length"]) == sc.optimal_length
        assert abs(float(r["planned_length"]) - sc.optimal_length) <= sc.tolerance
        assert r["start"] == f"{sc.start[0]},{sc.start[1]}" and r["goal"] == f"{sc.goal[0]},{sc.goal[1]}"
    assert "gap to optimum %" in text and "| 0 [0, 0] |" in text  # A*'s gap to the optimum is 0
    assert "gap to optimum %" in summary.read_text()


def test_scen_bucket_and_map_dir(tmp_path):
    scens = read_scenarios(SCEN)
    b = scens[4].bucket
    cases = scen_cases(SCEN, bucket=b)
    assert [c.task for c in cases] == [f"scen:{i}" for i, sc in enumerate(scens) if sc.bucket == b]
    # the scen file alone in a folder: the map is found only with map_dir
    lone = tmp_path / "x.scen"
    lone.write_text(SCEN.read_text())
    with pytest.raises(ValueError, match="--map-dir"):
        scen_cases(lone, rows=1)
    (c,) = scen_cases(lone, rows=1, map_dir=ROOT / "tests" / "data" / "movingai" / "maps")
    assert c.map_id == "x-r0" and c.optimal_length == scens[0].optimal_length and c.source["scen_row"] == 0


@pytest.mark.parametrize("extra, message", [
    (["--map-files", str(WAREHOUSE), "--tasks", "0"], "--tasks"),
    (["--maps", "1", "--tasks", "2"], "--tasks N applies to --map-files"),
    (["--map-files", str(WAREHOUSE), "--tasks", "2", "--start", "0,0"], "without --start"),
    (["--maps", "1", "--rows", "2"], "give --scen"),
    (["--scen", str(SCEN), "--rows", "2", "--bucket", "1"], "either --rows K or --bucket B"),
    (["--scen", str(SCEN), "--rows", "0"], "--rows"),
    (["--scen", str(SCEN), "--rows", "100000"], "has only"),
    (["--scen", str(SCEN), "--bucket", "999"], "no row in that bucket"),
    (["--scen", str(SCEN), "--map-dir", "/nonexistent-dir"], "not a folder"),
    (["--scen", str(ROOT / "maps" / "README.md")], "version"),
    (["--warehouse", "shelf_rows=2,shelfs=3"], "no parameter 'shelfs'"),
    (["--warehouse", "shelf_rows=0"], "shelf_rows"),
    (["--warehouse", "aisle=two"], "expected an integer"),
    (["--maps", "1", "--address", "127.0.0.1:6379"], "--backend ray"),
    (["--maps", "1", "--backend", "ray", "--address", " "], "--address"),
    (["--maps", "1", "--backend", "slurm"], "--backend"),
])
def test_bad_task_and_backend_arguments_exit_2_and_write_nothing(capsys, tmp_path, extra, message):
    out = tmp_path / "runs.csv"
    rc, text, err = _run(capsys, ["evaluate", "--planners", "astar", "--quiet", "--out", str(out), *extra])
    assert rc == 2 and message in text + err
    assert list(tmp_path.iterdir()) == []


def test_the_env_takes_the_same_tasks_as_the_sweep():
    g = load_map(WAREHOUSE)
    cases = file_cases([WAREHOUSE], seed=5, tasks=3)
    tasks = random_tasks(g, 3, task_seed(5, WAREHOUSE.stem))
    assert [(c.start, c.goal) for c in cases] == tasks
    env = AGVGridEnv(map=g, scenarios=tasks, planner="astar")
    try:
        seen = []
        for k in range(4):
            env.reset(seed=0) if k == 0 else env.reset()
            seen.append((env.start, env.goal))
    finally:
        env.close()
    assert seen == tasks + tasks[:1]  # cycled from the first after a seeded reset
