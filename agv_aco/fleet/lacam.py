"""The ``lacam`` fleet solver: LaCAM with PIBT (and its swap) generating configurations, refined as LaCAM* until
the time limit (lacam_kernels).

The search is complete: it returns a solution if one exists within its memory and time, and its first
solution usually comes after few nodes. With ``anytime=True`` (LaCAM*) it then spends the rest of
``time_limit`` lowering the sum of loss, stopping early when its stack empties, which proves the solution
optimal. With ``refine="lns"`` a large-neighbourhood search then replans a few agents at a time until the time
limit, from LaCAM's solution or, when it is better, from prioritized planning with soft collisions repaired
(``repair``, :mod:`agv_aco.fleet.repair`). Memory is budgeted before anything is allocated: the node tables take
the configurations (K int32), priorities (K float64) and orders (K int32) of every high-level node, so
``max_memory_mb`` fixes how many nodes fit; running out is a result (``success=False`` if no solution yet),
never a crash.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from agv_aco.fleet.distances import goal_distances
from agv_aco.fleet.instance import FleetInstance
from agv_aco.fleet.lacam_kernels import (
    EXHAUSTED,
    FOUND,
    MEMORY,
    S_EDGES,
    S_GOAL,
    S_ITERS,
    S_KNOWN,
    S_LL,
    S_NODES,
    S_PIBT_FAIL,
    S_REWRITES,
    STATE_SIZE,
    backtrack,
    lacam_search,
)
from agv_aco.fleet.lns_kernels import agent_losses, fill_occupancy, lns_refine
from agv_aco.fleet.pibt_kernels import degrees, seed_state
from agv_aco.fleet.registry import register_solver
from agv_aco.fleet.repair import repair_solution, table_bytes
from agv_aco.fleet.resources import MB, check_budget, distance_bytes
from agv_aco.fleet.result import FleetResult, trim_paths
from agv_aco.fleet.retime import check_turns, timed_result
from agv_aco.validate import Bool, Choice, Int, Real, check_fields, option

#: low-level (constraint) nodes, edges and stack entries allowed per high-level node
LL_PER_NODE, EDGES_PER_NODE, STACK_PER_NODE = 24, 4, 4
#: bytes of a low-level node (5 int32), an edge (3 int32), a stack and a rewrite-queue entry
LL_BYTES, EDGE_BYTES, STACK_BYTES = 20, 12, 4
#: the fewest high-level nodes a run needs room for
MIN_NODES = 16
#: the most high-level nodes (the int32 indices' range)
MAX_NODES = 2**30
#: the share of the time left after the first solution that LaCAM* gets at most before LNS (refine="lns") takes over
LACAM_STAR_SHARE = 0.25
#: ... and the share after which LaCAM* hands over early when it has not lowered the sum of loss for that long
LACAM_STAR_PATIENCE = 0.05
#: kernel iterations between two looks at the clock: grown while a chunk takes under CHUNK_SECONDS
CHUNK_SECONDS = 0.02
#: with lns_threads > 1, the chains run this long between two comparisons (the worse ones then take the best's paths)
LNS_SYNC_SECONDS = 0.5


@dataclass(frozen=True)
class LacamConfig:
    """Options of ``lacam``."""

    anytime: bool = option(True, Bool(), "LaCAM*: after the first solution, lower its sum of loss until the time limit")
    swap: bool = option(True, Bool(), "PIBT's swap operation in the configuration generator")
    restart_rate: float = option(0.001, Real(0.0, 1.0), "chance that reaching a known configuration restarts at the root")
    refine: str = option("lns", Choice("lns", "none"), "lns: also replan a few agents at a time (space-time A*) until the "
                                                      "time limit, keeping what lowers the sum of loss")
    lns_size: int = option(4, Int(2, 128), "agents replanned together by one refinement step")
    lns_threads: int = option(2, Int(1, 64), "lns: chains refined at once, one per thread (each kept step not worse); "
                                             "every LNS_SYNC_SECONDS the others restart from the best")
    repair: bool = option(True, Bool(), "lns: a second start beside LaCAM's, prioritized planning with soft collisions "
                                        "repaired by LNS (MAPF-LNS2); the LNS refines the better of the two")
    repair_share: float = option(0.35, Real(0.0, 1.0), "the most of the time left after LaCAM* that the repair may take")
    max_memory_mb: float = option(1024.0, Real(0.01, 1e6), "memory for the goal distances and the search's node tables (MB)")
    max_work: float = option(2e10, Real(1.0, 1e15), "refuse a run whose goal distances need more cell visits (K x H*W)")
    turn_cost: int = option(0, Int(0, 8), "re-time the plan: a quarter turn in place takes this many steps, each "
                                          "cell's order of visits kept (agv_aco.fleet.retime)")
    following: bool = option(False, Bool(), "re-time the plan with a step's gap: never enter a cell in the step another "
                                            "agent leaves it")

    def __post_init__(self) -> None:
        check_fields(self)


def node_bytes(k: int) -> int:
    """Bytes per high-level node: configuration, priorities, order, scalars, hash slots, and its share of the pools."""
    return 16 * k + 8 * 2 + 4 * 5 + 8 + 8 + 1 + LL_PER_NODE * LL_BYTES + EDGES_PER_NODE * EDGE_BYTES + \
        (STACK_PER_NODE + 1) * STACK_BYTES


def node_capacity(instance: FleetInstance, config: LacamConfig) -> int:
    """How many high-level nodes fit in ``max_memory_mb`` beside the goal distances (refused below MIN_NODES)."""
    k = instance.n_agents
    per = node_bytes(k)
    room = config.max_memory_mb * MB - distance_bytes(instance)
    cap = int(min(room // per, MAX_NODES)) if room > 0 else 0
    check_budget("lacam", instance, {f"{MIN_NODES} search nodes": MIN_NODES * per}, config.max_memory_mb,
                 config.max_work, f"each search node takes {per / 1024:,.1f} kB")
    return cap


def run_lacam(instance: FleetInstance, config: LacamConfig, seed: int, deadline: float) -> FleetResult:
    """LaCAM(*) until the first solution (``anytime=False``), proof of optimality, memory or ``deadline``."""
    check_turns(instance.moves, config.turn_cost)
    t0 = time.perf_counter()
    cap = node_capacity(instance, config)
    k = instance.n_agents
    nb = instance.neighbour_table()
    dist = goal_distances(instance)
    w = instance.grid.width
    starts = np.array([r * w + c for r, c in instance.starts], dtype=np.int32)
    goals = np.array([r * w + c for r, c in instance.goals], dtype=np.int32)
    deg = degrees(nb)
    table_size = 1 << max(4, int(2 * cap - 1).bit_length())
    a = {  # np.empty: pages are committed only as the search fills them
        "cfg": np.empty((cap, k), dtype=np.int32), "prio": np.empty((cap, k)), "order": np.empty((cap, k), dtype=np.int32),
        "g": np.empty(cap, dtype=np.int64), "h": np.empty(cap, dtype=np.int64), "par": np.empty(cap, dtype=np.int32),
        "hashes": np.empty(cap, dtype=np.uint64), "table": np.full(table_size, -1, dtype=np.int32),
        "q_head": np.empty(cap, dtype=np.int32), "q_tail": np.empty(cap, dtype=np.int32),
        "adj": np.empty(cap, dtype=np.int32),
        **{name: np.empty(cap * LL_PER_NODE, dtype=np.int32) for name in ("ll_parent", "ll_who", "ll_where", "ll_depth",
                                                                          "ll_next")},
        **{name: np.empty(cap * EDGES_PER_NODE, dtype=np.int32) for name in ("e_to", "e_next", "e_cost")},
        "stack": np.empty(cap * STACK_PER_NODE, dtype=np.int32), "rq": np.empty(cap + 1, dtype=np.int32),
        "inq": np.zeros(cap, dtype=np.bool_),
    }
    state = np.zeros(STATE_SIZE, dtype=np.int64)
    state[S_GOAL] = -1
    rng = seed_state(seed)
    chunk, code, first_s, first_loss, star_until, patience, improved_at = 16, 0, None, None, deadline, float("inf"), 0.0
    history: list[tuple[float, int]] = []
    while True:
        t_chunk = time.perf_counter()
        code = lacam_search(nb, deg, dist, starts, goals, config.swap, w if instance.moves == 8 else 0, config.anytime,
                            config.restart_rate, chunk, state,
                            rng, a["cfg"], a["prio"], a["order"], a["g"], a["h"], a["par"], a["hashes"], a["table"],
                            a["q_head"], a["q_tail"], a["adj"], a["ll_parent"], a["ll_who"], a["ll_where"],
                            a["ll_depth"], a["ll_next"], a["e_to"], a["e_next"], a["e_cost"], a["stack"], a["rq"],
                            a["inq"])
        now = time.perf_counter()
        goal = int(state[S_GOAL])
        if goal >= 0:
            loss = int(a["g"][goal])
            if not history or history[-1][1] != loss:
                history.append((now - t0, loss))
                improved_at = now
        if code == FOUND:
            first_s, first_loss = now - t0, int(a["g"][goal])
            if not config.anytime:
                break
            if config.refine == "lns":  # LaCAM* gets a share of the time left (less if it stalls), LNS the rest
                star_until = now + LACAM_STAR_SHARE * max(deadline - now, 0.0)
                patience = LACAM_STAR_PATIENCE * max(deadline - now, 0.0)
            continue
        if code in (EXHAUSTED, MEMORY) or now >= min(deadline, star_until) or now - improved_at > patience:
            break
        if now - t_chunk < CHUNK_SECONDS and chunk < 1 << 20:
            chunk *= 2
    goal = int(state[S_GOAL])
    stats = {"nodes": int(state[S_NODES]), "low_level_nodes": int(state[S_LL]), "edges": int(state[S_EDGES]),
             "iterations": int(state[S_ITERS]), "known_configurations": int(state[S_KNOWN]),
             "generator_failures": int(state[S_PIBT_FAIL]), "rewrites": int(state[S_REWRITES]), "node_capacity": cap,
             "first_solution_s": first_s, "first_sum_of_loss": first_loss,
             "lacam_star_s": None if first_s is None else time.perf_counter() - t0 - first_s,
             "optimal": bool(goal >= 0 and code == EXHAUSTED), "loss_history": history}
    if goal < 0:
        if code == EXHAUSTED:
            why = "the search space is exhausted: no solution exists"
        elif code == MEMORY:
            why = f"out of memory (max_memory_mb={config.max_memory_mb:g}: {cap:,} nodes)"
        else:
            why = "the time limit"
        best = int((a["cfg"][: max(int(state[S_NODES]), 1)] == goals).sum(axis=1).max()) if state[S_NODES] else 0
        return FleetResult(False, "lacam", [], f"lacam found no solution before {why} after {int(state[S_ITERS]):,} "
                                               f"iterations and {int(state[S_NODES]):,} configurations; at best {best:,} "
                                               f"of {k:,} agents were on their goals", stats)
    configs = backtrack(goal, a["par"], a["cfg"])
    if config.refine == "lns" and config.anytime and code != EXHAUSTED and time.perf_counter() < deadline:
        configs = _improve(instance, config, configs, dist, nb, starts, goals, rng, deadline, stats)
    cells = [[instance.grid.cell(int(v)) for v in configs[:, i]] for i in range(k)]
    return timed_result("lacam", trim_paths(cells, instance.goals), config.turn_cost, config.following, stats)


def _loss(paths: np.ndarray, goals: np.ndarray) -> int:
    """Sum of loss of (K, T+1) flat paths."""
    return int(agent_losses(paths, goals).sum())


def _improve(instance: FleetInstance, config: LacamConfig, configs: np.ndarray, dist: np.ndarray, nb: np.ndarray,
             starts: np.ndarray, goals: np.ndarray, rng: np.ndarray, deadline: float, stats: dict) -> np.ndarray:
    """The repair's start (within ``repair_share`` of the time left) when it beats LaCAM's, then LNS until ``deadline``.
    With ``lns_threads`` > 1 the repair runs in a thread while the LNS already refines LaCAM's start, which it
    continues from when the repair fails or loses."""
    spent = None
    if config.repair and config.repair_share > 0:
        now = time.perf_counter()
        until = now + config.repair_share * (deadline - now)
        if config.lns_threads > 1:
            configs, spent = _repair_beside_lns(instance, config, configs, dist, nb, starts, goals, rng, until, stats)
        else:
            configs = _better_start(instance, config, configs, dist, nb, starts, goals, rng, until, stats)
    return _refine(instance, config, configs, dist, nb, starts, goals, rng, deadline, stats, spent=spent)


def _repair_beside_lns(instance: FleetInstance, config: LacamConfig, configs: np.ndarray, dist: np.ndarray,
                       nb: np.ndarray, starts: np.ndarray, goals: np.ndarray, rng: np.ndarray, until: float,
                       stats: dict) -> tuple[np.ndarray, np.ndarray | None]:
    """The repair (in a thread, its own rng) and one LNS chain on LaCAM's start (here) until the repair ends; the
    repaired configurations when they beat LaCAM's start, else the chain's (``stats["lns_start"]`` says which), and
    the chain's counters (None when no chain fitted in memory)."""
    n, horizon = instance.grid.n_cells, configs.shape[0]
    if _chain_mb(instance, horizon) > config.max_memory_mb - distance_bytes(instance) / MB:
        return _better_start(instance, config, configs, dist, nb, starts, goals, rng, until, stats), None
    args = _chain_args(instance, config, dist, nb, starts, goals, horizon)
    chain = _Chain(np.ascontiguousarray(configs.T), goals, n, args[0], seed_state(int(rng[0] >> np.uint64(1)) + 97))
    got: list[np.ndarray] = []
    worker = threading.Thread(target=lambda: got.append(_better_start(instance, config, configs, dist, nb, starts, goals,
                                                                       rng, until, stats)))
    worker.start()
    while worker.is_alive():
        _run_chain(chain, args, min(time.perf_counter() + 0.02, until + 1.0), None)
    worker.join()
    stats["lns_beside_repair_sum_of_loss"] = chain.loss()
    if stats.get("lns_start") == "repair":  # it beat LaCAM's start: taken even when the chain is lower by now, since
        return got[0], chain.counters        # the LNS goes lower from the repaired start (docs/fleet.md, by work)
    return np.ascontiguousarray(chain.paths.T), chain.counters


