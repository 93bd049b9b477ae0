"""Maps: file formats (io), MovingAI scenarios, seeded random maps (generate), warehouse layouts (warehouse),
the named maps (catalog) and tasks."""

from agv_aco.maps.catalog import DEFAULT_MAP_DENSITY, DEFAULT_MAP_SEED, default_map, default_task, resolve_map
from agv_aco.maps.generate import random_map, random_maps
from agv_aco.maps.io import MapFormatError, load_map, read_movingai_map, read_text_map, save_map
from agv_aco.maps.scenarios import Scenario, read_scenarios, scenario_map_path
from agv_aco.maps.tasks import check_task, corner_task, corners_or_nearest, random_partner, random_task, random_tasks
from agv_aco.maps.warehouse import WarehouseLayout, parse_warehouse, warehouse, warehouse_layout, warehouse_name

__all__ = ["DEFAULT_MAP_DENSITY", "DEFAULT_MAP_SEED", "MapFormatError", "Scenario", "check_task", "corner_task",
           "corners_or_nearest", "default_map", "default_task", "load_map", "random_map", "random_maps", "random_partner",
           "random_task", "random_tasks", "read_movingai_map", "read_scenarios", "read_text_map", "resolve_map", "save_map",
           "scenario_map_path", "WarehouseLayout", "parse_warehouse", "warehouse", "warehouse_layout",
           "warehouse_name"]
