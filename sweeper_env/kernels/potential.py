"""The compiled loops of a goal potential's grid values (numba): the loop form of the array passes in
:func:`sweeper_env.planner.potential.grid_values_numpy`, which stays the reference (``tests/test_potential.py``
holds the two equal, bit for bit).

A grid value is the best of three routes from the grid point: onto a clearance circle, round it to its next
node and through the tangent graph (:func:`_routes`); onto a circle and off it again onto the goal before
reaching a node (:func:`_routes` flags the arcs it cannot trust, the caller checks them, :func:`_finish`
takes them); and the straight segment to the goal (:func:`_finish`, one exact clearance check where it is
the shortest). Each function does the arithmetic of the numpy passes in the same order.
"""

from __future__ import annotations

import math

from sweeper_env import kernels

TWO_PI = 2.0 * math.pi
#: The pick codes beside a candidate's index (sweeper_env.planner.potential.PICK_GOAL / PICK_NONE).
PICK_GOAL, PICK_NONE = -1, -2


def _bisect(a, v, right):
    """``np.searchsorted(a, v, side="right" if right else "left")`` for one value (numba's builds an array)."""
    lo, hi = 0, a.shape[0]
    if v != v:  # NaN sorts last
        return hi
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v or (right and a[mid] == v):
            lo = mid + 1
        else:
            hi = mid
    return lo


def _routes(at, owner, n_static, node, line, key, to_next, arc_ok, radius, to_goal, leg_key, leg_line, via, pick, one,
            between):
    """Per pair n (grid point at table row ``at[n]``, goal ``owner[n]``): the best route through the graph
    (``via``, and the departure ``pick`` it leaves on), and per candidate j the one-circle route's sweep
    (``between``) and whether it exists (``one``: 1 legal, 2 to be checked by the caller, 0 none). Returns how
    many are to be checked."""
    unsure = 0
    n_cand = radius.shape[0]
    for n in range(at.shape[0]):
        a, o = at[n], owner[n]
        best, arg = math.inf, 0
        if n_static > 0:
            for j in range(n_cand):
                cost = line[a, j] + radius[j] * to_next[a, j] if arc_ok[a, j] else math.inf
                t = cost + to_goal[o, node[a, j]]
                if j == 0 or t < best:
                    best, arg = t, j
        via[n], pick[n] = best, arg
        for j in range(n_cand):
            b = (leg_key[o, j] - key[a, j]) % TWO_PI
            between[n, j] = b
            ok = math.isfinite(line[a, j]) and math.isfinite(leg_line[o, j]) and b <= to_next[a, j] + 1e-12
            if ok and not arc_ok[a, j]:
                one[n, j] = 2
                unsure += 1
            else:
                one[n, j] = 1 if ok else 0
    return unsure


def _finish(at, owner, point, line, legal, radius, leg_line, goal, ox, oy, spacing, ny, clearance, tol, one, between,
            via, pick, lox, loy, hix, hiy, first, count, sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr, value):
    """The grid values (``value``) and picks of the pairs of :func:`_routes`, the one-circle routes (``one`` now
    1 or 0) and the direct segment taken in."""
    n_cand = radius.shape[0]
    for n in range(at.shape[0]):
        a, o = at[n], owner[n]
        v, arg = via[n], pick[n]
        if n_cand > 0:
            best, best_j = math.inf, 0
            for j in range(n_cand):
                length = line[a, j] + radius[j] * between[n, j] + leg_line[o, j] if one[n, j] == 1 else math.inf
                if j == 0 or length < best:
                    best, best_j = length, j
            if best < v:
                v, arg = best, best_j
        else:
            arg = PICK_GOAL
        i, k = point[n] // ny, point[n] % ny
        px, py = ox + spacing * i, oy + spacing * k
        gx, gy = goal[o, 0], goal[o, 1]
        if legal[a]:
            direct = math.hypot(gx - px, gy - py)
            if direct < v and kernels.segment_clear(px, py, gx, gy, clearance, clearance - tol, lox, loy, hix, hiy, first, count,
                                                    sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr):
                v, arg = direct, PICK_GOAL
        else:
            v = math.inf
        if not v < math.inf:
            arg = PICK_NONE
        value[n], pick[n] = v, arg


