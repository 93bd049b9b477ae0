"""Basic ACO (eqs. 2-5) and the improved ACO of the paper, each improvement a named keyword option.

One function, :func:`run_aco`, runs every variant; :func:`aco_basic` and :func:`aco_improved` only
differ in their defaults (registered as ``aco-basic`` and ``aco-improved``, see
``agv_aco/planners/__init__.py`` for the variant names). The improvements:

1. ``init_pheromone=True``: eq. 6's differentiated initial pheromone around the sub-optimal path
   (falls back to the clear-line form when the procedure fails; ``stats["init_fallback"]``).
2. ``heuristic="repaired"`` (or ``"literal"``): eq. 10 instead of eq. 2's 1/d_ij.
3. ``dynamic_alpha=True``: eq. 12, alpha = NC_max / (NC_max - NC + 1) capped at ``alpha_max``.
4. ``corner_cutting=False`` (the forbidden grid) and ``dead_corners="single"`` (direction labels, the paper's one extra layer).

plus the MAX-MIN bounds ``tau_min``/``tau_max`` (None = unbounded). ``backtrack=True`` (not in the
paper, off by default) lets a stuck ant step back instead of dying, for maze-like maps. The basic ACO cuts corners
(``corner_cutting=True``): the forbidden grid is one of the paper's improvements. Every returned path
is checked against the move matrix it was planned under; ``stats["corner_cutting"]`` and
``stats["dead_corners"]`` record the rules.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from agv_aco.grid import Cell, GridMap
from agv_aco.heuristics import GOAL_AWARE, HEURISTICS, heuristic_matrix
from agv_aco.metrics import path_problems
from agv_aco.moves import DEAD_CORNER_MODES, move_matrix, neighbour_table
from agv_aco.planners import aco_kernels as K
from agv_aco.planners.base import make_result
from agv_aco.result import PlanResult

#: The evaporation rate chosen by ``scripts/sweep_rho.py`` (docs/algorithm.md).
DEFAULT_RHO = 0.2


@dataclass(frozen=True)
class AcoConfig:
    """All options of one ACO run, validated on construction."""

    ants: int = 50
    iterations: int = 50
    alpha: float = 1.0
    beta: float = 3.0
    rho: float = DEFAULT_RHO
    q: float = 100.0
    tau0: float = 1.0
    tau_min: float | None = None
    tau_max: float | None = None
    heuristic: str = "basic"
    omega: float = 27.0
    lam: float = 27.0
    init_pheromone: bool = False
    sigma: float = 20.0
    dynamic_alpha: bool = False
    alpha_max: float = 2.0
    corner_cutting: bool = True
    dead_corners: str = "none"
    backtrack: bool = False

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, rule: str) -> None:
            if not ok:
                raise ValueError(f"option {name} must be {rule}, got {getattr(self, name)!r}")

        for name in ("ants", "iterations"):
            v = getattr(self, name)
            need(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1, name, "an integer >= 1")
        for name in ("alpha", "beta", "q", "tau0", "omega", "lam", "sigma", "alpha_max"):
            v = getattr(self, name)
            num = isinstance(v, (int, float, np.number)) and not isinstance(v, bool) and np.isfinite(v)
            lo = 0.0 if name in ("alpha", "beta") else None
            need(num and (v >= 0 if lo is not None else v > 0), name, "a finite number >= 0" if lo is not None
                 else "a finite number > 0")
        r = self.rho
        need(isinstance(r, (int, float, np.number)) and not isinstance(r, bool) and 0.0 < r < 1.0, "rho",
             "a number in (0, 1)")
        for name in ("tau_min", "tau_max"):
            v = getattr(self, name)
            need(v is None or (isinstance(v, (int, float, np.number)) and not isinstance(v, bool) and 0 < v < np.inf),
                 name, "None or a finite number > 0")
        need((self.tau_min is None) == (self.tau_max is None), "tau_max", "given together with tau_min (both or neither)")
        if self.tau_min is not None:
            need(self.tau_min < self.tau_max, "tau_max", f"greater than tau_min={self.tau_min}")
        need(self.heuristic in HEURISTICS, "heuristic", f"one of {HEURISTICS}")
        need(self.dead_corners in DEAD_CORNER_MODES, "dead_corners", f"one of {DEAD_CORNER_MODES}")
        if self.dynamic_alpha:
            need(self.alpha_max >= 1.0, "alpha_max", "a number >= 1 (eq. 12 starts at alpha = 1)")
        for name in ("init_pheromone", "dynamic_alpha", "corner_cutting", "backtrack"):
            need(isinstance(getattr(self, name), (bool, np.bool_)), name, "True or False")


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


def run_aco(grid: GridMap, start: Cell, goal: Cell, config: AcoConfig, seed: Any = None,
            name: str = "aco") -> PlanResult:
    """Run the ant colony under ``config``; the result carries per-iteration history and stats."""
    t0 = time.perf_counter()
    c = config
    rng = np.random.default_rng(seed)
    kernel_seed = int(rng.integers(0, 2**31 - 1))
    s, e = grid.index(start), grid.index(goal)
    d = move_matrix(grid, bool(c.corner_cutting), c.dead_corners, e)
    nb = neighbour_table(grid)
    n = grid.n_cells
    stats: dict[str, Any] = {
        "corner_cutting": bool(c.corner_cutting), "dead_corners": c.dead_corners, "heuristic": c.heuristic,
        "seed": seed if seed is None or isinstance(seed, (int, np.integer)) else str(seed), "rng_seed": kernel_seed,
        "config": asdict(c),
    }
    if not K.reachable(d, nb, s, e):
        stats.update(time_s=time.perf_counter() - t0, run_time_s=time.perf_counter() - t0, iterations_to_stable=0,
                     time_to_stable_s=float("nan"), stuck_total=0, init_fallback=False)
        rules = "corner cutting" if c.corner_cutting else "the forbidden grid"
        return make_result(grid, name, [], stats,
                           reason=f"goal {tuple(goal)} is unreachable from start {tuple(start)} under {rules}")
    eta = heuristic_matrix(grid, d, start, goal, c.heuristic, c.omega, c.lam)
    etab = np.ascontiguousarray(eta ** c.beta) if c.beta != 1.0 else np.ascontiguousarray(eta)
    if c.init_pheromone:
        from agv_aco.pheromone import initial_pheromone

        tau, info = initial_pheromone(grid, d, start, goal, c.sigma)
        stats.update(info)
    else:
        tau = np.where(np.isfinite(d), c.tau0, 0.0)
        stats.update(init_mode="uniform", init_fallback=False)
    bounded = c.tau_min is not None
    tmin = float(c.tau_min) if bounded else 0.0
    tmax = float(c.tau_max) if bounded else np.inf
    if bounded:
        tau = np.clip(tau, tmin, tmax)
    tau = np.ascontiguousarray(tau, dtype=np.float64)
    alphas = alpha_schedule(c.iterations, c.alpha_max) if c.dynamic_alpha else np.full(c.iterations, float(c.alpha))
    greedy = c.heuristic in GOAL_AWARE
    n_it = c.iterations
    wcache = np.zeros((n, 8))
    wstamp = np.zeros(n, dtype=np.int64)
    visit = np.zeros(n, dtype=np.int64)
    paths = np.zeros((c.ants, n), dtype=np.int32)
    dirs = np.zeros((c.ants, n), dtype=np.int8)
    plen = np.zeros(c.ants, dtype=np.int64)
    lengths = np.zeros(c.ants)
    arrived = np.zeros(c.ants, dtype=np.bool_)
    hist = {
        "best_so_far": np.full(n_it, np.inf), "iteration_best": np.full(n_it, np.inf),
        "mean_length": np.full(n_it, np.nan), "arrivals": np.zeros(n_it, dtype=np.int64),
        "stuck": np.zeros(n_it, dtype=np.int64), "backtracks": np.zeros(n_it, dtype=np.int64),
        "alpha": alphas.copy(), "elapsed_s": np.zeros(n_it),
    }
    best_len, best_path = np.inf, None
    K.seed_rng(kernel_seed)
    t_setup = time.perf_counter()
    for it in range(n_it):
        arr, stuck, b_ant, b_len, sum_len, backs = K.run_iteration(
            tau, etab, d, nb, s, e, c.ants, float(alphas[it]), greedy, float(c.rho), float(c.q), bounded, tmin, tmax,
            wcache, wstamp, it + 1, visit, it * c.ants, paths, dirs, plen, lengths, arrived, bool(c.backtrack))
        hist["backtracks"][it] = backs
        if arr > 0:
            hist["iteration_best"][it] = b_len
            hist["mean_length"][it] = sum_len / arr
            if b_len < best_len - 1e-12:
                best_len = b_len
                best_path = paths[b_ant, : plen[b_ant]].copy()
        hist["arrivals"][it] = arr
        hist["stuck"][it] = stuck
        hist["best_so_far"][it] = best_len
        hist["elapsed_s"][it] = time.perf_counter() - t0
    t_end = time.perf_counter()
    stable = stable_iteration(hist["best_so_far"])
    stats.update(
        time_s=t_end - t0, run_time_s=t_end - t0, setup_time_s=t_setup - t0,
        iterations_to_stable=stable,
        time_to_stable_s=float(hist["elapsed_s"][stable - 1]) if stable else float("nan"),
        stuck_total=int(hist["stuck"].sum()), backtracks_total=int(hist["backtracks"].sum()),
        arrivals_total=int(hist["arrivals"].sum()),
        ants=c.ants, iterations=n_it,
    )
    if best_path is None:
        return make_result(grid, name, [], stats, history=hist,
                           reason=f"no ant reached the goal in {n_it} iterations of {c.ants} ants "
                                  f"({stats['stuck_total']} got stuck)")
    cells = [grid.cell(int(i)) for i in best_path]
    problems = path_problems(grid, cells, bool(c.corner_cutting), moves=d)
    if problems:  # a bug, never expected: the kernels only take allowed moves
        raise RuntimeError(f"ACO produced an invalid path: {problems[0]}")
    res = make_result(grid, name, cells, stats, history=hist)
    return res


def aco_basic(grid: GridMap, start: Cell, goal: Cell, *, seed: Any = None, ants: int = 50, iterations: int = 50,
              alpha: float = 1.0, beta: float = 3.0, rho: float = DEFAULT_RHO, q: float = 100.0, tau0: float = 1.0,
              tau_min: float | None = None, tau_max: float | None = None, heuristic: str = "basic",
              omega: float = 27.0, lam: float = 27.0, init_pheromone: bool = False, sigma: float = 20.0,
              dynamic_alpha: bool = False, alpha_max: float = 2.0, corner_cutting: bool = True,
              dead_corners: str = "none", backtrack: bool = False) -> PlanResult:
    """Basic ACO (eqs. 2-5): eta = 1/d_ij, fixed alpha, uniform tau0, corner cutting; any improvement by option."""
    cfg = AcoConfig(ants, iterations, alpha, beta, rho, q, tau0, tau_min, tau_max, heuristic, omega, lam,
                    init_pheromone, sigma, dynamic_alpha, alpha_max, corner_cutting, dead_corners, backtrack)
    return run_aco(grid, start, goal, cfg, seed, "aco-basic")


def aco_improved(grid: GridMap, start: Cell, goal: Cell, *, seed: Any = None, ants: int = 50, iterations: int = 50,
                 alpha: float = 1.0, beta: float = 3.0, rho: float = DEFAULT_RHO, q: float = 100.0, tau0: float = 1.0,
                 tau_min: float | None = 5.0, tau_max: float | None = 30.0, heuristic: str = "repaired",
                 omega: float = 27.0, lam: float = 27.0, init_pheromone: bool = True, sigma: float = 20.0,
                 dynamic_alpha: bool = True, alpha_max: float = 2.0, corner_cutting: bool = False,
                 dead_corners: str = "single", backtrack: bool = False) -> PlanResult:
    """Improved ACO (Table 1 defaults): eq. 6 init, eq. 10 heuristic, eq. 12 alpha, forbidden grid + dead corners."""
    cfg = AcoConfig(ants, iterations, alpha, beta, rho, q, tau0, tau_min, tau_max, heuristic, omega, lam,
                    init_pheromone, sigma, dynamic_alpha, alpha_max, corner_cutting, dead_corners, backtrack)
    return run_aco(grid, start, goal, cfg, seed, "aco-improved")


#: Ablation: each improvement alone on top of basic ACO (planner name -> fixed options).
ABLATION_VARIANTS: dict[str, dict[str, Any]] = {
    "aco-basic+init": {"init_pheromone": True},
    "aco-basic+heuristic": {"heuristic": "repaired"},
    "aco-basic+literal": {"heuristic": "literal"},
    "aco-basic+alpha": {"dynamic_alpha": True},
    "aco-basic+grid": {"corner_cutting": False, "dead_corners": "single"},
    "aco-basic+bounds": {"tau_min": 5.0, "tau_max": 30.0},
}
