"""The planning core's shared parts (issue 21 items 3-4, issue 20 items 8, 16, 26): one footprint option group,
every planner's own limits before the first run, one colony skeleton with the same numbers as before, and
``move_matrix`` taking a goal cell."""

from __future__ import annotations

import dataclasses
import hashlib
import time
from dataclasses import dataclass

import numpy as np
import pytest

from agv_aco.core.footprint_options import BODY_MESSAGE, FOOTPRINT_RULE, footprint_of, footprint_options
from agv_aco.core.grid import GridMap
from agv_aco.core.moves import move_matrix
from agv_aco.maps import default_map, default_task
from agv_aco.planners import parse_planner_spec, plan, planner_info, register_planner
from agv_aco.planners import registry as registry_module
from agv_aco.planners.aco.colony import STATE_SPACES, run_aco
from agv_aco.planners.aco.config import IMPROVED, AcoConfig, state_space
from agv_aco.planners.aco.lattice import run_aco_lattice
from agv_aco.planners.aco.limits import estimate_plus_resources, estimate_resources
from agv_aco.planners.aco.plus import PlusConfig
from agv_aco.planners.astar import SearchConfig
from agv_aco.validate import Bool, check_fields, option
from envs.cli import main

GRID = default_map()
START, GOAL = default_task(GRID)
GROUP = ("footprint", "margin", "turn_cost")


# --- one footprint option group -----------------------------------------------------------------------
@pytest.mark.parametrize("cls", [SearchConfig, AcoConfig, PlusConfig])
def test_every_planner_config_carries_the_one_footprint_group(cls):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    assert fields["footprint"].metadata["rule"] is FOOTPRINT_RULE
    assert (fields["margin"].default, fields["turn_cost"].default, fields["footprint"].default) == (0.05, 0.0, None)
    names = [f.name for f in dataclasses.fields(cls)]
    if cls is not PlusConfig:  # the group comes after the config's own options (aco-plus adds its own after)
        assert tuple(names[-3:]) == GROUP


def test_a_new_planner_config_takes_the_group_with_the_decorator():
    @dataclass(frozen=True)
    @footprint_options
    class LatticeConfig:
        smooth: bool = option(False, Bool(), "a planner's own option")

        def __post_init__(self) -> None:
            check_fields(self)

    assert [f.name for f in dataclasses.fields(LatticeConfig)] == ["smooth", *GROUP]
    assert footprint_of(LatticeConfig(footprint=(1.0, 0.7), margin=0.1)).describe() == \
        "1 m x 0.7 m footprint (margin 0.1 m)"
    assert footprint_of(LatticeConfig()) is None
    with pytest.raises(ValueError, match="option turn_cost=0.5 needs a footprint"):
        LatticeConfig(turn_cost=0.5)
    with pytest.raises(TypeError, match="declares 'margin' itself"):
        @footprint_options
        class Twice:
            margin: float = 0.1


@pytest.mark.parametrize("planner", ["astar", "dijkstra", "aco-basic", "aco-improved", "aco-plus"])
@pytest.mark.parametrize("option_name, value", [("margin", 0.2), ("turn_cost", 0.3)])
def test_margin_or_turn_cost_without_a_footprint_is_refused_not_ignored(planner, option_name, value):
    with pytest.raises(ValueError, match=rf"option {option_name}={value:g} needs a footprint.*footprint=LENGTHxWIDTH"):
        plan(GRID, START, GOAL, planner=planner, seed=0, **{option_name: value})
    with pytest.raises(ValueError, match=rf"{option_name}={value:g} needs a footprint"):
        parse_planner_spec(f"{planner}:{option_name}={value}")
    r = plan(GRID, START, GOAL, planner=planner, seed=0, footprint=(0.6, 0.4), **{option_name: value},
             **({"ants": 5, "iterations": 3} if planner.startswith("aco") else {}))
    assert r.planner == planner  # with a footprint the option is taken


def test_a_footprint_split_by_the_spec_list_comma_says_to_write_lxw():
    with pytest.raises(ValueError, match=r"comma splits the list.*footprint=1\.0x0\.7"):
        parse_planner_spec("astar:footprint=1.0")
    assert parse_planner_spec("astar:footprint=1.0x0.7") == ("astar", {"footprint": (1.0, 0.7)})


