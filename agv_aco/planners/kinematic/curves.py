"""Shortest Dubins (forward only) and Reeds-Shepp (forward and reverse) paths between poses, and their sampling.

Both follow the classic constructions in the form OMPL uses (Shkel & Lumelsky's six Dubins words; Reeds and
Shepp's 48 words as the CSC, CCC, CCCC, CCSC and CCSCC families with time-flip and reflection), written
here for numba. A path is a word of up to five segments, each a type (:data:`LEFT`, :data:`STRAIGHT`,
:data:`RIGHT`, :data:`NOP`) and a signed length in units of the turning radius (negative: reversing).
"""

from __future__ import annotations

import math

import numba
import numpy as np

NOP, LEFT, STRAIGHT, RIGHT = 0, 1, 2, 3
TWO_PI = 2.0 * math.pi
ZERO = 10.0 * np.finfo(float).eps
#: the 18 Reeds-Shepp segment patterns (OMPL's table order)
RS_TYPES = np.array([
    [1, 3, 1, 0, 0], [3, 1, 3, 0, 0], [1, 3, 1, 3, 0], [3, 1, 3, 1, 0], [1, 3, 2, 1, 0], [3, 1, 2, 3, 0],
    [1, 2, 3, 1, 0], [3, 2, 1, 3, 0], [1, 3, 2, 3, 0], [3, 1, 2, 1, 0], [3, 2, 3, 1, 0], [1, 2, 1, 3, 0],
    [1, 2, 3, 0, 0], [3, 2, 1, 0, 0], [1, 2, 1, 0, 0], [3, 2, 3, 0, 0], [1, 3, 2, 1, 3], [3, 1, 2, 3, 1],
], dtype=np.int64)
#: the six Dubins words LSL, RSR, RSL, LSR, RLR, LRL
DUBINS_TYPES = np.array([[1, 2, 1], [3, 2, 3], [3, 2, 1], [1, 2, 3], [3, 1, 3], [1, 3, 1]], dtype=np.int64)


@numba.njit(cache=True, inline="always")
def _mod2pi_signed(x):
    """x wrapped to [-pi, pi] (the Reeds-Shepp construction's convention)."""
    v = np.fmod(x, TWO_PI)
    if v < -math.pi:
        v += TWO_PI
    elif v > math.pi:
        v -= TWO_PI
    return v


@numba.njit(cache=True, inline="always")
def _mod2pi(x):
    """x wrapped to [0, 2 pi)."""
    v = np.fmod(x, TWO_PI)
    if v < 0.0:
        v += TWO_PI
    return v


@numba.njit(cache=True, inline="always")
def _polar(x, y):
    return math.sqrt(x * x + y * y), math.atan2(y, x)


@numba.njit(cache=True, inline="always")
def _tau_omega(u, v, xi, eta, phi):
    delta = _mod2pi_signed(u - v)
    a = math.sin(u) - math.sin(delta)
    b = math.cos(u) - math.cos(delta) - 1.0
    t1 = math.atan2(eta * a - xi * b, xi * a + eta * b)
    t2 = 2.0 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3.0
    tau = _mod2pi_signed(t1 + math.pi) if t2 < 0 else _mod2pi_signed(t1)
    omega = _mod2pi_signed(tau - u + v - phi)
    return tau, omega


