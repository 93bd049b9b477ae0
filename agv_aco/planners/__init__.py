"""Planners behind one interface; importing this package registers the built-in ones."""

import dataclasses

from agv_aco.planners.aco.colony import run_aco
from agv_aco.planners.aco.config import ABLATION_VARIANTS, BASIC, IMPROVED, AcoConfig
from agv_aco.planners.aco.limits import colony_limits, plus_limits
from agv_aco.planners.aco.plus import PLUS, run_aco_plus
from agv_aco.planners.astar import SearchConfig, astar, check_search_limits, dijkstra
from agv_aco.planners.kinematic.planner import HybridConfig, LatticeConfig, run_hybrid, run_lattice
from agv_aco.planners.kinematic.planner import check_limits as kinematic_limits
from agv_aco.planners.registry import (
    PlannerInfo,
    parse_planner_spec,
    plan,
    planner_info,
    planner_names,
    register_planner,
    warm_up,
)
from agv_aco.planners.result import PlanResult, make_result

#: what every colony of the paper registers with: a seed, and the cell or lattice limits by its footprint
_COLONY = {"seeded": True, "check_limits": colony_limits}
register_planner("astar", astar, SearchConfig(), check_limits=check_search_limits,
                 description="A* with the octile heuristic (the optimal reference)")
register_planner("dijkstra", dijkstra, SearchConfig(), check_limits=check_search_limits,
                 description="Dijkstra's algorithm (cross-check of A*)")
register_planner("aco-basic", run_aco, BASIC, **_COLONY,
                 description="basic ACO (eqs. 2-5): eta = 1/d_ij, corner cutting, no improvements")
register_planner("aco-basic-goal", run_aco, dataclasses.replace(BASIC, heuristic="goal"), **_COLONY,
                 description="basic ACO with eta = 1/(distance to goal), as in many public MATLAB codes")
register_planner("aco-improved", run_aco, IMPROVED, **_COLONY,
                 description="improved ACO: eq. 6 init, repaired eq. 10, eq. 12 alpha, forbidden grid + dead corners")
register_planner("aco-improved-literal", run_aco, dataclasses.replace(IMPROVED, heuristic="literal"), **_COLONY,
                 description="improved ACO with eq. 10 read literally (guards (a), (c))")
register_planner("aco-plus", run_aco_plus, PLUS, seeded=True, check_limits=plus_limits,
                 description="the project's ACO for large and maze-like maps (not the paper's): progress heuristic, "
                             "backtracking, corridor local search, MAX-MIN schedule, restarts")
register_planner("lattice", run_lattice, LatticeConfig(), check_limits=kinematic_limits,
                 description="differential drive over (x, y, heading): straight, arcs, rotation in place (docs/kinematic.md)")
register_planner("hybrid-astar", run_hybrid, HybridConfig(), check_limits=kinematic_limits,
                 description="car-like hybrid A* over (x, y, heading): Dubins, or Reeds-Shepp with reverse=true")
for _name, _changes in ABLATION_VARIANTS.items():
    register_planner(_name, run_aco, dataclasses.replace(BASIC, **_changes), **_COLONY,
                     description=f"ablation: basic ACO with {_changes}")

__all__ = ["AcoConfig", "PlanResult", "PlannerInfo", "SearchConfig", "astar", "dijkstra", "make_result",
           "parse_planner_spec", "plan", "planner_info", "planner_names", "register_planner", "warm_up"]
