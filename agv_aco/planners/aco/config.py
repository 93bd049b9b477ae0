"""AcoConfig: every option of the ant colony planners, its default and its rule, in one place.

The paper's two planners and the ablation variants are :func:`dataclasses.replace` of
:data:`BASIC`: :data:`IMPROVED` switches on all four improvements (and the MAX-MIN bounds), each
entry of :data:`ABLATION_VARIANTS` one of them. The registry, ``agv-aco planners`` and the CLI read
the options from these fields.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from agv_aco.core.footprint_options import footprint_options
from agv_aco.core.moves import DEAD_CORNER_MODES
from agv_aco.planners.aco.heuristics import HEURISTICS
from agv_aco.validate import Bool, Choice, Int, Maybe, Real, check_fields, option

#: The evaporation rate chosen by ``scripts/sweep_rho.py`` (docs/algorithm.md).
DEFAULT_RHO = 0.2
_POSITIVE = Real(0.0, low_open=True)
#: Resource limits, checked before any allocation (:func:`agv_aco.planners.aco.colony.check_resources`).
#: 4e9 ant steps admits a 1024x1024 map at the defaults (2.6e9) and refuses a 2000x2000 one (1e10);
#: 2 GB admits it too (about 0.9 GB) and refuses 2000x2000 (about 3.4 GB).
DEFAULT_MAX_WORK = 4e9
DEFAULT_MAX_MEMORY_MB = 2048.0


@dataclass(frozen=True)
@footprint_options
class AcoConfig:
    """All options of one ACO run, validated on construction (the defaults are the basic ACO's); the footprint
    group (:mod:`agv_aco.core.footprint_options`) comes last."""

    ants: int = option(50, Int(1, 100_000), "ants per iteration (M)")
    iterations: int = option(50, Int(1, 100_000), "iterations (NC_max)")
    alpha: float = option(1.0, Real(0.0), "pheromone exponent (fixed alpha)")
    beta: float = option(3.0, Real(0.0), "heuristic exponent")
    rho: float = option(DEFAULT_RHO, Real(0.0, 1.0, low_open=True, high_open=True), "evaporation rate")
    q: float = option(100.0, _POSITIVE, "deposit constant Q (eq. 4)")
    tau0: float = option(1.0, _POSITIVE, "uniform initial pheromone (without eq. 6)")
    tau_min: float | None = option(None, Maybe(_POSITIVE), "MAX-MIN lower bound (None: unbounded)")
    tau_max: float | None = option(None, Maybe(_POSITIVE), "MAX-MIN upper bound (None: unbounded)")
    heuristic: str = option("basic", Choice(*HEURISTICS), "eta: basic 1/d_ij, goal 1/d_je, eq. 10 literal or repaired")
    omega: float = option(27.0, _POSITIVE, "eq. 10 weight of d_ij")
    lam: float = option(27.0, _POSITIVE, "eq. 10 weight of d_je (lambda)")
    init_pheromone: bool = option(False, Bool(), "eq. 6 differentiated initial pheromone")
    sigma: float = option(20.0, _POSITIVE, "eq. 6 scale")
    dynamic_alpha: bool = option(False, Bool(), "eq. 12 alpha schedule")
    alpha_max: float = option(2.0, _POSITIVE, "cap of the eq. 12 alpha")
    corner_cutting: bool = option(True, Bool(), "allow diagonal steps past obstacle corners (False: forbidden grid)")
    dead_corners: str = option("none", Choice(*DEAD_CORNER_MODES), "dead-corner pruning: none, single, fixpoint")
    backtrack: bool = option(False, Bool(), "a stuck ant steps back instead of dying (not in the paper)")
    max_work: float = option(DEFAULT_MAX_WORK, Real(1.0), "refuse a run above this many ant steps (ants x iterations x cells)")
    max_memory_mb: float = option(DEFAULT_MAX_MEMORY_MB, Real(1.0), "refuse a run whose estimated memory is above this (MB)")

    def __post_init__(self) -> None:
        check_fields(self)
        if (self.tau_min is None) != (self.tau_max is None):
            raise ValueError(f"option tau_max must be given together with tau_min (both or neither), "
                             f"got tau_min={self.tau_min!r}, tau_max={self.tau_max!r}")
        if self.tau_min is not None and not self.tau_min < self.tau_max:
            raise ValueError(f"option tau_max must be greater than tau_min={self.tau_min}, got {self.tau_max!r}")
        if self.dynamic_alpha and self.alpha_max < 1.0:
            raise ValueError(f"option alpha_max must be a number >= 1 (eq. 12 starts at alpha = 1), got {self.alpha_max!r}")


#: The paper's basic ACO (eqs. 2-5): eta = 1/d_ij, fixed alpha, uniform tau0, corner cutting.
BASIC = AcoConfig()
#: The improved ACO (Table 1): eq. 6 init, repaired eq. 10, eq. 12 alpha, forbidden grid + dead corners, MAX-MIN bounds.
IMPROVED = dataclasses.replace(BASIC, tau_min=5.0, tau_max=30.0, heuristic="repaired", init_pheromone=True,
                               dynamic_alpha=True, corner_cutting=False, dead_corners="single")

#: Ablation: each improvement alone on top of basic ACO (planner name -> the fields it changes).
ABLATION_VARIANTS: dict[str, dict[str, Any]] = {
    "aco-basic+init": {"init_pheromone": True},
    "aco-basic+heuristic": {"heuristic": "repaired"},
    "aco-basic+literal": {"heuristic": "literal"},
    "aco-basic+alpha": {"dynamic_alpha": True},
    "aco-basic+grid": {"corner_cutting": False, "dead_corners": "single"},
    "aco-basic+bounds": {"tau_min": 5.0, "tau_max": 30.0},
}


def state_space(config: AcoConfig) -> str:
    """The states the paper's colony walks under ``config``: ``"lattice"`` ((cell, heading), with a footprint) or
    ``"cells"``."""
    return "cells" if config.footprint is None else "lattice"
