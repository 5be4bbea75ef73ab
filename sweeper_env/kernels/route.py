"""The compiled evaluation of a route's time (numba): the loop form of
:meth:`sweeper_env.planner.route.RouteModel.evaluate_numpy`, which stays the reference and the fallback
(``tests/test_fastest.py`` holds the two equal, bit for bit).

The fastest-path optimiser evaluates a route's time, its constraints and their Jacobians a hundred times per
route (SLSQP's iterations and its scaling). The arrays are a few dozen numbers, so numpy's cost is its calls:
about thirty of them, 130 us in all. The loop does the same arithmetic in the same order (numpy's sums
included), and writes every quantity into the arrays the caller hands it; the gradient's two matrix products
stay numpy's.
"""

from __future__ import annotations

import math

import numpy as np

from sweeper_env import kernels

HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi


def _pairwise_sum(a):
    """``a.sum()`` as numpy adds a 1-D array: eight running sums, then the rest, in halves beyond 128."""
    n = a.shape[0]
    if n > 128:  # numpy's halves: the first a multiple of eight
        half = n // 2
        half -= half % 8
        return _pairwise_sum(a[:half]) + _pairwise_sum(a[half:])
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - n % 8:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


def _evaluate(x, anchor, r0, free, radius_slot, angle_slot, fixed_angle, reach_offset, chains, parent, slot, d,
              line_from, line_to, switch_owner, pointed, h0, arc_circle, arc_in, arc_out, arc_ref, arc_d, v0,
              roll_offset, roll_gain, cx, cy, r, jx, jy, jr, phi, l2, marks, jm, theta, jtheta, dl, along, across,
              cons, cons_jac):
    """Fill the circles (cx, cy, r), their Jacobians, the lines' headings ``phi`` and squared lengths ``l2``,
    the marks, the sweeps ``theta`` and the constraints; return the time.

    The gradient's parts go out as numpy's reference computes them: ``dl`` (the lines' lengths' gradients
    summed), and per arc ``along`` (rho / v(rho), the weight of its sweep's gradient) and ``across`` (the
    weight of its radius's). The caller forms the gradient with numpy's matrix products, so that the two
    agree to the bit (a BLAS product adds in its own order). ``angle_slot`` is -1 for a free circle whose
    angle is fixed (a start circle); ``chains`` lists the chain circles parents first. Every output array is
    overwritten.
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
        dl[c] = 0.0
    lengths = np.empty(nl)
    for j in range(nl):
        a, b = line_from[j], line_to[j]
        dx, dy = cx[b] - cx[a], cy[b] - cy[a]
        kk = d[b] * r[b] - d[a] * r[a]
        d2 = dx * dx + dy * dy
        l2[j] = d2 - kk * kk
        big_l = math.sqrt(max(l2[j], 1e-18))
        big_d = math.sqrt(max(d2, 1e-18))
        phi[j] = math.atan2(dy, dx) + math.acos(min(max(kk / big_d, -1.0), 1.0)) - HALF_PI
        lengths[j] = big_l
        d2m = max(d2, 1e-18)
        w = kk / (big_l * d2m)
        for c in range(m):
            ddx, ddy = jx[b, c] - jx[a, c], jy[b, c] - jy[a, c]
            dk = d[b] * jr[b, c] - d[a] * jr[a, c]
            dot = dx * ddx + dy * ddy
            g = (dot - kk * dk) / big_l
            dl[c] = g if j == 0 else dl[c] + g  # numpy's sum over the rows: the first row, then one by one
            jm[j, c] = (-dy * ddx + dx * ddy) / d2m + w * dot - dk / big_l
            cons_jac[na + j, c] = 2 * dot - 2 * kk * dk
        marks[j] = phi[j]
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
    turning = np.empty(na)
    for i in range(na):
        raw = arc_d[i] * (marks[arc_out[i]] - marks[arc_in[i]])
        th = arc_ref[i] + (raw - arc_ref[i] + math.pi) % TWO_PI - math.pi
        theta[i] = th
        cons[i] = th
        rho = r[arc_circle[i]]
        e = math.exp(roll_offset - roll_gain * rho * rho)  # inf beyond the float range, as numpy's
        spu = (1.0 + e) / v0
        dspu = -2.0 * roll_gain * rho * e / v0
        along[i] = rho * spu
        across[i] = (spu + rho * dspu) * th
        turning[i] = along[i] * th
        for c in range(m):
            jtheta[i, c] = arc_d[i] * (jm[arc_out[i], c] - jm[arc_in[i], c])
            cons_jac[i, c] = jtheta[i, c]
    for j in range(nl):
        cons[na + j] = l2[j]
    return _pairwise_sum(lengths) / v0 + _pairwise_sum(turning)


if kernels.AVAILABLE:
    _pairwise_sum = kernels.numba.njit(cache=True)(_pairwise_sum)
    evaluate = kernels.numba.njit(cache=True)(_evaluate)
else:
    evaluate = None
