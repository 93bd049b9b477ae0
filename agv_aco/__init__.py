"""agv-aco: ant colony path planning for AGVs on the grid map of Li Jia-ning's improved ACO paper."""

from agv_aco.core.grid import DIRECTION_NAMES, DIRECTION_OFFSETS, GridMap
from agv_aco.core.metrics import count_turns, is_valid_path, path_clearance, path_length, path_problems
from agv_aco.core.moves import move_matrix, step_matrix
from agv_aco.maps import MapFormatError, default_map, default_task, load_map, random_map, read_scenarios, save_map
from agv_aco.planners import AcoConfig, PlanResult, plan, planner_names, register_planner

__version__ = "0.1.0"

__all__ = [
    "DIRECTION_NAMES", "DIRECTION_OFFSETS", "AcoConfig", "GridMap", "MapFormatError", "PlanResult", "count_turns",
    "default_map", "default_task", "is_valid_path", "load_map", "move_matrix", "path_clearance",
    "path_length", "path_problems", "plan", "planner_names", "random_map", "read_scenarios",
    "register_planner", "save_map", "step_matrix",
]
