"""The compiled drive phase of a step (numba): the loop form of :func:`sweeper_env.env.rules.drive_numpy`.

The core keeps its robots' state in two packed arrays, one row per quantity (floats and integers), so that
the loop takes a handful of arguments whatever the number of robots; the row indices are below. Each
function here does the arithmetic of its numpy counterpart in :mod:`sweeper_env.env.rules`,
:mod:`sweeper_env.geometry`, :mod:`sweeper_env.robot` and :mod:`sweeper_env.world`, in the same order, so
the two agree to float rounding (``tests/test_core.py``).
"""

from __future__ import annotations

import math

from sweeper_env import kernels

#: Rows of the core's float state (``state_f``, shape (N_FLOAT, N)).
X, Y, HEADING, SPEED, CURVATURE, TIME, DISTANCE, COST, HERE, MIN_CLEARANCE, POTENTIAL, TIME_LIMIT, PENALTY = range(13)
N_FLOAT = 13
#: Rows of the core's integer state (``state_i``, shape (N_INT, N)).
STAGE, STEPS = range(2)
N_INT = 2
#: Entries of the step's constants (``sweeper_env.env.rules.params``).
(P_V0, P_K_MAX, P_DT, P_LIMITER, P_GOAL_TOL, P_CLEARANCE_LIMIT, P_CUTOFF, P_TERMINATE, P_X0, P_Y0, P_X1, P_Y1,
 P_ROLL_OFFSET, P_ROLL_GAIN, P_STRAIGHT, P_TOL, P_NEAR_ON, P_NEAR_MARGIN, P_STEP_CAP, P_DIAGONAL,
 P_LIDAR_RANGE) = range(21)
#: Rows of the drive's float output (``out_f``, shape (N_OUT_F, N)) and of its flags (``out_b``).
O_SPEED, O_CURVATURE, O_LIMIT, O_MOVED, O_ELAPSED, O_CLEARANCE, O_COST = range(7)
N_OUT_F = 7
B_LIMITED, B_ROLLOVER, B_REACHED, B_COLLISION, B_OUT, B_GOAL = range(6)
N_OUT_B = 6
#: Rows of the finish's float output (``fin_f``) and of its flags (``fin_b``).
F_BEFORE, F_AFTER, F_DEPTH = range(3)
N_FIN_F = 3
FB_FAILED, FB_TERMINATED, FB_TRUNCATED = range(3)
N_FIN_B = 3
#: Cause codes (``sweeper_env.env.episode.Cause``).
C_GOES_ON, C_GOAL, C_COLLISION, C_ROLLOVER, C_OUT_OF_BOUNDS, C_TIME_LIMIT = range(6)
#: What a point's clearance is capped at where no obstacle is within reach (:data:`sweeper_env.world.FAR`).
FAR = 1e4
TWO_PI = 2.0 * math.pi


def _speed_limit(k, v0, offset, gain):
    """The rollover limit v(1 / |k|) of :func:`sweeper_env.robot.speed_limit` (v0 on a straight line)."""
    if k == 0.0:
        return v0
    r = 1.0 / abs(k)
    e = offset - gain * (r * r)
    return 0.0 if e > 700 else v0 / (1.0 + math.exp(e))


def _first_within(px, py, h, k, length, tx, ty, tol):
    """:func:`sweeper_env.geometry.first_within_batch` of one motion: the arc length at which it first comes
    within ``tol`` of (tx, ty), inf if it does not."""
    px, py = px - tx, py - ty
    p2 = px * px + py * py
    if p2 <= tol * tol:
        return 0.0
    ux, uy = math.cos(h), math.sin(h)
    if abs(k) < 1e-12:
        b = px * ux + py * uy
        disc = b * b - (p2 - tol * tol)
        if disc < 0:
            return math.inf
        s = -b - math.sqrt(disc)
        return s if 0.0 <= s <= length else math.inf
    r = 1.0 / abs(k)
    d = 1.0 if k > 0 else -1.0
    cx, cy = px + (-d * r * uy), py + d * r * ux
    dist_c = math.hypot(cx, cy)
    if dist_c < 1e-15:
        return 0.0 if abs(r - tol) == 0 else math.inf
    cos_val = (r * r + dist_c * dist_c - tol * tol) / (2 * r * dist_c)
    if cos_val > 1:
        return math.inf
    psi = math.atan2(-cy, -cx)
    half = math.acos(max(cos_val, -1.0))
    a0 = math.atan2(py - cy, px - cx)
    best = math.inf
    for phi in (psi - half, psi + half):
        s = r * (((phi - a0) * d) % TWO_PI)
        if s <= length and s < best:
            best = s
    return best


