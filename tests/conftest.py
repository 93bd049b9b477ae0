"""Shared fixtures: the benchmark folder (tests skip when ../shared is absent)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import BENCH


@pytest.fixture
def bench_dir() -> Path:
    if not (BENCH / "movingai").is_dir():
        pytest.skip("../shared/benchmarks is absent")
    return BENCH
