"""The shaping potentials of N robots' episodes, kept as rows of one matrix so that every robot's grid
corners are one gather.

Each distinct leg potential in use (a goal's :class:`~sweeper_env.planner.potential.GoalPotential`) has a
row. A drawn goal's potential keeps its grid in its row of the pool itself (no copy); a fixed task's
potential, shared by every env of the process, is copied into a row and kept in step as its grid fills.
A row is released when no robot's episode uses it any more; a released pool row's values are copied out
to the potential first, so an episode someone still holds keeps a working potential.
"""

from __future__ import annotations

import numpy as np

from sweeper_env.env.observation import goal_scale
from sweeper_env.planner.potential import (PICK_DTYPE, PICK_NONE, Departures, GoalPotential, TourPotential, bilinear_batch,
                                           cells, fill_cells, first_corner_batch)

#: Stands in for the picks and corners where the route hint is off (the compiled gather reads none).
_NO_PICKS, _NO_CORNERS = np.zeros((1, 1), PICK_DTYPE), np.zeros((1, 1, 2))


class PotentialRows:
    """Rows of grid values for the legs of ``n_robots`` episodes of ``n_targets`` targets each."""

    def __init__(self, departures: Departures, n_robots: int, n_targets: int, route: bool):
        self.dep = departures
        self.route = route
        self.goal_scale = goal_scale(departures.scene.bounds)
        self.points = int(np.prod(departures.shape))
        self.values = np.full((0, self.points), np.nan)
        # where each grid point's route first touches a clearance circle, as GoalPotential.pick codes (the route
        # hint reads it: 2 bytes a point where the corners themselves took 16)
        self.picks = np.full((0, self.points), PICK_NONE, PICK_DTYPE) if route else None
        self._row_of: dict[int, int] = {}  # id(GoalPotential) -> row
        self._leg: list[GoalPotential | None] = []  # row -> the potential held there
        self._refs: list[int] = []
        self._pooled: list[bool] = []  # row -> whether the potential's grid lives in the row itself
        self._free: list[int] = []
        self.robot_rows = np.zeros((n_robots, n_targets), np.int64)  # each robot's row per stage
        self.rest = np.zeros((n_robots, n_targets))  # the remaining legs' length after each stage
        self._holding = np.zeros(n_robots, bool)
        self._everyone = np.arange(n_robots)

    def __setstate__(self, state):
        # a pickle copies the pooled potentials' grids apart from the pool: point them at their rows again
        self.__dict__.update(state)
        for row, leg in enumerate(self._leg):
            if leg is not None and self._pooled[row]:
                self._point(leg, row)

    # -- rows --------------------------------------------------------------------------------------------

    def _new_row(self) -> int:
        if not self._free:
            self._grow()
        return self._free.pop()

    def _reserve(self, k: int) -> None:
        """At least ``k`` free rows, in one allocation (a batched reset of N robots grows the pool once)."""
        if len(self._free) < k:
            self._grow(k - len(self._free))

    def _grow(self, at_least: int = 1) -> None:
        """Double the rows, or add ``at_least`` if that is more (the pooled potentials are pointed at their
        rows' new place)."""
        old = len(self._leg)
        grow = max(old, at_least, 1)
        # one new array each, the old rows copied in (a stack of old and new would hold the new rows twice)
        values = np.full((old + grow, self.points), np.nan)
        values[:old] = self.values
        self.values = values
        if self.picks is not None:
            picks = np.full((old + grow, self.points), PICK_NONE, PICK_DTYPE)
            picks[:old] = self.picks
            self.picks = picks
        self._leg += [None] * grow
        self._refs += [0] * grow
        self._pooled += [False] * grow
        self._free += list(range(old + grow - 1, old - 1, -1))
        for row, leg in enumerate(self._leg[:old]):
            if leg is not None and self._pooled[row]:
                self._point(leg, row)

    def _point(self, leg: GoalPotential, row: int) -> None:
        leg.values = self.values[row]
        leg.pick = self.picks[row] if self.picks is not None else None

    def hold(self, robot: int, tour: TourPotential) -> None:
        """Robot ``robot``'s episode uses ``tour``'s legs from now on."""
        self.robot_rows[robot] = [self._hold(leg) for leg in tour.legs]
        self.rest[robot] = tour.rest
        self._holding[robot] = True

    def release(self, robot: int) -> None:
        """Robot ``robot``'s episode is over: its rows may go to other legs."""
        if self._holding[robot]:
            for row in self.robot_rows[robot]:
                self._release(int(row))
            self._holding[robot] = False

    def _hold(self, leg: GoalPotential) -> int:
        row = self._row_of.get(id(leg))
        if row is None:  # a shared potential: copied in (and kept in step by the gathers)
            row = self._new_row()
            self.values[row] = leg.values
            if self.picks is not None:
                self.picks[row] = leg.pick
            self._row_of[id(leg)] = row
            self._leg[row] = leg
        self._refs[row] += 1
        return row

    def _release(self, row: int) -> None:
        self._refs[row] -= 1
        if self._refs[row] == 0:
            leg = self._leg[row]
            if self._pooled[row]:  # the potential may outlive its episode: it keeps a copy of its grid
                leg.values = self.values[row].copy()
                leg.pick = self.picks[row].copy() if self.picks is not None else None
            self.values[row] = np.nan  # a pooled potential starts from an empty grid
            if self.picks is not None:
                self.picks[row] = PICK_NONE
            del self._row_of[id(leg)]
            self._leg[row] = None
            self._pooled[row] = False
            self._free.append(row)

    # -- building ----------------------------------------------------------------------------------------

    def build(self, sampler, robots: list[int], drawn: list) -> list[TourPotential]:
        """The potentials of drawn episodes: a fixed task's shared one, or new ones whose last legs are
        checked in one batch, their grids in rows of the pool and their start cells filled together."""
        potentials = [sampler.shared_potential(d[0]) for d in drawn]
        own = [k for k, p in enumerate(potentials) if p is None]
        if own:
            targets = [np.asarray(drawn[k][0][1:], float) for k in own]
            self._reserve(sum(len(t) for t in targets))
            rows = [self._new_row() for _ in range(sum(len(t) for t in targets))]
            storage = [(self.values[r], self.picks[r] if self.picks is not None else None) for r in rows]
            legs = GoalPotential.many(self.dep, np.concatenate(targets), storage)
            for row, leg in zip(rows, legs):
                self._row_of[id(leg)] = row
                self._leg[row] = leg
                self._pooled[row] = True
            first = np.cumsum([0] + [len(t) for t in targets])
            for m, k in enumerate(own):
                potentials[k] = sampler.new_potential(drawn[k][0], legs[first[m]:first[m + 1]])
            starts = np.array([drawn[k][0][0] for k in own], float)
            i, j = cells(self.dep, starts[:, 0], starts[:, 1])
            fill_cells(self.values, np.asarray(rows)[first[:-1]], i, j, self._leg.__getitem__, self.picks, in_rows=True)
        return potentials

    # -- gathers -----------------------------------------------------------------------------------------

    def _rows(self, stage: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.minimum(stage, self.robot_rows.shape[1] - 1)
        return self.robot_rows[self._everyone, k], self.rest[self._everyone, k]

    def gather(self, x: np.ndarray, y: np.ndarray, stage: np.ndarray, targets: np.ndarray, corners: bool,
               compiled: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """(the shaping potential at each robot's (x, y) for its stage, and with ``corners`` where its shortest
        route to ``targets`` (N, 2) first touches a clearance circle), computing missing grid values on the way:
        a compiled loop where ``compiled``, else :func:`bilinear_batch` and :func:`first_corner_batch`."""
        rows, rest = self._rows(stage)
        if not compiled:
            values = bilinear_batch(self.values, rows, x, y, self.dep, self._leg.__getitem__, self.picks) + rest
            if not corners:
                return values, None
            return values, first_corner_batch(self.values, self.picks, rows, x, y, self.dep, self._leg.__getitem__, targets)
        from sweeper_env.kernels import step as ks

        n, dep = len(rows), self.dep
        values, missing = np.empty(n), np.empty(n, np.bool_)
        out_c = np.empty((n, 2)) if corners else _NO_CORNERS[0]

        def gather() -> int:  # reads dep.corner anew: filling cells may grow the departure tables
            picks, table = (self.picks, dep.corner) if corners else (_NO_PICKS, _NO_CORNERS)
            return ks.gather(self.values, picks, dep.slot, table, corners, rows, rest, x, y, dep.origin[0], dep.origin[1],
                             dep.spacing, dep.shape[0], dep.shape[1], targets, values, out_c, missing)

        if gather():
            i, j = cells(dep, x[missing], y[missing])
            stale = rows[missing]
            fill_cells(self.values, stale, i, j, self._leg.__getitem__, self.picks, in_rows=all(self._pooled[r] for r in stale.tolist()))
            gather()
        return values, out_c if corners else None
