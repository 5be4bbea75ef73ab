"""The compiled evaluation of a route's time (numba): the loop form of
:meth:`sweeper_env.planner.route.RouteModel.evaluate_numpy`, which stays the reference and the fallback
(``tests/test_fastest.py`` holds the two equal to float rounding).

The fastest-path optimiser evaluates a route's time, its constraints and their Jacobians a hundred times per
route (SLSQP's iterations and its scaling). The arrays are a few dozen numbers, so numpy's cost is its calls:
about thirty of them, 130 us in all. The loop does the same arithmetic in the same order, and writes every
quantity into the arrays the caller hands it.
"""

from __future__ import annotations

import math

from sweeper_env import kernels

HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi


def _evaluate(x, anchor, r0, free, radius_slot, angle_slot, fixed_angle, reach_offset, chains, parent, slot, d,
              line_from, line_to, switch_owner, pointed, h0, arc_circle, arc_in, arc_out, arc_ref, arc_d, v0,
              roll_offset, roll_gain, cx, cy, r, jx, jy, jr, phi, l2, marks, jm, theta, jtheta, grad, cons, cons_jac):
    """Fill the circles (cx, cy, r), their Jacobians, the lines' headings ``phi`` and squared lengths ``l2``,
    the marks, the sweeps ``theta``, the gradient and the constraints; return the time.

    ``angle_slot`` is -1 for a free circle whose angle is fixed (a start circle); ``chains`` lists the chain
    circles parents first. Every output array is overwritten.
    """
    n, m = cx.shape[0], x.shape[0]
    for k in range(n):
        cx[k], cy[k], r[k] = anchor[k, 0], anchor[k, 1], r0[k]
        for c in range(m):
            jx[k, c] = 0.0
            jy[k, c] = 0.0
            jr[k, c] = 0.0
    for i in range(free.shape[0]):
        k, sr, sa_ = free[i], radius_slot[i], angle_slot[i]
        rho = x[sr]
        ang = fixed_angle[i] if sa_ < 0 else x[sa_]
        ca, sa = math.cos(ang), math.sin(ang)
        reach = rho - reach_offset[i]
        cx[k] += reach * ca
        cy[k] += reach * sa
        r[k] = rho
        jx[k, sr] = ca
        jy[k, sr] = sa
        jr[k, sr] = 1.0
        if sa_ >= 0:
            jx[k, sa_] = -(reach * sa)
            jy[k, sa_] = reach * ca
    for k in chains:
        p, s = parent[k], slot[k]
        beta, delta = x[s], x[s + 1]
        cb, sb = math.cos(beta), math.sin(beta)
        cx[k] = cx[p] - delta * cb
        cy[k] = cy[p] - delta * sb
        r[k] = r[p] + delta
        for c in range(m):
            jx[k, c], jy[k, c], jr[k, c] = jx[p, c], jy[p, c], jr[p, c]
        jx[k, s] += delta * sb
        jy[k, s] -= delta * cb
        jx[k, s + 1] -= cb
        jy[k, s + 1] -= sb
        jr[k, s + 1] += 1.0
    nl, ns, na = line_from.shape[0], switch_owner.shape[0], arc_circle.shape[0]
    for c in range(m):
        grad[c] = 0.0
    length = 0.0
    for j in range(nl):
        a, b = line_from[j], line_to[j]
        dx, dy = cx[b] - cx[a], cy[b] - cy[a]
        kk = d[b] * r[b] - d[a] * r[a]
        d2 = dx * dx + dy * dy
        l2[j] = d2 - kk * kk
        big_l = math.sqrt(max(l2[j], 1e-18))
        big_d = math.sqrt(max(d2, 1e-18))
        phi[j] = math.atan2(dy, dx) + math.acos(min(max(kk / big_d, -1.0), 1.0)) - HALF_PI
        length += big_l
        d2m = max(d2, 1e-18)
        w = kk / (big_l * d2m)
        for c in range(m):
            ddx, ddy = jx[b, c] - jx[a, c], jy[b, c] - jy[a, c]
            dk = d[b] * jr[b, c] - d[a] * jr[a, c]
            dot = dx * ddx + dy * ddy
            grad[c] += (dot - kk * dk) / big_l
            jm[j, c] = (-dy * ddx + dx * ddy) / d2m + w * dot - dk / big_l
            cons_jac[na + j, c] = 2 * dot - 2 * kk * dk
        marks[j] = phi[j]
    for c in range(m):
        grad[c] /= v0
    for i in range(marks.shape[0] - nl):
        for c in range(m):
            jm[nl + i, c] = 0.0
    for i in range(ns):
        o = switch_owner[i]
        marks[nl + i] = x[slot[o]] + d[o] * math.pi / 2
        jm[nl + i, slot[o]] = 1.0
    for i in range(pointed.shape[0]):
        w_ = pointed[i]
        marks[nl + ns + i] = x[slot[w_]] + math.pi + d[w_] * math.pi / 2
        jm[nl + ns + i, slot[w_]] = 1.0
    marks[marks.shape[0] - 1] = h0
    turning = 0.0
    for i in range(na):
        raw = arc_d[i] * (marks[arc_out[i]] - marks[arc_in[i]])
        th = arc_ref[i] + (raw - arc_ref[i] + math.pi) % TWO_PI - math.pi
        theta[i] = th
        cons[i] = th
        rho = r[arc_circle[i]]
        e = math.exp(roll_offset - roll_gain * rho * rho) if roll_offset - roll_gain * rho * rho < 709.0 else math.inf
        spu = (1.0 + e) / v0
        dspu = -2.0 * roll_gain * rho * e / v0
        turning += rho * spu * th
        along, across = rho * spu, (spu + rho * dspu) * th
        k = arc_circle[i]
        for c in range(m):
            jtheta[i, c] = arc_d[i] * (jm[arc_out[i], c] - jm[arc_in[i], c])
            cons_jac[i, c] = jtheta[i, c]
            grad[c] += along * jtheta[i, c] + across * jr[k, c]
    for j in range(nl):
        cons[na + j] = l2[j]
    return length / v0 + turning


if kernels.AVAILABLE:
    evaluate = kernels.numba.njit(cache=True)(_evaluate)
else:
    evaluate = None
