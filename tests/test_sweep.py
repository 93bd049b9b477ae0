"""envs.eval (cases, store, sweep, summary): map cases, CSV rows, resume (no row lost, none repeated), the summary."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers import ROOT

from agv_aco import load_map
from agv_aco.stats import proportion_ci
from envs.eval.cases import corner_task, file_cases, generated_cases, random_task
from envs.eval.rollout import COLUMNS, RolloutRecord
from envs.eval.store import read_records, record_key
from envs.eval.summary import summarize, summary_markdown
from envs.eval.sweep import run_sweep

REQUIRED = ["map_id", "planner", "seed", "success", "collisions", "min_clearance", "planned_length", "driven_length",
            "turns", "time_to_goal_s", "plan_time_s"]
SPECS = ["astar", "astar:corner_cutting=true"]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_map_cases():
    cases = generated_cases(3, 10, 0.2, seed=7)
    assert [c.map_id for c in cases] == [f"random-10x10-d0.2-s{s}" for s in (7, 8, 9)]
    assert all(c.start == (0, 0) and c.goal == (9, 9) for c in cases)
    g = load_map(ROOT / "maps" / "corridor-5x30.map")
    assert corner_task(g) == ((1, 0), (3, 29))
    a = random_task(g, 3)
    assert a == random_task(g, 3) and g.is_free(a[0]) and g.is_free(a[1]) and a[0] != a[1]
    (c,) = file_cases([ROOT / "maps" / "corridor-5x30.map"], start=(2, 0), goal=(2, 29))
    assert c.start == (2, 0) and c.goal == (2, 29) and c.map_id.startswith("corridor-5x30")


def test_movingai_file_case(bench_dir):
    (c,) = file_cases([bench_dir / "movingai" / "maps" / "random-32-32-20.map"])
    assert c.grid.shape == (32, 32) and c.grid.is_free(c.start) and c.grid.is_free(c.goal)


def test_csv_columns_and_resume_after_a_partial_run(tmp_path):
    out = tmp_path / "runs.csv"
    cases = generated_cases(2, 8, 0.2, seed=0)
    first = run_sweep(cases, SPECS, [0, 1], out, limit=3, progress=False)  # interrupted after 3 of 8 runs
    assert first.new == 3
    header = next(csv.reader(open(out)))
    assert header == COLUMNS and set(REQUIRED) <= set(header)
    before = open(out).read().splitlines()
    with open(out, "a") as f:  # a run killed mid-write leaves half a line
        f.write("random-8x8-d0.2-s1,astar,1,\"0,0\",tru")
    second = run_sweep(cases, SPECS, [0, 1], out, progress=False)
    assert second.skipped == 3 and second.new == 5
    after = open(out).read().splitlines()
    assert after[: len(before)] == before  # finished rows kept as they were
    keys = [(r["map_id"], r["planner"], r["seed"]) for r in _rows(out)]
    assert len(keys) == 8 == len(set(keys))
    third = run_sweep(cases, SPECS, [0, 1], out, progress=False)
    assert third.new == 0 and third.skipped == 8 and len(_rows(out)) == 8
    assert {record_key(r) for r in third.records} == {(c.map_id, s, k) for c in cases for s in SPECS for k in (0, 1)}


def test_resume_refuses_another_footprint(tmp_path):
    out = tmp_path / "runs.csv"
    cases = generated_cases(1, 8, 0.2, seed=0)
    run_sweep(cases, ["astar"], [0], out, progress=False)
    with pytest.raises(ValueError, match="footprint"):
        run_sweep(cases, ["astar"], [0], out, env_kwargs={"footprint": (0.8, 0.5)}, progress=False)


def test_resume_after_killing_a_parallel_sweep(tmp_path):
    out = tmp_path / "runs.csv"
    cmd = [sys.executable, "-m", "envs.cli", "evaluate", "--planners", "astar,aco-improved:ants=10:iterations=10",
           "--maps", "12", "--size", "10", "--density", "0.25", "--workers", "2", "--quiet", "--out", str(out)]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t0 = time.time()
        while time.time() - t0 < 60 and (not out.exists() or len(open(out).read().splitlines()) < 4):
            time.sleep(0.05)
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    before = [ln for ln in open(out).read().splitlines(keepends=True) if ln.endswith("\n")]
    n_before = len(before) - 1
    assert 3 <= n_before < 24
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    text = open(out).read()
    assert text.startswith("".join(before))
    keys = [(x["map_id"], x["planner"], x["seed"]) for x in _rows(out)]
    assert len(keys) == 24 == len(set(keys))
    assert f"{24 - n_before} new runs, {n_before} already in" in r.stdout


def _rec(planner, success, collisions, clearance, **kw):
    return RolloutRecord(map_id=kw.pop("map_id", "m"), planner=planner, seed=kw.pop("seed", 0), plan_success=True,
                         driven=True, success=success, collisions=collisions, min_clearance=clearance,
                         planned_length=10.0, turns=2, time_to_goal_s=20.0 if success else float("nan"), **kw)


def test_summary_numbers():
    recs = [_rec("a", True, 0, 0.2, seed=0), _rec("a", True, 0, 0.1, seed=1), _rec("a", False, 3, 0.0, seed=2),
            _rec("a", False, 1, 0.0, seed=3), _rec("b", True, 0, 0.3)]
    rows = summarize(recs, order=["b", "a"])
    assert [r["planner"] for r in rows] == ["b", "a"]
    a = rows[1]
    assert a["runs"] == 4 and a["success"].value == 0.5 and a["collision_rate"].value == 0.5
    assert a["success"].low == pytest.approx(proportion_ci(2, 4).low)
    assert a["collisions"].value == pytest.approx(1.0) and a["min_clearance"].value == pytest.approx(0.075)
    assert a["worst_clearance"] == 0.0 and a["time_to_goal_s"].value == 20.0 and a["time_to_goal_s"].n == 2
    md = summary_markdown(rows)
    assert "| `a` | 4 | 50% [" in md and md.count("\n") == 3


def test_read_records_round_trip(tmp_path):
    out = tmp_path / "r.csv"
    res = run_sweep(generated_cases(1, 8, 0.2, seed=3), ["astar"], [0], out, progress=False)
    (back,) = read_records(out)
    assert back.map_id == res.records[0].map_id and back.success == res.records[0].success
    assert back.min_clearance == pytest.approx(res.records[0].min_clearance)


class _Forward:
    """Goal-only driver kind: forward at ``speed`` (module level, so worker processes can unpickle it)."""

    needs_plan = False

    def __init__(self, speed: float):
        self.speed = speed

    def reset(self) -> None:
        pass

    def act(self, obs):
        return [self.speed, 0.0]


def forward_factory(arg, options):
    return _Forward(float(options.get("speed", 0.5)))


def test_driver_kinds_reach_worker_processes(tmp_path):
    from envs.eval.drivers import register_driver_kind

    register_driver_kind("test-forward", forward_factory)
    cases = file_cases([ROOT / "maps" / "corridor-5x30.map"], start=(2, 0), goal=(2, 29))
    res = run_sweep(cases, ["test-forward:x:speed=0.5", "astar"], [0, 1], tmp_path / "k.csv", workers=2, progress=False)
    assert not res.errors and res.new == 4
    fwd = [r for r in res.records if r.planner.startswith("test-forward")]
    assert len(fwd) == 2 and all(r.success and r.collisions == 0 and not r.plan_time_s for r in fwd)