def _inside_box(px, py, x0, y0, x1, y1, tol):
    return x0 - tol <= px <= x1 + tol and y0 - tol <= py <= y1 + tol


def _inside_motion(sx, sy, h, k, length, x0, y0, x1, y1, tol):
    """:func:`sweeper_env.env.rules.inside_bounds` of one motion."""
    cos_h, sin_h = math.cos(h), math.sin(h)
    if k == 0.0:
        return _inside_box(sx, sy, x0, y0, x1, y1, tol) and _inside_box(sx + length * cos_h, sy + length * sin_h, x0, y0, x1, y1, tol)
    r = 1.0 / abs(k)
    d = 1.0 if k > 0 else -1.0
    cx, cy = sx + d * r * -sin_h, sy + d * r * cos_h
    a0 = h - d * math.pi / 2
    sweep = d * length / r
    a1 = a0 + sweep
    if not (_inside_box(cx + r * math.cos(a0), cy + r * math.sin(a0), x0, y0, x1, y1, tol)
            and _inside_box(cx + r * math.cos(a1), cy + r * math.sin(a1), x0, y0, x1, y1, tol)):
        return False
    for q in range(4):  # the circle's extreme points the arc passes: east, north, west, south
        if ((q * math.pi / 2 - a0) * d) % TWO_PI <= abs(sweep):
            ex = 1.0 if q == 0 else (-1.0 if q == 2 else 0.0)
            ey = 1.0 if q == 1 else (-1.0 if q == 3 else 0.0)
            if not _inside_box(cx + ex * r, cy + ey * r, x0, y0, x1, y1, tol):
                return False
    return True


