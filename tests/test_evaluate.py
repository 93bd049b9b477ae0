"""`agv-aco evaluate` end to end: two tiny maps into tmp_path, map files, and spec errors."""

from __future__ import annotations

import csv

from helpers import ROOT

from envs.cli import main


def test_evaluate_two_tiny_maps_in_parallel(tmp_path, capsys):
    out, summ = tmp_path / "runs.csv", tmp_path / "summary.md"
    rc = main(["evaluate", "--maps", "2", "--size", "8", "--density", "0.2", "--workers", "2", "--quiet",
               "--out", str(out), "--summary", str(summ)])
    assert rc == 0
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 8
    assert {r["planner"] for r in rows} == {"astar", "astar:corner_cutting=true", "aco-basic", "aco-improved"}
    text = capsys.readouterr().out
    assert "8 new runs, 0 already in" in text
    for name in ("`astar`", "`astar:corner_cutting=true`", "`aco-basic`", "`aco-improved`"):
        assert name in text and name in summ.read_text()
    assert summ.with_suffix(".json").exists()
    assert main(["evaluate", "--maps", "2", "--size", "8", "--density", "0.2", "--quiet", "--out", str(out)]) == 0
    assert "0 new runs, 8 already in" in capsys.readouterr().out
    assert len(list(csv.DictReader(open(out)))) == 8


def test_evaluate_map_files(tmp_path, capsys):
    out = tmp_path / "files.csv"
    rc = main(["evaluate", "--planners", "astar", "--map-files", str(ROOT / "maps" / "corridor-5x30.map"),
               str(ROOT / "maps" / "dead-ends-10x12.map"), "--footprint", "0.5,0.3", "--seeds-per-map", "2", "--quiet",
               "--out", str(out)])
    assert rc == 0
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 4 and {r["map_id"] for r in rows} == {"corridor-5x30", "dead-ends-10x12"}
    assert {r["seed"] for r in rows} == {"0", "1"} and all(r["footprint_width"] == "0.3" for r in rows)
    assert all(r["collisions"] == "0" and r["success"] == "true" for r in rows)


def test_evaluate_bad_spec_is_named(tmp_path, capsys):
    rc = main(["evaluate", "--planners", "astar,astar:corner_cuting=true", "--maps", "1", "--quiet",
               "--out", str(tmp_path / "x.csv")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "'astar:corner_cuting=true'" in err and "corner_cuting" in err
    assert not (tmp_path / "x.csv").exists()
