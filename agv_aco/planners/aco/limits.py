"""The work and memory limits of the colonies, estimated before anything is allocated.

Each colony's run calls its check first, and the registry's ``check_limits`` calls the same one, so a
sweep can refuse a spec on every map before the first run. Work is counted in ant steps (``ants x
iterations x states``, the most the ants can walk without backtracking), memory from the tables the run
allocates: about ten ``H*W x 8`` float tables (moves, neighbours, heuristic and its power, pheromone,
weight cache, the eq. 6 and eq. 10 temporaries) plus the per-ant path arrays of the cell and lattice
colonies. ``max_work`` and ``max_memory_mb`` (config options) are the limits.
"""

from __future__ import annotations

from agv_aco.core.grid import GridMap
from agv_aco.planners.aco.config import AcoConfig, state_space

#: bytes per cell of the H*W x 8 float64 tables: ten of them, measured at 400-810 bytes per cell
TABLE_BYTES_PER_CELL = 10 * 8 * 8
#: bytes per ant and cell of the path arrays (int32 cells + int8 directions)
ANT_BYTES_PER_CELL = 5
#: headings per cell of the footprint lattice's states
HEADINGS = 8
#: bytes per cell of aco-plus's own arrays besides the tables: the float32 weight cache (32), the cell and
#: direction buffers of the current, iteration-best and local-search paths, the stamps and the local search's
#: distances and marks (about 70)
PLUS_BYTES_PER_CELL = 32 + 70


def estimate_resources(config: AcoConfig, n_cells: int) -> tuple[float, float]:
    """(work in ant steps, memory in MB) of one cell-level run on ``n_cells`` cells, before allocating anything."""
    work = float(config.ants) * config.iterations * n_cells
    memory = n_cells * (TABLE_BYTES_PER_CELL + ANT_BYTES_PER_CELL * config.ants) / 2**20
    return work, memory


def estimate_lattice_resources(config: AcoConfig, n_cells: int) -> tuple[float, float]:
    """(work, memory in MB) of one run of the footprint lattice: 8 states per cell in the ants' walks and tabu list."""
    states = HEADINGS * n_cells
    work = float(config.ants) * config.iterations * states
    memory = (n_cells * TABLE_BYTES_PER_CELL + config.ants * (states + 1) * ANT_BYTES_PER_CELL + states * 8) / 2**20
    return work, memory


def estimate_plus_resources(config: AcoConfig, n_cells: int) -> tuple[float, float]:
    """(work, memory in MB) of one aco-plus run: two path buffers instead of one per ant, so no per-ant memory."""
    work = float(config.ants) * config.iterations * n_cells
    return work, n_cells * (TABLE_BYTES_PER_CELL + PLUS_BYTES_PER_CELL) / 2**20


def _ants(n: int) -> str:
    return f"{n:,} ant" if n == 1 else f"{n:,} ants"


