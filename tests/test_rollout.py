"""envs.eval.rollout: the harness detects collisions, does not invent them, records plans, and runs driver kinds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import ROOT, grid_from

from agv_aco import default_map, load_map
from agv_aco.plain import csv_text
from envs.eval.drivers import register_driver_kind
from envs.eval.rollout import COLUMNS, record_from_row, rollout
from envs.eval.specs import parse_eval_spec
from envs.tracking import PurePursuit

CORRIDOR = ROOT / "maps" / "corridor-5x30.map"


def test_straight_corridor_has_no_collision_and_the_expected_clearance():
    rec = rollout(load_map(CORRIDOR), (2, 0), (2, 29), "astar", seed=0, map_id="corridor")
    assert rec.success and rec.driven and not rec.stuck and not rec.timed_out
    assert rec.collisions == 0 and rec.contact_time_s == 0.0
    assert rec.planned_length == pytest.approx(29.0) and rec.turns == 0 and rec.corner_cuts == 0
    # 0.6 m long AGV at the end cells' centres: 0.5 - 0.3 = 0.2 m to the end walls; 1.5 - 0.2 m to the side walls
    assert rec.min_clearance == pytest.approx(0.2, abs=0.01)
    assert 1.0 < rec.mean_clearance < 1.3
    assert rec.driven_length == pytest.approx(29.0, abs=0.3)
    assert rec.time_to_goal_s == pytest.approx(rec.sim_time_s) and 29.0 < rec.time_to_goal_s < 40.0


def test_a_corner_cutting_path_with_a_wide_footprint_collides():
    g = default_map()
    fp = {"footprint": (0.8, 0.6)}
    cut = rollout(g, (0, 0), (19, 19), "astar:corner_cutting=true", seed=0, env_kwargs=fp)
    assert cut.plan_valid and cut.corner_cuts > 0 and cut.path_clearance == 0.0
    assert cut.collisions >= 1 and cut.contact_time_s > 0 and cut.min_clearance == 0.0
    assert not cut.success and (cut.stuck or cut.timed_out) and "collision" in cut.reason
    safe = rollout(g, (0, 0), (19, 19), "astar", seed=0)  # the forbidden grid, default 0.6 x 0.4 footprint
    assert safe.corner_cuts == 0 and safe.success and safe.collisions == 0 and safe.min_clearance > 0


def test_one_cut_corner_collides_even_with_a_small_footprint():
    g = grid_from([".....",
                   ".....",
                   "..#..",
                   ".....",
                   "....."])
    # (3,1) -> (2,1) -> (1,2): the diagonal step touches the corner of the blocked (2,2)
    rec = rollout(g, (4, 1), (0, 3), "astar:corner_cutting=true", seed=0, env_kwargs={"footprint": (0.4, 0.3)})
    assert rec.corner_cuts >= 1
    assert rec.collisions >= 1


def test_stuck_run_ends_early_and_plan_failure_is_a_record():
    g = default_map()
    rec = rollout(g, (0, 0), (19, 19), "dummy-still:x", seed=1, stuck_time_s=2.0)
    assert rec.stuck and not rec.success and rec.collisions == 0 and rec.sim_time_s == pytest.approx(2.0, abs=0.15)
    walled = grid_from(["..#..",
                        "..#..",
                        "..#.."])
    rec = rollout(walled, (0, 0), (0, 4), "astar", seed=0)
    assert not rec.plan_success and not rec.driven and not rec.success and math.isnan(rec.collisions)
    assert rec.reason.startswith("no plan")


class _Still:
    needs_plan = True
    env_kwargs = {"obs_mode": "dict"}

    def reset(self) -> None:
        pass

    def act(self, obs):
        assert isinstance(obs, dict)  # the driver's env_kwargs reached the env
        return np.zeros(2, dtype=np.float32)


class _Pursuit:
    """A planner-fed driver kind wrapping pure pursuit, planned by the spec's ``planner`` option."""

    needs_plan = True

    def __init__(self, arg: str, options: dict):
        self.arg, self.planner = arg, options.get("planner", "astar")
        self.env_kwargs = {"n_rays": 8}
        self.tracker = None

    def bind(self, env) -> None:
        assert env.n_rays == 8
        self.tracker = PurePursuit.from_env(env)

    def reset(self) -> None:
        self.tracker.reset()

    def act(self, obs):
        return self.tracker(obs)


class _Straight:
    """Goal-only: drive forward at half speed (the env faces the goal at reset)."""

    needs_plan = False

    def reset(self) -> None:
        pass

    def act(self, obs):
        return np.array([0.5, 0.0], dtype=np.float32)


def still_factory(arg, options):
    return _Still()


def pursuit_factory(arg, options):
    return _Pursuit(arg, options)


def straight_factory(arg, options):
    return _Straight()


register_driver_kind("dummy-still", still_factory)
register_driver_kind("dummy-pursuit", pursuit_factory)
register_driver_kind("dummy-straight", straight_factory)


def test_driver_kind_spec_parsing():
    es = parse_eval_spec("dummy-pursuit:models/a:b.zip:planner=aco-improved:speed=0.5")
    assert es.kind == "driver" and es.name == "dummy-pursuit" and es.arg == "models/a:b.zip"
    assert es.options == {"planner": "aco-improved", "speed": "0.5"}  # text: the driver types its own options
    assert parse_eval_spec("astar:corner_cutting=true").options == {"corner_cutting": True}


def test_driver_kinds_drive_with_or_without_a_plan():
    g = default_map()
    rec = rollout(g, (0, 0), (19, 19), "dummy-pursuit:foo:planner=aco-improved", seed=3)
    assert rec.planner == "dummy-pursuit:foo:planner=aco-improved"
    assert rec.plan_success and rec.success and rec.collisions == 0 and rec.corner_cuts == 0
    rec = rollout(load_map(CORRIDOR), (2, 0), (2, 29), "dummy-straight:x", seed=0)
    assert rec.success and rec.collisions == 0 and math.isnan(rec.planned_length)


@pytest.mark.parametrize("spec, needle", [
    ("astar:bogus=1", "bogus"), ("nosuch", "nosuch"), ("astar:corner_cutting", "corner_cutting"),
    ("aco-improved:ants", "aco-improved:ants"), ("", "bad spec"),
])
def test_spec_errors_name_the_spec(spec, needle):
    with pytest.raises(ValueError, match="bad spec") as e:
        parse_eval_spec(spec)
    assert needle in str(e.value) and repr(spec) in str(e.value)


def test_record_row_round_trip():
    rec = rollout(load_map(CORRIDOR), (2, 0), (2, 29), "astar", seed=5, map_id="c")
    row = rec.to_row()
    assert list(row) == COLUMNS
    back = record_from_row({k: csv_text(v) for k, v in row.items()})
    for k in COLUMNS:
        a, b = getattr(rec, k), getattr(back, k)
        assert (isinstance(a, float) and math.isnan(a) and math.isnan(b)) or a == pytest.approx(b), k