def _better_start(instance: FleetInstance, config: LacamConfig, configs: np.ndarray, dist: np.ndarray, nb: np.ndarray,
                  starts: np.ndarray, goals: np.ndarray, rng: np.ndarray, deadline: float, stats: dict,
                  iterations: int | None = None) -> np.ndarray:
    """LaCAM's solution or, when the repair (agv_aco.fleet.repair) finishes by ``deadline`` with a lower sum of loss
    within LaCAM's makespan, the repaired one; ``stats["lns_start"]`` says which."""
    horizon = configs.shape[0] - 1
    columns = int((nb >= 0).sum(axis=1).max())
    need = table_bytes(instance.grid.n_cells, horizon, columns) / MB
    room = config.max_memory_mb - distance_bytes(instance) / MB
    stats["lns_start"] = "lacam"
    if need > room or instance.grid.n_cells * (horizon + 1) >= 2**31:
        stats["repair"] = f"skipped: its tables need {need:,.1f} MB, {room:,.1f} MB left of max_memory_mb"
        return configs
    repaired = repair_solution(instance, dist, nb, starts, goals, horizon, rng, deadline, stats, iterations)
    if repaired is None:
        return configs
    loss = _loss(np.ascontiguousarray(repaired.T), goals)
    stats["repair_sum_of_loss"] = loss
    if loss < _loss(np.ascontiguousarray(configs.T), goals):
        stats["lns_start"] = "repair"
        return repaired
    return configs


