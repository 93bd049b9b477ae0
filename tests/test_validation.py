"""Regression tests, API level, for the defects of issue 9 ("Trustworthy inputs and outputs").

Each test names the defect it guards: what the API did before (a traceback, a silent truncation, a
block on a FIFO) and what it must do now (a ValueError naming the file and line, the cell or the option).
The CLI side is in tests/test_cli_trust.py, the simulator's in tests/test_env_trust.py.
"""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np
import pytest

from agv_aco import default_map
from agv_aco.core.grid import GridMap
from agv_aco.maps import MapFormatError, load_map, random_map
from agv_aco.planners import plan
from agv_aco.validate import input_file, output_file, parse_bool
from envs.rl.train import check_model_out

GRID = default_map()
GOAL = (19, 19)


# --- map files -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, data, line, match", [
    ("bytes.map", b"type octile\nheight 2\nwidth 2\nmap\n.\xff\n..\n", 5, "UTF-8"),
    ("bytes.txt", b"01\n0\xfe\n", 2, "UTF-8"),
    ("tab.map", b"type octile\nheight 2\nwidth 2\nmap\n.\t\n..\n", 5, "'\\\\t'"),
    ("nul.txt", b"01\n0\x001\n", 2, "NUL"),
    # str.splitlines splits at these: one line of the file read as two rows of the map
    ("nel.txt", "01\u008501\n".encode(), 1, "\\\\x85"),
    ("ls.txt", "01\u202801\n".encode(), 1, "\\\\u2028"),
    ("ff.map", b"type octile\nheight 2\nwidth 2\nmap\n.\x0c.\n..\n", 5, "row of 2 characters"),
    ("cr.txt", b"01\r01\r", 1, "'\\\\r'"),
])
def test_bad_bytes_in_a_map_row_name_the_file_and_line(tmp_path, name, data, line, match):
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(MapFormatError, match=match) as info:
        load_map(path)
    assert f"{name}:{line}:" in str(info.value) and info.value.line == line


@pytest.mark.parametrize("width", ["99999999999", "100000000000000000000"])
def test_a_huge_header_width_is_a_format_error_not_an_allocation(tmp_path, width):
    path = tmp_path / "wide.map"
    path.write_text(f"type octile\nheight 1\nwidth {width}\nmap\n.\n")  # was MemoryError / "maximum dimension"
    with pytest.raises(MapFormatError, match=f"wide.map:5: expected a row of {width} characters"):
        load_map(path)


def test_an_empty_text_map_names_a_line(tmp_path):
    (tmp_path / "empty.txt").write_text("")
    (tmp_path / "comments.txt").write_text("# only\n\n# comments\n")
    with pytest.raises(MapFormatError, match="empty.txt:1: expected rows of 0/1 cells, found none"):
        load_map(tmp_path / "empty.txt")
    with pytest.raises(MapFormatError, match="comments.txt:3: "):
        load_map(tmp_path / "comments.txt")


def test_tabs_commas_and_crlf_are_separators_in_text_and_movingai_maps(tmp_path):
    (tmp_path / "a.txt").write_bytes(b"0\t1\r\n1,0\r\n")
    assert load_map(tmp_path / "a.txt").occupancy.tolist() == [[False, True], [True, False]]
    (tmp_path / "b.map").write_bytes(b"type octile\r\nheight 1\r\nwidth 2\r\nmap\r\n.@\r\n")
    assert load_map(tmp_path / "b.map").occupancy.tolist() == [[False, True]]


def _in_time(fn, seconds: float = 5.0):
    """Run ``fn`` in a thread; fail if it blocks (a FIFO opened for reading waits for a writer forever)."""
    box: dict = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), "blocked"
    if "error" in box:
        raise box["error"]
    return box["value"]


def test_folder_symlink_loop_fifo_and_device_are_refused_without_reading(tmp_path):
    loop = tmp_path / "loop.map"
    loop.symlink_to(loop)
    fifo = tmp_path / "pipe.map"
    os.mkfifo(fifo)
    for path, match in ((tmp_path, "is a folder"), (loop, "cannot be read"), (fifo, "is a FIFO"),
                        ("/dev/zero", "is a device")):
        with pytest.raises(ValueError, match=match):
            _in_time(lambda p=path: load_map(p))
    with pytest.raises(FileNotFoundError, match="not found"):
        load_map(tmp_path / "missing.map")


