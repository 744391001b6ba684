"""Tests of the nearest-vertex index (aerial_cap_planner.core.planning.neighbors)."""
import math

import numpy as np
import pytest

from aerial_cap_planner.core.planning.metric import DISTANCE_BOUND_SCALE, LimitsArray, nearest, quasi_metric_many
from aerial_cap_planner.core.planning.neighbors import IndexConfig, VertexIndex
from aerial_cap_planner.core.planning.trajectory import AxisLimits

LIMITS = LimitsArray.of([AxisLimits(0.5, 1.0, 4.0, 20.0), AxisLimits(1.5, 3.0, 12.0, 60.0)])
WRAP = np.array([False, True])


def tree(rng, n: int, spread: float = 3.0) -> np.ndarray:
    """n states [y, yd, ydd] of the two axes, the second an angle beyond +-pi (wrapped)."""
    V, A = LIMITS.v_max, LIMITS.a_max
    return np.hstack([rng.uniform(-spread, spread, (n, 2)) * [1.0, 2.0], rng.uniform(-0.5, 0.5, (n, 2)) * V,
                      rng.uniform(-0.3, 0.3, (n, 2)) * A])


def sample(rng, spread: float = 3.5) -> np.ndarray:
    return np.concatenate([rng.uniform(-spread, spread, 2) * [1.0, 2.0], rng.uniform(-0.5, 0.5, 2) * LIMITS.v_max,
                           np.zeros(2)])


def distance_bound(X: np.ndarray, x: np.ndarray, wrap=WRAP) -> np.ndarray:
    """max over the axes of 0.8 |dp| / V (wrapped), by brute force."""
    d = x[:2] - X[:, :2]
    d = np.where(wrap, d - 2 * math.pi * np.round(d / (2 * math.pi)), d)
    return (DISTANCE_BOUND_SCALE * np.abs(d) / LIMITS.v_max).max(axis=1)


def test_small_trees_are_searched_whole():
    rng = np.random.default_rng(1)
    X = tree(rng, 500)
    index = VertexIndex(np.arange(6), LIMITS, WRAP, IndexConfig(exact_below=501))
    for _ in range(50):
        x = sample(rng)
        answer = index.query(X, 500, x)
        assert answer.row == int(np.argmin(quasi_metric_many(X, x, LIMITS, WRAP)))
        assert answer.certified and not answer.indexed


@pytest.mark.parametrize("wrap", [(False, True), (False, False), (True, True)])
def test_candidates_are_the_smallest_bounds(wrap):
    """The index's candidates are the k smallest bounds of brute force: on a grid over both axes, over the first
    one with the second wrapped (a sample near +pi is near the vertices near -pi), and with no grid axis."""
    from aerial_cap_planner.core.planning.neighbors import _k_smallest
    rng = np.random.default_rng(2)
    X = tree(rng, 3000)
    X[:1000, 0] = rng.normal(0.0, 0.05, 1000)                            # a dense cluster, as real trees have
    wrap = np.array(wrap)
    index = VertexIndex(np.arange(6), LIMITS, wrap, IndexConfig(candidates=20, exact_below=1))
    index.query(X, 3000, sample(rng))                                    # builds the grid
    Z, start, order, lo, h, shape = index._grid
    for _ in range(60):
        x = sample(rng, spread=rng.choice([0.1, 3.5, 8.0]))             # inside the cluster, the tree, far away
        rows, bounds = _k_smallest(Z, start, order, index._axes, lo, h, shape, index._scaled(x[:2]),
                                   index._period, 20)
        brute = distance_bound(X, x, wrap)
        assert np.allclose(np.sort(brute)[:20], np.sort(bounds), atol=1e-12) and bounds[0] == bounds.max()
        assert np.allclose(brute[rows], bounds, atol=1e-12) and len(set(rows.tolist())) == 20


