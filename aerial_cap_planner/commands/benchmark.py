"""`aerial-cap benchmark`: N planning runs (seeds S..S+N-1) through OMPL's SimpleSetup, over all cores.

Writes a Table I style summary (mean, sigma, median; success count; time split) as Markdown and CSV, the
per-run records as JSON, and figures of the median run (3D tree and solution; tip tracking and configuration).
Every successful plan is also executed again: its task trajectory, as written to plan.json (every 10 ms),
is interpolated back to the controller rate and simulated from the start state through the same closed
loop; the table reports the largest tip deviation from the predicted motion and whether it stayed valid.
"""
from __future__ import annotations

import argparse
import csv
from dataclasses import asdict
from pathlib import Path

from aerial_cap_planner.commands.options import (
    add_scenario_arguments,
    fail,
    load_scenario_from_args,
    write_json,
)
from aerial_cap_planner.commands.plan import add_planner_arguments, planner_config_from_args

_WORKER: dict = {}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, default=None)
    add_planner_arguments(parser)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--processes", type=int, default=None, help="worker processes (default: one per core)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")


def _init(scenario_name, scenario_file, config, goal, shortcut_attempts):
    from ompl import util as ou

    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    from aerial_cap_planner.core.scene.scenario import load_scenario
    # OMPL's per-run info lines and SimpleSetup's warning that our tip goal region cannot be sampled (only its
    # path simplifier, which we do not use, needs that) would drown the progress bar.
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    scenario = load_scenario(path=scenario_file) if scenario_file else load_scenario(scenario_name)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    ControlAwarePlanner(loop, config).warm_up(start)      # no compilation inside the first run's planning time
    _WORKER.update(scenario=scenario, loop=loop, start=start, config=config, goal=goal, shortcut=shortcut_attempts)


def _work(seed: int) -> dict:
    from dataclasses import replace

    from aerial_cap_planner.core.planning.ompl_planner import simple_setup
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
    from aerial_cap_planner.core.plan.verification import replay_from_file_samples
    w = _WORKER
    config = replace(w["config"], seed=seed)
    setup, ompl_planner = simple_setup(w["loop"], w["start"], w["goal"], config)
    setup.solve(config.time_limit + 1.0)    # the planner's own budget ends it first
    plan = ompl_planner.last_plan
    record = {"seed": seed, "success": plan.success, "failure_reason": plan.failure_reason,
              "ompl_exact_solution": bool(setup.haveExactSolutionPath())}
    if plan.success:
        record["search"] = {"trajectory_time_s": plan.stats.trajectory_time_s,
                            "path_length_m": plan.stats.path_length_m}
        if w["shortcut"]:
            plan = shortcut(ControlAwarePlanner(w["loop"], config), plan,
                            ShortcutConfig(attempts=w["shortcut"], seed=seed))
        record["replay"] = replay_from_file_samples(w["loop"], plan)
    record["stats"] = plan.stats.as_dict()
    plan.edges = []
    record["plan"] = plan
    return record


