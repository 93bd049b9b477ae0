"""Hostile inputs and interruptions of the sweep, task and training surfaces (issue 20, items 6, 12, 14, 15, 19-21, 23-26).

Each bad input is exit 2 (or a ValueError) with one line naming it, before any run: no CSV, manifest or lock
written. A killed ``evaluate`` leaves no process behind; an interrupted ``train --overwrite`` leaves the old
model set whole; no command leaves files in the system temp folder; a sweep's manifest says whether it is
complete and a stale summary does not outlive the rows it described.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_aco.core.grid import GridMap
from agv_aco.maps import load_map, read_scenarios
from agv_aco.maps.tasks import corner_task, random_task
from envs.cli import main
from envs.config import EnvConfig
from envs.dynamic import DynamicObstaclesRule
from envs.env import AGVGridEnv
from envs.eval.cases import generated_cases
from envs.eval.manifest import manifest_path, read_manifest
from envs.eval.specs import footprint_mismatch, parse_eval_spec
from envs.eval.sweep import run_sweep

BASE = ["evaluate", "--planners", "astar", "--quiet"]
OPEN8 = "\n".join(["00000000"] * 8) + "\n"
#: (3, 3) has its four diagonal neighbours blocked: a 1.8 m square body fits there on OPEN8 only
POCKET = "00000000\n00000000\n00101000\n00000000\n00101000\n00000000\n00000000\n00000000\n"


def _run(capsys, argv: list[str]) -> tuple[int, str, str]:
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture
def files(tmp_path: Path) -> Path:
    """Map and scenario files of the hostile cases, in a folder of their own."""
    d = tmp_path / "in"
    d.mkdir()
    (d / "onefree.txt").write_text("111\n101\n111\n")
    (d / "one.txt").write_text("0\n")
    (d / "open8.txt").write_text(OPEN8)
    (d / "pocket.txt").write_text(POCKET)
    (d / "tiny.txt").write_text("000\n000\n")
    (d / "hex.map").write_text("type hexagonal\nheight 2\nwidth 2\nmap\n..\n..\n")
    (d / "sq.map").write_text("type octile\nheight 2\nwidth 3\nmap\n...\n...\n")
    for name, length in (("neg", "-1"), ("inf", "inf"), ("nan", "nan")):
        (d / f"{name}.scen").write_text(f"version 1\n0\tsq.map\t3\t2\t0\t0\t2\t1\t2.0\n0\tsq.map\t3\t2\t0\t0\t2\t1\t{length}\n")
    return d


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# (id, argv after BASE with {in} for the input folder, what the one-line message must name)
HOSTILE = [
    ("one-free-cell-random-task", ["--map-files", "{in}/onefree.txt", "--task", "random"], "onefree.txt"),
    ("one-free-cell-corners", ["--map-files", "{in}/onefree.txt"], "1 free cell"),
    ("one-by-one-map", ["--map-files", "{in}/one.txt"], "one.txt"),
    ("start-is-goal", ["--map-files", "{in}/open8.txt", "--start", "2,2", "--goal", "2,2"], "same cell"),
    ("one-free-cell-tasks", ["--map-files", "{in}/onefree.txt", "--tasks", "2"], "onefree.txt"),
    ("hexagonal-map", ["--map-files", "{in}/hex.map"], "hex.map:1"),
    ("scen-length-minus-one", ["--scen", "{in}/neg.scen"], "neg.scen:3"),
    ("scen-length-inf", ["--scen", "{in}/inf.scen"], "inf.scen:3"),
    ("scen-length-nan", ["--scen", "{in}/nan.scen"], "nan.scen:3"),
    ("dynamic-on-second-map", ["--map-files", "{in}/open8.txt", "{in}/tiny.txt", "--dynamic", "6"], "map tiny"),
    ("footprint-fits-first-map-only", ["--map-files", "{in}/open8.txt", "{in}/pocket.txt", "--start", "3,3", "--goal",
                                       "6,6", "--footprint", "1.8,1.8"], "pocket"),
    ("dynamic-count-twice", ["--maps", "1", "--size", "8", "--env", "dynamic_obstacles=count:6,count:1"], "count"),
    ("ray-unreachable", ["--maps", "1", "--size", "8", "--backend", "ray", "--address", "127.0.0.1:{port}"],
     "127.0.0.1:"),
    ("ray-address-no-port", ["--maps", "1", "--size", "8", "--backend", "ray", "--address", "somehost"], "somehost"),
    ("summary-in-proc", ["--maps", "1", "--size", "8", "--summary", "/proc/agv-aco-summary.md"], "/proc"),
    ("out-in-proc", ["--maps", "1", "--size", "8", "--out", "/proc/agv-aco-runs.csv"], "/proc"),
]


@pytest.mark.parametrize("extra,named", [c[1:] for c in HOSTILE], ids=[c[0] for c in HOSTILE])
def test_hostile_evaluate_input_is_one_line_exit_2_before_anything_is_written(files, tmp_path, capsys, extra, named):
    out = tmp_path / "out" / "runs.csv"
    port = str(_free_port())
    argv = BASE + ["--out", str(out)] + [a.replace("{in}", str(files)).replace("{port}", port) for a in extra]
    t0 = time.perf_counter()
    rc, stdout, err = _run(capsys, argv)
    assert rc == 2, err
    assert named in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and "new runs" not in stdout
    assert not (tmp_path / "out").exists()  # nothing written: no folder, CSV, manifest or lock
    assert time.perf_counter() - t0 < 60  # an unreachable Ray is refused, not waited for


def test_a_missing_ray_is_refused_before_anything_is_written(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError, as where it is not installed
    rc, _, err = _run(capsys, BASE + ["--maps", "1", "--size", "8", "--backend", "ray", "--out",
                                      str(tmp_path / "out" / "runs.csv")])
    assert rc == 2 and "Ray is not installed" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name,extra", [("onefree.txt", ["--task", "random"]), ("one.txt", [])])
def test_drive_refuses_a_task_that_starts_on_its_goal(files, capsys, name, extra):
    rc, out, err = _run(capsys, ["drive", str(files / name), *extra])
    assert rc == 2 and name in err and "1 free cell" in err and len(err.strip().splitlines()) == 1, err


# --- tasks (item 19) ---------------------------------------------------------------------------------
@pytest.mark.parametrize("rows", [["0"], ["1110", "1011", "1111"]], ids=["1x1", "one-free-cell"])
def test_a_map_without_two_connected_free_cells_gives_no_task(rows):
    grid = GridMap(np.array([[c == "1" for c in r] for r in rows]), name="m")
    for make in (corner_task, lambda g: random_task(g, 0)):
        with pytest.raises(ValueError, match="1 free cell"):
            make(grid)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), fraction=st.sampled_from([0.0, 0.4]), tries=st.integers(1, 3))
def test_a_random_task_never_starts_on_its_goal(seed, fraction, tries):
    grid = GridMap(np.array([[False, False]]))  # two cells: half of all draws pick one cell twice
    start, goal = random_task(grid, seed, fraction, tries)
    assert start != goal and {start, goal} == {(0, 0), (0, 1)}


def test_the_env_refuses_a_random_task_on_a_one_cell_region():
    with pytest.raises(ValueError, match="1 free cell"):
        env = AGVGridEnv(map=GridMap(np.array([[True, True, True], [True, False, True]])), start="random", planner=None)
        env.reset(seed=0)


# --- map and scenario files (item 26) ----------------------------------------------------------------
def test_map_and_scen_files_name_the_line(files):
    with pytest.raises(ValueError, match=r"hex\.map:1: expected 'type octile'.*hexagonal"):
        load_map(files / "hex.map")
    for name in ("neg", "inf", "nan"):
        with pytest.raises(ValueError, match=rf"{name}\.scen:3: expected an optimal length >= 0"):
            read_scenarios(files / f"{name}.scen")
    ok = files / "ok.scen"
    ok.write_text("version 1\n0\tsq.map\t3\t2\t0\t0\t2\t1\t2.0\n0\tsq.map\t3\t2\t0\t0\t0\t0\t0\n")
    assert [s.optimal_length for s in read_scenarios(ok)] == [2.0, 0.0]


# --- moving obstacles (items 21, 26) -----------------------------------------------------------------
WALLED = GridMap(np.array([[c == "1" for c in r] for r in ["0000000000", "0000110000", "0000000000",
                                                           "0000000000", "0000000000"]]))


@pytest.mark.parametrize("route,named", [
    ([(1, 2), (1, 8)], r"routes'\]\[0\]: the leg from cell \(1, 2\) \(index 0\) to cell \(1, 8\) \(index 1\) runs "
                       r"through blocked cell \(1, 4\)"),
    ([(0, 4), (1, 4), (2, 4)], r"routes'\]\[0\]\[1\] \(1, 4\) is on an obstacle cell"),
    ([(0, 0), (0, 12)], r"routes'\]\[0\]\[1\] \(0, 12\) is off the map"),
    ([(-1, 0), (0, 0)], r"routes'\]\[0\]\[0\] \(-1, 0\) is off the map"),
    ([(0, 3), (2, 5)], r"blocked cell \(1, 4\)"),  # a diagonal leg through the wall's corner cell
    ([(2, 3), (0, 5)], r"blocked cell \(1, 4\)"),
])
def test_an_obstacle_route_through_a_wall_or_off_the_map_is_refused(route, named):
    env = AGVGridEnv(map=WALLED, start=(4, 0), goal=(4, 9), planner=None,
                     dynamic_obstacles={"routes": [route, [(4, 9), (3, 9)]], "kinds": ["person"]})
    with pytest.raises(ValueError, match=named):
        env.reset(seed=0)


def test_a_straight_route_past_the_wall_is_accepted_and_walked():
    env = AGVGridEnv(map=WALLED, start=(4, 0), goal=(4, 9), planner=None,
                     dynamic_obstacles={"routes": [[(2, 0), (2, 9)], [(0, 0), (0, 9)], [(0, 9), (2, 7)]],
                                        "kinds": ["person"], "speed": (1.0, 1.0)})
    env.reset(seed=0)
    for _ in range(40):
        env.step(np.zeros(2, dtype=np.float32))


def test_a_dynamic_key_given_twice_is_refused():
    rule = DynamicObstaclesRule()
    with pytest.raises(ValueError, match="count is given twice"):
        rule.parse("dynamic_obstacles", "count:6,count:1")
    with pytest.raises(ValueError, match="behaviour is given twice"):
        EnvConfig.parse({"dynamic_obstacles": "count:2,behaviour:wander,behaviour:crossing"})
    assert rule.parse("dynamic_obstacles", "count:6,behaviour:crossing").count == 6


# --- footprint=body (item 24) ------------------------------------------------------------------------
def test_footprint_body_plans_for_the_driven_size(files, tmp_path, capsys):
    es = parse_eval_spec("astar:footprint=body", (0.9, 0.6))
    assert es.options["footprint"] == (0.9, 0.6) and es.text == "astar:footprint=body"
    assert parse_eval_spec("astar:footprint=body").options["footprint"] == (0.6, 0.4)  # the env's default body
    assert footprint_mismatch(es, (0.9, 0.6)) is None
    assert "0.3 x 0.2 m" in footprint_mismatch(parse_eval_spec("astar:footprint=0.3x0.2"), (1.0, 0.7))
    assert footprint_mismatch(parse_eval_spec("astar"), (1.0, 0.7)) is None  # point-robot plans: the default
    out = tmp_path / "runs.csv"
    rc, _, err = _run(capsys, BASE[:1] + ["--planners", "astar:footprint=body,astar:footprint=0.5x0.3", "--map-files",
                                          str(files / "open8.txt"), "--start", "3,3", "--goal", "6,6", "--footprint",
                                          "0.9,0.6", "--out", str(out), "--quiet"])
    assert rc in (0, 1), err
    specs = read_manifest(manifest_path(out))["specs"]
    assert specs["astar:footprint=body"]["config"]["footprint"] == [0.9, 0.6]
    assert "warning: spec 'astar:footprint=0.5x0.3' plans for a 0.5 x 0.3 m footprint" in err
    assert "footprint=body'" not in err.split("warning")[-1]


def test_a_parsed_body_spec_plans_for_the_body_each_run_drives(monkeypatch):
    """drive hands rollout a parsed spec: footprint=body must still mean the run's --footprint, not the default."""
    from envs.eval import rollout as rollout_mod

    seen = []
    real = rollout_mod.plan
    monkeypatch.setattr(rollout_mod, "plan", lambda *a, **kw: seen.append(kw.get("footprint")) or real(*a, **kw))
    grid = GridMap(np.zeros((8, 8), dtype=bool))
    es = parse_eval_spec("astar:footprint=body")  # resolved for the default body
    rollout_mod.rollout(grid, (3, 3), (6, 6), es, 0, env_kwargs={"footprint": (0.9, 0.6), "time_limit": 5.0})
    rollout_mod.rollout(grid, (3, 3), (6, 6), "astar:footprint=body", 0, env_kwargs={"footprint": (0.8, 0.5),
                                                                                   "time_limit": 5.0})
    assert seen == [(0.9, 0.6), (0.8, 0.5)]


