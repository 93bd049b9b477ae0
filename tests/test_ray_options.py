"""The Ray backend hands the rollout options (``--env`` kwargs, the stuck time) to its workers (issue 20).

Ray and one local worker must give the same rows under non-default options, and those rows must differ from the
default options' (so a worker that dropped the options would be seen). Ray's start (a few seconds) is paid once.
"""

from __future__ import annotations

import csv

import pytest
import ray

from envs.eval.backends import LocalBackend, RayBackend
from envs.eval.cases import generated_cases
from envs.eval.sweep import run_sweep

TIMES = ("wall_time_s", "plan_time_s")
OPTS = {"env_kwargs": {"max_speed": 0.4, "footprint": (0.5, 0.3)}, "stuck_time_s": 3.0}


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _rows(path):
    with open(path, newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: (r["map_id"], r["planner"], r["seed"]))
    return [{k: v for k, v in r.items() if k not in TIMES} for r in rows]


def test_ray_workers_use_the_sweeps_env_options_and_stuck_time(tmp_path):
    """2 maps of 8x8, astar, seed 0, under max_speed 0.4 m/s, a 0.5 x 0.3 m footprint and 3 s stuck time: the
    footprint columns read 0.5 and 0.3 and the rows of Ray equal those of one local worker; the default
    options' rows (0.6 x 0.4 m, 1 m/s) differ in footprint and time to goal."""
    cases = generated_cases(2, 8, 0.2, seed=4)
    ray_out, local_out, default_out = tmp_path / "ray.csv", tmp_path / "local.csv", tmp_path / "default.csv"
    ra = run_sweep(cases, ["astar"], [0], ray_out, progress=False, backend=RayBackend(1), **OPTS)
    rb = run_sweep(cases, ["astar"], [0], local_out, progress=False, backend=LocalBackend(1), **OPTS)
    rc = run_sweep(cases, ["astar"], [0], default_out, progress=False, backend=LocalBackend(1))
    assert ra.new == rb.new == rc.new == 2 and not ra.errors and not rb.errors
    rows_ray, rows_local, rows_default = _rows(ray_out), _rows(local_out), _rows(default_out)
    assert rows_ray == rows_local
    assert {(r["footprint_length"], r["footprint_width"]) for r in rows_ray} == {("0.5", "0.3")}
    for slow, fast in zip(rows_ray, rows_default, strict=True):
        assert slow["success"] == fast["success"] == "true"
        assert float(slow["time_to_goal_s"]) > 1.2 * float(fast["time_to_goal_s"])