def run(args) -> int:
    import numpy as np

    from aerial_cap_planner.plots import plan_figure, tracking_figure
    from aerial_cap_planner.runs import run_parallel
    if args.runs <= 0:
        fail("--runs must be > 0")
    scenario = load_scenario_from_args(args)
    config = planner_config_from_args(args)
    goal = args.goal if args.goal is not None else scenario.goal
    if goal is None:
        fail(f"scenario {scenario.name!r} has no default goal: give --goal X Y Z")
    seeds = list(range(args.seed, args.seed + args.runs))
    init_args = (args.scenario or args.default_scenario if not args.scenario_file else None,
                 str(args.scenario_file) if args.scenario_file else None, config, list(map(float, goal)),
                 args.shortcut)
    records = run_parallel(seeds, _init, init_args, _work, f"benchmark {scenario.name}",
                           note=lambda r: f"seed {r['seed']}: {'ok' if r['success'] else 'failed'} "
                                          f"{r['stats']['planning_time_s']:.2f} s",
                           processes=args.processes)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    table = table_one(records)
    name = scenario.name + ("" if config.flexible == "global" else f"_flexible_{config.flexible}")
    (out / f"benchmark_{name}.md").write_text(markdown(scenario.name, config, args.runs, table))
    write_csv(out / f"benchmark_{name}.csv", records)
    write_json(out / f"benchmark_{name}.json", {"scenario": scenario.name, "config": asdict(config), "summary": table,
                                                "runs": [{k: v for k, v in r.items() if k != "plan"} for r in records]})
    successes = [r for r in records if r["success"]]
    if successes:
        times = np.array([r["stats"]["planning_time_s"] for r in successes])
        median_run = successes[int(np.argsort(times)[len(times) // 2])]
        plan = median_run["plan"]
        plan_figure(out / f"benchmark_{name}_tree.png", scenario, plan,
                    f"{scenario.name}: tree and solution of the median run (seed {median_run['seed']})")
        m = plan.motion
        tracking_figure(out / f"benchmark_{name}_tracking.png", m.t, m.tip, m.tip_desired, m.q, m.u,
                        (scenario.robot.actuation.f_min, scenario.robot.actuation.f_max),
                        scenario.robot.arm_joint_names, f"{scenario.name}: tip tracking and configuration "
                                                        f"(seed {median_run['seed']})")
    print((out / f"benchmark_{name}.md").read_text())
    print(f"wrote {out}/benchmark_{name}.md, .csv, .json" + (" and figures" if successes else ""))
    return 0 if len(successes) == len(records) else 1


def table_one(records: list[dict]) -> dict:
    from aerial_cap_planner.runs import summarize
    ok = [r for r in records if r["success"]]
    stats = [r["stats"] for r in records]
    table = {
        "runs": len(records), "successes": len(ok),
        "planning_time_s": summarize(s["planning_time_s"] for s in stats),
        "planning_time_success_s": summarize(r["stats"]["planning_time_s"] for r in ok),
        "rejected_nodes": summarize(r["stats"]["rejected_nodes"] for r in ok),
        "accepted_nodes": summarize(r["stats"]["accepted_nodes"] for r in ok),
        "trajectory_time_s": summarize(r["stats"]["trajectory_time_s"] for r in ok),
        "path_length_m": summarize(r["stats"]["path_length_m"] for r in ok),
        "time_share": {k: summarize(s["time_share"][k] for s in stats)["mean"]
                       for k in ("steering", "collision", "neighbor", "path")},
    }
    if ok and "search" in ok[0]:
        table["trajectory_time_before_shortcut_s"] = summarize(r["search"]["trajectory_time_s"] for r in ok)
        table["path_length_before_shortcut_m"] = summarize(r["search"]["path_length_m"] for r in ok)
    if ok and "replay" in ok[0]:
        table["replay_max_tip_deviation_m"] = max(r["replay"]["max_tip_deviation_m"] for r in ok)
        table["replay_all_valid"] = all(r["replay"]["valid"] for r in ok)
    failures = {}
    for r in records:
        if not r["success"]:
            failures[r["failure_reason"].split(" (")[0].split(";")[0]] = failures.get(
                r["failure_reason"].split(" (")[0].split(";")[0], 0) + 1
    table["failures"] = failures
    return table


def _fmt(value, digits=2):
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(name: str, config, runs: int, t: dict) -> str:
    cols = [("Planning time [s]", "planning_time_success_s", 2), ("Rejected nodes #", "rejected_nodes", 1),
            ("Accepted nodes #", "accepted_nodes", 1), ("Trajectory time [s]", "trajectory_time_s", 2),
            ("Path length [m]", "path_length_m", 2)]
    lines = [f"### `{name}`: {t['successes']}/{t['runs']} runs succeeded "
             f"(time limit {config.time_limit:g} s, flexible {config.flexible}, seeds {config.seed}..)",
             "", "| | " + " | ".join(c[0] for c in cols) + " |", "|---|" + "---|" * len(cols)]
    for row, key in (("mean", "mean"), ("σ", "std"), ("median", "median")):
        lines.append(f"| {row} | " + " | ".join(_fmt(t[c[1]][key], c[2]) for c in cols) + " |")
    share = t["time_share"]
    lines += ["", "| | Steering method | Collision checking | Neighbor search | Selection of the best path |",
              "|---|---|---|---|---|",
              "| % of total time | " + " | ".join(
                  _fmt(100 * share[k] if share[k] is not None else None, 1)
                  for k in ("steering", "collision", "neighbor", "path")) + " |"]
    lines.append("")
    lines.append(f"Median planning time over all runs (failures count their full budget): "
                 f"{_fmt(t['planning_time_s']['median'])} s.")
    if "trajectory_time_before_shortcut_s" in t:
        lines.append(f"Shortcutting: trajectory time {_fmt(t['trajectory_time_before_shortcut_s']['mean'])} → "
                     f"{_fmt(t['trajectory_time_s']['mean'])} s, path length "
                     f"{_fmt(t['path_length_before_shortcut_m']['mean'])} → "
                     f"{_fmt(t['path_length_m']['mean'])} m (means).")
    if "replay_max_tip_deviation_m" in t:
        lines.append(f"Re-execution of every plan from its 10 ms samples: max tip deviation from the prediction "
                     f"{1000 * t['replay_max_tip_deviation_m']:.3f} mm, "
                     f"{'all valid (collision-free, within bounds)' if t['replay_all_valid'] else 'NOT all valid'}.")
    if t["failures"]:
        lines.append("Failures: " + ", ".join(f"{k} ({v})" for k, v in t["failures"].items()) + ".")
    return "\n".join(lines) + "\n"


def write_csv(path: Path, records: list[dict]) -> None:
    fields = ["seed", "success", "planning_time_s", "iterations", "accepted_nodes", "rejected_nodes",
              "partial_extensions", "trajectory_time_s", "path_length_m", "share_steering", "share_collision",
              "share_neighbor", "share_path", "replay_max_tip_deviation_m", "replay_valid", "failure_reason"]
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        for r in records:
            s = r["stats"]
            writer.writerow({
                "seed": r["seed"], "success": r["success"], "planning_time_s": s["planning_time_s"],
                "iterations": s["iterations"], "accepted_nodes": s["accepted_nodes"],
                "rejected_nodes": s["rejected_nodes"], "partial_extensions": s["partial_extensions"],
                "trajectory_time_s": s["trajectory_time_s"], "path_length_m": s["path_length_m"],
                **{f"share_{k}": v for k, v in s["time_share"].items()},
                "replay_max_tip_deviation_m": r.get("replay", {}).get("max_tip_deviation_m"),
                "replay_valid": r.get("replay", {}).get("valid"), "failure_reason": r["failure_reason"] or "",
            })
