"""`agv-aco fleet check`: judge another solver's solution file (lacam3, MAPF-LNS2, ...) with the independent checker.

The instance is built as ``fleet plan`` builds it (MAP, ``--scen``/``--agents``/``--seed``), the solution is read
by :mod:`agv_aco.fleet.solution_io`, and the checker and the metrics run on it. Exit 0: conflict-free; 1: conflicts
(each printed, at most ``--show``); 2: bad input (a malformed file names its line).
"""

from __future__ import annotations

import argparse
import json

from agv_aco.fleet import FleetResult, check_solution, summarize
from agv_aco.fleet.solution_io import FORMATS, read_solution
from agv_aco.validate import check_int, input_file
from envs.cli.fleet_common import build_instance, check_moves
from envs.cli.plan import seed_arg


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``fleet check``."""
    p = sub.add_parser(
        "check", help="check another solver's solution file with the independent checker",
        description="Read a solution file of another MAPF solver for the instance on MAP (the first K rows of --scen, or "
                    "K seeded random pairs) and run the independent checker and the metrics on it. Formats: lacam (Kei18's "
                    "lacam/lacam2/lacam3 result.txt) and lns (Jiaoyang Li's MAPF-LNS/MAPF-LNS2 --outputPaths). Exit 0: no "
                    "conflict; 1: conflicts; 2: bad input.")
    p.add_argument("map", metavar="MAP", help="map file, 'default', or 'warehouse[:KEY=VALUE,...]'")
    p.add_argument("solution", metavar="SOLUTION", help="the solution file")
    p.add_argument("--format", required=True, choices=FORMATS, help="the solution file's format")
    p.add_argument("--agents", type=int, required=True, metavar="K", help="number of agents")
    p.add_argument("--scen", metavar="FILE", help="the first K rows of this MovingAI .scen file (its map must be MAP)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of random starts and goals (without --scen; default 0)")
    p.add_argument("--moves", type=int, default=4, help="4 (default) or 8")
    p.add_argument("--following", action="store_true", help="also count following conflicts")
    p.add_argument("--show", type=int, default=10, metavar="N", help="print at most N conflicts (default 10)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_check)


def run_check(args: argparse.Namespace) -> int:
    """Build the instance, read the file, check it, print the verdict and the metrics; 0 clean, 1 conflicts."""
    moves = check_moves(args.moves)
    show = check_int("--show", args.show, 0, 10**6)
    inst = build_instance(args.map, args.agents, args.seed, moves, args.scen)
    paths = read_solution(input_file(args.solution, "solution file"), args.format, inst.goals)
    conflicts = check_solution(inst, paths, following=args.following)
    metrics = summarize(inst, FleetResult(True, args.format, paths))  # measured as given, conflicts or not
    out = {"valid": not conflicts, "conflicts": len(conflicts), "first_conflicts": [c.describe() for c in conflicts[:show]],
           **{key: metrics[key] for key in ("agents", "sum_of_costs", "sum_of_loss", "makespan", "sum_of_costs_lb",
                                            "makespan_lb", "loss_ratio")}}
    loss, soc_lb, mk_lb = out["sum_of_loss"], out["sum_of_costs_lb"], out["makespan_lb"]
    if args.json:
        print(json.dumps(out))
    else:
        verdict = "a solution" if not conflicts else f"NOT a solution: {len(conflicts)} conflicts"
        print(f"{args.solution}: {verdict} for {inst.n_agents} agents; sum of costs {out['sum_of_costs']}, sum of loss "
              f"{loss} ({out['loss_ratio']:.3f}x its lower bound {soc_lb}), makespan {out['makespan']} (lower bound {mk_lb})")
        for text in out["first_conflicts"]:
            print(f"  {text}")
    return 0 if not conflicts else 1