def _drive(actions, live, state_f, state_i, aimed, n_targets, p, obox, oidx, edges, discs, out_f, out_b):
    """Drive every robot one control period (see :func:`sweeper_env.env.rules.drive_numpy`): the command and
    motion of each into ``out_f`` / ``out_b``, and the live robots' new state into ``state_f`` / ``state_i``."""
    v0, k_max, dt, tol = p[P_V0], p[P_K_MAX], p[P_DT], p[P_TOL]
    x0, y0, x1, y1 = p[P_X0], p[P_Y0], p[P_X1], p[P_Y1]
    lox, loy, hix, hiy = obox[0], obox[1], obox[2], obox[3]
    first, count, dfirst, dcount = oidx[0], oidx[1], oidx[2], oidx[3]
    sx_, sy_, ex_, ey_ = edges[0], edges[1], edges[2], edges[3]
    dcx, dcy, dr = discs[0], discs[1], discs[2]
    for i in range(actions.shape[0]):
        # decode the action and apply the rollover law (or the limiter)
        a0 = min(max(actions[i, 0], -1.0), 1.0)
        a1 = min(max(actions[i, 1], -1.0), 1.0)
        if abs(a1) < p[P_STRAIGHT]:
            a1 = 0.0
        speed = (a0 + 1.0) * 0.5 * v0
        k = a1 * k_max
        limit = _speed_limit(k, v0, p[P_ROLL_OFFSET], p[P_ROLL_GAIN])
        rollover = speed > limit * (1.0 + tol)
        limited = rollover and p[P_LIMITER] != 0.0
        if limited:
            speed, rollover = limit, False
        # drive the period, stopping where the next target is reached
        x, y, h = state_f[X, i], state_f[Y, i], state_f[HEADING, i]
        length = speed * dt
        reach = _first_within(x, y, h, k, length, aimed[i, 0], aimed[i, 1], p[P_GOAL_TOL])
        reached = reach < math.inf
        moved = reach if reached else length
        clearance = math.inf
        if moved > 0:
            if k == 0.0:
                c = kernels.item_clearance(0, x, y, x + moved * math.cos(h), y + moved * math.sin(h), 0.0, p[P_CUTOFF],
                                           lox, loy, hix, hiy, first, count, sx_, sy_, ex_, ey_, dfirst, dcount, dcx, dcy, dr)
            else:
                r = 1.0 / abs(k)
                d = 1.0 if k > 0 else -1.0
                c = kernels.item_clearance(1, x + (d * r) * -math.sin(h), y + (d * r) * math.cos(h), r, h - d * math.pi / 2,
                                           d * moved / r, p[P_CUTOFF], lox, loy, hix, hiy, first, count, sx_, sy_, ex_, ey_,
                                           dfirst, dcount, dcx, dcy, dr)
            if c < p[P_CUTOFF]:
                clearance = c
        elapsed = moved / speed if speed > 0 else dt
        nx, ny, nh = x, y, h
        if speed > 0:
            s = speed * elapsed
            turn = k * s
            if abs(turn) < 1e-9:
                cc = 1.0 - turn * turn / 6.0
                dd = turn / 2.0 - turn * turn * turn / 24.0
            else:
                cc = math.sin(turn) / turn
                dd = (1.0 - math.cos(turn)) / turn
            cos_h, sin_h = math.cos(h), math.sin(h)
            nx, ny, nh = x + s * (cc * cos_h - dd * sin_h), y + s * (cc * sin_h + dd * cos_h), h + turn
        collision = clearance < p[P_CLEARANCE_LIMIT] - tol
        out = moved > 0 and not _inside_motion(x, y, h, k, moved, x0, y0, x1, y1, tol)
        violation = collision or rollover or out
        cost = (1.0 if collision else 0.0) + (1.0 if rollover else 0.0) + (1.0 if out else 0.0)
        out_f[O_SPEED, i], out_f[O_CURVATURE, i], out_f[O_LIMIT, i] = speed, k, limit
        out_f[O_MOVED, i], out_f[O_ELAPSED, i], out_f[O_CLEARANCE, i], out_f[O_COST, i] = moved, elapsed, clearance, cost
        out_b[B_LIMITED, i], out_b[B_ROLLOVER, i], out_b[B_REACHED, i] = limited, rollover, reached
        out_b[B_COLLISION, i], out_b[B_OUT, i], out_b[B_GOAL, i] = collision, out, False
        if not live[i]:
            continue
        # advance: the new pose, the episode's running figures, the stage
        state_i[STEPS, i] += 1
        state_f[X, i], state_f[Y, i], state_f[HEADING, i] = nx, ny, nh
        state_f[SPEED, i], state_f[CURVATURE, i] = speed, k
        state_f[TIME, i] += elapsed
        state_f[DISTANCE, i] += moved
        here = kernels.point_signed_clearance(nx, ny, sx_, sy_, ex_, ey_, first, count, dcx, dcy, dr, FAR)
        state_f[HERE, i] = here
        state_f[MIN_CLEARANCE, i] = min(min(state_f[MIN_CLEARANCE, i], here), clearance)
        state_f[COST, i] += cost
        if reached and not (violation and p[P_TERMINATE] != 0.0):
            state_i[STAGE, i] += 1
        out_b[B_GOAL, i] = state_i[STAGE, i] == n_targets[i]


