"""A route's driving time as a closed-form function of its turns' free numbers, with exact gradients.

A route is the turn sequence of a tangent-graph path. At a corner the turn's main circle contains the
corner's clearance circle (centre v, radius r0) and touches it from inside, so its centre is
c = v + (rho - r0) u(psi): two numbers per turn. Chained arcs before and after it are internally tangent
to their neighbour and wider (rho' = rho + delta, delta >= 0), so they contain the clearance circle too. A
start heading fixes the first circle's tangent (one number: its radius); a tour's waypoint, or the goal of
a turn-turn route, lies on its turn's circle (c = w + rho u(phi)). Lines between turns are tangents in
closed form, so the time sum(L / v0) + sum(rho theta / v(rho)) and its gradient are closed-form too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sweeper_env import geometry
from sweeper_env.planner.path import Arc, Line, Path
from sweeper_env.kernels import route as route_kernel
from sweeper_env.robot import ROLLOVER_GAIN, ROLLOVER_OFFSET, seconds_per_unit
from sweeper_env.scene import Scene

TWO_PI = 2.0 * math.pi
#: A corner's main circle keeps this much beyond the clearance, so round-off can never break the rule.
MARGIN = 1e-7
#: Largest turning radius the optimiser considers (beyond about 15 the speed law is already at v0).
MAX_RADIUS = 400.0
#: Turns sweeping less than this get a single arc: a chain cannot gain anything measurable there.
CHAIN_MIN_SWEEP = 0.05


@dataclass(frozen=True)
class Turn:
    """One turn of a route: where its circle is anchored, which way it turns, and what the route swept.

    ``kind`` is "corner" (around an obstacle's clearance circle: ``anchor`` its centre, ``radius`` its
    radius), "start" (tangent to the start heading at ``anchor``), or "waypoint" (through the point
    ``anchor``). ``center`` and ``radius`` are the route's own circle; ``entry`` the angle on it where the
    route arrives, ``sweep`` (>= 0) how far it turns.
    """

    kind: str
    direction: float
    anchor: np.ndarray
    center: np.ndarray
    radius: float
    entry: float
    sweep: float


# circle kinds of the optimisation problem
_POINT, _FIXED, _START, _CORNER, _WAYPOINT, _END, _CHAIN = range(7)


class RouteModel:
    """The time of a route as a closed-form function of its turns' free numbers, with gradient.

    The route is a sequence of circles in travel order (the start and goal points are circles of radius
    0). Consecutive circles of different turns are joined by a tangent line, consecutive circles of one
    turn (a chain) by an internal tangency at a switch angle. Each circle's arc runs between the headings
    ("marks") where it is entered and left.
    """

    def __init__(self, scene: Scene, start, goal, turns: list[Turn], heading: float | None, arcs_per_turn: int = 1):
        self.scene = scene
        self.v0 = scene.max_speed
        self.turns = turns
        self.h0 = 0.0 if heading is None else float(heading)
        self.start_normal = np.array([-math.sin(self.h0), math.cos(self.h0)])
        rmin = scene.min_turn_radius
        kind, direction, anchor, r0, parent, slot, turn_of = [], [], [], [], [], [], []
        x0, lo, hi = [], [], []

        def circle(k, d, a, r, t, params=(), par=-1):
            kind.append(k)
            direction.append(d)
            anchor.append(np.asarray(a, float))
            r0.append(r)
            parent.append(par)
            slot.append(len(x0))
            turn_of.append(t)
            for value, low in params:
                x0.append(value)
                lo.append(low)
                hi.append(None if low is None else MAX_RADIUS)
            return len(kind) - 1

        if heading is None:
            circle(_POINT, 0.0, start, 0.0, -1)
        self.n_side = []
        for t, turn in enumerate(turns):
            d = turn.direction
            if turn.kind == "corner" and float(1.0 / seconds_per_unit(turn.radius, self.v0)[0]) >= self.v0 * (1 - 1e-12):
                circle(_FIXED, d, turn.anchor, turn.radius, t)  # already at full speed: nothing to gain
                self.n_side.append(0)
                continue
            n_side = (arcs_per_turn - 1) // 2 if (turn.kind == "corner" and turn.sweep > CHAIN_MIN_SWEEP) else 0
            self.n_side.append(n_side)
            first = len(kind)
            for lvl in range(n_side, 0, -1):  # the before-chain, outermost first; each tangent to the next
                circle(_CHAIN, d, turn.anchor, 0.0, t, ((0.0, None), (0.0, 0.0)), par=first + n_side - lvl + 1)
            toward = math.atan2(*(turn.center - turn.anchor)[::-1])
            if turn.kind == "corner":
                main = circle(_CORNER, d, turn.anchor, turn.radius, t,
                              ((turn.entry + d * turn.sweep / 2 + math.pi, None), (turn.radius, max(rmin, turn.radius + MARGIN))))
            elif turn.kind == "start":
                main = circle(_START, d, turn.anchor, 0.0, t, ((turn.radius, rmin),))
            else:  # waypoint or end: the circle passes through the anchor point
                main = circle(_WAYPOINT if turn.kind == "waypoint" else _END, d, turn.anchor, 0.0, t,
                              ((toward, None), (turn.radius, rmin)))
            for lvl in range(1, n_side + 1):
                circle(_CHAIN, d, turn.anchor, 0.0, t, ((0.0, None), (0.0, 0.0)), par=main + lvl - 1)
        if not (turns and turns[-1].kind == "end"):
            circle(_POINT, 0.0, goal, 0.0, len(turns))

        self.kind = np.array(kind)
        self.d = np.array(direction, float)
        self.anchor = np.array(anchor, float).reshape(-1, 2)
        self.r0 = np.array(r0, float)
        self.parent = np.array(parent)
        self.slot = np.array(slot)
        self.turn_of = np.array(turn_of)
        self.n_params = len(x0)
        self.bounds = list(zip(lo, hi))
        self.x_template = np.array(x0, float)
        # Circles placed from their own numbers: centre = anchor + reach * u(angle), radius rho, where a
        # corner's reach is rho - r0 - MARGIN, a waypoint's rho, and a start circle's rho at the fixed
        # angle heading + d pi/2. Chains follow from their parent.
        free = np.flatnonzero(np.isin(self.kind, (_START, _CORNER, _WAYPOINT, _END)))
        start = self.kind[free] == _START
        self.free = free
        self.free_angled = free[~start]
        self.angle_slot = self.slot[self.free_angled]
        self.radius_slot = np.where(start, self.slot[free], self.slot[free] + 1)
        self.fixed_angle = self.h0 + self.d[free] * math.pi / 2
        self.angled = ~start
        self.reach_offset = np.where(self.kind[free] == _CORNER, self.r0[free] + MARGIN, 0.0)
        self.r0[free] = 0.0
        n = len(kind)
        self.level = np.zeros(n, int)
        for k in range(n):
            j = k
            while self.kind[j] == _CHAIN:
                j = self.parent[j]
                self.level[k] += 1
        self.chain_levels = [np.flatnonzero((self.kind == _CHAIN) & (self.level == v)) for v in range(1, self.level.max(initial=0) + 1)]

        # Marks, in this order: one per gap between consecutive circles (a line's heading, or a switch's),
        # one per waypoint or end circle (the heading at its point), and the start heading.
        gap_line, gap_switch = [], []
        line_from, switch_owner = [], []
        for k in range(n - 1):
            if self.turn_of[k] == self.turn_of[k + 1] and self.turn_of[k] >= 0:
                owner = k if (self.kind[k] == _CHAIN and self.parent[k] == k + 1) else k + 1
                gap_switch.append(k)
                switch_owner.append(owner)
            else:
                gap_line.append(k)
                line_from.append(k)
        self.line_from = np.array(line_from, int)
        self.line_to = self.line_from + 1
        self.switch_owner = np.array(switch_owner, int)
        gap_mark = {}
        for i, k in enumerate(gap_line):
            gap_mark[k] = i
        for i, k in enumerate(gap_switch):
            gap_mark[k] = len(gap_line) + i
        self.pointed = np.flatnonzero((self.kind == _WAYPOINT) | (self.kind == _END))
        point_mark = {k: len(gap_line) + len(gap_switch) + i for i, k in enumerate(self.pointed)}
        h0_mark = len(gap_line) + len(gap_switch) + len(self.pointed)
        self.n_marks = h0_mark + 1
        arc_circle, arc_in, arc_out, arc_ref = [], [], [], []
        for k in range(n):
            if self.kind[k] == _POINT:
                continue
            turn = turns[self.turn_of[k]]
            m_in = h0_mark if self.kind[k] == _START else gap_mark[k - 1]
            if self.kind[k] in (_WAYPOINT, _END):
                to_point = float(geometry.sweep(turn.entry, math.atan2(*(turn.anchor - turn.center)[::-1]), turn.direction))
                if to_point > turn.sweep + 1e-9 and self.kind[k] == _WAYPOINT:
                    to_point = 0.0 if to_point > math.pi else turn.sweep
                arc_circle.append(k)
                arc_in.append(m_in)
                arc_out.append(point_mark[k])
                arc_ref.append(min(to_point, turn.sweep) if self.kind[k] == _WAYPOINT else turn.sweep)
                if self.kind[k] == _END:
                    continue
                m_in, ref = point_mark[k], turn.sweep - arc_ref[-1]
            else:
                ref = turn.sweep / (2 * self.n_side[self.turn_of[k]] + 1)
            arc_circle.append(k)
            arc_in.append(m_in)
            arc_out.append(gap_mark[k])
            arc_ref.append(ref)
        self.arc_circle = np.array(arc_circle, int)
        self.arc_in = np.array(arc_in, int)
        self.arc_out = np.array(arc_out, int)
        self.arc_ref = np.array(arc_ref, float)
        self.arc_d = self.d[self.arc_circle]
        # the compiled evaluation's forms: every free circle's angle slot (-1: fixed), the chains parents first
        self._angle_slot = np.where(start, -1, self.slot[free]).astype(np.int64)
        self._chains = np.concatenate([np.zeros(0, np.int64)] + self.chain_levels).astype(np.int64)
        self._memo_key = None
        self._pieces_of = None

    # -- initial point ---------------------------------------------------------------------------------

    def initial(self, bump: float) -> np.ndarray:
        """The route itself with every free radius widened by ``bump``, and chains split evenly."""
        x = self.x_template.copy()
        for k in range(len(self.kind)):
            s = self.slot[k]
            if self.kind[k] in (_CORNER, _WAYPOINT, _END):
                x[s + 1] = max(x[s + 1] + bump, self.bounds[s + 1][0])
            elif self.kind[k] == _START:
                x[s] = x[s] + bump
            elif self.kind[k] == _CHAIN:
                t = self.turns[self.turn_of[k]]
                n, lvl = self.n_side[self.turn_of[k]], self.level[k]
                frac = (n - lvl + 1) / (2 * n + 1) if self.parent[k] > k else (n + lvl) / (2 * n + 1)
                x[s] = t.entry + t.direction * t.sweep * frac
                x[s + 1] = 0.25 * bump
        return x

    # -- evaluation ------------------------------------------------------------------------------------

    def evaluate(self, x: np.ndarray) -> dict:
        """Circles, lines, marks and sweeps at ``x`` with their Jacobians; time and gradient (memoised).

        The compiled loop (:mod:`sweeper_env.kernels.route`) where numba is installed, else
        :meth:`evaluate_numpy`, its reference."""
        key = x.tobytes()
        if self._memo_key == key:
            return self._memo
        out = self.evaluate_numpy(x) if route_kernel.evaluate is None else self._evaluate_compiled(x)
        self._memo_key, self._memo = key, out
        return out

    def _evaluate_compiled(self, x: np.ndarray) -> dict:
        n, m, nl, na = len(self.kind), self.n_params, len(self.line_from), len(self.arc_circle)
        x = np.ascontiguousarray(x, dtype=float)
        cx, cy, r, phi, l2 = np.empty(n), np.empty(n), np.empty(n), np.empty(nl), np.empty(nl)
        jx, jy, jr, jm = np.empty((n, m)), np.empty((n, m)), np.empty((n, m)), np.empty((self.n_marks, m))
        marks, theta, jtheta, dl = np.empty(self.n_marks), np.empty(na), np.empty((na, m)), np.empty(m)
        along, across, cons, cons_jac = np.empty(na), np.empty(na), np.empty(na + nl), np.empty((na + nl, m))
        time = route_kernel.evaluate(
            x, self.anchor, self.r0, self.free, self.radius_slot, self._angle_slot, self.fixed_angle,
            self.reach_offset, self._chains, self.parent, self.slot, self.d, self.line_from, self.line_to,
            self.switch_owner, self.pointed, self.h0, self.arc_circle, self.arc_in, self.arc_out, self.arc_ref,
            self.arc_d, self.v0, ROLLOVER_OFFSET, ROLLOVER_GAIN, cx, cy, r, jx, jy, jr, phi, l2, marks, jm, theta,
            jtheta, dl, along, across, cons, cons_jac)
        grad = dl / self.v0 + along @ jtheta + across @ jr[self.arc_circle]  # as evaluate_numpy forms it
        return {"cx": cx, "cy": cy, "r": r, "Jx": jx, "Jy": jy, "Jr": jr, "phi": phi, "L2": l2, "marks": marks,
                "Jm": jm, "theta": theta, "Jtheta": jtheta, "time": float(time), "grad": grad, "cons": cons,
                "cons_jac": cons_jac}

    def evaluate_numpy(self, x: np.ndarray) -> dict:
        """:meth:`evaluate` in array passes (the reference of the compiled loop; not memoised)."""
        n, m = len(self.kind), self.n_params
        cx, cy = self.anchor[:, 0].copy(), self.anchor[:, 1].copy()
        r = self.r0.copy()
        Jx, Jy, Jr = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m))
        f = self.free
        if len(f):
            rho = x[self.radius_slot]
            ang = self.fixed_angle.copy()
            ang[self.angled] = x[self.angle_slot]
            ca, sa = np.cos(ang), np.sin(ang)
            reach = rho - self.reach_offset
            cx[f] += reach * ca
            cy[f] += reach * sa
            r[f] = rho
            Jx[f, self.radius_slot] = ca
            Jy[f, self.radius_slot] = sa
            Jr[f, self.radius_slot] = 1.0
            g = self.angled
            Jx[self.free_angled, self.angle_slot] = -(reach * sa)[g]
            Jy[self.free_angled, self.angle_slot] = (reach * ca)[g]
        for k in self.chain_levels:
            p, s = self.parent[k], self.slot[k]
            beta, delta = x[s], x[s + 1]
            cb, sb = np.cos(beta), np.sin(beta)
            cx[k] = cx[p] - delta * cb
            cy[k] = cy[p] - delta * sb
            r[k] = r[p] + delta
            Jx[k], Jy[k], Jr[k] = Jx[p], Jy[p], Jr[p]
            Jx[k, s] += delta * sb
            Jy[k, s] -= delta * cb
            Jx[k, s + 1] -= cb
            Jy[k, s + 1] -= sb
            Jr[k, s + 1] += 1.0
        # Tangent lines: heading phi = atan2(dy, dx) + acos(k / D) - pi/2, length L = sqrt(D^2 - k^2), with
        # k = d_b r_b - d_a r_a (geometry.bitangents in closed form).
        a, b = self.line_from, self.line_to
        dx, dy = cx[b] - cx[a], cy[b] - cy[a]
        kk = self.d[b] * r[b] - self.d[a] * r[a]
        D2 = dx * dx + dy * dy
        L2 = D2 - kk * kk
        L = np.sqrt(np.maximum(L2, 1e-18))
        D = np.sqrt(np.maximum(D2, 1e-18))
        phi = np.arctan2(dy, dx) + np.arccos(np.clip(kk / D, -1.0, 1.0)) - math.pi / 2
        dDx, dDy = Jx[b] - Jx[a], Jy[b] - Jy[a]
        dK = self.d[b][:, None] * Jr[b] - self.d[a][:, None] * Jr[a]
        dot = dx[:, None] * dDx + dy[:, None] * dDy
        dL = (dot - kk[:, None] * dK) / L[:, None]
        dphi = (-dy[:, None] * dDx + dx[:, None] * dDy) / np.maximum(D2, 1e-18)[:, None] \
            + (kk / (L * np.maximum(D2, 1e-18)))[:, None] * dot - dK / L[:, None]
        marks = np.empty(self.n_marks)
        Jm = np.zeros((self.n_marks, m))
        nl, ns = len(a), len(self.switch_owner)
        marks[:nl] = phi
        Jm[:nl] = dphi
        if ns:
            o = self.switch_owner
            marks[nl:nl + ns] = x[self.slot[o]] + self.d[o] * math.pi / 2
            Jm[nl + np.arange(ns), self.slot[o]] = 1.0
        w = self.pointed
        if len(w):
            marks[nl + ns:nl + ns + len(w)] = x[self.slot[w]] + math.pi + self.d[w] * math.pi / 2
            Jm[nl + ns + np.arange(len(w)), self.slot[w]] = 1.0
        marks[-1] = self.h0
        raw = self.arc_d * (marks[self.arc_out] - marks[self.arc_in])
        theta = self.arc_ref + np.mod(raw - self.arc_ref + math.pi, TWO_PI) - math.pi
        Jtheta = self.arc_d[:, None] * (Jm[self.arc_out] - Jm[self.arc_in])
        rho = r[self.arc_circle]
        spu, dspu = seconds_per_unit(rho, self.v0)
        time = float(L.sum() / self.v0 + np.sum(rho * spu * theta))
        grad = dL.sum(axis=0) / self.v0 + (rho * spu) @ Jtheta + ((spu + rho * dspu) * theta) @ Jr[self.arc_circle]
        out = {"cx": cx, "cy": cy, "r": r, "Jx": Jx, "Jy": Jy, "Jr": Jr, "phi": phi, "L2": L2, "marks": marks,
               "Jm": Jm, "theta": theta, "Jtheta": Jtheta, "time": time, "grad": grad,
               "cons": np.concatenate([theta, L2]), "cons_jac": np.vstack([Jtheta, 2 * dot - 2 * kk[:, None] * dK])}
        return out

    def feasible(self, x: np.ndarray) -> bool:
        e = self.evaluate(x)
        return bool(np.all(e["theta"] >= -1e-12) and np.all(e["L2"] > 0))

    # -- pieces ----------------------------------------------------------------------------------------

    def pieces(self, x: np.ndarray) -> list:
        """[(piece, (kind, index))] in travel order, zero-length ones included; kind "arc" or "line"."""
        e = self.evaluate(x)
        if self._pieces_of is e:  # built already for this evaluation (the rules kept as constraints each ask)
            return list(self._pieces)
        cx, cy, r, marks = e["cx"], e["cy"], e["r"], e["marks"]
        out = []
        lines = dict(zip(self.line_from.tolist(), range(len(self.line_from))))
        arc = 0
        for k in range(len(self.kind)):
            c = np.array([cx[k], cy[k]])
            while arc < len(self.arc_circle) and self.arc_circle[arc] == k:
                d = self.arc_d[arc]
                start = float(marks[self.arc_in[arc]] - d * math.pi / 2)
                out.append((Arc(c, float(r[k]), start, float(d * e["theta"][arc])), ("arc", arc)))
                arc += 1
            j = lines.get(k)
            if j is not None:
                b = self.line_to[j]
                normal = geometry.unit(e["phi"][j] + math.pi / 2)
                p = c - self.d[k] * r[k] * normal
                q = np.array([cx[b], cy[b]]) - self.d[b] * r[b] * normal
                out.append((Line(p, q), ("line", j)))
        self._pieces_of, self._pieces = e, out
        return list(out)

    def path(self, x: np.ndarray) -> Path:
        # pieces shorter than 1e-9 go: a turn that sweeps nothing (a start heading that is already the route's)
        # is an arc of float-noise sweep, whose sign, and so its direction, is noise too (a heading "jump" of pi)
        return Path.of([p for p, _ in self.pieces(x)], min_length=1e-9)

    def turn_of_piece(self, tag) -> int:
        """The turn a piece belongs to (a line: the turn it leaves, -1 for the start point)."""
        kind, i = tag
        k = self.arc_circle[i] if kind == "arc" else self.line_from[i]
        return int(self.turn_of[k])

    def point_jacobian(self, x: np.ndarray, tag, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The point at fraction ``t`` of a piece, and its Jacobian (2, n_params) with ``t`` held."""
        e = self.evaluate(x)
        kind, i = tag
        if kind == "line":
            a, b = self.line_from[i], self.line_to[i]
            pa, Ja = self._tangent_point(e, a, i)
            pb, Jb = self._tangent_point(e, b, i)
            return (1 - t) * pa + t * pb, (1 - t) * Ja + t * Jb
        k = self.arc_circle[i]
        d = self.arc_d[i]
        alpha = e["marks"][self.arc_in[i]] - d * math.pi / 2 + d * e["theta"][i] * t
        Jalpha = e["Jm"][self.arc_in[i]] + d * t * e["Jtheta"][i]
        return self._on_circle(e, k, alpha, Jalpha)

    def _on_circle(self, e, k, alpha, Jalpha):
        """The point of circle ``k`` at angle ``alpha`` (whose Jacobian is ``Jalpha``), and its Jacobian."""
        u = np.array([math.cos(alpha), math.sin(alpha)])
        up = np.array([-u[1], u[0]])
        p = np.array([e["cx"][k], e["cy"][k]]) + e["r"][k] * u
        J = np.stack([e["Jx"][k], e["Jy"][k]]) + np.outer(u, e["Jr"][k]) + e["r"][k] * np.outer(up, Jalpha)
        return p, J

    def _tangent_point(self, e, k, line):
        """Where line ``line`` touches circle ``k``, and its Jacobian."""
        alpha = e["phi"][line] - self.d[k] * math.pi / 2
        return self._on_circle(e, k, alpha, e["Jm"][line])

    # -- solver support -------------------------------------------------------------------------------

    def scales(self, x: np.ndarray) -> np.ndarray:
        """Per-variable scales 1 / sqrt(H_ii) from a coloured finite-difference diagonal of the Hessian.

        The time's Hessian couples only neighbouring turns, so variables of turns three apart are perturbed
        together: about six gradient evaluations, whatever the number of turns. SLSQP's quasi-Newton start is
        then the diagonal of the true Hessian, which cuts its iterations by half or more.
        """
        m = self.n_params
        if m == 0:
            return np.ones(0)
        turn = self.turn_of[np.repeat(np.arange(len(self.kind)), np.diff(np.r_[self.slot, m]))]
        within = np.arange(m) - np.searchsorted(turn, turn)  # position of each variable inside its turn
        g0 = self.evaluate(x)["grad"]
        diag = np.zeros(m)
        h = 1e-5
        for colour in range(3):
            for pos in range(int(within.max()) + 1):
                sel = np.flatnonzero((turn % 3 == colour) & (within == pos))
                if not len(sel):
                    continue
                xp = x.copy()
                xp[sel] += h
                diag[sel] = (self.evaluate(xp)["grad"][sel] - g0[sel]) / h
        return 1.0 / np.sqrt(np.maximum(np.abs(diag), 1e-6))

    def first_point(self, prev: "RouteModel | None" = None, x_prev: np.ndarray | None = None) -> np.ndarray | None:
        """A feasible first point: the previous stage's solution split into chains, or the widened route."""
        if prev is not None and x_prev is not None:
            x = self.x_template.copy()
            e = prev.evaluate(x_prev)
            for k in range(len(self.kind)):
                if self.kind[k] == _CHAIN:
                    continue
                j = np.flatnonzero((prev.turn_of == self.turn_of[k]) & (prev.kind == self.kind[k]))
                if self.kind[k] in (_POINT, _FIXED) or not len(j):
                    continue
                j = j[0]
                n_p = 1 if self.kind[k] == _START else 2
                x[self.slot[k]:self.slot[k] + n_p] = x_prev[prev.slot[j]:prev.slot[j] + n_p]
            for k in np.flatnonzero(self.kind == _CHAIN):
                t = self.turn_of[k]
                j = np.flatnonzero((prev.turn_of == t) & (prev.kind != _CHAIN))[0]
                arc = np.flatnonzero(prev.arc_circle == j)[0]
                d = prev.arc_d[arc]
                entry = e["marks"][prev.arc_in[arc]] - d * math.pi / 2
                n, lvl = self.n_side[t], self.level[k]
                frac = (n - lvl + 1) / (2 * n + 1) if self.parent[k] > k else (n + lvl) / (2 * n + 1)
                x[self.slot[k]] = entry + d * e["theta"][arc] * frac
                x[self.slot[k] + 1] = 0.5
            if self.feasible(x):
                return x
        for bump in (2.0, 0.5, 0.05, 1e-3):
            x = self.initial(bump)
            if self.feasible(x):
                return x
            x = self._open_end(x)
            if x is not None and self.feasible(x):
                return x
        return None


    def _open_end(self, x: np.ndarray, gap: float = 0.05) -> np.ndarray | None:
        """Turn an end circle about the goal until a tangent of length > 0 joins it to the circle before.

        A turn-turn route starts with the two circles touching (a tangent of length 0, where the time is not
        differentiable) and widening either makes them overlap.
        """
        ends = np.flatnonzero(self.kind == _END)
        if not len(ends) or ends[0] == 0:
            return None
        k = int(ends[0])
        j = k - 1
        e = self.evaluate(x)
        cj, rj = np.array([e["cx"][j], e["cy"][j]]), e["r"][j]
        rk = x[self.slot[k] + 1]
        want = (rj + rk if self.d[j] != self.d[k] else abs(rk - rj)) + gap
        g = self.anchor[k]
        delta = cj - g
        dist = math.hypot(*delta)
        if not abs(rk - want) <= dist <= rk + want or dist == 0:
            return None
        a = (rk * rk - want * want + dist * dist) / (2 * dist)  # from the goal along the line to cj
        h = math.sqrt(max(rk * rk - a * a, 0.0))
        u = delta / dist
        v = np.array([-u[1], u[0]])
        best = None
        for sign in (1.0, -1.0):
            c = g + a * u + sign * h * v
            phi = math.atan2(c[1] - g[1], c[0] - g[0])
            y = x.copy()
            y[self.slot[k]] = phi
            if self.feasible(y) and (best is None or self.evaluate(y)["time"] < self.evaluate(best)["time"]):
                best = y
        return best
