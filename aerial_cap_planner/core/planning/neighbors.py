"""Nearest vertex of a growing tree by the quasi-metric (paper Sec. VI-B) at every tree size.

`metric.nearest` prunes the scan with lower bounds of the estimate, but it still computes every vertex's bound,
and a search that samples far from its tree finds a long best estimate that leaves about 40 % of the tree to
estimate: 1.2-1.4 ms per query at 20 000 vertices, more than a third of an iteration (docs/planner.md). A k-d tree
cannot search the quasi-metric itself (it is not a norm), but an index can search the distance part of its bound,

    b(x0, x1) = max_i 0.8 |p1_i - p0_i| / V_i,

the Chebyshev distance between the positions scaled per axis by 0.8 / V (periodic on wrapped axes). Wherever the
estimate does not undercut its distance bound (metric.py: never with the shipped limits), b is below the estimate.

`VertexIndex` searches the whole tree with `metric.pruned_nearest` while the tree has fewer than `exact_below`
vertices. From then on it searches, with the same pruned search, the `candidates` vertices with the smallest b
and every vertex added since the index was last built (every `rebuild` additions). The index is a uniform grid
over the surface coordinates that are not wrapped (scaled as b; about 4 vertices per cell), its vertices sorted by
cell; the columns of cells outward from the sample's, and in each the cells outward from its row, are scanned for
the k smallest b, skipping those farther than the k-th b found so far (an exact k nearest neighbours in b, the
other axes included in the distance). One compiled call (numba) does that and the pruned search; a scipy
cKDTree giving the same candidates took 163 µs per query at 20 000 vertices in a search, 8 % of an iteration,
against 64 µs (docs/planner.md).

That is an approximate nearest neighbour: a vertex outside the candidates whose velocity matches the sample much
better can be nearer by the estimate. Whether an answer is the exact one
is known per query: it is when the best estimate found is below the bound b of the k-th candidate, which no
vertex outside the candidates undercuts (a certified query; `Answer.certified`). How often answers are exact, and
how much longer their estimates are when not: `docs/analysis/nearest_share.py --check`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from aerial_cap_planner.core.planning.metric import DISTANCE_BOUND_SCALE, LimitsArray, pruned_nearest

_PER_CELL = 4.0        # vertices per grid cell on average


@dataclass(frozen=True)
class IndexConfig:
    """Where the index takes over from the exact scan, how many candidates it gives and how often it is rebuilt."""

    candidates: int = 64       # vertices with the smallest bound b taken from the index
    exact_below: int = 2000    # the whole tree is searched while it has fewer vertices
    rebuild: int = 256         # vertices added before the index is rebuilt (they are searched meanwhile)


@dataclass
class Answer:
    """One nearest-vertex query's result."""

    row: int
    evaluated: int       # quasi-metric estimates computed
    indexed: bool        # the index's candidates were searched (not the whole tree)
    certified: bool      # the answer is the whole tree's argmin (always true when not indexed)


@njit(cache=True)
def _b(Z, r, z, period):
    """Chebyshev distance between scaled positions, periodic where period > 0: the bound b."""
    b = 0.0
    for i in range(z.shape[0]):
        d = abs(z[i] - Z[r, i])
        if period[i] > 0.0:
            d = min(d, period[i] - d)
        b = max(b, d)
    return b


