"""One test per equation of the paper (eqs. 2-12), each against numbers worked out by hand on a tiny map.

A failure names the equation that is wrong. The functions under test are the smallest ones that compute each
equation: ``agv_aco.planners.aco.kernels`` (``update_pheromone``: eqs. 3-5 and the MAX-MIN clip;
``run_iteration``: eq. 2's roulette; called with flat arguments or, after the colony refactor, the kernels'
NamedTuples ``ColonyTables``/``AntWalks``/``ColonyParams``), ``heuristics.heuristic_matrix`` (eq. 2's 1/d_ij, eqs. 7-10),
``pheromone.initial_pheromone`` / ``suboptimal_path`` (eq. 6), ``agv_aco.core.moves.move_matrix`` (eq. 11),
``iterations.alpha_schedule`` (eq. 12), and A* through ``agv_aco.plan``. Cells are ``(row, col)``, the cell size
1 m unless said otherwise; direction index k is the column of ``DIRECTION_OFFSETS`` (0 up-left, clockwise).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import agv_aco
from agv_aco import GridMap
from agv_aco.core.grid import DIRECTION_OFFSETS
from agv_aco.core.moves import move_matrix, neighbour_table
from agv_aco.planners.aco import kernels
from agv_aco.planners.aco.heuristics import heuristic_matrix
from agv_aco.planners.aco.iterations import alpha_schedule
from agv_aco.planners.aco.pheromone import initial_pheromone, suboptimal_path

SQ2 = math.sqrt(2.0)


def _k(dr: int, dc: int) -> int:
    """The direction index of the step (dr, dc)."""
    return int(np.flatnonzero((DIRECTION_OFFSETS[:, 0] == dr) & (DIRECTION_OFFSETS[:, 1] == dc))[0])


RIGHT, LEFT, UP = _k(0, 1), _k(0, -1), _k(-1, 0)


def _kernel_args(tau, etab, d, nb, wstamp, visit, walks, start, goal, ants, greedy, rho, q, bounded, lo, hi):
    """The colony kernels' arguments in whichever form this version takes: NamedTuples (tables, walks, params) or
    the flat list of arrays and scalars (the refactor of the colonies changes only how they travel)."""
    if hasattr(kernels, "ColonyTables"):
        tables = kernels.ColonyTables(tau, etab, d, nb, np.zeros(tau.shape), wstamp, visit)
        params = kernels.ColonyParams(start, goal, ants, greedy, rho, q, bounded, lo, hi, False, 0.0)
        return tables, kernels.AntWalks(*walks), params
    return tau, etab, d, nb, wstamp, visit, walks, (start, goal, ants, greedy, rho, q, bounded, lo, hi)


def _call_update(tau, wstamp, rho, q, bounded, lo, hi, ants, walks):
    """One pheromone update (eqs. 3-5 and the MAX-MIN clip) of iteration 1."""
    n = tau.shape[0]
    if hasattr(kernels, "ColonyTables"):
        tables, w, params = _kernel_args(tau, np.ones((n, 8)), np.ones((n, 8)), np.zeros((n, 8), dtype=np.int64), wstamp,
                                         np.zeros(n, dtype=np.int64), walks, 0, 0, ants, False, rho, q, bounded, lo, hi)
        kernels.update_pheromone(tables, w, params, 1)
    else:
        kernels.update_pheromone(tau, wstamp, 1, rho, q, bounded, lo, hi, ants, *walks)


def _call_iteration(tau, etab, d, nb, start, goal, ants, alpha, walks, greedy=False):
    """One iteration of ``ants`` basic-ACO ants (no goal step, no bounds, no backtracking); its return tuple."""
    n = tau.shape[0]
    wstamp, visit = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    if hasattr(kernels, "ColonyTables"):
        tables, w, params = _kernel_args(tau, etab, d, nb, wstamp, visit, walks, start, goal, ants, greedy, 0.2, 100.0,
                                         False, 0.0, np.inf)
        return kernels.run_iteration(tables, w, params, alpha, 1, 0)
    return kernels.run_iteration(tau, etab, d, nb, start, goal, ants, alpha, greedy, 0.2, 100.0, False, 0.0, np.inf,
                                 np.zeros((n, 8)), wstamp, 1, visit, 0, *walks, False)


def _update(tau, paths, lengths, rho=0.2, q=100.0, bounds=None):
    """Run the pheromone update on ``tau`` (n x 8) for ants with ``paths`` [(cells, dirs)] and ``lengths``."""
    ants = len(paths)
    steps = max(len(c) for c, _ in paths)
    p = np.zeros((ants, steps), dtype=np.int32)
    dr = np.zeros((ants, steps), dtype=np.int8)
    plen = np.zeros(ants, dtype=np.int64)
    for a, (cells, dirs) in enumerate(paths):
        p[a, :len(cells)] = cells
        dr[a, :len(dirs)] = dirs
        plen[a] = len(cells)
    arrived = np.isfinite(np.asarray(lengths, float))
    bounded = bounds is not None
    lo, hi = bounds if bounded else (0.0, np.inf)
    _call_update(tau, np.zeros(tau.shape[0], dtype=np.int64), rho, q, bounded, lo, hi, ants,
                 (p, dr, plen, np.asarray(lengths, float), arrived))
    return tau


def test_eq3_evaporation_keeps_one_minus_rho():
    """Eq. 3 without deposits (the one ant is stuck, L = inf): tau(t+1) = (1 - rho) tau(t) on every edge.
    tau = 10 everywhere, rho = 0.2: 8.0 everywhere (keeping rho would give 2.0)."""
    tau = _update(np.full((2, 8), 10.0), [([0], [])], [np.inf])
    assert np.allclose(tau, 8.0)


def test_eq5_each_arrived_ant_deposits_q_over_its_length():
    """Eqs. 3-5 on two cells: one ant walks 0 -> 1 (direction RIGHT) with L = 4, Q = 100, rho = 0.2, tau = 1:
    the edge (0, RIGHT) gets 0.8 * 1 + 100 / 4 = 25.8; every other edge 0.8 (Q * L would give 400.8)."""
    tau = _update(np.ones((2, 8)), [([0, 1], [RIGHT])], [4.0])
    assert tau[0, RIGHT] == pytest.approx(25.8)
    rest = np.delete(tau.ravel(), RIGHT)
    assert np.allclose(rest, 0.8)


def test_eq4_deposits_of_several_ants_add_up():
    """Eq. 4: Delta tau is the sum over the ants. Two ants on the same edge with L = 4 and L = 5: 0.8 + 25 + 20 =
    45.8; a third ant that got stuck (L = inf) adds nothing."""
    tau = _update(np.ones((2, 8)), [([0, 1], [RIGHT]), ([0, 1], [RIGHT]), ([0], [])], [4.0, 5.0, np.inf])
    assert tau[0, RIGHT] == pytest.approx(45.8)


def test_max_min_bounds_clip_after_the_update():
    """The MAX-MIN bounds of Table 1, [5, 30], after eqs. 3-5: the deposited edge 0.8 * 20 + 100 / 4 = 41 is cut to
    tau_max = 30; the others, 0.8 * 20 = 16, stay; an edge at 5 evaporates to 4 and is lifted back to tau_min = 5."""
    tau = np.full((2, 8), 20.0)
    tau[1, UP] = 5.0
    _update(tau, [([0, 1], [RIGHT])], [4.0], bounds=(5.0, 30.0))
    assert tau[0, RIGHT] == 30.0
    assert tau[0, LEFT] == pytest.approx(16.0) and tau[1, RIGHT] == pytest.approx(16.0)
    assert tau[1, UP] == 5.0


def _fork(tau_left: float, tau_right: float, eta_left: float, eta_right: float, alpha: float, ants: int = 4000,
          greedy: bool = False):
    """A 1x3 corridor, start in the middle (0, 1), goal (0, 0): an ant going left arrives, one going right is stuck
    at the dead end (0, 2). Returns the share of ants that went left (all ants read the same tau: no update
    reaches them within one iteration)."""
    g = GridMap(np.zeros((1, 3), bool))
    d = move_matrix(g, True, "none", 0)
    nb = neighbour_table(g)
    n = g.n_cells
    tau = np.zeros((n, 8))
    etab = np.zeros((n, 8))
    tau[1, LEFT], tau[1, RIGHT] = tau_left, tau_right
    etab[1, LEFT], etab[1, RIGHT] = eta_left, eta_right
    tau[2, LEFT] = etab[2, LEFT] = 1.0
    buffers = (np.zeros((ants, n), dtype=np.int32), np.zeros((ants, n), dtype=np.int8), np.zeros(ants, dtype=np.int64),
               np.zeros(ants), np.zeros(ants, dtype=np.bool_))
    arrivals, stuck, *_ = _call_iteration(tau, etab, d, nb, 1, 0, ants, alpha, buffers, greedy)
    assert arrivals + stuck == ants
    return arrivals / ants


def test_eq2_roulette_weights_are_tau_to_the_alpha_times_eta_to_the_beta():
    """Eq. 2 with alpha = 2: left weight 2^2 * 1 = 4, right 1^2 * 2 = 2, so p(left) = 4 / 6 = 0.667 (alpha on the
    whole product would give (2 * 1)^2 : (1 * 2)^2 = 1 : 1, p = 0.5). 4000 ants: the standard error is 0.0075."""
    assert _fork(2.0, 1.0, 1.0, 2.0, alpha=2.0) == pytest.approx(4 / 6, abs=0.03)
    # alpha = 1: 2 : 2, p = 0.5; and eta alone decides under equal tau: 1 : 3, p = 0.25
    assert _fork(2.0, 1.0, 1.0, 2.0, alpha=1.0) == pytest.approx(0.5, abs=0.03)
    assert _fork(1.0, 1.0, 1.0, 3.0, alpha=2.0) == pytest.approx(0.25, abs=0.03)


def test_eq10_guard_a_steps_onto_the_goal_when_it_is_a_neighbour():
    """Guard (a) of eq. 10: an ant next to the goal steps onto it whatever the weights. At the fork with the goal on
    the left and weights 1 : 9 against it, the roulette sends 10% left (arrived) and 90% right (stuck); with the
    guard (goal-aware heuristics) all 400 ants arrive."""
    assert _fork(1.0, 1.0, 1.0, 9.0, alpha=1.0, ants=400, greedy=True) == 1.0
    assert _fork(1.0, 1.0, 1.0, 9.0, alpha=1.0, ants=4000) == pytest.approx(0.1, abs=0.03)


def test_eq2_basic_heuristic_is_one_over_the_step_length():
    """The basic ACO's eta = 1 / d_ij: on cells of 2 m, 1/2 for a straight step, 1 / (2 sqrt 2) for a diagonal, 0
    for a move off the map."""
    g = GridMap(np.zeros((3, 3), bool), cell_size=2.0)
    d = move_matrix(g, True, "none", 0)
    eta = heuristic_matrix(g, d, (2, 0), (0, 2), "basic")
    centre = eta[g.index((1, 1))]
    assert centre[RIGHT] == pytest.approx(0.5) and centre[_k(1, 1)] == pytest.approx(1 / (2 * SQ2))
    assert eta[g.index((0, 0)), UP] == 0.0


def test_eqs7_to_10_literal_heuristic_by_hand():
    """Eq. 10 as printed on an open 3x3 map, start (2, 0), goal (0, 2), from the centre (1, 1): d_se = 2 sqrt 2,
    D_max = sqrt 2, D_min = 1, omega = lambda = 27.
    Step up to j = (0, 1): d_ij = 1, d_je = 1; eq. 9 q = 2 sqrt 2 / 1; eq. 8 phi = (sqrt 2 - 1) / (sqrt 2 - 1 + 0.01)
    * q; eq. 7 eta = phi / (27 * 1 + 27 * 1) = 2 sqrt 2 * 0.41421 / 0.42421 / 54 = 0.0511436.
    Step left to j = (1, 0): d_je = sqrt 5: eta = (2 sqrt 2 / sqrt 5) * 0.976427 / (27 + 27 sqrt 5) = 0.0139598.
    Diagonal down-left to (2, 0): d_ij = D_max, so phi = 0 and eta = 0 (flaw (b) of the notes).
    The diagonal onto the goal (0, 2) is guard (a): eta = 1."""
    g = GridMap(np.zeros((3, 3), bool))
    d = move_matrix(g, True, "none", g.index((0, 2)))
    eta = heuristic_matrix(g, d, (2, 0), (0, 2), "literal")[g.index((1, 1))]
    amp = (SQ2 - 1) / (SQ2 - 1 + 0.01)
    assert eta[UP] == pytest.approx(2 * SQ2 * amp / 54, rel=1e-12)
    assert eta[UP] == pytest.approx(0.0511436, abs=1e-7)
    assert eta[LEFT] == pytest.approx(2 * SQ2 / math.sqrt(5) * amp / (27 + 27 * math.sqrt(5)), rel=1e-12)
    assert eta[_k(1, -1)] == 0.0
    assert eta[_k(-1, 1)] == 1.0


def test_eq10_literal_guard_c_when_all_steps_have_one_length():
    """Guard (c): from (0, 1) of a 1x3 corridor both allowed steps are straight, D_max = D_min = 1, and eq. 8's
    (D_max - d_ij) would zero both; phi = 1 instead, so eta = q / (omega d_ij + lambda d_je). Start (0, 0), goal
    (0, 2): the step right lands on the goal (eta 1); the step left back to (0, 0) has d_je = 2, q = 2 / 2 = 1,
    eta = 1 / (27 + 54) = 1 / 81."""
    g = GridMap(np.zeros((1, 3), bool))
    d = move_matrix(g, True, "none", 2)
    eta = heuristic_matrix(g, d, (0, 0), (0, 2), "literal")[1]
    assert eta[RIGHT] == 1.0
    assert eta[LEFT] == pytest.approx(1 / 81)


def test_eq10_repaired_heuristic_by_hand():
    """The repaired eq. 10 (the default) from the centre of the 3x3 map above: F_ij = d_ij + d_je over the 8
    allowed moves; F_min = sqrt 2 + 0 (the diagonal onto the goal), F_max = sqrt 2 + 2 sqrt 2 = 3 sqrt 2 (down-left),
    D_min = 1. Up: F = 2, phi = (3 sqrt 2 - 2 + 1) / (3 sqrt 2 - sqrt 2 + 1) = 3.24264 / 3.82843 = 0.846990, q = 2 sqrt 2,
    eta = 2 sqrt 2 * 0.846990 / 54 = 0.0443639. Down-left: phi = 1 / (2 sqrt 2 + 1), q = 2 sqrt 2 / (2 sqrt 2) = 1,
    eta = phi / (27 sqrt 2 + 54 sqrt 2) = 0.00228 > 0: no diagonal is zeroed."""
    g = GridMap(np.zeros((3, 3), bool))
    d = move_matrix(g, True, "none", g.index((0, 2)))
    eta = heuristic_matrix(g, d, (2, 0), (0, 2), "repaired")[g.index((1, 1))]
    f_max = 3 * SQ2
    assert eta[UP] == pytest.approx(2 * SQ2 * (f_max - 1) / (2 * SQ2 + 1) / 54)
    assert eta[UP] == pytest.approx(0.0443639, abs=1e-7)
    assert eta[_k(1, -1)] == pytest.approx(1 / (2 * SQ2 + 1) / (81 * SQ2))


def test_eq6_clear_line_initial_pheromone():
    """Eq. 6, clear line: an open 3x5 map, start (1, 0), goal (1, 4), sigma = 20, d_se = 4. From the start:
    to (1, 1): 20 * 4 / (0 + 1 + 3) = 20; to (0, 1): 80 / (sqrt 2 + sqrt 10) = 17.4806."""
    g = GridMap(np.zeros((3, 5), bool))
    d = move_matrix(g, True, "none", g.index((1, 4)))
    tau, info = initial_pheromone(g, d, (1, 0), (1, 4), 20.0)
    assert info["init_mode"] == "line"
    row = tau[g.index((1, 0))]
    assert row[RIGHT] == pytest.approx(20.0)
    assert row[_k(-1, 1)] == pytest.approx(80 / (SQ2 + math.sqrt(10)))
    assert row[LEFT] == 0.0  # off the map


def test_eq6_around_the_suboptimal_path():
    """Eq. 6 with an obstacle on the line: 3x5 map, (1, 2) blocked, start (1, 0), goal (1, 4). The sub-optimal path
    is (1, 0), (1, 1), (0, 2), (1, 4): L_sub = 1 + sqrt 2 + sqrt 5 = 4.65028. Edge start -> (1, 1): d_si = 0,
    d_ij = 1, j is on the path so min d_jm = 0 and m = j, d_me = 3: tau = 20 * 4.65028 / (0 + 1 + 0 + 3) = 23.2514
    (without d_me: 93.0). Edge (1, 1) -> (0, 1): d_si = 1, d_ij = 1, j = (0, 1) is 0.5 sqrt(2) / ... from the
    segment (1, 1)-(0, 2): its centre (1.5, 2.5) projects at t = 0.5 onto the segment, d_jm = sqrt 2 / 2, m = (2, 2)
    in x, y, so d_me = dist((2, 2), (4.5, 1.5)) = sqrt(6.5): tau = 93.0056 / (1 + 1 + 0.70711 + 2.54951)."""
    occ = np.zeros((3, 5), bool)
    occ[1, 2] = True
    g = GridMap(occ)
    d = move_matrix(g, True, "none", g.index((1, 4)))
    tau, info = initial_pheromone(g, d, (1, 0), (1, 4), 20.0)
    length = 1 + SQ2 + math.sqrt(5)
    assert info["init_mode"] == "suboptimal" and info["suboptimal_length"] == pytest.approx(length)
    assert info["suboptimal_vertices"] == [(1, 0), (1, 1), (0, 2), (1, 4)]
    assert tau[g.index((1, 0)), RIGHT] == pytest.approx(20 * length / 4)
    assert tau[g.index((1, 1)), UP] == pytest.approx(20 * length / (2 + SQ2 / 2 + math.sqrt(6.5)))


def test_suboptimal_path_tie_goes_to_the_side_nearer_the_goal():
    """The sub-optimal path's search at a breakpoint: a 5x7 map with column 3 blocked on rows 1-3. From (2, 0) the
    line meets the wall; up from the breakpoint the free cell is (0, 3), down (4, 3), both after 2 obstacle cells:
    a tie, which goes to the free cell nearer the goal. Goal (1, 6): (0, 3) is sqrt 10 away, (4, 3) sqrt 18: up.
    Goal (3, 6): down. Either way L_sub = 2 + sqrt 5 + sqrt 10 = 7.3983."""
    occ = np.zeros((5, 7), bool)
    occ[1:4, 3] = True
    g = GridMap(occ)
    up = suboptimal_path(g, (2, 0), (1, 6))
    down = suboptimal_path(g, (2, 0), (3, 6))
    assert up.vertices == [(2, 0), (2, 2), (0, 3), (1, 6)]
    assert down.vertices == [(2, 0), (2, 2), (4, 3), (3, 6)]
    assert up.length == pytest.approx(2 + math.sqrt(5) + math.sqrt(10)) == down.length


def test_eq11_step_lengths_and_the_forbidden_grid():
    """Eq. 11 on a 3x3 map of 2 m cells with (0, 1) blocked, from the centre (1, 1): straight steps l = 2, free
    diagonals sqrt 2 * l = 2.828; up is blocked (inf); the diagonals up-left and up-right pass beside the blocked
    cell: inf under the forbidden grid, 2.828 with corner cutting."""
    occ = np.zeros((3, 3), bool)
    occ[0, 1] = True
    g = GridMap(occ, cell_size=2.0)
    row = move_matrix(g, False, "none", 0)[g.index((1, 1))]
    assert row[RIGHT] == row[LEFT] == 2.0 and row[_k(1, 0)] == 2.0
    assert row[_k(1, 1)] == pytest.approx(2 * SQ2) and row[_k(1, -1)] == pytest.approx(2 * SQ2)
    assert np.isinf(row[UP]) and np.isinf(row[_k(-1, -1)]) and np.isinf(row[_k(-1, 1)])
    cut = move_matrix(g, True, "none", 0)[g.index((1, 1))]
    assert cut[_k(-1, -1)] == pytest.approx(2 * SQ2) and np.isinf(cut[UP])


def test_eq12_dynamic_alpha_schedule():
    """Eq. 12 with NC_max = 50, alpha_max = 2: alpha = 50 / (50 - NC + 1): NC = 1: 1; NC = 11: 50/40 = 1.25;
    NC = 25: 50/26 = 1.923; NC = 26: 50/25 = 2 (the cap from here on); NC = 50: 2."""
    a = alpha_schedule(50, 2.0)
    assert len(a) == 50
    assert a[0] == 1.0 and a[10] == pytest.approx(1.25) and a[24] == pytest.approx(50 / 26)
    assert a[25] == 2.0 and a[49] == 2.0 and np.all(np.diff(a) >= 0)
    assert alpha_schedule(4, 10.0).tolist() == pytest.approx([1.0, 4 / 3, 2.0, 4.0])


def test_astar_breaks_f_ties_towards_the_deeper_node():
    """A* on an open 20x20 map with the octile heuristic: every cell on an optimal course has the same f, so the
    heap's tie-break decides the work. Deeper node first (larger g) walks straight to the goal and expands
    exactly the path's cells: 20 for (0, 0) -> (0, 19), (19, 19) and (5, 19); the shallower first expands many more."""
    g = GridMap(np.zeros((20, 20), bool))
    for goal in [(0, 19), (19, 19), (5, 19)]:
        r = agv_aco.plan(g, (0, 0), goal, planner="astar")
        assert len(r.path) == 20 and r.stats["expanded"] == 20, goal