def _missing_blocks(i, j, rows, matrix, nx, ny, reach, point, owner, live):
    """The grid points of each cell's block (:func:`sweeper_env.planner.potential.block_indices`) that row
    ``rows[n]`` of ``matrix`` has no value for (NaN), as :func:`numpy.nonzero` lists them: ``point``, with the
    index into ``live`` (the cells with any) of its cell in ``owner``. Returns (points, live cells)."""
    count = n_live = 0
    for n in range(i.shape[0]):
        first = True
        for a in range(i[n] + 1 - reach, i[n] + reach + 1):
            if a < 0 or a >= nx:
                continue
            for b in range(j[n] + 1 - reach, j[n] + reach + 1):
                if b < 0 or b >= ny:
                    continue
                k = a * ny + b
                if matrix[rows[n], k] != matrix[rows[n], k]:
                    if first:
                        live[n_live] = n
                        n_live += 1
                        first = False
                    point[count] = k
                    owner[count] = n_live - 1
                    count += 1
    return count, n_live


if kernels.AVAILABLE:
    _jit = kernels.numba.njit(cache=True)
    routes, finish, missing_blocks = _jit(_routes), _jit(_finish), _jit(_missing_blocks)
else:
    routes = finish = missing_blocks = None


def _last_legs(goals, cx, cy, cr, cdir, group_start, group_end, sorted_key, nkey, order, next_ok, x0, y0, x1, y1,
               clearance, tol, lox, loy, hix, hiy, first, count, sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr,
               node, sweep, angles, key, line, ok, check):
    """Per goal g and candidate (circle, direction) j: the last leg off the circle onto the goal
    (:func:`sweeper_env.planner.potential._last_legs_numpy`'s first pass): the node it leaves (``node``), the
    sweep from that node to its tangent point, the tangent point's angle on the circle (``angles``) and travel
    angle (``key``), the leg's length ``line`` (inf where illegal) and ``ok``; ``check`` flags the legs whose arc from the node the caller must check. Returns how
    many are flagged."""
    flagged = 0
    n_sorted = sorted_key.shape[0]
    top = max(n_sorted - 1, 0)
    for g in range(goals.shape[0]):
        gx, gy = goals[g, 0], goals[g, 1]
        for j in range(cx.shape[0]):
            # geometry.bitangents(centre j, radius j, direction j, goal, 0, 1): its tangent point on circle j
            d1, r1 = cdir[j], cr[j]
            dx, dy = gx - cx[j], gy - cy[j]
            dist = math.hypot(dx, dy)
            k = 0.0 - d1 * r1  # d2 r2 - d1 r1 with the goal's d2 = 1, r2 = 0 (so a zero stays +0.0)
            safe = dist if dist > 0 else 1.0
            a = k / safe
            good = abs(a) <= 1.0 + 1e-12 and dist > 0
            a = min(max(a, -1.0), 1.0)
            b = math.sqrt(1.0 - a * a)
            ex_, ey_ = dx / safe, dy / safe
            nx, ny = a * ex_ + b * -ey_, a * ey_ + b * ex_
            tx, ty = cx[j] - (d1 * r1) * nx, cy[j] - (d1 * r1) * ny
            good = good and b * dist > 1e-12
            angle = math.atan2(ty - cy[j], tx - cx[j])
            # NodeDistances.landing(..., forward=False): the static node before the tangent point
            grp = (j // 2) * 2 + (1 if d1 < 0 else 0)
            kk = (angle * d1) % TWO_PI
            gs, ge = group_start[grp], group_end[grp]
            has = ge > gs and n_sorted > 0
            s = 0.0
            at = 0
            trusted = False
            if n_sorted > 0:
                pos = _bisect(sorted_key, grp * 10.0 + kk, True)
                pos = (ge if pos <= gs else pos) - 1
                at = min(max(pos, 0), top)
                s = (kk - nkey[at]) % TWO_PI
                trusted = next_ok[at]
            node[g, j] = order[at] if order.shape[0] else at
            sweep[g, j] = s
            good = good and x0 - 1e-9 <= tx <= x1 + 1e-9 and y0 - 1e-9 <= ty <= y1 + 1e-9
            if good:
                good = kernels.segment_clear(tx, ty, gx, gy, clearance, clearance - tol, lox, loy, hix, hiy, first, count, sx, sy,
                                             ex, ey, dfirst, dcount, dcx, dcy, dr)
            angles[g, j], key[g, j] = angle, kk
            line[g, j] = math.hypot(gx - tx, gy - ty) if good else math.inf
            good = good and has
            ok[g, j] = good
            check[g, j] = good and not trusted
            flagged += check[g, j]
    return flagged


def _to_goal(distance, node, sweep, line, ok, radius, out):
    """Per goal g, every static node's shortest distance to it: the best over its legal last legs of the
    node distance to the leg's node plus the leg (:meth:`~sweeper_env.planner.potential.NodeDistances.to_goal`
    on the all-pairs table)."""
    for g in range(ok.shape[0]):
        for i in range(out.shape[1]):
            out[g, i] = math.inf
        for j in range(ok.shape[1]):
            if not ok[g, j]:
                continue
            last = sweep[g, j] * radius[j] + line[g, j]
            m = node[g, j]
            for i in range(out.shape[1]):
                t = distance[i, m] + last
                if t < out[g, i]:
                    out[g, i] = t


def _landing(sorted_key, nkey, group_start, group_end, grp, kk, forward):
    """NodeDistances.landing for one tangent point of travel angle ``kk`` on group ``grp``: (sorted position of
    the static node reached, sweep to it, position of the node before it); -1 where the group has none."""
    gs, ge = group_start[grp], group_end[grp]
    if ge <= gs:
        return -1, 0.0, -1
    top = sorted_key.shape[0] - 1
    if forward:
        pos = _bisect(sorted_key, grp * 10.0 + kk, False)
        pos = gs if pos >= ge else pos
        prev = ge - 1 if pos == gs else pos - 1
        at = min(max(pos, 0), top)
        return at, (nkey[at] - kk) % TWO_PI, min(max(prev, 0), top)
    pos = _bisect(sorted_key, grp * 10.0 + kk, True)
    pos = (ge if pos <= gs else pos) - 1
    at = min(max(pos, 0), top)
    return at, (kk - nkey[at]) % TWO_PI, at


def _arc_inside(cx, cy, r, a0, sw, x0, y0, x1, y1, tol):
    """geometry.arc_bounds_ok for one arc (centre, radius, start angle, signed sweep)."""
    for k in range(2):
        a = a0 if k == 0 else a0 + sw
        px, py = cx + r * math.cos(a), cy + r * math.sin(a)
        if not (px >= x0 - tol and px <= x1 + tol and py >= y0 - tol and py <= y1 + tol):
            return False
    direction = 1.0 if sw >= 0 else -1.0
    for k in range(4):
        angle = k * (math.pi / 2) if k < 3 else 1.5 * math.pi
        covered = ((angle - a0) * direction) % TWO_PI <= abs(sw) + 1e-12
        extreme = (cx + r if k == 0 else cy + r if k == 1 else cx - r if k == 2 else cy - r)
        over = extreme - x1 if k == 0 else extreme - y1 if k == 1 else x0 - extreme if k == 2 else y0 - extreme
        if covered and not over <= tol:
            return False
    return True


def _reaches(scx, scy, sr, sdir, sangle, cx, cy, cr, cone_start, cone_width, group_start, group_end, sorted_key, nkey,
             order, next_ok, to_goal, apart, x0, y0, x1, y1, clearance, tol, lox, loy, hix, hiy, first, count, sx, sy, ex,
             ey, dfirst, dcount, dcx, dcy, dr):
    """:func:`sweeper_env.planner.potential.reaches_from` as one loop that stops at the first sure path: per start
    circle i (centre, radius, direction, the pose's angle on it) and clearance circle c either way round, the
    tangent of ``graph.bitangents`` (with the normal-cone test of ``TangentGraph._tangents``), its landing, the
    tangent's and the start arc's exact checks."""
    if order.shape[0] == 0:
        return False
    for i in range(scx.shape[0]):
        d1, r1 = sdir[i], sr[i]
        for c in range(cx.shape[0]):
            for q in range(2):
                d2, r2 = (1.0 if q == 0 else -1.0), cr[c]
                dx, dy = cx[c] - scx[i], cy[c] - scy[i]
                dist = math.hypot(dx, dy)
                k = d2 * r2 - d1 * r1
                safe = dist if dist > 0 else 1.0
                a = k / safe
                if not (abs(a) <= 1.0 + 1e-12 and dist > 0):
                    continue
                a = min(max(a, -1.0), 1.0)
                b = math.sqrt(1.0 - a * a)
                if not b * dist > 1e-12:
                    continue
                ex_, ey_ = dx / safe, dy / safe
                nx, ny = a * ex_ + b * -ey_, a * ey_ + b * ex_
                t1x, t1y = scx[i] - (d1 * r1) * nx, scy[i] - (d1 * r1) * ny
                t2x, t2y = cx[c] - (d2 * r2) * nx, cy[c] - (d2 * r2) * ny
                arrival = math.atan2(t2y - cy[c], t2x - cx[c])
                off = (arrival - cone_start[c]) % TWO_PI
                if not (off <= cone_width[c] + 1e-9 or off >= TWO_PI - 1e-9):
                    continue
                grp = c * 2 + (1 if d2 < 0 else 0)
                kk = (arrival * d2) % TWO_PI
                at, ahead, prev = _landing(sorted_key, nkey, group_start, group_end, grp, kk, True)
                if at < 0 or not next_ok[prev] or not ahead > apart:
                    continue
                _, behind, _ = _landing(sorted_key, nkey, group_start, group_end, grp, kk, False)
                if not behind > apart or not to_goal[order[at]] < math.inf:
                    continue
                if not (x0 - 1e-9 <= t1x <= x1 + 1e-9 and y0 - 1e-9 <= t1y <= y1 + 1e-9 and x0 - 1e-9 <= t2x <= x1 + 1e-9
                        and y0 - 1e-9 <= t2y <= y1 + 1e-9):
                    continue
                if not kernels.segment_clear(t1x, t1y, t2x, t2y, clearance, clearance - tol, lox, loy, hix, hiy, first, count,
                                             sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr):
                    continue
                start = sangle[i]
                sw = (math.atan2(t1y - scy[i], t1x - scx[i]) - start) * d1 % TWO_PI
                if not _arc_inside(scx[i], scy[i], r1, start, d1 * sw, x0, y0, x1, y1, 1e-9):
                    continue
                if kernels.item_clearance(1, scx[i], scy[i], r1, start, d1 * sw, clearance, lox, loy, hix, hiy, first,
                                          count, sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr) >= clearance - tol:
                    return True
    return False


if kernels.AVAILABLE:
    _bisect, _landing, _arc_inside = _jit(_bisect), _jit(_landing), _jit(_arc_inside)
    last_legs, to_goal, reaches = _jit(_last_legs), _jit(_to_goal), _jit(_reaches)
else:
    last_legs = to_goal = reaches = None
