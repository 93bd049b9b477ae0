"""`agv-aco evaluate` inputs and outputs one can trust (issue 9): pre-flight checks, the manifest, the lock, damaged CSVs.

Every bad input is exit 2 with a message naming the thing, before any run: no CSV and no manifest
written. A rerun resumes only under the same settings (the manifest), a second evaluate on the same
``--out`` is refused (the lock), and a damaged results file is an error naming its line, never truncated.
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import ROOT

from envs.cli import main
from envs.eval.manifest import manifest_path
from envs.eval.rollout import COLUMNS
from envs.eval.store import CsvSink, lock_path, read_records

BASE = ["evaluate", "--maps", "1", "--size", "8", "--density", "0.2", "--planners", "astar", "--quiet"]
CORRIDOR = ROOT / "maps" / "corridor-5x30.map"


def _run(capsys, argv: list[str]) -> tuple[int, str, str]:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own usage errors (exit 2 too)
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _keys(path: Path) -> list[tuple[str, str, str]]:
    with open(path, newline="") as f:
        return [(r["map_id"], r["planner"], r["seed"]) for r in csv.DictReader(f)]


# --- pre-flight: bad input is exit 2 before any run -------------------------------------------------
# (id, extra argv with {tmp} for the test's folder, what the message must name)
BAD_INPUT = [
    ("spec-int-value", ["--planners", "aco-improved:ants=abc"], "ants"),
    ("spec-bool-value", ["--planners", "astar:corner_cutting=flase"], "corner_cutting"),
    ("spec-unknown-option", ["--planners", "astar:corner_cuting=true"], "corner_cuting"),
    ("spec-twice", ["--planners", "astar,astar"], "twice"),
    ("spec-aco-work-limit", ["--planners", "aco-improved:ants=100000:iterations=100000"], "max_work"),
    ("ppo-missing-model", ["--planners", "ppo:{tmp}/missing.zip"], "missing.zip"),
    ("ppo-bad-option", ["--planners", "ppo:{tmp}/missing.zip:bogus=1"], "ppo"),
    ("footprint-zero", ["--footprint", "0,0"], "footprint"),
    ("footprint-nan", ["--footprint", "nan,0.4"], "footprint"),
    ("footprint-one-value", ["--footprint", "1"], "footprint"),
    ("footprint-does-not-fit", ["--footprint", "5,5"], "does not fit"),
    ("env-max-speed-text", ["--env", "max_speed=abc"], "max_speed"),
    ("env-unknown", ["--env", "bogus=1"], "bogus"),
    ("env-goal-obs-has-no-waypoints", ["--env", "obs_mode=goal"], "obs_mode=goal"),
    ("env-time-limit-negative", ["--env", "time_limit=-5"], "time_limit"),
    ("env-footprint", ["--env", "footprint=1"], "--footprint"),
    ("env-run-owned", ["--env", "map=default"], "--env map"),
    ("env-scenarios", ["--env", "scenarios=x.scen"], "--env scenarios"),
    ("env-bool-typo", ["--env", "terminate_on_collision=flase"], "terminate_on_collision"),
    ("env-init-noise", ["--env", "init_noise=5,0"], "init_noise"),
    ("env-tunnelling", ["--env", "physics_dt=0.1"], "physics_dt"),
    ("env-no-value", ["--env", "max_speed"], "key=value"),
    ("import-missing", ["--import", "nosuchmod_agv"], "nosuchmod_agv"),
    ("stuck-negative", ["--stuck-time", "-1"], "--stuck-time"),
    ("stuck-zero", ["--stuck-time", "0"], "--stuck-time"),
    ("stuck-nan", ["--stuck-time", "nan"], "--stuck-time"),
    ("stuck-inf", ["--stuck-time", "inf"], "--stuck-time"),
    ("seeds-per-map-zero", ["--seeds-per-map", "0"], "--seeds-per-map"),
    ("maps-negative", ["--maps", "-1"], "--maps"),
    ("no-maps", ["--maps", "0"], "no maps"),
    ("too-many-cells", ["--maps", "1000", "--size", "10000"], "cells"),
    ("density-one", ["--density", "1"], "--density"),
    ("density-negative", ["--density", "-0.1"], "--density"),
    ("size-zero", ["--size", "0"], "--size"),
    ("size-one", ["--size", "1x8"], "--size"),
    ("seed-negative", ["--seed", "-1"], "--seed"),
    ("workers-zero", ["--workers", "0"], "--workers"),
    ("start-without-map-files", ["--start", "0,0"], "--start"),
    ("map-file-folder", ["--maps", "0", "--map-files", "{tmp}/adir"], "adir"),
    ("map-file-missing", ["--maps", "0", "--map-files", "{tmp}/none.map"], "none.map"),
    ("map-files-same-name", ["--maps", "0", "--map-files", str(CORRIDOR), "{tmp}/adir/corridor-5x30.map"],
     "given twice"),
    ("out-folder", ["--out", "{tmp}/adir"], "is a folder"),
    ("out-parent-is-file", ["--out", "{tmp}/afile/x.csv"], "afile"),
    ("summary-folder", ["--summary", "{tmp}/adir"], "--summary"),
    ("summary-parent-is-file", ["--summary", "{tmp}/afile/s.md"], "afile"),
    ("summary-json", ["--summary", "{tmp}/s.json"], "--summary"),
    ("summary-is-out", ["--summary", "{tmp}/out/runs.csv"], "--summary"),
]


@pytest.fixture
def scratch(tmp_path: Path) -> Path:
    (tmp_path / "adir").mkdir()
    shutil.copy(CORRIDOR, tmp_path / "adir" / "corridor-5x30.map")
    (tmp_path / "afile").write_text("a file, not a folder\n")
    return tmp_path


@pytest.mark.parametrize("extra,named", [c[1:] for c in BAD_INPUT], ids=[c[0] for c in BAD_INPUT])
def test_bad_input_is_exit_2_before_any_run(scratch, capsys, extra, named):
    argv = BASE + ["--out", str(scratch / "out" / "runs.csv")] + [a.replace("{tmp}", str(scratch)) for a in extra]
    rc, out, err = _run(capsys, argv)
    assert rc == 2, err
    assert named in err and "Traceback" not in err and "internal error" not in err
    assert "new runs" not in out
    assert not list(scratch.rglob("*.csv")) and not list(scratch.rglob("*.manifest.json"))
    assert not list(scratch.rglob("*.lock"))


def test_unwritable_out_folder_is_exit_2(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "ro"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p) == locked else real(p, mode, **kw))
    rc, _, err = _run(capsys, BASE + ["--out", str(locked / "runs.csv")])
    assert rc == 2 and "not writable" in err and not list(locked.iterdir())


def test_workers_above_the_cpu_count_warn_and_cap(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    rc, out, err = _run(capsys, BASE + ["--workers", "3", "--out", str(tmp_path / "runs.csv")])
    assert rc == 0
    assert "warning: --workers 3 is more than the 1 CPU" in err and "s wall in this process" in out


def test_env_text_is_typed_into_the_manifest(tmp_path, capsys):
    out = tmp_path / "runs.csv"
    rc, _, err = _run(capsys, BASE + ["--env", "terminate_on_collision=no", "--out", str(out)])
    assert rc == 0, err
    m = json.loads(manifest_path(out).read_text())
    assert m["settings"]["env"]["terminate_on_collision"] is False  # "no" is False, not a truthy string


# --- the manifest: resume only under the same settings ---------------------------------------------
@pytest.fixture(scope="module")
def base_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("base")
    out = d / "runs.csv"
    assert main(BASE + ["--out", str(out)]) == 0
    return out


def _copy_run(base: Path, to: Path) -> Path:
    out = to / "runs.csv"
    shutil.copy(base, out)
    shutil.copy(manifest_path(base), manifest_path(out))
    return out


def test_the_manifest_is_written_beside_the_csv(base_run):
    m = json.loads(manifest_path(base_run).read_text())
    assert m["tool"] == "agv-aco evaluate" and m["columns"] == COLUMNS
    assert m["settings"]["footprint"] == [0.6, 0.4] and m["settings"]["stuck_time_s"] == 8.0
    assert set(m["specs"]) == {"astar"} and list(m["maps"]) == ["random-8x8-d0.2-s0"]
    assert m["maps"]["random-8x8-d0.2-s0"]["generator"] == {"size": [8, 8], "density": 0.2, "seed": 0}
    assert not [p for p in base_run.parent.iterdir() if p.name.startswith(".")]  # no temporary file left


@pytest.mark.parametrize("extra,named", [
    (["--env", "max_speed=0.8"], "max_speed"),
    (["--env", "time_limit=50"], "time_limit"),
    (["--footprint", "0.5,0.3"], "footprint"),
    (["--stuck-time", "5"], "stuck_time"),
], ids=["env", "env-time-limit", "footprint", "stuck-time"])
def test_resume_under_other_settings_is_refused(base_run, tmp_path, capsys, extra, named):
    out = _copy_run(base_run, tmp_path)
    before, manifest = out.read_bytes(), manifest_path(out).read_bytes()
    rc, _, err = _run(capsys, BASE + extra + ["--out", str(out)])
    assert rc == 2 and named in err and "--overwrite" in err and "another --out" in err
    assert out.read_bytes() == before and manifest_path(out).read_bytes() == manifest


def test_resume_skips_and_new_specs_and_maps_join(base_run, tmp_path, capsys):
    out = _copy_run(base_run, tmp_path)
    rc, text, _ = _run(capsys, BASE + ["--out", str(out)])
    assert rc == 0 and "0 new runs, 1 already in" in text
    rc, text, err = _run(capsys, BASE[:-3] + ["--maps", "2", "--planners", "astar,astar:corner_cutting=true", "--quiet",
                                              "--out", str(out)])
    assert rc == 0, err
    assert "3 new runs, 1 already in" in text
    m = json.loads(manifest_path(out).read_text())
    assert set(m["specs"]) == {"astar", "astar:corner_cutting=true"} and len(m["maps"]) == 2
    keys = _keys(out)
    assert len(keys) == 4 == len(set(keys))


def test_overwrite_replaces_csv_and_manifest(base_run, tmp_path, capsys):
    out = _copy_run(base_run, tmp_path)
    rc, text, err = _run(capsys, BASE + ["--env", "max_speed=0.8", "--overwrite", "--out", str(out)])
    assert rc == 0 and "1 new runs, 0 already" in text, err
    assert json.loads(manifest_path(out).read_text())["settings"]["env"]["max_speed"] == 0.8
    assert len(_keys(out)) == 1


def test_a_changed_map_file_with_the_same_name_is_refused(tmp_path, capsys):
    m = tmp_path / "corridor.map"
    shutil.copy(CORRIDOR, m)
    out = tmp_path / "runs.csv"
    argv = ["evaluate", "--planners", "astar", "--quiet", "--map-files", str(m), "--out", str(out)]
    assert _run(capsys, argv)[0] == 0
    lines = m.read_text().splitlines()
    lines[6] = lines[6][:-1] + "@"  # one more obstacle, same name, same shape
    m.write_text("\n".join(lines) + "\n")
    before = out.read_bytes()
    rc, _, err = _run(capsys, argv)
    assert rc == 2 and "map 'corridor'" in err and "sha256" in err
    assert out.read_bytes() == before


def test_a_csv_without_manifest_is_never_touched(base_run, tmp_path, capsys):
    out = tmp_path / "runs.csv"
    shutil.copy(base_run, out)  # rows, but no manifest: not a file this tool wrote (or an old one)
    before = out.read_bytes()
    rc, _, err = _run(capsys, BASE + ["--out", str(out)])
    assert rc == 2 and "no manifest" in err and "--overwrite" in err
    assert out.read_bytes() == before and not manifest_path(out).exists()
    other = tmp_path / "notes.csv"
    other.write_text("my,own\nprecious,data\n")
    rc, _, err = _run(capsys, BASE + ["--out", str(other)])
    assert rc == 2 and other.read_text() == "my,own\nprecious,data\n"


# --- damaged results files: an error naming the line, never truncated ------------------------------
def _row_lines(base: Path) -> list[str]:
    return base.read_text().splitlines(keepends=True)


def _line(cells: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerow(cells)
    return buf.getvalue()


def _damage(kind: str, lines: list[str]) -> tuple[str, str]:
    """(the damaged file's text, what the error must say)."""
    header, row = lines[0], lines[1]
    cells = next(csv.reader([row]))
    if kind == "header-cut":
        return header[:17], "line 1"
    if kind == "other-columns":
        return header.replace("min_clearance", "min_clear") + row, "line 1"
    if kind == "bad-number":
        c = list(cells)
        c[COLUMNS.index("min_clearance")] = "abc"
        return header + _line(c), "line 2: column min_clearance"
    if kind == "bad-bool":
        c = list(cells)
        c[COLUMNS.index("success")] = "tru"
        return header + _line(c), "line 2: column success"
    if kind == "bad-seed":
        c = list(cells)
        c[COLUMNS.index("seed")] = "1.5"
        return header + _line(c), "line 2: column seed"
    if kind == "too-many-fields":
        return header + row.rstrip("\r\n") + ",extra\r\n", "line 2:"
    if kind == "too-few-fields":
        return header + _line(cells[:5]) + row, "line 2: 5 fields"
    if kind == "repeated-run":
        return header + row + row, "line 3"
    if kind == "unknown-map":
        return header + row + row.replace("random-8x8-d0.2-s0", "other-map", 1), "line 3"
    raise AssertionError(kind)


DAMAGE = ["header-cut", "other-columns", "bad-number", "bad-bool", "bad-seed", "too-many-fields", "too-few-fields",
          "repeated-run", "unknown-map"]


@pytest.mark.parametrize("kind", DAMAGE)
def test_a_damaged_csv_names_the_line_and_is_kept(base_run, tmp_path, capsys, kind):
    out = _copy_run(base_run, tmp_path)
    text, said = _damage(kind, _row_lines(base_run))
    out.write_bytes(text.encode())
    rc, _, err = _run(capsys, BASE + ["--out", str(out)])
    assert rc == 2 and str(out) in err and said in err, err
    assert out.read_bytes() == text.encode()  # never truncated or rewritten


def test_read_records_and_sink_refuse_a_cut_header(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("map_id,planner,se")
    with pytest.raises(ValueError, match=r"r\.csv line 1: the header is cut"):
        read_records(p)
    with pytest.raises(ValueError, match="line 1"):
        CsvSink(p)
    assert p.read_text() == "map_id,planner,se"  # was truncated to 0 bytes


def test_a_partial_last_line_of_a_killed_sweep_is_still_cut(base_run, tmp_path, capsys):
    out = _copy_run(base_run, tmp_path)
    good = out.read_text()
    with open(out, "a", newline="") as f:
        f.write('random-8x8-d0.2-s0,astar,1,"0,0",tru')
    rc, text, err = _run(capsys, BASE + ["--seeds-per-map", "2", "--out", str(out)])
    assert rc == 0 and "1 new runs, 1 already" in text, err
    assert out.read_text().startswith(good) and len(_keys(out)) == 2


def test_an_unreadable_manifest_is_refused(base_run, tmp_path, capsys):
    out = _copy_run(base_run, tmp_path)
    manifest_path(out).write_text('{"bad')
    rc, _, err = _run(capsys, BASE + ["--out", str(out)])
    assert rc == 2 and "manifest" in err and manifest_path(out).read_text() == '{"bad'


# --- the lock: one evaluate per --out --------------------------------------------------------------
def test_a_held_lock_refuses_a_second_evaluate(tmp_path, capsys):
    out = tmp_path / "runs.csv"
    fd = os.open(lock_path(out), os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, b"4242\n")
        rc, _, err = _run(capsys, BASE + ["--out", str(out)])
    finally:
        os.close(fd)
    assert rc == 2 and "another evaluate is writing" in err and "pid 4242" in err
    assert not out.exists() and not manifest_path(out).exists()
    assert _run(capsys, BASE + ["--out", str(out)])[0] == 0  # released: the next one runs


def test_two_evaluates_at_once_write_each_row_once(tmp_path):
    out = tmp_path / "runs.csv"
    cmd = [sys.executable, "-m", "envs.cli", "evaluate", "--maps", "3", "--size", "8", "--planners", "astar", "--quiet",
           "--out", str(out)]
    procs = [subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=120), p.stdout.read(), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(r[0] for r in results)
    assert codes in ([0, 0], [0, 2]), results
    for rc, _, err in results:
        if rc == 2:
            assert "another evaluate is writing" in err
    keys = _keys(out)
    assert len(keys) == 3 == len(set(keys))


# --- the summary: checked up front, written atomically after the sweep -----------------------------
def test_summary_is_written_atomically(tmp_path, capsys):
    out, summ = tmp_path / "runs.csv", tmp_path / "s" / "summary.md"
    rc, _, err = _run(capsys, BASE + ["--out", str(out), "--summary", str(summ)])
    assert rc == 0, err
    assert "`astar`" in summ.read_text() and json.loads(summ.with_suffix(".json").read_text())["rows"]
    assert sorted(p.name for p in summ.parent.iterdir()) == ["summary.json", "summary.md"]
    assert oct(summ.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