# --- the manifest's status and the summary (item 23) -------------------------------------------------
def test_the_manifest_marks_a_sweep_complete_and_its_seeds(tmp_path):
    cases = generated_cases(2, 8, 0.2, seed=3)
    out = tmp_path / "runs.csv"
    run_sweep(cases, ["astar"], [0, 1], out, progress=False, limit=3)
    status = read_manifest(manifest_path(out))["status"]
    assert status["complete"] is False and status["runs"] == 3 and status["seeds"] == [0]
    run_sweep(cases, ["astar"], [0, 1], out, progress=False)
    status = read_manifest(manifest_path(out))["status"]
    assert status == {"complete": True, "runs": 4, "seeds": [0, 1], "errors": 0, "summary": None}


def test_a_resumed_sweep_removes_the_summary_of_the_old_rows(tmp_path, capsys, monkeypatch):
    from envs.eval import sweep

    out, summary = tmp_path / "runs.csv", tmp_path / "summary.md"
    argv = BASE + ["--size", "8", "--out", str(out)]
    rc, _, err = _run(capsys, argv + ["--maps", "1", "--summary", str(summary)])
    assert rc == 0, err
    assert "Sweep complete: 1 rows" in summary.read_text() and summary.with_suffix(".json").is_file()
    assert json.loads(summary.with_suffix(".json").read_text())["status"]["complete"] is True
    before = read_manifest(manifest_path(out))
    assert before["status"]["summary"] == str(summary.resolve())

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # the sweep is killed after it opened the CSV

    monkeypatch.setattr(sweep, "_sweep", killed)
    rc, _, err = _run(capsys, argv + ["--maps", "2"])
    assert rc == 130 and "interrupted" in err
    assert not summary.exists() and not summary.with_suffix(".json").exists()  # no stale summary beside the CSV
    assert f"removed {summary}" in err
    after = read_manifest(manifest_path(out))
    assert after["status"]["complete"] is False and after["sha256"] != before["sha256"]  # a map joined