@numba.njit(cache=True)
def _lsl(x, y, phi):
    u, t = _polar(x - math.sin(phi), y - 1.0 + math.cos(phi))
    if t >= -ZERO:
        v = _mod2pi_signed(phi - t)
        if v >= -ZERO:
            return True, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _lsr(x, y, phi):
    u1, t1 = _polar(x + math.sin(phi), y - 1.0 - math.cos(phi))
    u1 = u1 * u1
    if u1 >= 4.0:
        u = math.sqrt(u1 - 4.0)
        theta = math.atan2(2.0, u)
        t = _mod2pi_signed(t1 + theta)
        v = _mod2pi_signed(t - phi)
        return t >= -ZERO and v >= -ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _lrl(x, y, phi):
    xi = x - math.sin(phi)
    eta = y - 1.0 + math.cos(phi)
    u1, theta = _polar(xi, eta)
    if u1 <= 4.0:
        u = -2.0 * math.asin(0.25 * u1)
        t = _mod2pi_signed(theta + 0.5 * u + math.pi)
        v = _mod2pi_signed(phi - t + u)
        return t >= -ZERO and u <= ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _lrlr_a(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = 0.25 * (2.0 + math.sqrt(xi * xi + eta * eta))
    if rho <= 1.0:
        u = math.acos(rho)
        t, v = _tau_omega(u, -u, xi, eta, phi)
        return t >= -ZERO and v <= ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _lrlr_b(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = (20.0 - xi * xi - eta * eta) / 16.0
    if 0.0 <= rho <= 1.0:
        u = -math.acos(rho)
        if u >= -0.5 * math.pi:
            t, v = _tau_omega(u, u, xi, eta, phi)
            return t >= -ZERO and v >= -ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _lrsl(x, y, phi):
    xi = x - math.sin(phi)
    eta = y - 1.0 + math.cos(phi)
    rho, theta = _polar(xi, eta)
    if rho >= 2.0:
        r = math.sqrt(rho * rho - 4.0)
        u = 2.0 - r
        t = _mod2pi_signed(theta + math.atan2(r, -2.0))
        v = _mod2pi_signed(phi - 0.5 * math.pi - t)
        return t >= -ZERO and u <= ZERO and v <= ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _lrsr(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho, theta = _polar(-eta, xi)
    if rho >= 2.0:
        t = theta
        u = 2.0 - rho
        v = _mod2pi_signed(t + 0.5 * math.pi - phi)
        return t >= -ZERO and u <= ZERO and v <= ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _lrslr(x, y, phi):
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho, theta = _polar(xi, eta)
    if rho >= 2.0:
        u = 4.0 - math.sqrt(rho * rho - 4.0)
        if u <= ZERO:
            t = _mod2pi_signed(math.atan2((4.0 - u) * xi - 2.0 * eta, -2.0 * xi + (u - 4.0) * eta))
            v = _mod2pi_signed(t - phi)
            return t >= -ZERO and v >= -ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@numba.njit(cache=True)
def _take(best, kind, segs, lengths, k, a, b, c, d, e):
    """Keep word ``k`` with segments (a..e) when its total is below ``best``; returns the new best."""
    total = abs(a) + abs(b) + abs(c) + abs(d) + abs(e)
    if total < best:
        kind[0] = k
        segs[0], segs[1], segs[2], segs[3], segs[4] = a, b, c, d, e
        return total
    return best


@numba.njit(cache=True)
def rs_word(x, y, phi):
    """The shortest Reeds-Shepp word to the pose (x, y, phi) from the origin, radius 1: (length, word index, 5 segments)."""
    kind = np.zeros(1, dtype=np.int64)
    segs = np.zeros(5)
    best = np.inf
    lengths = segs
    # CSC
    for flip in range(4):
        sx = -1.0 if flip == 1 or flip == 3 else 1.0
        sy = -1.0 if flip >= 2 else 1.0
        sp = sx * sy
        sg = -1.0 if flip == 1 or flip == 3 else 1.0  # time-flip negates the lengths
        ok, t, u, v = _lsl(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, 14 if flip < 2 else 15, sg * t, sg * u, sg * v, 0.0, 0.0)
        ok, t, u, v = _lsr(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, 12 if flip < 2 else 13, sg * t, sg * u, sg * v, 0.0, 0.0)
    # CCC, forwards then backwards
    xb = x * math.cos(phi) + y * math.sin(phi)
    yb = x * math.sin(phi) - y * math.cos(phi)
    for flip in range(4):
        sx = -1.0 if flip == 1 or flip == 3 else 1.0
        sy = -1.0 if flip >= 2 else 1.0
        sp = sx * sy
        sg = -1.0 if flip == 1 or flip == 3 else 1.0
        k = 0 if flip < 2 else 1
        ok, t, u, v = _lrl(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, k, sg * t, sg * u, sg * v, 0.0, 0.0)
        ok, t, u, v = _lrl(sx * xb, sy * yb, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, k, sg * v, sg * u, sg * t, 0.0, 0.0)
    # CCCC
    for flip in range(4):
        sx = -1.0 if flip == 1 or flip == 3 else 1.0
        sy = -1.0 if flip >= 2 else 1.0
        sp = sx * sy
        sg = -1.0 if flip == 1 or flip == 3 else 1.0
        k = 2 if flip < 2 else 3
        ok, t, u, v = _lrlr_a(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, k, sg * t, sg * u, -sg * u, sg * v, 0.0)
        ok, t, u, v = _lrlr_b(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, k, sg * t, sg * u, sg * u, sg * v, 0.0)
    # CCSC, forwards then backwards
    h = 0.5 * math.pi
    for flip in range(4):
        sx = -1.0 if flip == 1 or flip == 3 else 1.0
        sy = -1.0 if flip >= 2 else 1.0
        sp = sx * sy
        sg = -1.0 if flip == 1 or flip == 3 else 1.0
        ok, t, u, v = _lrsl(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, 4 if flip < 2 else 5, sg * t, -sg * h, sg * u, sg * v, 0.0)
        ok, t, u, v = _lrsr(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, 8 if flip < 2 else 9, sg * t, -sg * h, sg * u, sg * v, 0.0)
        ok, t, u, v = _lrsl(sx * xb, sy * yb, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, 6 if flip < 2 else 7, sg * v, sg * u, -sg * h, sg * t, 0.0)
        ok, t, u, v = _lrsr(sx * xb, sy * yb, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, 10 if flip < 2 else 11, sg * v, sg * u, -sg * h, sg * t, 0.0)
    # CCSCC
    for flip in range(4):
        sx = -1.0 if flip == 1 or flip == 3 else 1.0
        sy = -1.0 if flip >= 2 else 1.0
        sp = sx * sy
        sg = -1.0 if flip == 1 or flip == 3 else 1.0
        ok, t, u, v = _lrslr(sx * x, sy * y, sp * phi)
        if ok:
            best = _take(best, kind, segs, lengths, 16 if flip < 2 else 17, sg * t, -sg * h, sg * u, -sg * h, sg * v)
    return best, kind[0], segs


@numba.njit(cache=True)
def _relative(x0, y0, t0, x1, y1, t1, radius):
    dx, dy = x1 - x0, y1 - y0
    c, s = math.cos(t0), math.sin(t0)
    return (c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, t1 - t0


@numba.njit(cache=True)
def reeds_shepp(x0, y0, t0, x1, y1, t1, radius):
    """Shortest Reeds-Shepp path between two poses: (length in m, (5,) segment types, (5,) signed lengths in radii)."""
    x, y, phi = _relative(x0, y0, t0, x1, y1, t1, radius)
    total, k, segs = rs_word(x, y, phi)
    return total * radius, RS_TYPES[k].copy(), segs


@numba.njit(cache=True)
def reeds_shepp_length(x0, y0, t0, x1, y1, t1, radius):
    """Length (m) of the shortest Reeds-Shepp path."""
    x, y, phi = _relative(x0, y0, t0, x1, y1, t1, radius)
    return rs_word(x, y, phi)[0] * radius


@numba.njit(cache=True)
def dubins(x0, y0, t0, x1, y1, t1, radius):
    """Shortest Dubins path: (length in m, (3,) segment types, (3,) lengths in radii, all forward)."""
    dx, dy = x1 - x0, y1 - y0
    d = math.sqrt(dx * dx + dy * dy) / radius
    th = math.atan2(dy, dx) if d > 0 else 0.0
    a = _mod2pi(t0 - th)
    b = _mod2pi(t1 - th)
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    cab = math.cos(a - b)
    best = np.inf
    word = 0
    out = np.zeros(3)
    if d < 1e-10 and abs(_mod2pi_signed(a - b)) < 1e-10:
        return 0.0, DUBINS_TYPES[0].copy(), out
    for k in range(6):
        ok = False
        t = p = q = 0.0
        if k == 0:  # LSL
            tmp = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
            if tmp >= 0.0:
                theta = math.atan2(cb - ca, d + sa - sb)
                t, p, q, ok = _mod2pi(-a + theta), math.sqrt(tmp), _mod2pi(b - theta), True
        elif k == 1:  # RSR
            tmp = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
            if tmp >= 0.0:
                theta = math.atan2(ca - cb, d - sa + sb)
                t, p, q, ok = _mod2pi(a - theta), math.sqrt(tmp), _mod2pi(-b + theta), True
        elif k == 2:  # RSL
            tmp = d * d - 2.0 + 2.0 * cab - 2.0 * d * (sa + sb)
            if tmp >= 0.0:
                p = math.sqrt(tmp)
                theta = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
                t, q, ok = _mod2pi(a - theta), _mod2pi(b - theta), True
        elif k == 3:  # LSR
            tmp = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
            if tmp >= 0.0:
                p = math.sqrt(tmp)
                theta = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
                t, q, ok = _mod2pi(-a + theta), _mod2pi(-b + theta), True
        elif k == 4:  # RLR
            tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
            if abs(tmp) <= 1.0:
                p = _mod2pi(TWO_PI - math.acos(tmp))
                theta = math.atan2(ca - cb, d - sa + sb)
                t = _mod2pi(a - theta + 0.5 * p)
                q = _mod2pi(a - b - t + p)
                ok = True
        else:  # LRL
            tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
            if abs(tmp) <= 1.0:
                p = _mod2pi(TWO_PI - math.acos(tmp))
                theta = math.atan2(-ca + cb, d + sa - sb)
                t = _mod2pi(-a + theta + 0.5 * p)
                q = _mod2pi(b - a - t + p)
                ok = True
        if ok and t + p + q < best:
            best = t + p + q
            word = k
            out[0], out[1], out[2] = t, p, q
    return best * radius, DUBINS_TYPES[word].copy(), out


@numba.njit(cache=True)
def dubins_length(x0, y0, t0, x1, y1, t1, radius):
    """Length (m) of the shortest Dubins path."""
    return dubins(x0, y0, t0, x1, y1, t1, radius)[0]


@numba.njit(cache=True)
def sample_word(x, y, th, types, lengths, radius, step):
    """Poses every ``step`` m (and at each segment's end) along a word from (x, y, th): (N, 3) poses and (N,) +1/-1
    directions (the first pose is the start)."""
    total = 0.0
    for i in range(types.shape[0]):
        if types[i] != NOP:
            total += abs(lengths[i]) * radius
    n_max = int(total / step) + 2 + types.shape[0]
    out = np.empty((n_max, 3))
    dirs = np.empty(n_max, dtype=np.int64)
    out[0, 0], out[0, 1], out[0, 2] = x, y, th
    dirs[0] = 1
    n = 1
    for i in range(types.shape[0]):
        kind = types[i]
        if kind == NOP or lengths[i] == 0.0:
            continue
        seg = lengths[i]
        sgn = 1 if seg > 0 else -1
        m = max(1, int(math.ceil(abs(seg) * radius / step)))
        for j in range(1, m + 1):
            s = seg * j / m
            if kind == LEFT:
                px = x + radius * (math.sin(th + s) - math.sin(th))
                py = y + radius * (-math.cos(th + s) + math.cos(th))
                pt = th + s
            elif kind == RIGHT:
                px = x + radius * (-math.sin(th - s) + math.sin(th))
                py = y + radius * (math.cos(th - s) - math.cos(th))
                pt = th - s
            else:
                px = x + radius * s * math.cos(th)
                py = y + radius * s * math.sin(th)
                pt = th
            out[n, 0], out[n, 1], out[n, 2] = px, py, pt
            dirs[n] = sgn
            n += 1
        x, y, th = out[n - 1, 0], out[n - 1, 1], out[n - 1, 2]
    if n > 1:
        dirs[0] = dirs[1]
    return out[:n], dirs[:n]
