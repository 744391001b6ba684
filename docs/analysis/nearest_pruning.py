"""How well the nearest-vertex search's lower bounds prune (core/planning/metric.py), and whether they are bounds.

1. The velocity bound |v1 - v0| / A + 2 K tau against the estimate, on random pairs of admissible states (random
   limits, 2-4 axes, positions within +-5 cm .. +-3 m, velocities within +-V, accelerations within +-A): the
   smallest estimate / bound ratio must stay >= 1.
2. On random trees of 20 000 vertices (3 axes: the floor's two and the vehicle height of low_passage), the number
   of estimates `metric.nearest` computes per query, and whether it returns the full scan's argmin.

    .venv/bin/python docs/analysis/nearest_pruning.py [--pairs-trials 40] [--queries 300]
"""
from __future__ import annotations

import argparse

import numpy as np

from aerial_cap_planner.core.planning import metric
from aerial_cap_planner.core.planning.trajectory import AxisLimits


def velocity_bound_ratio(trials: int, rows: int, rng: np.random.Generator) -> float:
    worst = np.inf
    for _ in range(trials):
        m = int(rng.integers(2, 5))
        limits = metric.LimitsArray.of([AxisLimits(rng.uniform(0.2, 1.5), rng.uniform(0.3, 2.0), rng.uniform(1, 8),
                                                   rng.uniform(5, 40)) for _ in range(m)])
        scale = rng.choice([0.05, 0.3, 1.0, 3.0])
        X = np.concatenate([rng.uniform(-scale, scale, (rows, m)), rng.uniform(-1, 1, (rows, m)) * limits.v_max,
                            rng.uniform(-1, 1, (rows, m)) * limits.a_max], axis=1)
        x1 = np.concatenate([rng.uniform(-scale, scale, m), rng.uniform(-1, 1, m) * limits.v_max,
                             rng.uniform(-1, 1, m) * limits.a_max])
        estimate = metric.quasi_metric_many(X, x1, limits)
        bound = np.max(np.abs(x1[m:2 * m] - X[:, m:2 * m]) / limits.a_max + 2.0 * limits.constants[:, 8], axis=1)
        worst = min(worst, float(np.min(estimate / bound)))
    return worst


def evaluations(spread: float, queries: int, rng: np.random.Generator, n: int = 20000, checked: int = 50):
    limits = metric.LimitsArray.of([AxisLimits(0.6, 1.0, 4.0, 20.0)] * 2 + [AxisLimits(0.3, 0.6, 2.0, 10.0)])
    m = limits.dim
    X = np.concatenate([rng.uniform(-spread, spread, (n, m)), rng.uniform(-1, 1, (n, m)) * 0.5 * limits.v_max,
                        rng.uniform(-1, 1, (n, m)) * 0.3 * limits.a_max], axis=1)
    counts, wrong = [], 0
    for q in range(queries):
        x1 = np.concatenate([rng.uniform(-spread, spread, m), rng.uniform(-1, 1, m) * 0.5 * limits.v_max, np.zeros(m)])
        row, count = metric.nearest(X, x1, limits)
        counts.append(count)
        if q < checked:
            wrong += int(np.argmin(metric.quasi_metric_many(X, x1, limits))) != row
    return np.array(counts), wrong, checked


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs-trials", type=int, default=40, help="trials of 50 000 pairs each")
    parser.add_argument("--queries", type=int, default=300)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    ratio = velocity_bound_ratio(args.pairs_trials, 50000, rng)
    print(f"velocity bound: smallest estimate / bound over {args.pairs_trials * 50000} pairs = {ratio:.4f}")
    for spread in (0.5, 3.0):
        counts, wrong, checked = evaluations(spread, args.queries, rng)
        print(f"random tree of 20000 vertices, spread {spread} m: estimates per query median {np.median(counts):.0f}, "
              f"mean {counts.mean():.0f} ({100 * counts.mean() / 20000:.1f} %); argmin differs from the full scan in "
              f"{wrong} of {checked} queries")


if __name__ == "__main__":
    main()
