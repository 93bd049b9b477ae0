"""Fleets: multi-agent path finding (MAPF) on grid maps, an independent checker, and the fleet solvers.

``FleetInstance`` (instance) holds a validated problem; ``solve(instance, solver=..., time_limit=...)``
(registry) runs a registered solver and checks its ``FleetResult`` with ``check_solution`` (checker).
Importing this package imports the solver modules, which register themselves.
"""

from agv_aco.fleet import cbs, lacam, pibt, pp  # noqa: E402, F401, I001  (the solvers register on import)
from agv_aco.fleet.checker import Conflict, check_solution
from agv_aco.fleet.distances import goal_distances
from agv_aco.fleet.instance import FleetInstance, random_instance, warehouse_instance
from agv_aco.fleet.metrics import lower_bounds, makespan, sum_of_costs, sum_of_loss, summarize
from agv_aco.fleet.registry import parse_solver_spec, register_solver, solve, solver_info, solver_names
from agv_aco.fleet.result import FleetResult

__all__ = ["Conflict", "FleetInstance", "FleetResult", "check_solution", "goal_distances", "lower_bounds", "makespan",
           "parse_solver_spec", "random_instance", "register_solver", "solve", "solver_info", "solver_names",
           "sum_of_costs", "sum_of_loss", "summarize", "warehouse_instance"]
