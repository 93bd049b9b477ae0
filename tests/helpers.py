"""Small helpers shared by the tests (importable because pytest puts tests/ on sys.path).

Besides map builders this holds the suite's independent reference: :func:`read_octile` and
:func:`plain_shortest_length` read a MovingAI ``.map`` and find an optimal 8-connected length in
plain Python (a text parser and Dijkstra with ``heapq``), with the move rule written out here, so
the golden numbers the tests compare the planners with do not come from the code under test.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from agv_aco.core.grid import GridMap

ROOT = Path(__file__).resolve().parents[1]
#: the committed benchmark subset (tests/data/README.md says where each file comes from)
DATA = ROOT / "tests" / "data"
MOVINGAI = DATA / "movingai"


def grid_from(rows: list[str]) -> GridMap:
    """Map from strings: '#' or '@' blocked, anything else free."""
    return GridMap(np.array([[ch in "#@" for ch in row] for row in rows]))


def read_octile(path: str | Path) -> list[list[bool]]:
    """The blocked cells of a MovingAI ``.map`` file, row 0 first: ``.``, ``G`` and ``S`` are free, all else blocked."""
    lines = Path(path).read_text().splitlines()
    assert lines[0] == "type octile" and lines[3] == "map", f"{path}: not a MovingAI octile map"
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    rows = lines[4:4 + height]
    assert len(rows) == height and all(len(r) == width for r in rows), f"{path}: not {height} rows of {width}"
    return [[ch not in ".GS" for ch in row] for row in rows]


def plain_shortest_length(blocked: Sequence[Sequence[bool]], start: tuple[int, int], goal: tuple[int, int],
                          corner_cutting: bool = False) -> float:
    """Dijkstra over the 8 neighbours: straight steps cost 1, diagonal steps sqrt(2); ``inf`` when unreachable.

    The forbidden-grid rule (``corner_cutting=False``, the paper's and MovingAI's): a diagonal step
    (dr, dc) from (r, c) needs both cells beside it, (r + dr, c) and (r, c + dc), to be free. With
    ``corner_cutting=True`` a diagonal step needs only a free target. Nothing here uses agv_aco.
    """
    h, w = len(blocked), len(blocked[0])

    def free(r: int, c: int) -> bool:
        return 0 <= r < h and 0 <= c < w and not blocked[r][c]

    assert free(*start) and free(*goal), "start and goal must be free cells"
    steps = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]
    best = {start: 0.0}
    queue = [(0.0, start)]
    while queue:
        d, (r, c) = heapq.heappop(queue)
        if (r, c) == goal:
            return d
        if d > best[(r, c)]:
            continue
        for dr, dc in steps:
            nr, nc = r + dr, c + dc
            if not free(nr, nc):
                continue
            diagonal = dr != 0 and dc != 0
            if diagonal and not corner_cutting and not (free(r + dr, c) and free(r, c + dc)):
                continue
            nd = d + (math.sqrt(2.0) if diagonal else 1.0)
            if nd < best.get((nr, nc), math.inf):
                best[(nr, nc)] = nd
                heapq.heappush(queue, (nd, (nr, nc)))
    return math.inf
