"""A uniform grid over axis-aligned boxes: which boxes come near which query boxes, without testing every pair.

The clearance checks' broad phase asks, for many query boxes (segments', arcs'), which obstacle boxes lie within
a cutoff. Testing all pairs costs queries x obstacles; bucketing the obstacles into grid cells of about one
obstacle each makes it cost about the number of pairs that are actually near.
"""

from __future__ import annotations

import numpy as np


def ranges(start: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flatten the integer ranges [start_k, start_k + count_k): (k of each element, the element)."""
    count = np.asarray(count, int)
    which = np.repeat(np.arange(len(count)), count)
    offset = np.arange(len(which)) - np.repeat(np.cumsum(count) - count, count)
    return which, np.asarray(start, int)[which] + offset


def rectangles(c0: np.ndarray, c1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells of the integer rectangles [c0, c1] (both (K, 2), inclusive): (k, cell x, cell y) of each."""
    size = np.maximum(c1 - c0 + 1, 0)
    which, flat = ranges(np.zeros(len(c0), int), size[:, 0] * size[:, 1])
    return which, c0[which, 0] + flat // size[which, 1], c0[which, 1] + flat % size[which, 1]


class BoxGrid:
    """Boxes ``lo``, ``hi`` (n, 2) bucketed into square cells of side ``cell``, for :meth:`near` queries."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, cell: float):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.origin = self.lo.min(axis=0)
        self.cell = float(cell)
        self.shape = self._cell_of(self.hi.max(axis=0)) + 1
        box, cx, cy = rectangles(self._cell_of(self.lo), self._cell_of(self.hi))
        key = cx * self.shape[1] + cy
        order = np.argsort(key, kind="stable")
        self.boxes = box[order]
        self.start = np.searchsorted(key[order], np.arange(self.shape[0] * self.shape[1] + 1))

    def _cell_of(self, p: np.ndarray) -> np.ndarray:
        return np.floor((p - self.origin) / self.cell).astype(int)

    def near(self, lo: np.ndarray, hi: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
        """(query, box) pairs whose boxes come within ``cutoff`` on both axes, in order of query.

        The same pairs as testing every query against every box, each once.
        """
        qlo, qhi = lo - cutoff, hi + cutoff
        top = self.shape - 1
        query, cx, cy = rectangles(np.clip(self._cell_of(qlo), 0, top), np.clip(self._cell_of(qhi), 0, top))
        key = cx * self.shape[1] + cy
        which, slot = ranges(self.start[key], self.start[key + 1] - self.start[key])
        query, box, key = query[which], self.boxes[slot], key[which]
        hit = np.all(qlo[query] <= self.hi[box], axis=1) & np.all(qhi[query] >= self.lo[box], axis=1)
        query, box, key = query[hit], box[hit], key[hit]
        # A box spanning several cells a query covers is found in each: keep it in the one cell that holds the
        # lower corner of the two boxes' overlap.
        corner = np.clip(self._cell_of(np.maximum(qlo[query], self.lo[box])), 0, top)
        once = corner[:, 0] * self.shape[1] + corner[:, 1] == key
        return query[once], box[once]


__all__ = ["BoxGrid", "ranges", "rectangles"]