def test_an_oversized_map_file_is_refused_before_reading(tmp_path):
    big = tmp_path / "big.txt"
    with open(big, "wb") as fh:
        fh.truncate(2000)
    with pytest.raises(ValueError, match="more than the limit of 1,000"):
        input_file(big, max_bytes=1000)


# --- resources ---------------------------------------------------------------------------------------
def test_aco_on_2000x2000_at_defaults_is_refused_fast_naming_the_limit():
    grid = GridMap(np.zeros((2000, 2000), bool))
    t0 = time.perf_counter()
    for planner in ("aco-basic", "aco-improved"):
        with pytest.raises(ValueError, match=r"max_memory_mb=2048.*at most [\d,]+ cells") as info:
            plan(grid, (0, 0), (1999, 1999), planner=planner)
        assert "3,395 MB" in str(info.value)
    assert time.perf_counter() - t0 < 5.0
    with pytest.raises(ValueError, match=r"max_work=.*at most [\d,]+ ants at .* iterations"):
        plan(GRID, (0, 0), GOAL, planner="aco-basic", ants=1000, iterations=100_000)


@pytest.mark.parametrize("options, match", [
    ({"ants": 10**9}, r"option ants must be an integer in \[1, 100_000\]"),
    ({"ants": True}, "option ants"),
    ({"ants": 2.0}, "option ants"),
    ({"iterations": 0}, "option iterations"),
    ({"rho": 1.0}, "option rho"),
    ({"rho": math.nan}, "option rho"),
    ({"corner_cutting": "false"}, "option corner_cutting must be True or False, got 'false'"),
    ({"corner_cutting": 0}, "option corner_cutting"),
    ({"heuristic": "Basic"}, "option heuristic"),
    ({"antz": 3}, "has no option 'antz'"),
    ({"tau_min": 1.0}, "tau_max must be given together with tau_min"),
])
def test_bad_aco_options_are_refused_naming_the_option(options, match):
    with pytest.raises(ValueError, match=match):
        plan(GRID, (0, 0), GOAL, planner="aco-basic", seed=0, **options)


def test_astar_corner_cutting_text_is_refused():
    with pytest.raises(ValueError, match="option corner_cutting must be True or False"):
        plan(GRID, (0, 0), GOAL, corner_cutting="false")


# --- cells, seeds, numbers ---------------------------------------------------------------------------
@pytest.mark.parametrize("cell", [(18.7, 18.99), (19.0, 19.0), "00", "19,19", (True, True), (np.True_, 0), {0: 0, 1: 0},
                                  (math.inf, 0), (math.nan, 0), (0,), (0, 0, 0), None, 5, [None, 0]])
def test_a_cell_that_is_not_a_pair_of_integers_is_refused(cell):
    with pytest.raises(ValueError, match=r"goal must be a \(row, col\) pair of integers"):
        plan(GRID, (0, 0), cell)


@pytest.mark.parametrize("cell", [np.array(5), np.array([[0, 0], [1, 1]]), np.array([0.0, 0.0]), range(3)])
def test_arrays_of_the_wrong_shape_are_refused_as_cells(cell):  # a 0-d array was a TypeError from len()
    with pytest.raises(ValueError, match=r"start must be a \(row, col\) pair of integers"):
        plan(GRID, cell, GOAL)


@pytest.mark.parametrize("value", [10**400, -(10**400)])
def test_an_int_too_large_for_a_float_is_refused_naming_the_option(value):  # was OverflowError
    with pytest.raises(ValueError, match="option rho must be a number in"):
        plan(GRID, (0, 0), GOAL, planner="aco-basic", rho=value)
    with pytest.raises(ValueError, match="option cell_size"):
        GridMap(np.zeros((2, 2), bool), cell_size=value)


def test_an_unprintable_value_still_gives_a_message_naming_the_option():
    with pytest.raises(ValueError, match=r"option ants must be an integer in \[1, 100_000\], got <int>"):
        plan(GRID, (0, 0), GOAL, planner="aco-basic", ants=10**5000)  # repr() of it raises ValueError itself


def test_numpy_integers_are_cells():
    r = plan(GRID, (np.int64(0), np.int32(0)), np.array([19, 19]))
    assert r.success and r.path[-1] == (19, 19) and all(type(v) is int for v in r.path[-1])


