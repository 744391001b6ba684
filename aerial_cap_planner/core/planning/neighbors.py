"""Nearest vertex of a growing tree by the quasi-metric (paper Sec. VI-B) at every tree size.

`metric.nearest` prunes the scan with lower bounds of the estimate, but it still computes every vertex's bound,
and a search that samples far from its tree finds a long best estimate that leaves about 40 % of the tree to
estimate: 1.2-1.4 ms per query at 20 000 vertices, more than a third of an iteration (docs/planner.md). A k-d tree
cannot search the quasi-metric itself (it is not a norm), but it can search the distance part of its bound,

    b(x0, x1) = max_i 0.8 |p1_i - p0_i| / V_i,

the Chebyshev distance between the positions scaled per axis by 0.8 / V (periodic on wrapped axes). Wherever the
estimate does not undercut its distance bound (metric.py: never with the shipped limits), b is below the estimate.

`VertexIndex` searches the whole tree with `metric.nearest` while the tree has fewer than `exact_below`
vertices. From then on it searches, with the same pruned search, the `candidates` vertices with the smallest b
(a scipy cKDTree over the vertices present when it was last built) and every vertex added since (the tree is
rebuilt every `rebuild` additions). That is an approximate nearest neighbour: a vertex outside the candidates
whose velocity matches the sample much better can be nearer by the estimate. Whether an answer is the exact one
is known per query: it is when the best estimate found is below the bound b of the k-th candidate, which no
vertex outside the candidates undercuts (a certified query; `Answer.certified`). How often answers are exact, and
how much longer their estimates are when not: `docs/analysis/nearest_share.py --check`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from aerial_cap_planner.core.planning.metric import DISTANCE_BOUND_SCALE, LimitsArray, nearest_estimate


@dataclass(frozen=True)
class IndexConfig:
    candidates: int = 64       # vertices with the smallest bound taken from the k-d tree
    exact_below: int = 2000    # the whole tree is searched while it has fewer vertices
    rebuild: int = 256         # vertices added before the k-d tree is rebuilt (they are searched meanwhile)


@dataclass
class Answer:
    row: int
    evaluated: int       # quasi-metric estimates computed
    indexed: bool        # the k-d tree's candidates were searched (not the whole tree)
    certified: bool      # the answer is the whole tree's argmin (always true when not indexed)


class VertexIndex:
    """The nearest-vertex search of one search level: its columns of the tree, limits and wrapped axes."""

    def __init__(self, columns: np.ndarray, limits: LimitsArray, wrap, config: IndexConfig = IndexConfig()):
        m = limits.dim
        self.columns = np.asarray(columns, dtype=np.int64)
        self.limits = limits
        self.wrap = np.asarray(wrap, dtype=np.bool_).reshape(-1)
        self.config = config
        self._scale = DISTANCE_BOUND_SCALE / limits.v_max
        self._period = np.where(self.wrap, 2.0 * math.pi * self._scale, 0.0)
        self._positions = self.columns[:m]
        self._tree: cKDTree | None = None
        self._built = 0           # vertices in the k-d tree: rows 0 .. _built - 1

    def _scaled(self, positions: np.ndarray) -> np.ndarray:
        """Positions scaled so that the Chebyshev distance is the bound b; wrapped axes mapped into [0, period)
        as cKDTree's periodic topology requires."""
        z = positions * self._scale
        if np.any(self.wrap):
            w = self.wrap
            z[..., w] = np.mod(z[..., w], self._period[w])
            z[..., w] = np.where(z[..., w] >= self._period[w], 0.0, z[..., w])     # round-off of np.mod
        return z

    def query(self, X: np.ndarray, n: int, x1: np.ndarray) -> Answer:
        """The vertex among rows 0 .. n-1 of X (the tree) nearest to x1 (the level's [y, yd, ydd])."""
        cfg = self.config
        if n < cfg.exact_below:
            row, _, evaluated = nearest_estimate(X[:n], x1, self.limits, self.wrap, columns=self.columns)
            return Answer(row, evaluated, False, True)
        if self._tree is None or n - self._built >= cfg.rebuild or n < self._built:
            self._tree = cKDTree(self._scaled(X[:n, self._positions]),
                                 boxsize=self._period if np.any(self.wrap) else None)
            self._built = n
        k = min(cfg.candidates, self._built)
        bounds, rows = self._tree.query(self._scaled(x1[:self.limits.dim]), k=k, p=np.inf)
        rows = np.concatenate([np.atleast_1d(rows), np.arange(self._built, n)])
        row, best, evaluated = nearest_estimate(X, x1, self.limits, self.wrap, columns=self.columns, rows=rows)
        # Every vertex outside the candidates has b >= the k-th candidate's, and b is below its estimate.
        certified = k == self._built or best < float(np.atleast_1d(bounds)[-1])
        return Answer(row, evaluated, True, certified)
