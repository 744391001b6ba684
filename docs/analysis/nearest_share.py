"""The nearest-vertex search's share of a long search's time, per tree size, for the grid search (`--nearest
grid`, the default) and, on the very same queries, the pruned scan (`--nearest pruned`).

A search that does not reach its goal grows its tree to 20 000 vertices and more. Each query is answered by the
planner's search (timed, used: the grid from planner.GRID_MIN_VERTICES vertices on, the pruned scan below) and the
pruned scan is timed on the same query and tree (in alternating order; checked to give the same vertex) and left
out of the iteration's time. Per bucket of tree sizes: the mean time of an iteration and of each search, and
each search's share of an iteration (the pruned scan's as if it had been the one used).

    .venv/bin/python docs/analysis/nearest_share.py --scenario low_passage --flexible off --time-limit 900
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np


def main() -> None:
    from ompl import util as ou

    from aerial_cap_planner.core.planning import metric, planner
    from aerial_cap_planner.core.planning.ompl_planner import simple_setup
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="low_passage")
    parser.add_argument("--flexible", default="off", choices=("off", "local", "global"))
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bucket", type=int, default=2000, help="tree sizes per row of the table")
    args = parser.parse_args()
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    scenario = load_scenario(args.scenario)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    config = replace(planner.PlannerConfig(), flexible=args.flexible, time_limit=args.time_limit,
                     max_iterations=10 ** 9, seed=args.seed, nearest="grid")
    planner.ControlAwarePlanner(loop, config).warm_up(start)

    records = []                     # (vertices, call start, grid s, pruned s) per query
    used = planner._Search._nearest

    def both(search, x_rand, level):
        # The two in alternating order: the second one finds the tree in the cache.
        cols, limits, wrap = search.metric_args[level]
        began = time.perf_counter()
        for first in ((True, False) if len(records) % 2 else (False, True)):
            t0 = time.perf_counter()
            if first:
                row = used(search, x_rand, level)
                grid = time.perf_counter() - t0
            else:
                other, _ = metric.nearest(search.X[:search.n], x_rand[cols], limits, wrap, columns=cols)
                pruned = time.perf_counter() - t0
        if other != row:
            raise AssertionError(f"the pruned scan and the grid differ at {search.n} vertices")
        records.append((search.n, began, grid, pruned))
        return row

    planner._Search._nearest = both
    setup, ompl_planner = simple_setup(loop, start, scenario.goal, config)
    setup.solve(args.time_limit + 1.0)
    stats = ompl_planner.last_plan.stats
    r = np.array(records)
    n, began, grid, pruned = r[:, 0], r[:, 1], r[:, 2], r[:, 3]
    iteration = np.diff(began) - pruned[:-1]           # wall time of an iteration without the shadow scan
    print(f"{args.scenario}, flexible {args.flexible}, seed {args.seed}: {stats.iterations} iterations, "
          f"{stats.accepted_nodes + 1} vertices, {stats.planning_time_s:.0f} s (the shadow scans included)")
    print("| vertices | iterations | iteration [ms] | grid [us] | pruned scan [us] | grid share | pruned share |")
    print("|---|---|---|---|---|---|---|")
    for lo in range(0, int(n.max()) + 1, args.bucket):
        k = np.flatnonzero((n[:-1] >= lo) & (n[:-1] < lo + args.bucket))
        if k.size == 0:
            continue
        it, g, p = iteration[k].mean(), grid[k].mean(), pruned[k].mean()
        print(f"| {lo}-{lo + args.bucket - 1} | {k.size} | {it * 1e3:.2f} | {g * 1e6:.0f} | {p * 1e6:.0f} | "
              f"{100 * g / it:.1f} % | {100 * p / (it - g + p):.1f} % |")


if __name__ == "__main__":
    main()