def check_resources(config: AcoConfig, height: int, width: int) -> None:
    """Refuse a cell-level run above ``max_memory_mb`` or ``max_work``, naming the estimate, the limit and what fits."""
    n = height * width
    work, memory = estimate_resources(config, n)
    size = f"{height}x{width} map ({n:,} cells)"
    if memory > config.max_memory_mb:
        budget = config.max_memory_mb * 2**20
        fit_ants = int((budget - n * TABLE_BYTES_PER_CELL) // (ANT_BYTES_PER_CELL * n))
        fit = f"at most {_ants(fit_ants)} at this map size" if fit_ants >= 1 else \
            f"even 1 ant does not fit: at most {int(budget // (TABLE_BYTES_PER_CELL + ANT_BYTES_PER_CELL)):,} cells"
        raise ValueError(f"ACO on a {size} with {_ants(config.ants)} needs about {memory:,.0f} MB, above the limit "
                         f"option max_memory_mb={config.max_memory_mb:g}; {fit} (or raise max_memory_mb)")
    _check_work(config, work, n, size, "ACO", 1)


def _check_work(config: AcoConfig, work: float, n: int, size: str, what: str, per_cell: int) -> None:
    """Refuse ``work`` ant steps above ``max_work``, naming the ants or iterations that would fit."""
    if work <= config.max_work:
        return
    states = n * per_cell
    fit_ants = int(config.max_work // (config.iterations * states))
    fit_its = int(config.max_work // (config.ants * states))
    fit = f"at most {_ants(fit_ants)} at {config.iterations:,} iterations or {fit_its:,} iterations at " \
          f"{_ants(config.ants)} at this map size" if max(fit_ants, fit_its) >= 1 else \
        f"even 1 ant for 1 iteration does not fit: at most {int(config.max_work // per_cell):,} cells"
    headings = f" x {per_cell} headings" if per_cell > 1 else ""
    raise ValueError(f"{what} on a {size}{headings} with {_ants(config.ants)} x {config.iterations:,} iterations is up "
                     f"to {work:.3g} ant steps, above the limit option max_work={config.max_work:.3g}; {fit} "
                     "(or raise max_work)")


def check_lattice_resources(config: AcoConfig, height: int, width: int) -> None:
    """Refuse a footprint-lattice run above ``max_memory_mb`` or ``max_work`` (8 states per cell)."""
    n = height * width
    work, memory = estimate_lattice_resources(config, n)
    size = f"{height}x{width} map ({n:,} cells)"
    if memory > config.max_memory_mb:
        per_ant = (HEADINGS * n + 1) * ANT_BYTES_PER_CELL
        fit_ants = int((config.max_memory_mb * 2**20 - n * (TABLE_BYTES_PER_CELL + HEADINGS * 8)) // per_ant)
        fit = f"at most {_ants(fit_ants)} at this map size" if fit_ants >= 1 else "even 1 ant does not fit"
        raise ValueError(f"footprint-aware ACO on a {size} with {_ants(config.ants)} needs about {memory:,.0f} MB, above "
                         f"the limit option max_memory_mb={config.max_memory_mb:g}; {fit} (or raise max_memory_mb)")
    _check_work(config, work, n, size, "footprint-aware ACO", HEADINGS)


def check_plus_resources(config: AcoConfig, height: int, width: int) -> None:
    """Refuse an aco-plus run above ``max_memory_mb`` or ``max_work``."""
    n = height * width
    work, memory = estimate_plus_resources(config, n)
    size = f"{height}x{width} map ({n:,} cells)"
    if memory > config.max_memory_mb:
        cells = int(config.max_memory_mb * 2**20 // (TABLE_BYTES_PER_CELL + PLUS_BYTES_PER_CELL))
        raise ValueError(f"aco-plus on a {size} needs about {memory:,.0f} MB, above the limit option "
                         f"max_memory_mb={config.max_memory_mb:g}; at most {cells:,} cells fit (or raise max_memory_mb)")
    _check_work(config, work, n, size, "aco-plus", 1)


def cell_limits(config: AcoConfig, grid: GridMap) -> None:
    """The limits of the paper's colony on cells (:func:`check_resources`)."""
    check_resources(config, grid.height, grid.width)


def lattice_limits(config: AcoConfig, grid: GridMap) -> None:
    """The limits of the footprint colony on (cell, heading) states (:func:`check_lattice_resources`)."""
    check_lattice_resources(config, grid.height, grid.width)


def colony_limits(config: AcoConfig, grid: GridMap) -> None:
    """The registry's ``check_limits`` of the paper's colonies: those of the state space the config names."""
    (lattice_limits if state_space(config) == "lattice" else cell_limits)(config, grid)


def plus_limits(config: AcoConfig, grid: GridMap) -> None:
    """The registry's ``check_limits`` of aco-plus."""
    check_plus_resources(config, grid.height, grid.width)
