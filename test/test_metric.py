"""Tests of the approximate quasi-metric (aerial_cap_planner.core.planning.metric)."""
import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from aerial_cap_planner.core.planning.metric import LimitsArray, quasi_metric, quasi_metric_many
from aerial_cap_planner.core.planning.trajectory import (
    AxisLimits,
    TaskState,
    admissible_velocity_range,
    plan_task_trajectory,
)

PLANNER_LIMITS = [AxisLimits(1.0, 2.0, 10.0, 100.0), AxisLimits(1.0, 2.0, 10.0, 100.0),
                  AxisLimits(2.0, 3.0, 15.0, 150.0)]


def random_limits(rng) -> AxisLimits:
    return AxisLimits(rng.uniform(0.3, 3.0), rng.uniform(0.5, 5.0), rng.uniform(1.0, 30.0), rng.uniform(5.0, 300.0))


def random_states(rng, limits, n: int, at_end: bool = False, spread: float = 3.0) -> np.ndarray:
    """n admissible states (rows [y, yd, ydd]) with positions uniform in +-spread."""
    m = len(limits)
    X = np.empty((n, 3 * m))
    X[:, :m] = rng.uniform(-spread, spread, (n, m))
    for i, lim in enumerate(limits):
        for k in range(n):
            while True:
                a = rng.uniform(-lim.a_max, lim.a_max)
                lo, hi = admissible_velocity_range(a, lim, at_end)
                if lo <= hi:
                    break
            X[k, m + i], X[k, 2 * m + i] = rng.uniform(lo, hi), a
    return X


def rank_correlation(rng, n_pairs: int, fixed_limits: bool, spread: float) -> float:
    estimates, durations = [], []
    for _ in range(n_pairs):
        limits = PLANNER_LIMITS if fixed_limits else [random_limits(rng) for _ in range(3)]
        x0 = random_states(rng, limits, 1)[0]
        x1 = random_states(rng, limits, 1, at_end=True)[0]
        if spread < 3.0:
            x1[:3] = x0[:3] + rng.uniform(-spread, spread, 3)
        estimates.append(quasi_metric(x0, x1, limits))
        durations.append(plan_task_trajectory(TaskState.from_vector(x0), TaskState.from_vector(x1), limits).duration)
    return spearmanr(estimates, durations)[0]


@pytest.mark.parametrize("fixed_limits, spread", [(True, 3.0), (False, 3.0), (True, 0.3), (False, 0.3)])
def test_rank_correlation_with_the_generator(fixed_limits, spread):
    rho = rank_correlation(np.random.default_rng(2015), 1000, fixed_limits, spread)
    print(f"Spearman rho (fixed limits={fixed_limits}, positions +-{spread} m): {rho:.3f}")
    assert rho >= 0.9


def test_zero_on_equal_states():
    rng = np.random.default_rng(1)
    for _ in range(50):
        limits = [random_limits(rng) for _ in range(int(rng.integers(1, 6)))]
        x = random_states(rng, limits, 1)[0]
        assert quasi_metric(x, x, limits) == 0.0
        wrap = rng.random(len(limits)) < 0.5
        y = x.copy()
        y[:len(limits)][wrap] += 2.0 * math.pi * rng.integers(-2, 3, int(wrap.sum()))
        assert quasi_metric(x, y, limits, wrap) == 0.0
        assert quasi_metric(x, x + 1e-3, limits) > 0.0


def test_many_agrees_with_scalar():
    rng = np.random.default_rng(2)
    for m in (2, 3, 5):
        limits = [random_limits(rng) for _ in range(m)]
        X0 = random_states(rng, limits, 200)
        x1 = random_states(rng, limits, 1, at_end=True)[0]
        X0[7] = x1                                              # one vertex equal to the target
        wrap = np.arange(m) == m - 1
        for w in (None, wrap):
            many = quasi_metric_many(X0, x1, limits, w)
            assert many.shape == (200,) and many[7] == 0.0 and np.all(many[np.arange(200) != 7] > 0.0)
            scalar = [quasi_metric(x0, x1, limits, w) for x0 in X0]
            np.testing.assert_allclose(many, scalar, rtol=1e-14, atol=0.0)
        np.testing.assert_array_equal(quasi_metric_many(X0, x1, LimitsArray.of(limits)),
                                      quasi_metric_many(X0, x1, limits))


