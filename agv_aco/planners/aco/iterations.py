"""Per-iteration bookkeeping every colony shares: eq. 12's alpha schedule, the history arrays, and the iteration
at which the best length stopped improving."""

from __future__ import annotations

import numpy as np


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