@pytest.mark.parametrize("cell, match", [((-1, 0), "off the map"), ((20, 0), "off the map"), ((0, 5), "obstacle")])
def test_off_map_and_blocked_cells_are_refused(cell, match):
    with pytest.raises(ValueError, match=f"start .* {match}"):
        plan(GRID, cell, GOAL)


@pytest.mark.parametrize("seed", [1.5, -1, True, "1", np.float64(2.0)])
def test_a_bad_seed_is_refused(seed):
    with pytest.raises(ValueError, match="seed must be None, an integer >= 0 or a numpy.random.Generator"):
        plan(GRID, (0, 0), GOAL, planner="aco-basic", seed=seed, ants=2, iterations=2)


def test_good_seeds_are_taken():
    for seed in (0, np.int64(3), np.random.default_rng(1), None):
        assert plan(GRID, (0, 0), GOAL, planner="aco-basic", seed=seed, ants=2, iterations=2).planner == "aco-basic"


@pytest.mark.parametrize("cell_size", [True, 1e307, 0.0, -1.0, math.inf, math.nan, "1"])
def test_cell_size_out_of_range_or_not_a_number_is_refused(cell_size):
    with pytest.raises(ValueError, match="option cell_size must be a number in"):
        GridMap(np.zeros((3, 3), bool), cell_size=cell_size)


def test_random_map_refuses_a_start_off_the_map_instead_of_wrapping():
    with pytest.raises(ValueError, match=r"start \(-9, -9\) is off a 5x5 map"):
        random_map(5, 5, start=(-9, -9))
    with pytest.raises(ValueError, match="goal"):
        random_map(5, 5, goal=(5, 0))
    assert random_map(5, 5, seed=0, start=(-5, -5)).is_free((0, 0))


def test_plan_takes_default_like_the_cli():
    r = plan("default", (0, 0), GOAL)
    assert r.success and r.length == pytest.approx(plan(GRID, (0, 0), GOAL).length)
    with pytest.raises(ValueError, match="map must be a GridMap"):
        plan(None, (0, 0), GOAL)


def test_parse_bool_words():
    for text, value in (("true", True), ("YES", True), (" 1 ", True), ("False", False), ("no", False), ("0", False)):
        assert parse_bool("x", text) is value
    for text in ("flase", "", "2", "on", "t"):
        with pytest.raises(ValueError, match="option x must be one of true/yes/1/false/no/0"):
            parse_bool("x", text)


# --- output paths ------------------------------------------------------------------------------------
def test_output_file_refuses_a_folder_and_a_file_as_folder(tmp_path):
    (tmp_path / "dir.png").mkdir()
    (tmp_path / "o.txt").write_text("")
    with pytest.raises(ValueError, match="is a folder"):
        output_file(tmp_path / "dir.png", "--plot", suffix=".png")
    with pytest.raises(ValueError, match="its folder .* is not a folder"):
        output_file(tmp_path / "o.txt" / "x.png", "--plot", suffix=".png")
    with pytest.raises(ValueError, match="does not exist"):
        output_file(tmp_path / "missing" / "x.png", "--plot", suffix=".png")


def test_model_path_policy_before_training(tmp_path):
    (tmp_path / "dir.zip").mkdir()
    (tmp_path / "old.zip").write_bytes(b"")
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="is a folder"):  # stable-baselines3 would save to dir.zip_2
        check_model_out(tmp_path / "dir.zip", overwrite=True)
    with pytest.raises(ValueError, match="already exist.*--overwrite"):
        check_model_out(tmp_path / "old.zip", overwrite=False)
    assert check_model_out(tmp_path / "old.zip", overwrite=True) == tmp_path / "old.zip"
    with pytest.raises(ValueError, match="not a folder"):
        check_model_out(tmp_path / "file" / "m.zip")
    with pytest.raises(ValueError, match=r"\.zip"):
        check_model_out(tmp_path / "m.pt")
    (tmp_path / "side.json").mkdir()
    with pytest.raises(ValueError, match="sidecar .* is a folder"):
        check_model_out(tmp_path / "side.zip")
    assert check_model_out(tmp_path / "new" / "m.zip", overwrite=False).parent.is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.zip", "file", "new", "old.zip", "side.json"]
