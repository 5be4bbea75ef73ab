"""Compiled loops for the hottest exact queries, used when numba is installed (``sweeper-env[fast]``).

The loops do the arithmetic of the numpy versions in :mod:`sweeper_env.geometry` and
:mod:`sweeper_env.world`, which stay the reference (tests hold the two equal) and the fallback. numpy pays
a few microseconds per call and builds (items x obstacles x edges) temporaries; a loop pays for the edges
near each item only. Measured on this 2-core machine: a swept clearance check 128 us -> 2 us, a lidar of
32 rays 45 us -> 1 us (``benchmarks/env_speed.py``). ``SWEEPER_ENV_NUMBA=0`` turns them off.

The loops are compiled on first use and the machine code is cached on disk (numba's ``cache=True``, in
``__pycache__`` or ``NUMBA_CACHE_DIR``), so only the first process after an install pays for it.
"""

from __future__ import annotations

import math
import os


try:
    import numba
except ImportError:  # the numpy versions serve
    numba = None

#: Whether the compiled loops are used: numba is installed and ``SWEEPER_ENV_NUMBA`` is not ``0``.
AVAILABLE = numba is not None and os.environ.get("SWEEPER_ENV_NUMBA", "1") != "0"


def _lidar_one(xi, yi, dx, dy, max_range, sax, say, ssx, ssy, lox, hix, loy, hiy, is_wall, outside, dcx, dcy, dr, out):
    """Ranges (out, R) of one robot's rays (dx, dy: R unit directions) from (xi, yi) against edges and discs."""
    n_rays = dx.shape[0]
    for r in range(n_rays):
        out[r] = max_range
    for e in range(sax.shape[0]):
        if lox[e] > xi + max_range or hix[e] < xi - max_range or loy[e] > yi + max_range or hiy[e] < yi - max_range:
            continue
        ax = sax[e] - xi
        ay = say[e] - yi
        if outside and not is_wall[e] and not (ssx[e] * ay - ssy[e] * ax > 0):
            continue  # an edge facing away: a ray from outside meets the polygon's near side first
        for r in range(n_rays):
            den = dx[r] * ssy[e] - dy[r] * ssx[e]
            if den == 0.0:
                continue
            inv = 1.0 / den
            t = (ax * ssy[e] - ay * ssx[e]) * inv
            s = (ax * dy[r] - ay * dx[r]) * inv
            if t >= 0 and s >= 0 and s <= 1 and t < out[r]:
                out[r] = t
    for d in range(dcx.shape[0]):
        ox = dcx[d] - xi
        oy = dcy[d] - yi
        for r in range(n_rays):
            proj = dx[r] * ox + dy[r] * oy
            disc = proj * proj - (ox * ox + oy * oy - dr[d] * dr[d])
            if disc < 0:
                continue
            root = math.sqrt(disc)
            near = proj - root if proj - root >= 0 else proj + root
            if near >= 0 and near < out[r]:
                out[r] = near


def _lidar(x, y, dx, dy, max_range, sax, say, ssx, ssy, lox, hix, loy, hiy, is_wall, outside, dcx, dcy, dr, out):
    """Ranges (out, N x R) of rays (dx, dy: N x R unit directions) from (x, y) against edges and discs."""
    for i in range(x.shape[0]):
        _lidar_one(x[i], y[i], dx[i], dy[i], max_range, sax, say, ssx, ssy, lox, hix, loy, hiy, is_wall, outside[i],
                   dcx, dcy, dr, out[i])


def _point_signed_clearance(px, py, sx, sy, ex, ey, first, count, dcx, dcy, dr, far):
    """Distance from (px, py) to the nearest obstacle, negative inside one, at most ``far``."""
    best = far
    for o in range(first.shape[0]):
        if count[o] == 0:
            continue
        dist = math.inf
        inside = True
        for e in range(first[o], first[o] + count[o]):
            abx, aby = ex[e] - sx[e], ey[e] - sy[e]
            apx, apy = px - sx[e], py - sy[e]
            denom = abx * abx + aby * aby
            t = (apx * abx + apy * aby) / denom if denom > 0 else 0.0
            t = min(max(t, 0.0), 1.0)
            qx, qy = apx - t * abx, apy - t * aby
            dist = min(dist, math.sqrt(qx * qx + qy * qy))
            if abx * apy - aby * apx <= 0:
                inside = False
        best = min(best, -dist if inside else dist)
    for d in range(dcx.shape[0]):
        best = min(best, math.hypot(px - dcx[d], py - dcy[d]) - dr[d])
    return best


def _signed_clearance(px, py, sx, sy, ex, ey, first, count, dcx, dcy, dr, far, out):
    for i in range(px.shape[0]):
        out[i] = _point_signed_clearance(px[i], py[i], sx, sy, ex, ey, first, count, dcx, dcy, dr, far)


def _point_segment_dist2(px, py, ax, ay, ux, uy, iu):
    t = ((px - ax) * ux + (py - ay) * uy) * iu
    t = min(max(t, 0.0), 1.0)
    ex = px - ax - t * ux
    ey = py - ay - t * uy
    return ex * ex + ey * ey


