"""Bookkeeping every colony shares (``aco-basic``/``aco-improved``, the footprint lattice, ``aco-plus``): the kernel
seed, the stats a run starts and ends with, the ant buffers, eq. 12's alpha schedule, the history arrays, and the
iteration at which the best length stopped improving."""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

import numpy as np

from agv_aco.planners.aco.kernels import AntWalks


def alpha_schedule(iterations: int, alpha_max: float) -> np.ndarray:
    """Eq. 12 for NC = 1..NC_max: NC_max / (NC_max - NC + 1), capped at alpha_max."""
    nc = np.arange(1, iterations + 1)
    return np.minimum(iterations / (iterations - nc + 1.0), alpha_max)


def stable_iteration(best_so_far: np.ndarray) -> int:
    """First iteration (1-based) at which the best-so-far length reaches its final value (0 if never finite)."""
    final = best_so_far[-1]
    if not np.isfinite(final):
        return 0
    return int(np.argmax(best_so_far <= final + 1e-9)) + 1


def new_history(iterations: int, alphas: np.ndarray) -> dict[str, np.ndarray]:
    """The per-iteration arrays of a run (``PlanResult.history``), unfilled: lengths inf or nan, counts 0."""
    return {
        "best_so_far": np.full(iterations, np.inf), "iteration_best": np.full(iterations, np.inf),
        "mean_length": np.full(iterations, np.nan), "arrivals": np.zeros(iterations, dtype=np.int64),
        "stuck": np.zeros(iterations, dtype=np.int64), "backtracks": np.zeros(iterations, dtype=np.int64),
        "alpha": alphas.copy(), "elapsed_s": np.zeros(iterations),
    }


def kernel_seed(seed: Any) -> int:
    """The seed of numba's generator for a run seeded with ``seed`` (None: fresh entropy)."""
    return int(np.random.default_rng(seed).integers(0, 2**31 - 1))


def base_stats(config: Any, seed: Any, rng_seed: int) -> dict[str, Any]:
    """The stats every colony run starts with: its rules, seeds and whole config."""
    return {
        "corner_cutting": bool(config.corner_cutting), "dead_corners": config.dead_corners,
        "heuristic": config.heuristic,
        "seed": seed if seed is None or isinstance(seed, (int, np.integer)) else str(seed), "rng_seed": rng_seed,
        "config": asdict(config),
    }


def no_run_stats(t0: float) -> dict[str, Any]:
    """The stats of a run that ended before any ant walked (no path exists), timed from ``t0``."""
    return {"time_s": time.perf_counter() - t0, "run_time_s": time.perf_counter() - t0, "iterations_to_stable": 0,
            "time_to_stable_s": float("nan"), "stuck_total": 0, "init_fallback": False}


def run_stats(hist: dict[str, np.ndarray], t0: float, t_setup: float, t_end: float) -> dict[str, Any]:
    """The timing and totals of a finished run from its history (start ``t0``, ants from ``t_setup``, end ``t_end``)."""
    stable = stable_iteration(hist["best_so_far"])
    return {
        "time_s": t_end - t0, "run_time_s": t_end - t0, "setup_time_s": t_setup - t0, "iterations_to_stable": stable,
        "time_to_stable_s": float(hist["elapsed_s"][stable - 1]) if stable else float("nan"),
        "stuck_total": int(hist["stuck"].sum()), "backtracks_total": int(hist["backtracks"].sum()),
        "arrivals_total": int(hist["arrivals"].sum()),
    }


def ant_buffers(ants: int, steps: int) -> AntWalks:
    """Per-ant path cells (int32), directions (int8), path lengths in cells, lengths and arrival flags."""
    return AntWalks(np.zeros((ants, steps), dtype=np.int32), np.zeros((ants, steps), dtype=np.int8),
                    np.zeros(ants, dtype=np.int64), np.zeros(ants), np.zeros(ants, dtype=np.bool_))