def test_respects_wrapping():
    limits = PLANNER_LIMITS
    x0 = np.array([0.0, 0.0, 3.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    x1 = np.array([0.0, 0.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    wrap = [False, False, True]
    near = x1.copy()
    near[2] = 2.0 * math.pi - 3.0
    assert quasi_metric(x0, x1, limits, wrap) == quasi_metric(x0, near, limits)
    assert quasi_metric(x0, x1, limits, wrap) < quasi_metric(x0, x1, limits)


def test_is_a_quasi_metric_not_symmetric():
    rng = np.random.default_rng(4)
    X = random_states(rng, PLANNER_LIMITS, 2)
    assert quasi_metric(X[0], X[1], PLANNER_LIMITS) != quasi_metric(X[1], X[0], PLANNER_LIMITS)


def test_rejects_bad_shapes():
    with pytest.raises(ValueError):
        quasi_metric_many(np.zeros((4, 6)), np.zeros(9), PLANNER_LIMITS)


@pytest.mark.parametrize("axes", [2, 4])
def test_pruned_nearest_is_the_full_scan_argmin(axes):
    """The pruned neighbour search returns the argmin of the full scan (the lower bounds never prune the best
    vertex) on trees of admissible states, computing fewer estimates."""
    from aerial_cap_planner.core.planning.metric import DISTANCE_BOUND_SCALE, nearest
    rng = np.random.default_rng(axes)
    limits = LimitsArray.of([AxisLimits(0.5, 1.0, 4.0, 20.0), AxisLimits(1.5, 3.0, 12.0, 60.0)] * (axes // 2))
    wrap = (False, True) * (axes // 2)
    V, A = limits.v_max, limits.a_max
    saved = 0
    for spread in (0.05, 0.5, 3.0):
        n = 3000
        X = np.hstack([rng.uniform(-spread, spread, (n, axes)), rng.uniform(-1, 1, (n, axes)) * V,
                       rng.uniform(-1, 1, (n, axes)) * A])
        for _ in range(100):
            x = np.concatenate([rng.uniform(-spread, spread, axes), rng.uniform(-0.5, 0.5, axes) * V, np.zeros(axes)])
            row, evaluated = nearest(X, x, limits, wrap)
            full = quasi_metric_many(X, x, limits, wrap)
            assert row == int(np.argmin(full))
            saved += n - evaluated
            # the bounds are below every estimate, which is what makes the pruning exact
            d = x[:axes] - X[:, :axes]
            d = np.where(wrap, d - 2 * np.pi * np.round(d / (2 * np.pi)), d)
            bound = np.maximum(DISTANCE_BOUND_SCALE * np.abs(d) / V, np.abs(x[axes:2 * axes] - X[:, axes:2 * axes]) / A)
            assert np.all(bound.max(axis=1) <= full + 1e-12)
    assert saved > 0


def test_pruned_nearest_finds_an_equal_state_behind_a_near_one():
    """A state equal to the query has estimate 0, below its bound (the ramp overheads). Behind an earlier row 1 mm
    away with the same velocity (the same, smallest bound: evaluated first), the equal row is evaluated with that
    row's small estimate as cutoff; the estimate's early exit must not skip it (an axis' own estimate of an equal
    state with its acceleration is not 0). Of equal rows the first one is returned."""
    from aerial_cap_planner.core.planning.metric import nearest
    rng = np.random.default_rng(11)
    limits = LimitsArray.of([AxisLimits(0.5, 1.0, 4.0, 20.0)] * 2)
    V, A = limits.v_max, limits.a_max
    n = 400
    X = np.hstack([rng.uniform(-2, 2, (n, 2)), rng.uniform(-0.5, 0.5, (n, 2)) * V, rng.uniform(-0.5, 0.5, (n, 2)) * A])
    for q in range(100, 150):
        X[q - 100] = X[q] + np.array([1e-3, 0, 0, 0, 0, 0])      # earlier, near, the same velocity and acceleration
    X[300:350] = X[100:150]                                        # later copies: the first one must win
    for q in range(100, 150):
        full = quasi_metric_many(X, X[q], limits)
        assert full[q] == 0.0 < full[q - 100]
        row, _ = nearest(X, X[q].copy(), limits)
        assert row == q == int(np.argmin(full))
