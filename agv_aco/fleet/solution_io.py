"""Read the solution files of published MAPF solvers, so the independent checker and the metrics judge them too.

Two formats, both on the MovingAI benchmark's grids:

* ``lacam`` (Kei18's lacam, lacam2 and lacam3 ``result.txt``): ``key=value`` lines, then ``solution=`` and one line
  per time step ``t:(x,y),(x,y),...,`` giving every agent's cell as (column, row);
* ``lns`` (Jiaoyang Li's MAPF-LNS and MAPF-LNS2 ``--outputPaths``): one line per agent ``Agent i:(row,col)->...``.

A malformed file raises ValueError naming the file, the line and what was expected; the paths are returned as
they are (the checker, not the reader, says whether they are a solution), cut after each agent's arrival for good.
"""

from __future__ import annotations

import re
from pathlib import Path

from agv_aco.core.grid import Cell
from agv_aco.fleet.result import trim_paths

FORMATS = ("lacam", "lns")
_PAIR = re.compile(r"\((-?\d+),(-?\d+)\)")
_LACAM_STEP = re.compile(r"^(\d+):((?:\(-?\d+,-?\d+\),?)*)$")
_LNS_AGENT = re.compile(r"^Agent (\d+):((?:\(-?\d+,-?\d+\)(?:->)?)*)$")


def _pairs(text: str) -> list[tuple[int, int]]:
    return [(int(a), int(b)) for a, b in _PAIR.findall(text)]


def read_lacam_solution(path: str | Path) -> tuple[dict[str, str], list[list[Cell]]]:
    """The ``key=value`` header and the per-agent paths ((row, col) per step) of a lacam-family ``result.txt``."""
    path = Path(path)
    header: dict[str, str] = {}
    steps: list[list[tuple[int, int]]] = []
    in_solution = False
    for no, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if not in_solution:
            if line == "solution=":
                in_solution = True
                continue
            key, sep, value = line.partition("=")
            if not sep or not key:
                raise ValueError(f"{path}:{no}: expected key=value or 'solution=', got {line[:60]!r}")
            header[key] = value
            continue
        m = _LACAM_STEP.match(line)
        if m is None:
            raise ValueError(f"{path}:{no}: expected 't:(x,y),(x,y),...' after 'solution=', got {line[:60]!r}")
        if int(m.group(1)) != len(steps):
            raise ValueError(f"{path}:{no}: expected time step {len(steps)}, got {m.group(1)}")
        cells = [(y, x) for x, y in _pairs(m.group(2))]
        if steps and len(cells) != len(steps[0]):
            raise ValueError(f"{path}:{no}: expected {len(steps[0])} agents' cells as at t=0, got {len(cells)}")
        steps.append(cells)
    if not in_solution:
        raise ValueError(f"{path}: no 'solution=' line: not a lacam result file (or the solver found no solution)")
    if not steps:
        raise ValueError(f"{path}: 'solution=' is followed by no time step (the solver found no solution)")
    return header, [[steps[t][i] for t in range(len(steps))] for i in range(len(steps[0]))]


def read_lns_paths(path: str | Path) -> list[list[Cell]]:
    """The per-agent paths ((row, col) per step) of a MAPF-LNS / MAPF-LNS2 ``--outputPaths`` file."""
    path = Path(path)
    paths: list[list[Cell]] = []
    for no, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        m = _LNS_AGENT.match(line)
        if m is None:
            raise ValueError(f"{path}:{no}: expected 'Agent i:(row,col)->(row,col)->...', got {line[:60]!r}")
        if int(m.group(1)) != len(paths):
            raise ValueError(f"{path}:{no}: expected agent {len(paths)}, got agent {m.group(1)}")
        cells = _pairs(m.group(2))
        if not cells:
            raise ValueError(f"{path}:{no}: agent {m.group(1)} has no cell")
        paths.append(cells)
    if not paths:
        raise ValueError(f"{path}: no 'Agent i:' line: not a MAPF-LNS paths file")
    return paths


def read_solution(path: str | Path, fmt: str, goals: tuple[Cell, ...] | list[Cell]) -> list[list[Cell]]:
    """The paths of a solution file in ``fmt`` (one of :data:`FORMATS`), each cut after its arrival for good at its
    goal in ``goals``; a file with another number of agents than ``goals`` raises ValueError."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown solution format {fmt!r}; choose one of {', '.join(FORMATS)}")
    paths = read_lacam_solution(path)[1] if fmt == "lacam" else read_lns_paths(path)
    if len(paths) != len(goals):
        raise ValueError(f"{path}: {len(paths)} agents' paths, expected {len(goals)} (the instance's agents)")
    return trim_paths(paths, goals)
