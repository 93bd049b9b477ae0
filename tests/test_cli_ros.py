"""`agv-aco plan` on ROS maps: a YAML map, starts and goals in metres, poses in the JSON, nav_msgs/Path files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from agv_aco.core.grid import GridMap
from agv_aco.maps.io import save_map
from envs.cli import main


@pytest.fixture
def ros_map(tmp_path):
    occ = np.zeros((16, 20), dtype=bool)
    occ[5:11, 9:11] = True
    save_map(GridMap(occ, 0.25, "room", (-1.0, 2.0, 0.0)), tmp_path / "room.yaml")
    return tmp_path / "room.yaml"


def run(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plan_ros_map_in_metres_with_poses_and_path_files(ros_map, tmp_path, capsys):
    # the map spans x in [-1, 4], y in [2, 6]; start and goal in metres
    code, out, _ = run(capsys, "plan", str(ros_map), "--start-xy=-0.2,4.0", "--goal-xy", "3.1,4.0", "--json",
                       "--planner", "lattice:footprint=0.9x0.6:min_radius=0.5", "--path-out", str(tmp_path / "p.json"))
    assert code == 0
    d = json.loads(out)
    assert d["success"] and d["path"][0] == [7, 3] and d["path"][-1] == [7, 16]
    poses = np.array(d["poses"])
    assert poses[0, :2] == pytest.approx([-1.0 + 3.5 * 0.25, 2.0 + 8.5 * 0.25])
    nav = json.loads((tmp_path / "p.json").read_text())
    assert nav["header"]["frame_id"] == "map" and len(nav["poses"]) == len(poses)
    q = nav["poses"][-1]["pose"]
    assert q["position"]["x"] == pytest.approx(poses[-1, 0])
    assert 2 * math.atan2(q["orientation"]["z"], q["orientation"]["w"]) == pytest.approx(poses[-1, 2])
    code, _, _ = run(capsys, "plan", str(ros_map), "--start", "7,3", "--goal", "7,16", "--path-out", str(tmp_path / "p.yaml"))
    assert code == 0
    nav = yaml.safe_load((tmp_path / "p.yaml").read_text())
    assert nav["poses"][0]["pose"]["position"]["x"] == pytest.approx(-1.0 + 3.5 * 0.25)


def test_point_planner_poses_follow_the_cells(ros_map, capsys):
    code, out, _ = run(capsys, "plan", str(ros_map), "--start", "0,0", "--goal", "0,5", "--json")
    assert code == 0
    poses = json.loads(out)["poses"]
    assert [round(p[0], 6) for p in poses] == [round(-1.0 + (c + 0.5) * 0.25, 6) for c in range(6)]
    assert all(p[2] == 0.0 for p in poses)


@pytest.mark.parametrize(("argv", "needle"), [
    (["--start-xy", "9,3"], "--start-xy"), (["--goal-xy", "0,1.9"], "--goal-xy"), (["--start-xy", "a,b"], "X,Y"),
    (["--path-out", "x.txt"], "--path-out"), (["--start", "0,0", "--start-xy", "0,3"], "not both"),
])
def test_bad_metres_and_path_files_exit_2(ros_map, capsys, argv, needle):
    code, _, err = run(capsys, "plan", str(ros_map), *argv)
    assert code == 2 and needle in err and sum("error" in line for line in err.splitlines()) == 1 and "Traceback" not in err


def test_bad_yaml_exits_2_naming_file_and_field(ros_map, capsys):
    text = ros_map.read_text().replace("resolution: 0.25\n", "")
    ros_map.write_text(text)
    code, _, err = run(capsys, "plan", str(ros_map))
    assert code == 2 and "room.yaml" in err and "'resolution'" in err and "Traceback" not in err