def test_evaluate_names_the_comma_in_a_footprint_spec(capsys, tmp_path):
    rc = main(["evaluate", "--maps", "1", "--size", "8", "--planners", "astar:footprint=1.0,0.7", "--quiet",
               "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "1.0x0.7" in err and "comma" in err
    assert not (tmp_path / "o.csv").exists()


def test_footprint_body_is_the_simulators_word_not_the_planners():
    for call in (lambda: plan(GRID, START, GOAL, planner="astar", footprint="body"),
                 lambda: parse_planner_spec("aco-improved:footprint=body")):
        with pytest.raises(ValueError, match=BODY_MESSAGE.replace("(", r"\(").replace(")", r"\)")):
            call()


# --- every planner checks its own limits before the first run -------------------------------------------
def test_register_planner_takes_a_limits_check_that_plan_runs_before_the_planner():
    ran = []

    def run(grid, start, goal, config, seed):
        ran.append(1)
        return plan(grid, start, goal, planner="astar")

    def limits(config, grid):
        if grid.n_cells > 100:
            raise ValueError(f"limited planner: {grid.n_cells} cells is above 100")

    try:
        register_planner("limited-test", run, SearchConfig(), check_limits=limits)
        with pytest.raises(ValueError, match="400 cells is above 100"):
            plan(GRID, START, GOAL, planner="limited-test")
        assert ran == []
        register_planner("unlimited-test", run, SearchConfig())
        info = planner_info("unlimited-test")
        assert info.limits is None
        info.check_limits(info.config, GridMap(np.zeros((3000, 3000), bool)))  # no limits: nothing raised
        with pytest.raises(ValueError, match="check_limits must be a callable"):
            register_planner("bad-limits-test", run, SearchConfig(), check_limits=5)
    finally:
        for name in ("limited-test", "unlimited-test", "bad-limits-test"):
            registry_module._REGISTRY.pop(name, None)


def test_astar_on_a_4001x4002_warehouse_is_refused_before_running_naming_estimate_and_limit():
    grid = GridMap(np.zeros((4001, 4002), bool))
    t0 = time.perf_counter()
    for planner in ("astar", "dijkstra"):
        with pytest.raises(ValueError, match=r"16,012,002 cells\) needs about 1,527 MB, above the limit option "
                                             r"max_memory_mb=1024"):
            plan(grid, (0, 0), (4000, 4001), planner=planner)
    assert time.perf_counter() - t0 < 5.0  # refused from the sizes, nothing searched
    info = planner_info("astar")
    info.check_limits(info.configure({"max_memory_mb": 2000}), grid)  # the limit is an option
    # the (cell, heading) search holds up to 9 states per cell: its estimate is the larger one
    mid = GridMap(np.zeros((2500, 2500), bool))
    info.check_limits(info.config, mid)
    with pytest.raises(ValueError, match=r"the \(cell, heading\) search .* above the limit"):
        info.check_limits(info.configure({"footprint": (0.6, 0.4)}), mid)


def test_the_aco_lattice_has_its_own_8x_stricter_limit():
    open512 = GridMap(np.zeros((512, 512), bool))
    info = planner_info("aco-improved")
    info.check_limits(info.config, open512)  # cells: 50 x 50 x 262,144 = 6.6e8 ant steps
    with pytest.raises(ValueError, match=r"footprint-aware ACO on a 512x512 map .* x 8 headings .* 5\.24e\+09 ant "
                                         r"steps, above the limit option max_work=4e\+09; at most 38 ants"):
        info.check_limits(info.configure({"footprint": (0.6, 0.4)}), open512)
    with pytest.raises(ValueError, match="max_work"):  # run_aco checks it too, before allocating anything
        run_aco(open512, (0, 0), (511, 511), dataclasses.replace(IMPROVED, footprint=(0.6, 0.4)), seed=0)


def test_aco_plus_estimates_its_own_memory_without_per_ant_paths():
    config = planner_info("aco-plus").config
    n = 1000 * 1000
    assert estimate_plus_resources(config, n)[0] == estimate_resources(config, n)[0]
    assert estimate_plus_resources(dataclasses.replace(config, ants=5000), n)[1] == estimate_plus_resources(config, n)[1]
    assert estimate_resources(dataclasses.replace(config, ants=5000), n)[1] > 10 * estimate_plus_resources(config, n)[1]
    with pytest.raises(ValueError, match=r"aco-plus on a 2000x2000 map .* above the limit option max_memory_mb=2048"):
        plan(GridMap(np.zeros((2000, 2000), bool)), (0, 0), (1999, 1999), planner="aco-plus")


def _open_map(path, h, w):
    path.write_text(f"type octile\nheight {h}\nwidth {w}\nmap\n" + "\n".join("." * w for _ in range(h)) + "\n")
    return path


def test_evaluate_refuses_the_footprint_lattice_on_an_open_512_map_before_any_run(capsys, tmp_path):
    """issue 21's defect: the pre-check knew only the cell-level limit, and every run failed with a traceback."""
    big = _open_map(tmp_path / "open512.map", 512, 512)
    out = tmp_path / "out" / "o.csv"
    rc = main(["evaluate", "--map-files", str(big), "--planners", "aco-improved:footprint=0.6x0.4", "--quiet",
               "--out", str(out)])
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, cap.err
    assert "aco-improved:footprint=0.6x0.4" in lines[0] and "open512" in lines[0] and "max_work" in lines[0]
    assert "Traceback" not in cap.err and not out.exists() and not out.parent.exists()


def test_evaluate_checks_the_limits_on_every_map_not_the_first(capsys, tmp_path):
    small = _open_map(tmp_path / "small.map", 8, 8)
    big = _open_map(tmp_path / "wide.map", 600, 600)
    rc = main(["evaluate", "--map-files", str(small), str(big), "--planners", "astar:max_memory_mb=10", "--quiet",
               "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "wide" in err and "max_memory_mb=10" in err
    assert not (tmp_path / "o.csv").exists()


# --- the colony skeleton: one loop, the same numbers ------------------------------------------------------
def test_run_aco_dispatches_explicitly_by_the_state_space_its_config_names():
    assert set(STATE_SPACES) == {"cells", "lattice"}
    assert state_space(IMPROVED) == "cells"
    fp = dataclasses.replace(IMPROVED, footprint=(0.6, 0.4), ants=6, iterations=4)
    assert state_space(fp) == "lattice"
    a, b = run_aco(GRID, START, GOAL, fp, seed=2), run_aco_lattice(GRID, START, GOAL, fp, seed=2)
    assert a.headings is not None and (a.path, a.length, a.headings) == (b.path, b.length, b.headings)
    assert np.array_equal(a.history["best_so_far"], b.history["best_so_far"])
    cells = run_aco(GRID, START, GOAL, dataclasses.replace(IMPROVED, ants=6, iterations=4), seed=2)
    assert cells.headings is None and "ant_steps" in cells.stats


def _fingerprint(r) -> str:
    h = hashlib.sha256(repr((r.success, r.path, round(float(r.length), 9), r.headings)).encode())
    for k in sorted(r.history or {}):
        if k != "elapsed_s":
            h.update(k.encode())
            h.update(np.ascontiguousarray(r.history[k]).tobytes())
    return h.hexdigest()[:16]


#: recorded from commit 9b3f25d, before the colonies shared one skeleton and their kernels took NamedTuples
PRE_SKELETON = [
    ("aco-basic", {}, "7a0cc05f04611b04"),
    ("aco-improved", {}, "b8a810e63d203de7"),
    ("aco-basic", {"backtrack": True, "corner_cutting": False}, "bbf752aff68ba8a8"),
    ("aco-improved", {"footprint": (0.6, 0.4), "turn_cost": 0.2}, "baf03660f1bface7"),
    ("aco-plus", {}, "006daf28ff2ac7b9"),
    ("aco-plus", {"bound": 1.25, "restart_after": 3}, "01d3935fa19b01e5"),
]


@pytest.mark.parametrize("planner, options, expected", PRE_SKELETON)
def test_the_colonies_give_the_numbers_they_gave_before_the_skeleton(planner, options, expected):
    r = plan(GRID, START, GOAL, planner=planner, seed=3, ants=12, iterations=10, **options)
    assert _fingerprint(r) == expected


# --- move_matrix takes the goal as a cell -----------------------------------------------------------------
def test_move_matrix_takes_a_goal_cell_or_index_and_names_anything_else():
    goal = (19, 19)
    by_cell = move_matrix(GRID, False, "single", goal)
    assert np.array_equal(by_cell, move_matrix(GRID, False, "single", GRID.index(goal)))
    assert np.array_equal(move_matrix(GRID, False, "fixpoint", goal=[19, 19]),
                          move_matrix(GRID, False, "fixpoint", goal=GRID.index(goal)))
    for bad, match in [((20, 3), r"goal \(20, 3\) is off the map"), (400, "goal index 400 is off the map"),
                       ("19,19", "goal must be a \\(row, col\\) cell or a flat cell index, got '19,19'"),
                       (True, "got True"), ((1.5, 2), "goal"), (19.0, "got 19.0")]:
        with pytest.raises(ValueError, match=match):
            move_matrix(GRID, False, "single", bad)
