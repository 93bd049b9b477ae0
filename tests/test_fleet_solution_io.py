"""Other solvers' solution files (lacam3's result.txt, MAPF-LNS2's --outputPaths): read exactly, malformed files named
by file and line, and `agv-aco fleet check` judging them with the independent checker (0 clean, 1 conflicts, 2 bad)."""

from __future__ import annotations

import json

import pytest
from test_fleet_cli import _map, _scen

from agv_aco.fleet import FleetInstance, solve
from agv_aco.fleet.solution_io import read_lacam_solution, read_lns_paths, read_solution
from agv_aco.maps import resolve_map
from envs.cli import main

ROWS = ["....", ".@..", "....", "...."]
PAIRS = [((0, 0), (3, 3)), ((3, 3), (0, 0)), ((2, 0), (0, 3))]


def _instance(tmp_path):
    m = _map(tmp_path, ROWS)
    s = _scen(tmp_path, m.name, 4, 4, PAIRS)
    return m, s, FleetInstance.from_scen(s, len(PAIRS), map_grid=resolve_map(str(m)))


def _lacam_text(paths: list[list[tuple[int, int]]], extra_header: str = "") -> str:
    """A lacam3-style result.txt: (x, y) = (column, row), one line per time step, every agent padded at its goal."""
    horizon = max(len(p) for p in paths)
    lines = [f"agents={len(paths)}", "solved=1", "sum_of_loss=0", *([extra_header] if extra_header else []), "solution="]
    for t in range(horizon):
        cells = [p[min(t, len(p) - 1)] for p in paths]
        lines.append(f"{t}:" + "".join(f"({c},{r})," for r, c in cells))
    return "\n".join(lines) + "\n"


def _lns_text(paths: list[list[tuple[int, int]]]) -> str:
    """A MAPF-LNS2-style paths file: (row, col), '->' after every cell."""
    return "".join(f"Agent {i}:" + "".join(f"({r},{c})->" for r, c in p) + "\n" for i, p in enumerate(paths))


@pytest.fixture
def solved(tmp_path):
    m, s, inst = _instance(tmp_path)
    r = solve(inst, "pp", time_limit=10, seed=0)
    assert r.success
    return m, s, inst, r.paths


def test_both_formats_read_back_the_same_paths(tmp_path, solved):
    _, _, inst, paths = solved
    a, b = tmp_path / "result.txt", tmp_path / "paths.txt"
    a.write_text(_lacam_text(paths))
    b.write_text(_lns_text(paths))
    header, raw = read_lacam_solution(a)
    assert header["agents"] == "3" and len(raw) == 3 and len({len(p) for p in raw}) == 1  # padded to the horizon
    assert read_solution(a, "lacam", inst.goals) == paths  # trimmed after arrival, (row, col)
    assert read_lns_paths(b) == paths
    assert read_solution(b, "lns", inst.goals) == paths


def test_check_accepts_a_solution_and_reports_its_metrics(tmp_path, solved, capsys):
    m, s, inst, paths = solved
    f = tmp_path / "result.txt"
    f.write_text(_lacam_text(paths))
    assert main(["fleet", "check", str(m), str(f), "--format", "lacam", "--scen", str(s), "--agents", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["valid"] and out["conflicts"] == 0 and out["agents"] == 3
    assert out["sum_of_costs"] == sum(len(p) - 1 for p in paths) >= out["sum_of_costs_lb"] == 6 + 6 + 5
    assert out["loss_ratio"] == pytest.approx(out["sum_of_loss"] / 17)


def test_check_finds_the_conflicts_of_a_broken_solution(tmp_path, solved, capsys):
    m, s, inst, paths = solved
    broken = [list(p) for p in paths]
    broken[1] = [(3, 3)] + [(0, 0)] * 3  # jumps across the map: a forbidden move, and it may collide
    f = tmp_path / "paths.txt"
    f.write_text(_lns_text(broken))
    assert main(["fleet", "check", str(m), str(f), "--format", "lns", "--scen", str(s), "--agents", "3"]) == 1
    out = capsys.readouterr().out
    assert "NOT a solution" in out and "move conflict of agent 1" in out


def test_an_agent_that_never_reaches_its_goal_is_a_conflict(tmp_path, solved, capsys):
    m, s, inst, paths = solved
    short = [list(p) for p in paths]
    short[2] = short[2][:1]  # stays at its start
    f = tmp_path / "paths.txt"
    f.write_text(_lns_text(short))
    assert main(["fleet", "check", str(m), str(f), "--format", "lns", "--scen", str(s), "--agents", "3"]) == 1
    assert "goal conflict of agent 2" in capsys.readouterr().out


@pytest.mark.parametrize("fmt,text,where,expected", [
    ("lacam", "agents=3\nsolution=\n0:(0,0),(3,3),(0,2),\n2:(1,0),(3,2),(0,1),\n", ":4:", "expected time step 1"),
    ("lacam", "agents=3\nsolution=\n0:(0,0),(3,3),(0,2),\n1:(1,0),(3,2),\n", ":4:", "expected 3 agents' cells"),
    ("lacam", "agents=3\nsolution=\n0:(0,0) (3,3)\n", ":3:", "expected 't:(x,y),(x,y),...'"),
    ("lacam", "agents=3\nsolved=0\n", "", "no 'solution=' line"),
    ("lacam", "agents\nsolution=\n", ":1:", "expected key=value"),
    ("lns", "Agent 0:(0,0)->(0,1)->\nAgent 2:(3,3)->\n", ":2:", "expected agent 1"),
    ("lns", "Agent 0:(0,0)->(0,1)\nrubbish\n", ":2:", "expected 'Agent i:(row,col)->"),
    ("lns", "", "", "no 'Agent i:' line"),
])
def test_a_malformed_file_names_its_line_and_what_was_expected(tmp_path, fmt, text, where, expected):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(ValueError) as err:
        read_lacam_solution(f) if fmt == "lacam" else read_lns_paths(f)
    assert f"{f}{where}" in str(err.value) and expected in str(err.value)


def test_check_exits_2_on_a_wrong_agent_count_or_a_malformed_file(tmp_path, solved, capsys):
    m, s, inst, paths = solved
    f = tmp_path / "paths.txt"
    f.write_text(_lns_text(paths[:2]))
    assert main(["fleet", "check", str(m), str(f), "--format", "lns", "--scen", str(s), "--agents", "3"]) == 2
    err = capsys.readouterr().err
    assert "2 agents' paths, expected 3" in err and len(err.strip().splitlines()) == 1
    f.write_text(_lns_text(paths))
    assert main(["fleet", "check", str(m), str(f), "--format", "lacam", "--scen", str(s), "--agents", "3"]) == 2
    assert f"{f}:1: expected key=value" in capsys.readouterr().err
    assert main(["fleet", "check", str(m), str(tmp_path / "missing.txt"), "--format", "lns", "--scen", str(s),
                 "--agents", "3"]) == 2
    assert "missing.txt" in capsys.readouterr().err
