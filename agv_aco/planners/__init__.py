"""Planners behind one interface; importing this package registers the built-in ones."""

from agv_aco.planners.astar import astar, dijkstra
from agv_aco.planners.base import make_result, plan, planner_info, planner_names, register_planner

register_planner("astar", astar, description="A* with the octile heuristic (the optimal reference)")
register_planner("dijkstra", dijkstra, description="Dijkstra's algorithm (cross-check of A*)")

from agv_aco.planners.aco import ABLATION_VARIANTS, aco_basic, aco_improved  # noqa: E402

register_planner("aco-basic", aco_basic, seeded=True,
                 description="basic ACO (eqs. 2-5): eta = 1/d_ij, corner cutting, no improvements")
register_planner("aco-basic-goal", aco_basic, seeded=True, heuristic="goal",
                 description="basic ACO with eta = 1/(distance to goal), as in many public MATLAB codes")
register_planner("aco-improved", aco_improved, seeded=True,
                 description="improved ACO: eq. 6 init, repaired eq. 10, eq. 12 alpha, forbidden grid + dead corners")
register_planner("aco-improved-literal", aco_improved, seeded=True, heuristic="literal",
                 description="improved ACO with eq. 10 read literally (guards (a), (c))")
for _name, _fixed in ABLATION_VARIANTS.items():
    register_planner(_name, aco_basic, seeded=True, description=f"ablation: basic ACO with {_fixed}", **_fixed)

__all__ = ["astar", "dijkstra", "make_result", "plan", "planner_info", "planner_names", "register_planner"]