def _segment_pair_distance(ax, ay, bx, by, cx, cy, ex, ey):
    ux, uy, vx, vy = bx - ax, by - ay, ex - cx, ey - cy
    lu, lv = ux * ux + uy * uy, vx * vx + vy * vy
    iu = 1.0 / lu if lu > 0 else 0.0
    iv = 1.0 / lv if lv > 0 else 0.0
    o1 = ux * (cy - ay) - uy * (cx - ax)
    o2 = ux * (ey - ay) - uy * (ex - ax)
    o3 = vx * (ay - cy) - vy * (ax - cx)
    o4 = vx * (by - cy) - vy * (bx - cx)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return 0.0
    d2 = min(min(_point_segment_dist2(ax, ay, cx, cy, vx, vy, iv), _point_segment_dist2(bx, by, cx, cy, vx, vy, iv)),
             min(_point_segment_dist2(cx, cy, ax, ay, ux, uy, iu), _point_segment_dist2(ex, ey, ax, ay, ux, uy, iu)))
    return math.sqrt(d2)


def _on_arc(x, y, cx, cy, a0, direction, span):
    return ((math.atan2(y - cy, x - cx) - a0) * direction) % (2 * math.pi) <= span


def _arc_pair_distance(cx, cy, r, a0, sw, ax, ay, bx, by):
    direction = 1.0 if sw >= 0 else -1.0
    span = abs(sw) + 1e-12
    e0x, e0y = cx + r * math.cos(a0), cy + r * math.sin(a0)
    e1x, e1y = cx + r * math.cos(a0 + sw), cy + r * math.sin(a0 + sw)
    ux, uy = bx - ax, by - ay
    lu = ux * ux + uy * uy
    iu = 1.0 / lu if lu > 0 else 0.0
    best = math.sqrt(min(_point_segment_dist2(e0x, e0y, ax, ay, ux, uy, iu), _point_segment_dist2(e1x, e1y, ax, ay, ux, uy, iu)))
    for k in range(2):
        px = ax if k == 0 else bx
        py = ay if k == 0 else by
        ends = math.sqrt(min((px - e0x) ** 2 + (py - e0y) ** 2, (px - e1x) ** 2 + (py - e1y) ** 2))
        if _on_arc(px, py, cx, cy, a0, direction, span):
            ends = min(abs(math.hypot(px - cx, py - cy) - r), ends)
        best = min(best, ends)
    t = ((cx - ax) * ux + (cy - ay) * uy) * iu
    fx, fy = ax + t * ux, ay + t * uy
    h = math.hypot(fx - cx, fy - cy)
    if t >= 0 and t <= 1 and h > 0 and _on_arc(fx, fy, cx, cy, a0, direction, span):
        best = min(best, abs(h - r))
    if h <= r and lu > 0:
        half = math.sqrt(max(r * r - h * h, 0.0) * iu)
        for tt in (t - half, t + half):
            if tt >= 0 and tt <= 1 and _on_arc(ax + tt * ux, ay + tt * uy, cx, cy, a0, direction, span):
                best = 0.0
    return best


def _point_arc_distance(px, py, cx, cy, r, a0, sw):
    direction = 1.0 if sw >= 0 else -1.0
    e0x, e0y = cx + r * math.cos(a0), cy + r * math.sin(a0)
    e1x, e1y = cx + r * math.cos(a0 + sw), cy + r * math.sin(a0 + sw)
    ends = min(math.hypot(px - e0x, py - e0y), math.hypot(px - e1x, py - e1y))
    if _on_arc(px, py, cx, cy, a0, direction, abs(sw) + 1e-12):
        return min(abs(math.hypot(px - cx, py - cy) - r), ends)
    return ends


def _inside(px, py, first, count, sx, sy, ex, ey):
    for e in range(first, first + count):
        if (ex[e] - sx[e]) * (py - sy[e]) - (ey[e] - sy[e]) * (px - sx[e]) <= 0:
            return False
    return count > 0


def _item_clearance(kind, q0, q1, q2, q3, q4, cutoff, lox, loy, hix, hiy, first, count, sx, sy, ex, ey, dfirst,
                    dcount, dcx, dcy, dr):
    """The distance from one item (kind 0: the segment (q0, q1)-(q2, q3); 1: the arc of centre (q0, q1),
    radius q2, start angle q3 and sweep q4) to the nearest obstacle whose box comes within ``cutoff`` of the
    item's box (inf if none)."""
    if kind == 0:
        ilx, ihx, ily, ihy = min(q0, q2), max(q0, q2), min(q1, q3), max(q1, q3)
        px, py = q0, q1
    else:
        ilx, ihx, ily, ihy = q0 - q2, q0 + q2, q1 - q2, q1 + q2
        px, py = q0 + q2 * math.cos(q3), q1 + q2 * math.sin(q3)
    best = math.inf
    for o in range(first.shape[0]):
        if ilx > hix[o] + cutoff or ihx < lox[o] - cutoff or ily > hiy[o] + cutoff or ihy < loy[o] - cutoff:
            continue
        for e in range(first[o], first[o] + count[o]):
            if kind == 0:
                d = _segment_pair_distance(q0, q1, q2, q3, sx[e], sy[e], ex[e], ey[e])
            else:
                d = _arc_pair_distance(q0, q1, q2, q3, q4, sx[e], sy[e], ex[e], ey[e])
            best = min(best, d)
        if _inside(px, py, first[o], count[o], sx, sy, ex, ey):
            best = 0.0  # wholly inside a polygon: no edge is crossed
        for k in range(dfirst[o], dfirst[o] + dcount[o]):
            if kind == 0:
                ux, uy = q2 - q0, q3 - q1
                lu = ux * ux + uy * uy
                d = math.sqrt(_point_segment_dist2(dcx[k], dcy[k], q0, q1, ux, uy, 1.0 / lu if lu > 0 else 0.0))
            else:
                d = _point_arc_distance(dcx[k], dcy[k], q0, q1, q2, q3, q4)
            best = min(best, max(d - dr[k], 0.0))
    return best