def _gather(values, picks, slot, table, use_first, rows, rest, x, y, ox, oy, spacing, nx, ny, goals, out_v, out_c, missing):
    """The bilinear potential (plus the legs after, ``rest``) at each robot's (x, y) from row ``rows[n]`` of
    ``values`` (:func:`sweeper_env.planner.potential.bilinear_batch`), and with ``use_first`` its route
    corner (:func:`~sweeper_env.planner.potential.first_corner_batch`: the ``picks`` of the rows, read in the
    departure tables' ``table`` of tangent points at row ``slot[k]`` of grid point k, or the goal). A robot
    whose cell has a corner not computed yet (NaN) is flagged in ``missing`` and left; returns how many were."""
    count = 0
    r2 = 2 ** 0.5
    for n in range(rows.shape[0]):
        px = min(max((x[n] - ox) / spacing, 0.0), nx - 1 - 1e-9)
        py = min(max((y[n] - oy) / spacing, 0.0), ny - 1 - 1e-9)
        i, j = int(px), int(py)
        k = i * ny + j
        row = rows[n]
        v = (values[row, k], values[row, k + ny], values[row, k + 1], values[row, k + ny + 1])
        if v[0] != v[0] or v[1] != v[1] or v[2] != v[2] or v[3] != v[3]:
            missing[n] = True
            count += 1
            continue
        missing[n] = False
        fx, fy = px - i, py - j
        a, b, c, d = v
        if not (a < math.inf and b < math.inf and c < math.inf and d < math.inf):
            # corners inside a margin take their best legal neighbour plus their distance (potential._fill_margin)
            g = (0.0, spacing * 1.0, spacing * 1.0, spacing * r2)
            a0 = a if a < math.inf else min(b + g[1], min(c + g[2], d + g[3]))
            b0 = b if b < math.inf else min(a + g[1], min(c + g[3], d + g[2]))
            c0 = c if c < math.inf else min(a + g[2], min(b + g[3], d + g[1]))
            d0 = d if d < math.inf else min(a + g[3], min(b + g[1], c + g[2]))
            a, b, c, d = a0, b0, c0, d0
        out_v[n] = (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy + rest[n]
        if use_first:
            # the route corner of the nearest legal grid corner of the cell (a stable order of the four)
            gaps = (math.hypot(px - i, py - j), math.hypot(px - (i + 1), py - j), math.hypot(px - i, py - (j + 1)),
                    math.hypot(px - (i + 1), py - (j + 1)))
            corner = (k, k + ny, k + 1, k + ny + 1)
            best, pick = math.inf, -1
            for m in range(4):
                if v[m] < math.inf and gaps[m] < best:
                    best, pick = gaps[m], m
            code = picks[row, corner[pick]] if pick >= 0 else -1
            if code < 0:  # no legal corner, or the route goes straight to the goal (PICK_GOAL)
                out_c[n, 0], out_c[n, 1] = goals[n, 0], goals[n, 1]
            else:
                at = slot[corner[pick]]
                out_c[n, 0], out_c[n, 1] = table[at, code, 0], table[at, code, 1]
    return count


def _finish(live, out_f, out_b, gathered, state_f, state_i, p, fin_f, fin_b, cause):
    """The step's end (see :meth:`sweeper_env.env.core.SweeperCore.finish_numpy`): the potential before and
    after (0 at the goal; where no path leaves a point, the distance driven is added to the last), the depth
    of the near band, failure, termination, truncation and the cause code."""
    tol, limit = p[P_TOL], p[P_CLEARANCE_LIMIT]
    for i in range(live.shape[0]):
        goal = out_b[B_GOAL, i]
        before = state_f[POTENTIAL, i]
        after = 0.0 if goal else gathered[i]
        if not math.isfinite(after):  # inside a margin there is no path: never reward that
            after = before + out_f[O_MOVED, i]
        fin_f[F_BEFORE, i], fin_f[F_AFTER, i] = before, after
        if live[i]:
            state_f[POTENTIAL, i] = after
        depth = 0.0
        if p[P_NEAR_ON] != 0.0:
            depth = min(max(1.0 - (out_f[O_CLEARANCE, i] - limit) / p[P_NEAR_MARGIN], 0.0), 1.0)
        fin_f[F_DEPTH, i] = depth
        collision, rollover, out = out_b[B_COLLISION, i], out_b[B_ROLLOVER, i], out_b[B_OUT, i]
        failed = live[i] and (collision or rollover or out) and p[P_TERMINATE] != 0.0
        terminated = failed or (goal and not failed)
        truncated = live[i] and not terminated and (state_f[TIME, i] >= state_f[TIME_LIMIT, i] - tol
                                                    or state_i[STEPS, i] >= p[P_STEP_CAP])
        fin_b[FB_FAILED, i], fin_b[FB_TERMINATED, i], fin_b[FB_TRUNCATED, i] = failed, terminated, truncated
        if failed:
            cause[i] = C_COLLISION if collision else (C_ROLLOVER if rollover else C_OUT_OF_BOUNDS)
        elif goal:
            cause[i] = C_GOAL
        elif truncated:
            cause[i] = C_TIME_LIMIT
        else:
            cause[i] = C_GOES_ON


def _observe(state_f, state_i, targets, n_targets, corners, use_route, offsets, p, segs, is_wall, ldiscs, low, high,
             scratch, out):
    """The default observation parts of every robot (:func:`sweeper_env.env.observation.default_parts`, and the
    route hint with ``use_route``), clipped to [low, high], into ``out`` (N, size) in that order."""
    v0, k_max, diag, lidar_range = p[P_V0], p[P_K_MAX], p[P_DIAGONAL], p[P_LIDAR_RANGE]
    x0, y0, x1, y1 = p[P_X0], p[P_Y0], p[P_X1], p[P_Y1]
    n_rays = offsets.shape[0]
    dx, dy, ranges = scratch[0], scratch[1], scratch[2]
    for i in range(state_f.shape[1]):
        x, y, h = state_f[X, i], state_f[Y, i], state_f[HEADING, i]
        cos_h, sin_h = math.cos(h), math.sin(h)
        t = targets[i, min(state_i[STAGE, i], n_targets[i] - 1)]
        tdx, tdy = t[0] - x, t[1] - y
        forward, left = cos_h * tdx + sin_h * tdy, -sin_h * tdx + cos_h * tdy
        dist = math.hypot(forward, left)
        k = state_f[CURVATURE, i]
        values = (2 * (x - x0) / (x1 - x0) - 1, 2 * (y - y0) / (y1 - y0) - 1, cos_h, sin_h, state_f[SPEED, i] / v0,
                  k / k_max, _speed_limit(k, v0, p[P_ROLL_OFFSET], p[P_ROLL_GAIN]) / v0, forward / diag, left / diag,
                  dist / diag, forward / dist if dist > 0 else 1.0, left / dist if dist > 0 else 0.0)
        c = 0
        for value in values:
            out[i, c] = min(max(value, low[c]), high[c])
            c += 1
        for r in range(n_rays):
            dx[r], dy[r] = math.cos(h + offsets[r]), math.sin(h + offsets[r])
        kernels.lidar_one(x, y, dx, dy, lidar_range, segs[0], segs[1], segs[2], segs[3], segs[4], segs[5], segs[6],
                          segs[7], is_wall, state_f[HERE, i] >= 0, ldiscs[0], ldiscs[1], ldiscs[2], ranges)
        for r in range(n_rays):
            out[i, c] = min(max(ranges[r] / lidar_range, low[c]), high[c])
            c += 1
        if use_route:
            cdx, cdy = corners[i, 0] - x, corners[i, 1] - y
            cf, cl = cos_h * cdx + sin_h * cdy, -sin_h * cdx + cos_h * cdy
            cd = math.hypot(cf, cl)
            for value in (cf / cd if cd > 0 else 1.0, cl / cd if cd > 0 else 0.0, cd / diag):
                out[i, c] = min(max(value, low[c]), high[c])
                c += 1


if kernels.AVAILABLE:
    _jit = kernels.numba.njit(cache=True)
    _speed_limit, _first_within, _inside_box, _inside_motion = (_jit(_speed_limit), _jit(_first_within), _jit(_inside_box),
                                                                _jit(_inside_motion))
    drive, gather, finish, observe = _jit(_drive), _jit(_gather), _jit(_finish), _jit(_observe)
else:
    drive = gather = finish = observe = None