def _chain_mb(instance: FleetInstance, horizon: int) -> float:
    """MB of one LNS chain's tables for (T+1) = ``horizon`` steps: occupancy, search scratch, paths."""
    n, k = instance.grid.n_cells, instance.n_agents
    return (4 * horizon * n + 12 * n * horizon + 4 * k * horizon) / MB


def _chain_args(instance: FleetInstance, config: LacamConfig, dist: np.ndarray, nb: np.ndarray, starts: np.ndarray,
                goals: np.ndarray, horizon: int) -> tuple:
    """The arguments every chain of one refinement shares (see :func:`_run_chain`)."""
    size = min(config.lns_size, instance.n_agents)
    return size, dist, nb, starts, goals, instance.grid.width, instance.moves == 8, 50 * instance.grid.n_cells * horizon


class _Chain:
    """One LNS chain's solution (paths, per-agent loss, occupancy) and its own search scratch, rng and counters."""

    def __init__(self, paths: np.ndarray, goals: np.ndarray, n: int, size: int, rng: np.ndarray) -> None:
        k, horizon = paths.shape
        states = n * horizon
        self.paths = paths.copy()
        self.arrival = agent_losses(paths, goals)  # each agent's loss
        self.occ = np.empty((horizon, n), dtype=np.int32)
        fill_occupancy(self.paths, self.occ)
        self.stamp = np.zeros(states, dtype=np.int32)
        self.parent = np.empty(states, dtype=np.int32)
        self.gbest = np.empty(states, dtype=np.int32)
        self.gen = np.zeros(1, dtype=np.int64)
        self.backup = np.empty((size, horizon), dtype=np.int32)
        self.counters = np.zeros(5, dtype=np.int64)  # iterations, accepted, improved, A* expansions, A* searches
        self.weights = np.ones(3)  # random, agent-based, map-based neighbourhoods
        self.rng = rng
        self.chunk = 1

    def loss(self) -> int:
        return int(self.arrival.sum())

    def take(self, other: _Chain) -> None:
        """Continue from ``other``'s solution (its scratch, rng, weights and counters stay its own)."""
        self.paths[:] = other.paths
        self.arrival[:] = other.arrival
        self.occ[:] = other.occ


