"""The nearest-vertex search's share of a long search's time, per tree size (not averaged over the run: the
search's cost grows with the tree, the rest of an iteration does not).

A search that does not reach its goal grows its tree to 20 000 vertices and more. Every query of the search is
timed, and the wall time between the starts of consecutive queries is the iteration's time. Per bucket of tree
sizes: the mean time of an iteration and of a query, its share, and the estimates computed per query.

    .venv/bin/python docs/analysis/nearest_share.py --scenario low_passage --flexible off --time-limit 900
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np


def main() -> None:
    from ompl import util as ou

    from aerial_cap_planner.core.planning import planner
    from aerial_cap_planner.core.planning.ompl_planner import simple_setup
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="low_passage")
    parser.add_argument("--flexible", default="off", choices=("off", "local", "global"))
    parser.add_argument("--nearest", default="pruned", choices=("pruned", "scan"))
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bucket", type=int, default=2000, help="tree sizes per row of the table")
    args = parser.parse_args()
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    scenario = load_scenario(args.scenario)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    config = replace(planner.PlannerConfig(), flexible=args.flexible, time_limit=args.time_limit,
                     max_iterations=10 ** 9, seed=args.seed, nearest=args.nearest)
    planner.ControlAwarePlanner(loop, config).warm_up(start)

    records = []                     # (vertices, query start, query s, estimates) per query
    search_nearest = planner._Search._nearest

    def timed(search, x_rand, level):
        before = search.stats.metric_evaluations
        began = time.perf_counter()
        row = search_nearest(search, x_rand, level)
        records.append((search.n, began, time.perf_counter() - began, search.stats.metric_evaluations - before))
        return row

    planner._Search._nearest = timed
    setup, ompl_planner = simple_setup(loop, start, scenario.goal, config)
    setup.solve(args.time_limit + 1.0)
    stats = ompl_planner.last_plan.stats
    r = np.array(records)
    n, began, query, estimates = r[:, 0], r[:, 1], r[:, 2], r[:, 3]
    iteration = np.diff(began)
    print(f"{args.scenario}, flexible {args.flexible}, nearest {args.nearest}, seed {args.seed}: {stats.iterations} "
          f"iterations, {stats.accepted_nodes + 1} vertices in {stats.planning_time_s:.0f} s; neighbour search "
          f"{100 * stats.time_s['neighbor'] / stats.planning_time_s:.1f} % of the whole run")
    print("| vertices | iterations | iteration [ms] | query [us] | share | estimates per query (% of the tree) |")
    print("|---|---|---|---|---|---|")
    for lo in range(0, int(n.max()) + 1, args.bucket):
        k = np.flatnonzero((n[:-1] >= lo) & (n[:-1] < lo + args.bucket))
        if k.size == 0:
            continue
        it, q, e = iteration[k].mean(), query[k].mean(), estimates[k].mean()
        print(f"| {lo}-{lo + args.bucket - 1} | {k.size} | {it * 1e3:.2f} | {q * 1e6:.0f} | {100 * q / it:.1f} % | "
              f"{e:.0f} ({100 * e / n[k].mean():.0f} %) |")


if __name__ == "__main__":
    main()
