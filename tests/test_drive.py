"""`agv-aco drive`: the evaluate row of one run, a GIF of it, the MP4 encoder check, --show without a display, bad input."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from envs.cli import main
from envs.eval.cases import file_cases
from envs.eval.rollout import COLUMNS, rollout

ROOT = Path(__file__).resolve().parents[1]
WAREHOUSE = str(ROOT / "maps" / "warehouse-24x24.map")
CORRIDOR = str(ROOT / "maps" / "dead-ends-10x12.map")


def _title_rows(im) -> int:
    """Rows of the title band above the map: the rows before the first row with the map's colours."""
    from envs.render import FREE

    rgb = np.asarray(im.convert("RGB"))
    return int(np.argmax((rgb == FREE).all(axis=2).any(axis=1)))


def _same(a, b) -> bool:
    return (isinstance(a, float) and math.isnan(a) and b is None) or a == b or (
        isinstance(a, float) and isinstance(b, float) and abs(a - b) < 1e-12)


def test_the_issue_command_writes_a_gif_and_prints_the_evaluate_row(tmp_path, capsys) -> None:
    out = tmp_path / "run.gif"
    assert main(["drive", WAREHOUSE, "--planner", "aco-improved", "--seed", "0", "--video", str(out)]) == 0
    text = capsys.readouterr().out
    assert "reached the goal" in text and f"video: {out}" in text
    with Image.open(out) as im:
        assert im.n_frames >= 20 and im.size[0] == 480 and im.size[1] > 480  # the map, a title band and a legend
        im.seek(im.n_frames - 1)
        last = im.convert("RGB")
    top = _title_rows(last)
    # the last frame shows the AGV (red) on the goal cell, bottom right of the map: what "success" says
    red = [(x, y) for x in range(400, 480) for y in range(top + 400, top + 480) if last.getpixel((x, y)) == (220, 40, 40)]
    assert red


def test_drive_row_is_evaluates_row(capsys) -> None:
    assert main(["drive", CORRIDOR, "--planner", "astar", "--seed", "3", "--task", "random", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    case = file_cases([CORRIDOR], "random", 3)[0]
    ref = rollout(case.grid, case.start, case.goal, "astar", 3, map_id=case.map_id,
                  env_kwargs={"footprint": (0.6, 0.4)}).to_row()
    ref["task"] = case.task  # as evaluate's sweep sets it from the map case
    assert list(row) == COLUMNS
    bad = [k for k in COLUMNS if k not in ("wall_time_s", "plan_time_s") and not _same(ref[k], row[k])]
    assert not bad, [(k, ref[k], row[k]) for k in bad]


def test_recording_does_not_change_the_numbers(tmp_path, capsys) -> None:
    args = ["drive", "default", "--planner", "astar", "--start", "0,0", "--goal", "12,12", "--json"]
    assert main(args) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main([*args, "--video", str(tmp_path / "a.gif"), "--fps", "10", "--speed", "1", "--px", "6"]) == 0
    recorded = json.loads(capsys.readouterr().out)
    assert all(_same(plain[k], recorded[k]) for k in COLUMNS if k not in ("wall_time_s", "plan_time_s"))
    with Image.open(tmp_path / "a.gif") as im:  # every step at --speed 1 --fps 10 (0.1 s steps)
        assert im.n_frames == round(plain["sim_time_s"] / 0.1) + 1 and im.size[0] == 120


def test_mp4_without_an_encoder_is_refused_before_driving(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    monkeypatch.setitem(sys.modules, "moviepy", None)
    assert main(["drive", "default", "--video", str(tmp_path / "run.mp4")]) == 2
    err = capsys.readouterr()
    assert "MP4 needs an encoder" in err.err and "agv-aco[video]" in err.err and err.out == ""
    assert not (tmp_path / "run.mp4").exists()


def test_show_says_when_there_is_no_display(monkeypatch, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["drive", "default", "--planner", "astar", "--goal", "5,5", "--start", "0,0", "--show"]) == 0
    assert "no display" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "match"), [
    (["--video", "nowhere/x.gif"], "folder"), (["--video", "x.avi"], r"\.gif or \.mp4"), (["--fps", "0"], "fps"),
    (["--speed", "-1"], "speed"), (["--env", "map=default"], "map"), (["--env", "obs_mode=goal"], "obs_mode=goal"),
    (["--env", "max_speed=abc"], "max_speed"),
    (["--footprint", "0.6"], "footprint"), (["--planner", "nope"], "nope"), (["--start", "0,5", "--goal", "1,1"], "start"),
    (["--px", "0"], "px"), (["--stuck-time", "0"], "stuck-time"),
])
def test_bad_arguments_exit_2_naming_them(args: list[str], match: str, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["drive", "default", *args]) == 2
    err = capsys.readouterr().err
    assert "agv-aco drive: error:" in err
    import re

    assert re.search(match, err), err


def test_version_prints_the_version(capsys) -> None:
    import agv_aco

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and agv_aco.__version__ in capsys.readouterr().out


def test_frames_are_kept_as_exact_palette_indices() -> None:
    from envs.cli.video import PALETTE, to_indices, to_rgb
    from envs.env import AGVGridEnv

    env = AGVGridEnv(render_mode="rgb_array", render_cell_px=8, dynamic_obstacles=3)
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([0.6, 0.3]))
    frame = env.render()
    idx = to_indices(frame)
    assert idx.dtype == np.uint8 and idx.shape == frame.shape[:2] and np.array_equal(to_rgb(idx), frame)
    odd = frame.copy()
    odd[0, 0] = (1, 2, 3)  # a colour outside the palette: the nearest one (black)
    assert tuple(PALETTE[to_indices(odd)[0, 0]]) == (0, 0, 0)
