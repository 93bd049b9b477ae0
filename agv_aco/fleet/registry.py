"""The fleet solver registry and the one entry point ``solve(instance, solver=..., time_limit=..., seed=..., **options)``.

Like :mod:`agv_aco.planners.registry`: each solver registers ``run(instance, config, seed, deadline) ->
FleetResult`` (``deadline`` a :func:`time.perf_counter` value) and a base config, a frozen dataclass whose
fields carry :func:`agv_aco.validate.option` rules; options given to :func:`solve` replace its fields, so a
bad name or value is refused before any work. :func:`solve` checks every successful result with the
independent checker (a conflicting one becomes ``success=False`` naming the first conflict) and fills
``stats`` with ``runtime_s`` and the metrics.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from agv_aco.fleet.checker import check_solution
from agv_aco.fleet.instance import FleetInstance
from agv_aco.fleet.metrics import summarize
from agv_aco.fleet.result import FleetResult
from agv_aco.specs import parse_spec
from agv_aco.validate import Configured, check_int, check_real, show

FleetRun = Callable[[FleetInstance, Any, int, float], FleetResult]
#: the longest time limit :func:`solve` accepts (seconds: one day)
MAX_TIME_LIMIT = 86_400.0
#: the largest seed (the kernels take a uint64 state)
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class SolverInfo(Configured):
    """A registered fleet solver: its function, base config (options and defaults), and whether it takes a seed."""

    name: str
    run: FleetRun
    config: Any
    seeded: bool
    description: str
    KIND = "fleet solver"


_REGISTRY: dict[str, SolverInfo] = {}


def register_solver(name: str, run: FleetRun, config: Any, *, description: str = "", seeded: bool = True) -> None:
    """Register ``run(instance, config, seed, deadline)`` under ``name`` with ``config`` as its defaults (replaces a name)."""
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise ValueError(f"fleet solver {name!r}: config must be a dataclass instance, got {config!r}")
    _REGISTRY[name] = SolverInfo(name, run, config, seeded, description)


def solver_names() -> list[str]:
    """Every registered fleet solver name, sorted."""
    return sorted(_REGISTRY)


def solver_info(name: str) -> SolverInfo:
    """The registered solver ``name``; an unknown name lists the known ones."""
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(f"unknown fleet solver {show(name)}; choose one of {', '.join(solver_names())}")
    return _REGISTRY[name]


def parse_solver_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"pp:router=aco-improved"`` -> ``("pp", {"router": "aco-improved"})``: name checked, values typed and checked."""
    name, texts = parse_spec(spec)
    return name, solver_info(name).spec_options(spec, texts)


def check_time_limit(value: Any) -> float:
    """A time limit in seconds: finite, above 0 and at most :data:`MAX_TIME_LIMIT`."""
    return check_real("time_limit", value, 0.0, MAX_TIME_LIMIT, low_open=True)


def solve(instance: FleetInstance, solver: str = "lacam", time_limit: float = 10.0, seed: int = 0,
          **options: Any) -> FleetResult:
    """Solve ``instance`` with a registered solver within ``time_limit`` seconds; the result is checked.

    Raises ValueError for a non-instance, an unknown solver or option, a bad value, time limit or seed. No
    solution in time is a result with ``success=False`` and a reason saying how far the solver got.
    """
    if not isinstance(instance, FleetInstance):
        raise ValueError(f"instance must be a FleetInstance, got {show(instance)}")
    info = solver_info(solver)
    limit = check_time_limit(time_limit)
    seed = check_int("seed", seed, 0, MAX_SEED)
    config = info.configure(options)
    t0 = time.perf_counter()
    result = info.run(instance, config, seed, t0 + limit)
    runtime = time.perf_counter() - t0
    result.solver = solver
    if result.success:
        conflicts = check_solution(instance, result.paths)
        if conflicts:  # a solver bug: never hand out a conflicting solution
            result = FleetResult(False, solver, [], f"internal error: {solver} returned {len(conflicts)} conflicts, "
                                                   f"first {conflicts[0].describe()}", result.stats)
    elif result.paths:
        result.paths = []
    result.stats["runtime_s"] = runtime
    result.stats["time_limit_s"] = limit
    result.stats["seed"] = seed
    result.stats.update(summarize(instance, result))
    return result
