"""Planners behind one interface; importing this package registers the built-in ones."""

from agv_aco.planners.astar import astar, dijkstra
from agv_aco.planners.base import make_result, plan, planner_info, planner_names, register_planner

register_planner("astar", astar, description="A* with the octile heuristic (the optimal reference)")
register_planner("dijkstra", dijkstra, description="Dijkstra's algorithm (cross-check of A*)")

__all__ = ["astar", "dijkstra", "make_result", "plan", "planner_info", "planner_names", "register_planner"]