def test_certified_answers_are_exact_and_most_answers_are_near():
    rng = np.random.default_rng(3)
    n = 3000
    X = tree(rng, n)
    index = VertexIndex(np.arange(6), LIMITS, WRAP, IndexConfig(candidates=32, exact_below=1))
    exact = 0
    for _ in range(200):
        x = sample(rng)
        answer = index.query(X, n, x)
        full = quasi_metric_many(X, x, LIMITS, WRAP)
        assert answer.indexed and answer.evaluated <= 32
        if answer.certified:
            assert answer.row == int(np.argmin(full))
        exact += answer.row == int(np.argmin(full))
        assert full[answer.row] <= 2.0 * full.min()
    assert exact >= 150
    for r in range(0, n, 300):                 # a query equal to a vertex: estimate 0, below every other bound
        answer = index.query(X, n, X[r].copy())
        assert answer.certified and answer.row == r


def test_vertices_added_after_the_build_are_searched():
    """Vertices added since the index was built are candidates: a vertex equal to the query wins (estimate 0)."""
    rng = np.random.default_rng(4)
    X = tree(rng, 1200)
    index = VertexIndex(np.arange(6), LIMITS, WRAP, IndexConfig(candidates=8, exact_below=1, rebuild=512))
    index.query(X, 1000, sample(rng))                                    # built on rows 0 .. 999
    for r in range(1000, 1200, 20):
        answer = index.query(X, r + 1, X[r].copy())
        assert answer.row == r and index._built == 1000
    X = np.vstack([X, tree(rng, 400)])
    index.query(X, 1600, sample(rng))
    assert index._built == 1600                                          # rebuilt after 512 more


@pytest.mark.parametrize("k", [1, 32])
def test_candidates_beyond_the_tree_make_the_exact_search(k):
    rng = np.random.default_rng(5)
    X = tree(rng, k)
    index = VertexIndex(np.arange(6), LIMITS, WRAP, IndexConfig(candidates=64, exact_below=1))
    for _ in range(20):
        x = sample(rng)
        answer = index.query(X, k, x)
        assert answer.certified and answer.row == nearest(X, x, LIMITS, WRAP)[0]


def test_candidates_include_the_flexible_axes_in_the_bound():
    """At a level with a flexible component (a third axis, not gridded), the candidates are still the k smallest
    b over all three axes: a vertex near in the surface coordinates but far in height is not one of them."""
    from aerial_cap_planner.core.planning.neighbors import _k_smallest
    rng = np.random.default_rng(6)
    limits = LimitsArray.of([AxisLimits(0.5, 1.0, 4.0, 20.0)] * 2 + [AxisLimits(0.2, 0.5, 2.0, 10.0)])
    wrap = np.zeros(3, dtype=bool)
    n = 4000
    X = np.hstack([rng.uniform(-3, 3, (n, 2)), rng.uniform(0.5, 2.0, (n, 1)), rng.uniform(-0.2, 0.2, (n, 3)),
                   np.zeros((n, 3))])
    index = VertexIndex(np.arange(9), limits, wrap, IndexConfig(candidates=16, exact_below=1))
    index.query(X, n, X[0])
    Z, start, order, lo, h, shape = index._grid
    assert shape[0] > 1 and shape[1] > 1
    for _ in range(40):
        x = np.concatenate([rng.uniform(-3, 3, 2), rng.uniform(0.5, 2.0, 1), np.zeros(6)])
        rows, bounds = _k_smallest(Z, start, order, index._axes, lo, h, shape, index._scaled(x[:3]),
                                   index._period, 16)
        brute = (DISTANCE_BOUND_SCALE * np.abs(X[:, :3] - x[:3]) / limits.v_max).max(axis=1)
        assert np.allclose(np.sort(brute)[:16], np.sort(bounds), atol=1e-12)
        assert np.allclose(brute[rows], bounds, atol=1e-12)
        answer = index.query(X, n, x)
        full = quasi_metric_many(X, x, limits)
        assert full[answer.row] <= full[rows].min() + 1e-12      # the best of the candidates, by the estimate
