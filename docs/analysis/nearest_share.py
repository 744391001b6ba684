r"""The nearest-vertex search's share of a long search's time, per tree size (not averaged over the run: the
search's cost grows with the tree, the rest of an iteration does not).

A search that does not reach its goal grows its tree to 20 000 vertices and more. Every query of the search is
timed, and the wall time between the starts of consecutive queries is the iteration's time. Per bucket of tree
sizes: the mean time of an iteration and of a query, its share, and the estimates computed per query.

With `--check` (meaningful for `--nearest index`), every query is also answered by the exact pruned scan, untimed
(its time is taken out of the iteration's): per bucket, the share of queries whose answer is the exact one, the
share certified exact by the index itself, and the mean and largest ratio of the answer's estimate to the exact
nearest estimate (1: the exact nearest vertex's estimate).

    .venv/bin/python docs/analysis/nearest_share.py --scenario low_passage --flexible off --time-limit 900

At a flexible level (the vehicle height planned too: three axes, the third one only in the distance, not in the
index's grid), on a search that cannot reach its goal: low_passage with its beam lowered to 0.30 m, where no
height within the component's range passes,

    sed 's/position: \[0.0, 0.0, 1.5\]}   # from 0.50 m/position: [0.0, 0.0, 1.3]}   # from 0.30 m/' \
        config/scenarios/low_passage.yaml > /tmp/low_beam.yaml
    .venv/bin/python docs/analysis/nearest_share.py --scenario-file /tmp/low_beam.yaml --flexible global \
        --time-limit 700
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np


def main() -> None:
    from ompl import util as ou

    from aerial_cap_planner.core.planning import planner
    from aerial_cap_planner.core.planning.metric import nearest, quasi_metric_many
    from aerial_cap_planner.core.planning.ompl_planner import simple_setup
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="low_passage")
    parser.add_argument("--scenario-file", default=None, help="any scenario YAML file (instead of --scenario)")
    parser.add_argument("--flexible", default="off", choices=("off", "local", "global"))
    parser.add_argument("--nearest", default="index", choices=("index", "pruned", "scan"))
    parser.add_argument("--candidates", type=int, default=planner.PlannerConfig().nearest_candidates)
    parser.add_argument("--exact-below", type=int, default=planner.PlannerConfig().nearest_exact_below)
    parser.add_argument("--check", action="store_true", help="compare every answer with the exact pruned scan's")
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bucket", type=int, default=2000, help="tree sizes per row of the table")
    args = parser.parse_args()
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    scenario = load_scenario(path=args.scenario_file) if args.scenario_file else load_scenario(args.scenario)
    shown = args.scenario_file or args.scenario
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    config = replace(planner.PlannerConfig(), flexible=args.flexible, time_limit=args.time_limit,
                     max_iterations=10 ** 9, seed=args.seed, nearest=args.nearest,
                     nearest_candidates=args.candidates, nearest_exact_below=args.exact_below)
    planner.ControlAwarePlanner(loop, config).warm_up(start)

    # per query: vertices, start, query s, estimates, check s, exact answer, estimate ratio, certified, level
    records = []
    search_nearest = planner._Search._nearest

    def timed(search, x_rand, level):
        before = search.stats.metric_evaluations
        certified = search.stats.certified_queries
        began = time.perf_counter()
        row = search_nearest(search, x_rand, level)
        query = time.perf_counter() - began
        record = [search.n, began, query, search.stats.metric_evaluations - before, 0.0, 1.0, 1.0,
                  search.stats.certified_queries - certified or search.n < args.exact_below, level]
        if args.check:
            cols, limits, wrap = search.metric_args[level]
            exact, _ = nearest(search.X[:search.n], x_rand[cols], limits, wrap, columns=cols)
            estimates = quasi_metric_many(search.X[[row, exact]], x_rand[cols], limits, wrap, columns=cols)
            record[4:7] = time.perf_counter() - began - query, float(row == exact), \
                estimates[0] / estimates[1] if estimates[1] > 0 else 1.0
        records.append(record)
        return row

    planner._Search._nearest = timed
    setup, ompl_planner = simple_setup(loop, start, scenario.goal, config)
    setup.solve(args.time_limit + 1.0)
    stats = ompl_planner.last_plan.stats
    r = np.array(records, dtype=float)
    n, began, query, estimates, check, same, ratio, certified, levels = r.T
    iteration = np.diff(began) - check[:-1]
    print(f"{shown}, flexible {args.flexible}, nearest {args.nearest}"
          + (f" ({args.candidates} candidates from {args.exact_below} vertices)" if args.nearest == "index" else "")
          + f", seed {args.seed}: {stats.iterations} iterations, {stats.accepted_nodes + 1} vertices in "
          f"{stats.planning_time_s:.0f} s; neighbour search "
          f"{100 * stats.time_s['neighbor'] / stats.planning_time_s:.1f} % of the whole run")
    header = ("| vertices | iterations | at a flexible level | iteration [ms] | query [us] | share "
              "| estimates per query (% of the tree) |")
    if args.check:
        header += " exact answer | certified | estimate / exact: mean, max |"
    print(header)
    print("|---" * (header.count("|") - 1) + "|")
    for lo in range(0, int(n.max()) + 1, args.bucket):
        k = np.flatnonzero((n[:-1] >= lo) & (n[:-1] < lo + args.bucket))
        if k.size == 0:
            continue
        it, q, e = iteration[k].mean(), query[k].mean(), estimates[k].mean()
        line = (f"| {lo}-{lo + args.bucket - 1} | {k.size} | {100 * (levels[k] > 0).mean():.0f} % | {it * 1e3:.2f} | "
                f"{q * 1e6:.0f} | {100 * q / it:.1f} % | {e:.0f} ({100 * e / n[k].mean():.0f} %) |")
        if args.check:
            line += (f" {100 * same[k].mean():.1f} % | {100 * certified[k].mean():.1f} % | "
                     f"{ratio[k].mean():.4f}, {ratio[k].max():.3f} |")
        print(line)


if __name__ == "__main__":
    main()