def _run_chain(chain: _Chain, args: tuple, until: float, iterations: int | None) -> None:
    """LNS steps on ``chain`` until the clock passes ``until`` (or exactly ``iterations`` steps in all)."""
    size, dist, nb, starts, goals, width, moves8, cap = args
    while (chain.counters[0] < iterations) if iterations is not None else (time.perf_counter() < until):
        t_chunk = time.perf_counter()
        n = chain.chunk if iterations is None else min(chain.chunk, iterations - int(chain.counters[0]))
        lns_refine(n, size, chain.paths, chain.arrival, chain.occ, dist, nb, starts, goals, width, moves8, chain.rng,
                   chain.stamp, chain.parent, chain.gbest, chain.gen, chain.backup, chain.counters, cap, chain.weights)
        if time.perf_counter() - t_chunk < CHUNK_SECONDS and chain.chunk < 1 << 16:
            chain.chunk *= 2


def _refine(instance: FleetInstance, config: LacamConfig, configs: np.ndarray, dist: np.ndarray, nb: np.ndarray,
            starts: np.ndarray, goals: np.ndarray, rng: np.ndarray, deadline: float, stats: dict,
            iterations: int | None = None, spent: np.ndarray | None = None) -> np.ndarray:
    """LNS on the first solution's paths until ``deadline`` (or, one chain, for exactly ``iterations``); returns the
    best configurations (T+1, K). With ``lns_threads`` > 1 (and a deadline) that many chains run in threads (the
    kernel releases the GIL) and every LNS_SYNC_SECONDS each worse chain continues from the best one. ``spent``: the
    counters of LNS work done before (beside the repair), added to the stats."""
    n = instance.grid.n_cells
    horizon = configs.shape[0]
    states = n * horizon
    per_chain = _chain_mb(instance, horizon)
    room = config.max_memory_mb - distance_bytes(instance) / MB
    threads = 1 if iterations is not None else max(1, min(config.lns_threads, int(room // per_chain)))  # as many fit
    need = threads * per_chain
    if need > room or states >= 2**31:
        stats["lns"] = f"skipped: its tables need {need:,.1f} MB, {room:,.1f} MB left of max_memory_mb"
        return configs
    args = _chain_args(instance, config, dist, nb, starts, goals, horizon)
    paths0 = np.ascontiguousarray(configs.T)
    rngs = [rng] + [seed_state(int(rng[0] >> np.uint64(1)) + j) for j in range(1, threads)]
    chains = [_Chain(paths0, goals, n, args[0], r) for r in rngs]
    start_loss = chains[0].loss()
    syncs = 0
    t0 = time.perf_counter()
    if threads == 1:
        _run_chain(chains[0], args, deadline, iterations)
    else:
        while time.perf_counter() < deadline:
            until = min(time.perf_counter() + LNS_SYNC_SECONDS, deadline)
            workers = [threading.Thread(target=_run_chain, args=(c, args, until, None)) for c in chains[1:]]
            for w in workers:
                w.start()
            _run_chain(chains[0], args, until, None)
            for w in workers:
                w.join()
            best = min(chains, key=_Chain.loss)
            for c in chains:
                if c.loss() > best.loss():
                    c.take(best)
                    syncs += 1
    best = min(chains, key=_Chain.loss)
    loss = best.loss()
    total = np.sum([c.counters for c in chains], axis=0) + (0 if spent is None else spent)
    stats.update(lns_iterations=int(total[0]), lns_accepted=int(total[1]), lns_improved=int(total[2]),
                 lns_searches=int(total[4]), lns_expansions=int(total[3]), lns_threads=threads, lns_syncs=syncs,
                 lns_s=time.perf_counter() - t0, lns_start_sum_of_loss=start_loss, lns_sum_of_loss=loss)
    return np.ascontiguousarray(best.paths.T) if loss <= start_loss else configs


def refine_configs(instance: FleetInstance, configs: np.ndarray, seed: int, iterations: int,
                   config: LacamConfig | None = None) -> tuple[np.ndarray, dict]:
    """Exactly ``iterations`` LNS steps on a solution given as (T+1, K) flat configurations (for tests and studies)."""
    config = config or LacamConfig()
    w = instance.grid.width
    starts = np.array([r * w + c for r, c in instance.starts], dtype=np.int32)
    goals = np.array([r * w + c for r, c in instance.goals], dtype=np.int32)
    stats: dict = {}
    out = _refine(instance, config, np.ascontiguousarray(configs, dtype=np.int32), goal_distances(instance),
                  instance.neighbour_table(), starts, goals, seed_state(seed), 0.0, stats, iterations)
    return out, stats


def repair_configs(instance: FleetInstance, horizon: int, seed: int, iterations: int) -> tuple[np.ndarray | None, dict]:
    """The repair alone for at most ``iterations`` steps, paths within ``horizon`` (for tests and studies): (T+1, K)
    flat configurations or None while collisions are left, and its stats."""
    w = instance.grid.width
    starts = np.array([r * w + c for r, c in instance.starts], dtype=np.int32)
    goals = np.array([r * w + c for r, c in instance.goals], dtype=np.int32)
    stats: dict = {}
    out = repair_solution(instance, goal_distances(instance), instance.neighbour_table(), starts, goals, horizon,
                          seed_state(seed), 0.0, stats, iterations)
    return out, stats


register_solver("lacam", run_lacam, LacamConfig(), seeded=True,
                description="LaCAM with PIBT+swap, refined as LaCAM* within the time limit (Okumura AAAI 2023, IJCAI 2023)")