# --- a killed evaluate leaves no process (item 12) ---------------------------------------------------
def _children(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


@pytest.mark.parametrize("how", ["SIGKILL", "SIGINT"])
def test_killing_evaluate_ends_its_pool(tmp_path, how):
    """evaluate --workers 2 killed (kill -9, or Ctrl-C to its process group) once its workers run: its forkserver,
    workers and resource tracker are gone within seconds (before: alive 150 s later)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "envs.cli", "evaluate", "--planners", "astar,aco-improved", "--maps",
                          "200", "--size", "12", "--workers", "2", "--out", str(tmp_path / "runs.csv"), "--quiet"],
                         cwd=tmp_path, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            tree = _children(p.pid)
            tree += [g for k in tree for g in _children(k)]
            seen |= set(tree)
            if len(tree) >= 4:  # resource tracker, forkserver and its two workers
                break
            assert p.poll() is None, "evaluate ended before its pool started"
            time.sleep(0.1)
        assert len(seen) >= 4, f"the pool did not start: {sorted(seen)}"
        if how == "SIGINT":
            os.killpg(p.pid, signal.SIGINT)
        else:
            p.send_signal(getattr(signal, how))
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_running(q) for q in seen | {p.pid}):
            p.poll()
            time.sleep(0.1)
        p.poll()
        alive = [q for q in seen | {p.pid} if _running(q)]
        assert not alive, f"alive {time.monotonic() - deadline + 15:.1f} s after {how}: {alive}"
    finally:
        for q in seen | {p.pid}:
            if _running(q):
                os.kill(q, signal.SIGKILL)
        p.wait(10)


# --- training (items 6, 14, 25) ----------------------------------------------------------------------
def _tiny(**kw):
    from envs.rl import TrainConfig

    base = dict(timesteps=128, n_envs=2, n_steps=64, batch_size=64, n_epochs=1, map_sizes=(6, 8), eval_freq=128,
                eval_episodes=1, eval_size=6, eval_time_limit=10.0, time_limit=10.0)
    base.update(kw)
    return TrainConfig(**base)


def test_training_leaves_nothing_in_the_temp_folder(tmp_path, monkeypatch):
    """SB3's default logger made an SB3-<date> folder in the temp folder per learn(); in process and from the CLI."""
    import tempfile

    from envs.rl import train

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    train(_tiny(), tmp_path / "m.zip")
    assert (tmp_path / "m.zip").is_file() and not list(tmp.iterdir())
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmp))
    for key in ("SB3_LOGDIR", "TORCHINDUCTOR_CACHE_DIR"):  # (the suite points both under pytest's temp folder)
        env.pop(key, None)
    r = subprocess.run([sys.executable, "-m", "envs.cli", "train", "--timesteps", "64", "--n-envs", "1", "--n-steps",
                        "64", "--batch-size", "64", "--eval-freq", "0", "--out", "c.zip", "--quiet"], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "c.zip").is_file() and not list(tmp.iterdir())


