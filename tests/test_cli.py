import json
import subprocess
import sys

import pytest
from helpers import ROOT

from envs.cli import main


def test_plan_json_on_default_map(capsys):
    assert main(["plan", "default", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["length"] == pytest.approx(33.3137085, abs=1e-6)
    assert out["path"][0] == [0, 0] and out["path"][-1] == [19, 19]
    assert {"turns", "time_s"} <= out.keys()


def test_plan_map_file_with_options_and_plot(tmp_path, capsys):
    png = tmp_path / "p.png"
    code = main(["plan", str(ROOT / "maps" / "warehouse-24x24.map"), "--start", "0,0", "--goal", "23,23",
                 "-o", "corner_cutting=true", "--plot", str(png)])
    assert code == 0 and png.stat().st_size > 1000
    assert capsys.readouterr().out.startswith("astar: length")


def test_plan_errors_are_clear(tmp_path, capsys):
    assert main(["plan", "default", "--start", "0,5"]) == 2
    assert "start (0, 5) is on an obstacle" in capsys.readouterr().err
    bad = tmp_path / "bad.map"
    bad.write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.\n")
    assert main(["plan", str(bad)]) == 2
    assert "bad.map:6: expected a row of 2 characters" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["plan", "default", "--start", "x"])


def test_unreachable_goal_exit_code(tmp_path, capsys):
    m = tmp_path / "wall.txt"
    m.write_text("010\n010\n010\n")
    assert main(["plan", str(m), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["success"] is False and "unreachable" in out["reason"] and out["length"] is None


def test_help_and_planners(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    assert "plan" in capsys.readouterr().out
    assert main(["planners"]) == 0
    assert "astar" in capsys.readouterr().out


def test_module_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "envs.cli", "plan", "default", "--json"], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert json.loads(out.stdout)["success"]


def test_plan_time_is_labelled_warm_or_cold(capsys):
    """By default the planner is warmed up first and the time says so; --cold times the first call and says what
    it includes. The path is the same either way."""
    assert main(["plan", "default", "--planner", "aco-improved", "--seed", "0"]) == 0
    warm = capsys.readouterr().out.splitlines()
    assert warm[0].endswith("ms (warm)")
    assert main(["plan", "default", "--planner", "aco-improved", "--seed", "0", "--cold"]) == 0
    cold = capsys.readouterr().out.splitlines()
    assert "cold: includes loading or compiling" in cold[0] and cold[1] == warm[1]
    assert main(["plan", "default", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stats"]["timing"] == "warm"
