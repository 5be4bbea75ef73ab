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

import numpy as np

from sweeper_env import kernels

TWO_PI = 2.0 * math.pi
#: The pick codes beside a candidate's index (sweeper_env.planner.potential.PICK_GOAL / PICK_NONE).
PICK_GOAL, PICK_NONE = -1, -2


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
            if direct < v and kernels.item_clearance(0, px, py, gx, gy, 0.0, clearance, lox, loy, hix, hiy, first, count,
                                                     sx, sy, ex, ey, dfirst, dcount, dcx, dcy, dr) >= clearance - tol:
                v, arg = direct, PICK_GOAL
        else:
            v = math.inf
        if not v < math.inf:
            arg = PICK_NONE
        value[n], pick[n] = v, arg


if kernels.AVAILABLE:
    _jit = kernels.numba.njit(cache=True)
    routes, finish = _jit(_routes), _jit(_finish)
else:
    routes = finish = None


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
                pos = np.searchsorted(sorted_key, grp * 10.0 + kk, side="right")
                pos = (ge if pos <= gs else pos) - 1
                at = min(max(pos, 0), top)
                s = (kk - nkey[at]) % TWO_PI
                trusted = next_ok[at]
            node[g, j] = order[at] if order.shape[0] else at
            sweep[g, j] = s
            if good:
                good = kernels.item_clearance(0, tx, ty, gx, gy, 0.0, clearance, lox, loy, hix, hiy, first, count, sx, sy,
                                              ex, ey, dfirst, dcount, dcx, dcy, dr) >= clearance - tol
            good = good and x0 - 1e-9 <= tx <= x1 + 1e-9 and y0 - 1e-9 <= ty <= y1 + 1e-9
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


if kernels.AVAILABLE:
    last_legs, to_goal = _jit(_last_legs), _jit(_to_goal)
else:
    last_legs = to_goal = None
