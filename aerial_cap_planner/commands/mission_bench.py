"""`aerial-cap mission-bench`: a mission planned over several seeds, in the given and the optimized order, and in
random orders: completion, time until the first leg can start, whole-mission planning time, planned duration, and the
lifts' flights (how each was found, its planning time and duration)."""
from __future__ import annotations

import argparse
from pathlib import Path

from aerial_cap_planner.commands.mission import FLIGHT_CHOICES
from aerial_cap_planner.commands.options import fail, write_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mission-file", type=Path, required=True, metavar="PATH")
    parser.add_argument("--seeds", type=int, default=20, help="planner seeds 0..N-1 per order mode (default 20)")
    parser.add_argument("--orders", nargs="+", choices=("given", "optimize"), default=["given", "optimize"])
    parser.add_argument("--random-orders", type=int, default=0, metavar="R",
                        help="also plan R random orders (seeded 0..R-1; planner seed 0) for the best of them")
    parser.add_argument("--shortcut", type=int, default=30, metavar="N", help="as `mission --shortcut` (30)")
    parser.add_argument("--time-limit", type=float, default=30.0, metavar="S", help="budget per slide [s] (30)")
    parser.add_argument("--flight", choices=FLIGHT_CHOICES, default="rrt", help="as `mission --flight` (rrt)")
    parser.add_argument("--out", type=Path, required=True, help="JSON file of every run and the summary")


def run(args) -> int:
    import os
    import statistics
    from dataclasses import replace

    import numpy as np

    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.mission.file import load_mission
    from aerial_cap_planner.core.mission.legs import Legs
    from aerial_cap_planner.core.mission.runner import plan_mission
    from aerial_cap_planner.core.planning.planner import PlannerConfig

    try:
        mission = load_mission(args.mission_file)
    except ConfigError as exc:
        fail(f"invalid mission file {args.mission_file}: {exc}")
    if args.seeds < 0 or args.random_orders < 0:
        fail("--seeds and --random-orders must be >= 0")

    def one(mode: str, seed: int, order=None) -> dict:
        config = PlannerConfig(seed=seed, time_limit=args.time_limit)
        legs = Legs(mission.scenario, config, shortcut_attempts=args.shortcut, flight=args.flight)
        load = os.getloadavg()[0]
        result = plan_mission(replace(mission, order="optimize" if mode == "optimize" else "given"), config,
                              order=order, legs=legs)
        s = result.statistics()
        times = [o.planning_time_s for o in result.outcomes]
        record = {"mode": mode, "seed": seed, "complete": s["complete"], "reached": s["reached"],
                  "targets": s["targets"], "first_leg_ready_s": s["first_leg_ready_s"],
                  "planning_time_s": s["planning_time_s"], "leg_planning_median_s": statistics.median(times),
                  "leg_planning_max_s": max(times), "mission_duration_s": s["mission_duration_s"],
                  "dwell_max_tip_error_m": s["dwell_max_tip_error_m"], "min_clearance_m": s["min_clearance_m"],
                  "ordering": result.ordering, "order": result.order,
                  "failures": {o.name: o.reason for o in result.outcomes if not o.reached},
                  "flights": [{"target": o.name, "method": o.flight, "planning_time_s": o.flight_planning_time_s,
                               "duration_s": o.flight_duration_s} for o in result.outcomes if o.flight],
                  "load_average": [load, os.getloadavg()[0]]}
        print(f"{mode:>9} seed {seed:3d}: {s['reached']}/{s['targets']} reached, first leg after "
              f"{s['first_leg_ready_s'] or float('nan'):.2f} s, planned in {s['planning_time_s']:.2f} s, mission "
              f"{s['mission_duration_s']:.1f} s (load {load:.1f})", flush=True)
        return record

    runs: list = []
    header = {"mission_file": str(args.mission_file), "shortcut": args.shortcut, "time_limit_s": args.time_limit,
              "flight": args.flight}

    def record(run: dict) -> None:     # every run written at once: an interrupted campaign keeps what it measured
        runs.append(run)
        write_json(args.out, {**header, "summary": None, "runs": runs})
    for mode in args.orders:
        for seed in range(args.seeds):
            record(one(mode, seed))
    rng = np.random.default_rng(0)
    names = [t.name for t in mission.targets]
    for k in range(args.random_orders):
        record(one("random", k, [names[i] for i in rng.permutation(len(names))]))
    summary = summarise(runs)
    write_json(args.out, {**header, "summary": summary, "runs": runs})
    for mode, s in summary.items():
        print(f"{mode}: {s}")
    print(f"wrote {args.out}")
    return 0


def summarise(runs: list) -> dict:
    """Per order mode: completions, medians and maxima of the times, the planned durations; the ratios."""
    import statistics
    summary = {}
    for mode in ("given", "optimize", "random"):
        rows = [r for r in runs if r["mode"] == mode]
        if not rows:
            continue
        done = [r for r in rows if r["complete"]]

        def med(key, of=rows):
            values = [r[key] for r in of if r[key] is not None]
            return statistics.median(values) if values else None
        summary[mode] = {
            "runs": len(rows), "complete": len(done),
            "first_leg_ready_median_s": med("first_leg_ready_s"),
            "first_leg_ready_max_s": max((r["first_leg_ready_s"] or 0.0) for r in rows),
            "planning_time_median_s": med("planning_time_s"),
            "planning_time_max_s": max(r["planning_time_s"] for r in rows),
            "planning_per_leg_median_s": statistics.median(r["planning_time_s"] / r["targets"] for r in rows),
            "mission_duration_median_s": med("mission_duration_s", done),
            "mission_duration_min_s": min((r["mission_duration_s"] for r in done), default=None),
            "load_average_range": [min(r["load_average"][0] for r in rows), max(r["load_average"][1] for r in rows)],
            "flights": flight_summary([f for r in rows for f in r.get("flights", [])]),
        }
    if "optimize" in summary and "random" in summary and summary["random"]["complete"]:
        summary["optimize_over_best_random"] = (summary["optimize"]["mission_duration_median_s"]
                                                / summary["random"]["mission_duration_min_s"])
    if "optimize" in summary and "given" in summary and summary["given"]["complete"]:
        summary["optimize_over_given"] = (summary["optimize"]["mission_duration_median_s"]
                                          / summary["given"]["mission_duration_median_s"])
    return summary


def flight_summary(flights: list) -> dict:
    """The lifts' flights of some runs: how many by method (line, rrt, routes, failed), the median and largest
    planning time and the median duration of those found (a method's own figures under its name)."""
    import statistics
    out: dict = {"count": len(flights), "by_method": {}}
    for method in sorted({f["method"] for f in flights}):
        rows = [f for f in flights if f["method"] == method]
        times = [f["planning_time_s"] for f in rows]
        entry = {"count": len(rows), "planning_median_s": statistics.median(times), "planning_max_s": max(times)}
        if method != "failed":
            entry["duration_median_s"] = statistics.median(f["duration_s"] for f in rows)
        out["by_method"][method] = entry
    return out