def _segment_clear(ax, ay, bx, by, cutoff, limit, lox, loy, hix, hiy, first, count, sx, sy, ex, ey, dfirst, dcount, dcx,
                   dcy, dr):
    """Whether the segment (ax, ay)-(bx, by) keeps ``limit`` (<= ``cutoff``) from every obstacle:
    ``_item_clearance(0, ...) >= limit`` for the same cutoff, the same answer, sooner. It stops at the first
    distance below the limit, and skips an obstacle whose bounding circle lies beyond the cutoff from the
    segment (each of its distances would be more than the cutoff)."""
    ilx, ihx, ily, ihy = min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)
    ux, uy = bx - ax, by - ay
    lu = ux * ux + uy * uy
    iu = 1.0 / lu if lu > 0 else 0.0
    for o in range(first.shape[0]):
        if ilx > hix[o] + cutoff or ihx < lox[o] - cutoff or ily > hiy[o] + cutoff or ihy < loy[o] - cutoff:
            continue
        half = 0.5 * math.hypot(hix[o] - lox[o], hiy[o] - loy[o])
        far = half + cutoff + 1e-6 * (1.0 + half + cutoff)
        if _point_segment_dist2(0.5 * (lox[o] + hix[o]), 0.5 * (loy[o] + hiy[o]), ax, ay, ux, uy, iu) > far * far:
            continue
        for e in range(first[o], first[o] + count[o]):
            # an edge whose bounding circle lies beyond the cutoff is farther than the cutoff
            mx, my, h = 0.5 * (sx[e] + ex[e]), 0.5 * (sy[e] + ey[e]), 0.5 * math.hypot(ex[e] - sx[e], ey[e] - sy[e])
            reach = h + cutoff + 1e-6 * (1.0 + h + cutoff)
            if _point_segment_dist2(mx, my, ax, ay, ux, uy, iu) > reach * reach:
                continue
            if not _segment_pair_distance(ax, ay, bx, by, sx[e], sy[e], ex[e], ey[e]) >= limit:
                return False
        if _inside(ax, ay, first[o], count[o], sx, sy, ex, ey) and not 0.0 >= limit:
            return False
        for k in range(dfirst[o], dfirst[o] + dcount[o]):
            d = math.sqrt(_point_segment_dist2(dcx[k], dcy[k], ax, ay, ux, uy, iu))
            if not max(d - dr[k], 0.0) >= limit:
                return False
    return True


def _clearance(kind, q, cutoff, lox, loy, hix, hiy, first, count, sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr, out):
    """Per item (kind 0: segments q = (ax, ay, bx, by); 1: arcs q = (cx, cy, r, a0, sweep)), the distance to
    the nearest obstacle whose box comes within ``cutoff`` of the item's box (inf if none)."""
    for i in range(q.shape[0]):
        q4 = q[i, 4] if kind == 1 else 0.0
        out[i] = _item_clearance(kind, q[i, 0], q[i, 1], q[i, 2], q[i, 3], q4, cutoff, lox, loy, hix, hiy, first, count,
                                 sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr)


if AVAILABLE:
    _jit = numba.njit(cache=True)
    _point_segment_dist2, _segment_pair_distance, _on_arc = _jit(_point_segment_dist2), _jit(_segment_pair_distance), _jit(_on_arc)
    _arc_pair_distance, _point_arc_distance, _inside = _jit(_arc_pair_distance), _jit(_point_arc_distance), _jit(_inside)
    _point_signed_clearance, _item_clearance = _jit(_point_signed_clearance), _jit(_item_clearance)
    _segment_clear = _jit(_segment_clear)
    _lidar_one = _jit(_lidar_one)
    lidar = _jit(_lidar)
    signed_clearance = _jit(_signed_clearance)
    clearance = _jit(_clearance)
else:
    lidar = signed_clearance = clearance = None
#: One item's exact clearance, one point's signed clearance and one robot's lidar, for other compiled loops.
item_clearance, point_signed_clearance, lidar_one = _item_clearance, _point_signed_clearance, _lidar_one
#: Whether one segment keeps a clearance (``item_clearance(0, ...) >= limit``, stopping at the first breach).
segment_clear = _segment_clear