def test_an_interrupted_overwrite_keeps_the_old_model_set(tmp_path, monkeypatch):
    import importlib

    from envs.rl import load_driver, train

    train_mod = importlib.import_module("envs.rl.train")  # the module (envs.rl.train is also the function's name)

    out = tmp_path / "m.zip"
    train(_tiny(), out)
    names = ["m.zip", "m.json", "m.csv", "m.best.zip", "m.best.json"]
    before = {n: (tmp_path / n).read_bytes() for n in names}
    real = train_mod._callback

    def interrupted(*args, **kwargs):
        cb = real(*args, **kwargs)
        end = cb._on_rollout_end

        def stop() -> None:
            end()  # the new run's first CSV row and best checkpoint are written, then the run is killed
            raise KeyboardInterrupt

        cb._on_rollout_end = stop
        return cb

    monkeypatch.setattr(train_mod, "_callback", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(_tiny(seed=5, timesteps=256), out, overwrite=True)
    assert {n: (tmp_path / n).read_bytes() for n in names} == before  # the old set, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)  # no staging folder left
    assert load_driver(out).needs_plan
    monkeypatch.setattr(train_mod, "_callback", real)
    train(_tiny(seed=5, eval_freq=0), out, overwrite=True)  # a complete run without evaluations replaces the set
    assert json.loads((tmp_path / "m.json").read_text())["config"]["seed"] == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "m.json", "m.zip"]  # the old best went with it


@pytest.mark.parametrize("env,named", [("dynamic_obstacles=150", "8x8 training map"),
                                       ("footprint=3,3", "8x8 training map")])
def test_train_env_is_checked_on_the_training_maps(tmp_path, capsys, monkeypatch, env, named):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(capsys, ["train", "--timesteps", "64", "--env", env, "--out", "m.zip", "--quiet"])
    assert rc == 2 and named in err and env.split("=")[0] in err and len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.iterdir())  # no header-only CSV blocking the rerun


# --- the RL protocol's record (item 26) --------------------------------------------------------------
def test_protocol_records_hold_no_absolute_paths():
    logs = sorted((ROOT / "models").glob("*/protocol.json"))
    assert logs
    for log in logs:
        for run in json.loads(log.read_text())["runs"]:
            assert not os.path.isabs(run["model"]) and (ROOT / run["model"]).is_file(), (log, run["model"])
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import rl_protocol
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    assert rl_protocol._portable(ROOT / "models" / "x" / "a.zip", ROOT / "models" / "x") == "models/x/a.zip"
    outside = Path("/elsewhere/runs/a.zip")
    assert rl_protocol._portable(outside, outside.parent) == "a.zip"
