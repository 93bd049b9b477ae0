"""A footprint-checked smoother: replace runs of primitives by one Dubins or Reeds-Shepp curve where that is shorter.

From each node it tries the farthest later nodes first (the last, then halving the gap, at most
:data:`TRIES` of them); a curve is taken when its length is below the run it replaces and every sample
is clear with the planner's own check margin, so the result keeps the vehicle's turning radius (and its
direction changes, with Reeds-Shepp) and the footprint's margin.
"""

from __future__ import annotations

import numpy as np

from agv_aco.planners.kinematic.collision import CollisionMap
from agv_aco.planners.kinematic.curves import sample_word
from agv_aco.planners.kinematic.search import curve_clear, curve_word

TRIES = 8


def smooth(cm: CollisionMap, v, nodes: list, segments: list, analytic: int, rmin: float, step: float,
           rotate_cost: float = 0.0) -> tuple[list, list]:
    """Shortened (nodes, segments); every new segment is a clear curve of radius ``rmin``."""
    n = len(nodes)
    if n < 3:
        return nodes, segments
    starts = np.array(nodes[:-1], dtype=float)
    counts = np.array([len(s[0]) for s in segments])
    pts = np.vstack([s[0] for s in segments])
    prev = np.vstack([np.vstack((starts[i:i + 1], s[0][:-1])) for i, s in enumerate(segments)])
    each = np.hypot(pts[:, 0] - prev[:, 0], pts[:, 1] - prev[:, 1]) + rotate_cost * np.abs(pts[:, 2] - prev[:, 2])
    seg_cost = np.add.reduceat(each, np.concatenate(([0], np.cumsum(counts)[:-1])))
    prefix = np.concatenate(([0.0], np.cumsum(seg_cost)))
    out_nodes = [nodes[0]]
    out_segs = []
    i = 0
    while i < n - 1:
        taken = False
        gap = n - 1 - i
        tries = 0
        while gap >= 2 and tries < TRIES:
            j = i + gap
            x, y, t = nodes[i]
            gx, gy, gt = nodes[j]
            length, types, segs = curve_word(analytic, x, y, t, gx, gy, gt, rmin)
            if length < prefix[j] - prefix[i] - 1e-9:
                pts, dirs = sample_word(x, y, t, types, segs, rmin, step)
                if curve_clear(cm.up, cm.lower, cm.upper, cm.cell_size, pts, v.a, v.b, v.circum, v.margin):
                    pts = pts[1:].copy()
                    pts[-1] = (gx, gy, gt)
                    out_segs.append((pts, dirs[1:]))
                    out_nodes.append(nodes[j])
                    i = j
                    taken = True
                    break
            gap = gap // 2 if gap > 3 else gap - 1
            tries += 1
        if not taken:
            out_segs.append(segments[i])
            out_nodes.append(nodes[i + 1])
            i += 1
    return out_nodes, out_segs
