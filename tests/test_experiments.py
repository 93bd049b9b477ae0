"""Experiments (Table 2, ablation, multi-map, sweeps, table output) and the `agv-aco reproduce` main job."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agv_aco.experiments import protocols
from agv_aco.experiments.tables import to_markdown, write_csv
from agv_aco.maps import default_map, default_task, random_maps
from agv_aco.plain import jsonable
from agv_aco.planners import plan
from envs.cli import main

FAST = {"ants": 20, "iterations": 5}


@pytest.fixture(scope="module")
def task():
    grid = default_map()
    return (grid, *default_task(grid))


def test_table2_rows(task):
    grid, s, e = task
    t = protocols.table2(grid, s, e, seeds=3, extra=["aco-basic-goal"], **FAST)
    keys = [r["key"] for r in t.rows]
    assert keys[:5] == list(protocols.PAPER_TABLE2)
    length = t.rows[0]
    assert length["paper_basic"] == 35.1 and length["paper_improved"] == 33.6
    assert length["paper_ratio"] == pytest.approx(33.6 / 35.1)
    assert length["ratio"] == pytest.approx(length["improved_mean"] / length["basic_mean"])
    assert length["astar_improved_rules"] == pytest.approx(33.3137, abs=1e-3)
    assert length["astar_basic_rules"] <= length["astar_improved_rules"]
    assert length["improved_mean"] >= length["astar_improved_rules"] - 1e-9
    assert "aco-basic-goal_mean" in length
    assert t.basic.history().shape == (3, 5) and len(t.improved.results) == 3
    assert t.basic.seeds == [0, 1, 2]


def test_ablation_and_summary(task):
    grid, s, e = task
    variants = {k: protocols.ABLATION[k] for k in ("basic", "+ dynamic alpha (eq. 12)", "all (improved, repaired eq. 10)")}
    rows = protocols.ablation(grid, s, e, seeds=2, variants=variants, **FAST)
    assert [r["variant"] for r in rows] == list(variants)
    assert rows[0]["corner_cutting"] is True and rows[2]["corner_cutting"] is False
    for r in rows:
        assert r["runs"] == 2 and not r["gap_pct"] < -1e-9 and 0 <= r["optimal_runs"] <= 1


def test_multi_map_and_aggregate():
    maps = random_maps(2, 8, 0.3, seed=1000)
    rows = protocols.multi_map(maps, seeds=2, **FAST)
    assert len(rows) == 4 and {r["planner"] for r in rows} == {"aco-basic", "aco-improved"}
    agg = protocols.aggregate(rows)
    assert [a["planner"] for a in agg] == ["aco-basic", "aco-improved"] and agg[0]["maps"] == 2
    assert random_maps(2, 8, 0.3, seed=1000)[1].occupancy.tolist() == maps[1].occupancy.tolist()
    ratios = protocols.paired_ratios(rows, "aco-basic", "aco-improved")
    assert [r["indicator"] for r in ratios][0] == "path length" and ratios[0]["maps"] == 2
    assert ratios[2]["paper_ratio"] == pytest.approx(9 / 16)


def test_sweep_rho(task):
    grid, s, e = task
    rows = protocols.sweep_rho(grid, s, e, rhos=(0.1, 0.5), seeds=2, planners=("aco-improved",), **FAST)
    assert [r["rho"] for r in rows] == [0.1, 0.5]
    for row in rows:  # each row is the mean of the same seeds planned directly with that rho
        runs = [plan(grid, s, e, planner="aco-improved", seed=k, rho=row["rho"], **FAST) for k in range(2)]
        for key in ("iterations_to_stable", "stuck_total"):
            assert row[f"{key}_mean"] == pytest.approx(np.mean([r.stats[key] for r in runs])), key
        assert row["length_mean"] == pytest.approx(np.mean([r.length for r in runs]))
        assert row["turns_mean"] == pytest.approx(np.mean([r.turns for r in runs]))
        assert row["astar"] == pytest.approx(22 + 8 * math.sqrt(2))  # the default map's optimum, 33.3137
        assert row["gap_pct"] == pytest.approx(100 * (row["length_mean"] / row["astar"] - 1))
    # rho reaches the colony: seeds 0 and 1 under rho 0.1 and 0.5 (20 ants, 5 iterations) get stuck 44 and 27 times
    assert [r["stuck_total_mean"] for r in rows] == [44.0, 27.0]


def test_tables_to_text(tmp_path):
    rows = [{"a": 1, "b": 0.5, "c": float("nan")}, {"a": 2, "b": np.float64(1.25), "c": (1, 2)}]
    md = to_markdown(rows)
    assert md.splitlines()[0] == "| a | b | c |" and "0.500" in md
    write_csv(rows, tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text().splitlines()[0] == "a,b,c"
    assert json.loads(json.dumps(jsonable(rows)))[0]["c"] is None


def test_reproduce_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "rep"
    rc = main(["reproduce", "--seeds", "2", "--maps", "2", "--ants", "5", "--iterations", "5", "--ablation",
               "--quiet", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "path length" in text and "35.100" in text and "Ablation" in text
    for name in ("table2.csv", "table2.json", "table2.md", "figure7_paths.png", "convergence.png", "initial_pheromone.png",
                 "multimap.csv",
                 "multimap_summary.md", "multimap_ratios.md", "ablation.csv", "baselines.md", "summary.json"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == 2 and summary["improved_best"]["success"]
    rows = json.loads((out / "table2.json").read_text())
    assert rows[0]["key"] == "length"


def test_reproduce_cli_rejects_bad_options(tmp_path, capsys):
    assert main(["reproduce", "--seeds", "0", "--quiet", "--out", str(tmp_path)]) == 2
    assert main(["reproduce", "--seeds", "1", "--maps", "0", "--no-plots", "--quiet", "--out", str(tmp_path),
                 "--improved", "aco-improved:ants=0"]) == 2
    assert "ants" in capsys.readouterr().err
