"""The sweep backends (issue 14): Ray on a local Ray of 1 CPU (started once for the module) gives the rows of one
local worker; the local pool runs small sweeps in this process and big ones in chunks on a forkserver pool.

Few and fast: Ray's start (a few seconds) is paid once; each sweep is a handful of runs on 8x8 maps.
"""

from __future__ import annotations

import csv

import pytest
import ray

from envs.eval.backends import LocalBackend, RayBackend
from envs.eval.cases import generated_cases
from envs.eval.manifest import manifest_path, read_manifest
from envs.eval.sweep import run_sweep

SPECS = ["astar", "aco-improved:ants=10:iterations=10"]
TIMES = ("wall_time_s", "plan_time_s")


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _rows(path):
    with open(path, newline="") as f:
        return sorted(csv.DictReader(f), key=lambda r: (r["map_id"], r["planner"], r["seed"]))


def test_ray_and_one_local_worker_give_identical_rows_and_manifests(tmp_path):
    cases = generated_cases(2, 8, 0.2, seed=4)
    a, b = tmp_path / "ray.csv", tmp_path / "local.csv"
    ra = run_sweep(cases, SPECS, [0, 1], a, progress=False, backend=RayBackend(1))
    rb = run_sweep(cases, SPECS, [0, 1], b, progress=False, backend=LocalBackend(1))
    assert ra.new == rb.new == 8 and not ra.errors and not rb.errors
    rows_a, rows_b = _rows(a), _rows(b)
    assert [{k: v for k, v in r.items() if k not in TIMES} for r in rows_a] == \
        [{k: v for k, v in r.items() if k not in TIMES} for r in rows_b]
    assert read_manifest(manifest_path(a))["sha256"] == read_manifest(manifest_path(b))["sha256"]
    assert ray.is_initialized()  # a Ray it did not start is left running


def test_ray_sweep_resumes_and_keeps_rows_written_before_an_interruption(tmp_path):
    cases = generated_cases(3, 8, 0.2, seed=9)
    out = tmp_path / "runs.csv"
    first = run_sweep(cases, ["astar"], [0], out, progress=False, backend=RayBackend(1), limit=2)
    assert first.new == 2
    before = out.read_text()
    second = run_sweep(cases, ["astar", "aco-basic:ants=5:iterations=5"], [0], out, progress=False,
                       backend=RayBackend(1))
    assert second.skipped == 2 and second.new == 4 and out.read_text().startswith(before)
    keys = [(r["map_id"], r["planner"]) for r in _rows(out)]
    assert len(keys) == 6 == len(set(keys))


def test_local_pool_chunks_and_gives_the_rows_of_one_process(tmp_path):
    from envs.eval import backends

    assert LocalBackend(2).chunk_size(400) == 8 and LocalBackend(2).chunk_size(20) == 1
    cases = generated_cases(3, 8, 0.2, seed=1)
    a, b = tmp_path / "pool.csv", tmp_path / "one.csv"
    pool = run_sweep(cases, SPECS, [0, 1], a, progress=False, backend=LocalBackend(2, small_sweep=0))
    one = run_sweep(cases, SPECS, [0, 1], b, progress=False, backend=LocalBackend(1))
    assert pool.new == one.new == 12 and not pool.errors
    assert [{k: v for k, v in r.items() if k not in TIMES} for r in _rows(a)] == \
        [{k: v for k, v in r.items() if k not in TIMES} for r in _rows(b)]
    assert backends.PRELOAD == ["envs.eval.warm"]


def test_a_small_sweep_runs_in_this_process(tmp_path, monkeypatch):
    from envs.eval import backends

    def no_pool(*args, **kwargs):
        raise AssertionError("a small sweep started a process pool")

    monkeypatch.setattr(backends, "ProcessPoolExecutor", no_pool)
    res = run_sweep(generated_cases(2, 8, 0.2, seed=2), ["astar"], [0, 1], tmp_path / "s.csv", progress=False,
                    workers=2)
    assert res.new == 4 < backends.SMALL_SWEEP