@njit(cache=True)
def _insert(heap_b, heap_row, count, b, r):
    """Keep the k smallest (b, r) in a max-heap (heap_b[0] the largest kept); returns the new count."""
    k = heap_b.shape[0]
    if count < k:                                   # sift up
        j = count
        while j > 0 and heap_b[(j - 1) // 2] < b:
            heap_b[j], heap_row[j] = heap_b[(j - 1) // 2], heap_row[(j - 1) // 2]
            j = (j - 1) // 2
        heap_b[j], heap_row[j] = b, r
        return count + 1
    if b >= heap_b[0]:
        return count
    j = 0                                           # replace the largest, sift down
    while True:
        c = 2 * j + 1
        if c >= k:
            break
        if c + 1 < k and heap_b[c + 1] > heap_b[c]:
            c += 1
        if heap_b[c] <= b:
            break
        heap_b[j], heap_row[j] = heap_b[c], heap_row[c]
        j = c
    heap_b[j], heap_row[j] = b, r
    return count


@njit(cache=True)
def _scan_cell(Z, start, order, c, z, period, best_b, best_row, count):
    for p in range(start[c], start[c + 1]):
        r = order[p]
        count = _insert(best_b, best_row, count, _b(Z, r, z, period), r)
    return count


@njit(cache=True)
def _cell_of(q, lo, h, cells):
    """The cell of a position on one grid axis, clamped to the grid (0 when the axis is absent: h = inf)."""
    if math.isinf(h):
        return 0
    return min(max(int(math.floor((q - lo) / h)), 0), cells - 1)


@njit(cache=True)
def _gap(q, i, lo, h):
    """Distance from q to cell i of one grid axis (0 when the axis is absent), a lower bound of b on that axis."""
    if math.isinf(h):
        return 0.0
    return max(0.0, lo + i * h - q, q - lo - (i + 1) * h)


@njit(cache=True)
def _k_smallest(Z, start, order, axes, lo, h, shape, z, period, k):
    """The k rows of Z with the smallest b to z and those b (a heap: the largest first). Columns of cells outward
    from z's, and in each the cells outward from z's row, skipping (with all further ones that way) those whose
    distance to z, a lower bound of their rows' b, exceeds the k-th b found so far."""
    best_b = np.full(k, np.inf)
    best_row = np.full(k, -1, dtype=np.int64)
    nx, ny = shape[0], shape[1]
    qx = z[axes[0]] if axes[0] >= 0 else 0.0
    qy = z[axes[1]] if axes[1] >= 0 else 0.0
    cx, cy = _cell_of(qx, lo[0], h[0], nx), _cell_of(qy, lo[1], h[1], ny)
    count = 0
    open_x = np.array([True, True])                  # directions of the columns still worth a look
    for di in range(max(nx, ny)):
        for side in range(2):
            i = cx - di if side == 0 else cx + di
            if not open_x[side] or (di == 0 and side == 1):
                continue
            if i < 0 or i >= nx:
                open_x[side] = False
                continue
            gx = _gap(qx, i, lo[0], h[0])
            if count == k and gx > best_b[0]:
                open_x[side] = False
                continue
            for dj in range(ny):
                lower = cy - dj >= 0 and (count < k or max(gx, _gap(qy, cy - dj, lo[1], h[1])) <= best_b[0])
                if lower:
                    count = _scan_cell(Z, start, order, i * ny + cy - dj, z, period, best_b, best_row, count)
                upper = dj > 0 and cy + dj < ny and (count < k or max(gx, _gap(qy, cy + dj, lo[1], h[1]))
                                                     <= best_b[0])
                if upper:
                    count = _scan_cell(Z, start, order, i * ny + cy + dj, z, period, best_b, best_row, count)
                if not lower and not upper and dj > 0:
                    break
        if not open_x[0] and not open_x[1]:
            break
    return best_row[:count], best_b[:count]


@njit(cache=True)
def _indexed_nearest(X, n, built, Z, start, order, axes, lo, h, shape, z, period, k, columns, x1, constants,
                     wrap, distance_scale):
    """The pruned search (metric.pruned_nearest) over the k smallest b of the indexed rows and the rows added since;
    the row, its estimate, the estimates computed and the k-th b (inf when fewer rows)."""
    rows, b = _k_smallest(Z, start, order, axes, lo, h, shape, z, period, k)
    candidates = np.empty(rows.shape[0] + n - built, dtype=np.int64)
    candidates[:rows.shape[0]] = rows
    candidates[rows.shape[0]:] = np.arange(built, n)
    row, best, evaluated = pruned_nearest(X, candidates, columns, x1, constants, wrap, distance_scale)
    kth = b[0] if rows.shape[0] == k else np.inf
    return row, best, evaluated, kth


class VertexIndex:
    """The nearest-vertex search of one search level: its columns of the tree, limits and wrapped axes."""

    def __init__(self, columns: np.ndarray, limits: LimitsArray, wrap, config: IndexConfig = IndexConfig()):
        m = limits.dim
        self.columns = np.asarray(columns, dtype=np.int64)
        self.limits = limits
        self.wrap = np.asarray(wrap, dtype=np.bool_).reshape(-1)
        self.config = config
        self._constants = limits.constants
        self._scale = DISTANCE_BOUND_SCALE / limits.v_max
        self._period = np.where(self.wrap, 2.0 * math.pi * self._scale, 0.0)
        self._positions = self.columns[:m]
        # The grid's axes: the surface coordinates (the first two) that are not wrapped; -1: none.
        gridded = [i for i in range(min(m, 2)) if not self.wrap[i]]
        self._axes = np.array((gridded + [-1, -1])[:2], dtype=np.int64)
        self._built = 0           # vertices in the index: rows 0 .. _built - 1
        self._grid = None

    def _scaled(self, positions: np.ndarray) -> np.ndarray:
        """Positions scaled so that the Chebyshev distance is the bound b, wrapped axes into [0, period)."""
        z = positions * self._scale
        if self.wrap.any():
            w = self.wrap
            z[..., w] = np.mod(z[..., w], self._period[w])
        return z

    def _build(self, X: np.ndarray, n: int) -> None:
        """The grid over rows 0 .. n-1: about _PER_CELL vertices per cell, spanning their bounding box."""
        Z = np.ascontiguousarray(self._scaled(X[:n, self._positions]))
        gridded = [a for a in self._axes if a >= 0]
        cells_per_axis = max(1, int((n / _PER_CELL) ** (1.0 / max(len(gridded), 1))))
        lo, h, shape = np.zeros(2), np.full(2, np.inf), np.ones(2, dtype=np.int64)
        cells = [np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)]
        for g, a in enumerate(self._axes):
            if a < 0:
                continue
            lo[g] = Z[:, a].min()
            span = Z[:, a].max() - lo[g]
            shape[g] = cells_per_axis if span > 0 else 1
            h[g] = span / shape[g] if span > 0 else 1.0
            cells[g] = np.clip(np.floor((Z[:, a] - lo[g]) / h[g]).astype(np.int64), 0, shape[g] - 1)
        index = cells[0] * shape[1] + cells[1]                 # cell (i, j) is i * ny + j, as _k_smallest reads it
        order = np.argsort(index, kind="stable")
        start = np.searchsorted(index[order], np.arange(shape[0] * shape[1] + 1))
        self._grid = (Z, start.astype(np.int64), order.astype(np.int64), lo, h, shape)
        self._built = n

    def query(self, X: np.ndarray, n: int, x1: np.ndarray) -> Answer:
        """The vertex among rows 0 .. n-1 of X (the tree) nearest to x1 (the level's [y, yd, ydd])."""
        cfg = self.config
        if n < cfg.exact_below:
            row, _, evaluated = pruned_nearest(X, np.arange(n), self.columns, x1, self._constants, self.wrap,
                                               DISTANCE_BOUND_SCALE)
            return Answer(int(row), int(evaluated), False, True)
        if self._grid is None or n - self._built >= cfg.rebuild or n < self._built:
            self._build(X, n)
        Z, start, order, lo, h, shape = self._grid
        k = min(cfg.candidates, self._built)
        row, best, evaluated, kth = _indexed_nearest(
            X, n, self._built, Z, start, order, self._axes, lo, h, shape, self._scaled(x1[:self.limits.dim]),
            self._period, k, self.columns, x1, self._constants, self.wrap, DISTANCE_BOUND_SCALE)
        # Every vertex outside the candidates has b >= the k-th candidate's, and b is below its estimate.
        return Answer(int(row), int(evaluated), True, k == self._built or best < kth)
