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
from dataclasses import asdict, replace
from pathlib import Path

from aerial_cap_planner.commands.options import (
    add_scenario_arguments,
    fail,
    load_scenario_from_args,
    suite_scenarios,
    write_json,
)
from aerial_cap_planner.commands.plan import add_planner_arguments, apply_clearance, planner_config_from_args
from aerial_cap_planner.core.plan.result import TIME_PARTS
from aerial_cap_planner.runs import add_backend_arguments

_WORKER: dict = {}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, default=None, suites=True)
    add_planner_arguments(parser)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--scaling", action="store_true",
                        help="with --scenario, --scenario-file or --suite: the --halls figures per scene (planning "
                             "per second of motion, the lead's share, its per-scene grid build, the simulate-once "
                             "floor) instead of Table I")
    parser.add_argument("--rejection-memo", choices=("on", "off"), default="on",
                        help="on: an extension already rejected (same vertex, sample and level) is rejected again "
                             "without simulating it (the same tree); off: every extension is simulated (the ablation)")
    add_backend_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="output directory")


def _init(scenario_name, scenario_file, config, goal, shortcut_attempts, clearance, yaw="nominal"):
    from ompl import util as ou

    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    from aerial_cap_planner.core.scene.scenario import load_scenario
    # OMPL's per-run info lines and SimpleSetup's warning that our tip goal region cannot be sampled (only its
    # path simplifier, which we do not use, needs that) would drown the progress bar.
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    scenario = load_scenario(path=scenario_file) if scenario_file else load_scenario(scenario_name)
    scenario = apply_clearance(scenario, clearance, yaw)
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
    if args.runs <= 0:
        fail("--runs must be > 0")
    config = replace(planner_config_from_args(args), rejection_memo=args.rejection_memo)
    if args.halls:
        from aerial_cap_planner.commands.scaling import run_halls
        return run_halls(args, config)
    if args.scaling:
        from aerial_cap_planner.commands.scaling import run_scenes
        return run_scenes(args, config, _variant(config) + _yaw_variant(args))
    if args.suite:
        return _run_suite(args, config)
    scenario = apply_clearance(load_scenario_from_args(args), args.clearance, args.yaw)
    ref = (None, str(args.scenario_file)) if args.scenario_file else (args.scenario or args.default_scenario, None)
    table = benchmark_scenario(scenario, ref, config, args)
    return 0 if table["successes"] == table["runs"] else 1


def _run_suite(args, config) -> int:
    """Every scenario of the suite in turn (each over all cores), then one table of all of them."""
    from aerial_cap_planner.core.scene.scenario import load_scenario
    names = suite_scenarios(args.suite)
    if args.goal is not None:
        fail("--goal does not apply to a suite (each scenario has its own goal)")
    tables, refused = {}, {}
    for name in names:
        scenario = apply_clearance(load_scenario(name), args.clearance, args.yaw)
        refused[name] = _start_problem(scenario)
        if refused[name] is None:
            tables[name] = benchmark_scenario(scenario, (name, None), config, args)
        else:
            print(f"{name}: refused, the start is unreachable: {refused[name]}")
    refused = {name: reason for name, reason in refused.items() if reason is not None}
    text = suite_markdown(args.suite, config, args.runs, tables, refused)
    out = args.out / f"benchmark_suite_{args.suite}{_variant(config)}{_yaw_variant(args)}.md"
    out.write_text(text)
    write_json(out.with_suffix(".json"), {"suite": args.suite, "config": asdict(config), "summaries": tables})
    print(text)
    print(f"wrote {out} and .json")
    return 0 if all(t["successes"] == t["runs"] for t in tables.values()) and not refused else 1


def _start_problem(scenario) -> str | None:
    """Why the robot cannot rest at the scenario's start, or None; checked before any worker starts: a worker's
    initializer that raises is started again and again by the process pool (e.g. `--yaw nominal` on a tank whose
    shell the arm's plane must turn with)."""
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
    try:
        ClosedLoop.build(scenario).start_state()
    except StartStateError as exc:
        return str(exc)
    return None


def _check_start(scenario) -> None:
    """Refuse (exit 2, the reason named) a scenario whose start the robot cannot rest at."""
    problem = _start_problem(scenario)
    if problem is not None:
        fail(f"scenario {scenario.name!r} refused: the start is unreachable: {problem}")


def _yaw_variant(args) -> str:
    """File-name suffix of `--yaw` (the orientation ablation), empty when the scenarios' own task.yaw is used."""
    return f"_yaw_{args.yaw}" if getattr(args, "yaw", None) else ""


def _narrow_off(config) -> bool:
    """The lead's narrow-passage handling switched off (only meaningful with a lead)."""
    return config.guide != "off" and config.guide_narrow == "off"


def _posture_off(config) -> bool:
    """The lead's flexible-component postures switched off (only meaningful with a lead)."""
    return config.guide != "off" and config.guide_posture == "off"


def _guide(config) -> str:
    off = [name for name, is_off in (("narrow", _narrow_off(config)), ("posture", _posture_off(config))) if is_off]
    reference = config.guide != "off" and config.lead != "fast"
    return config.guide + (f" ({', '.join(off)} off)" if off else "") + (f", {config.lead} lead" if reference else "")


def _nearest(config) -> str:
    if config.nearest != "index":
        return config.nearest
    return f"index ({config.nearest_candidates} candidates from {config.nearest_exact_below} vertices)"


def _switches(config) -> str:
    """The switches of a benchmark's configuration, as its tables' headings give them."""
    return (f"flexible {config.flexible}, guide {_guide(config)}, "
            f"partial edges {'on' if config.keep_valid_prefix else 'off'}, nearest {_nearest(config)}"
            + (", sealed check off" if config.sealed_check == "off" else "")
            + (", auto posture off" if config.auto_posture == "off" else "")
            + (", rejection memo off" if config.rejection_memo == "off" else ""))


def _variant(config) -> str:
    """File-name suffix of a non-default configuration (the ablations)."""
    default = type(config)()
    parts = [f"_flexible_{config.flexible}" if config.flexible != "global" else "",
             f"_guide_{config.guide}" if config.guide != "lead" else "",
             "_guide_narrow_off" if _narrow_off(config) else "",
             "_guide_posture_off" if _posture_off(config) else "",
             f"_lead_{config.lead}" if config.guide != "off" and config.lead != "fast" else "",
             "_partial_edges_on" if config.keep_valid_prefix else "",
             f"_nearest_{config.nearest}" if config.nearest != "index" else "",
             f"_candidates_{config.nearest_candidates}" if config.nearest_candidates != default.nearest_candidates
             else "",
             f"_exact_below_{config.nearest_exact_below}" if config.nearest_exact_below != default.nearest_exact_below
             else "",
             "_sealed_check_off" if config.sealed_check == "off" else "",
             "_auto_posture_off" if config.auto_posture == "off" else "",
             "_rejection_memo_off" if config.rejection_memo == "off" else ""]
    return "".join(parts)


def benchmark_scenario(scenario, ref: tuple[str | None, str | None], config, args) -> dict:
    """N runs on one scenario: Table I as Markdown, CSV and JSON, and figures of the median run."""
    import numpy as np

    from aerial_cap_planner.plots import plan_figure, tracking_figure
    from aerial_cap_planner.runs import run_parallel
    goal = args.goal if args.goal is not None else scenario.goal
    if goal is None:
        fail(f"scenario {scenario.name!r} has no default goal: give --goal X Y Z")
    _check_start(scenario)
    seeds = list(range(args.seed, args.seed + args.runs))
    init_args = (*ref, config, list(map(float, goal)), args.shortcut, scenario.clearance, scenario.yaw)
    records = run_parallel(seeds, _init, init_args, _work, f"benchmark {scenario.name}",
                           note=lambda r: f"seed {r['seed']}: {'ok' if r['success'] else 'failed'} "
                                          f"{r['stats']['planning_time_s']:.2f} s",
                           processes=args.processes, backend=args.backend, address=args.address)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    table = table_one(records)
    name = scenario.name + _variant(config) + _yaw_variant(args)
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
    return table


def suite_markdown(suite: str, config, runs: int, tables: dict[str, dict], refused: dict[str, str] | None = None
                   ) -> str:
    """One row per scenario: successes, planning time mean ± σ beside median, p90 and max (failures count their
    whole budget), the time split; a scenario refused before any run (`refused`: its reason) says so."""
    lines = [f"### Suite `{suite}`: {runs} runs per scenario (time limit {config.time_limit:g} s, "
             f"{_switches(config)}, seeds {config.seed}..)", "",
             "| scenario | successes | planning time mean ± σ [s] | median | p90 | max | min clearance smallest / "
             "median [m] | steering / collision / neighbour / path / lead [%] |", "|---|---|---|---|---|---|---|---|"]
    for name, t in tables.items():
        p, c = t["planning_time_s"], t["min_clearance_m"]
        share = " / ".join(_fmt(100 * t["time_share"][k], 1) for k in TIME_PARTS)
        lines.append(f"| `{name}` | {t['successes']}/{t['runs']} | {_fmt(p['mean'])} ± {_fmt(p['std'])} | "
                     f"{_fmt(p['median'])} | {_fmt(p['p90'])} | {_fmt(p['max'])} | "
                     f"{_fmt(c['min'], 3)} / {_fmt(c['median'], 3)} | {share} |")
    for name, reason in (refused or {}).items():
        lines.append(f"| `{name}` | refused before any run: the start is unreachable ({reason}) | | | | | | |")
    return "\n".join(lines) + "\n"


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
        "min_clearance_m": summarize(r["stats"]["min_clearance_m"] for r in ok),
        "settle_time_s": summarize(r["stats"].get("settle_time_s") for r in ok
                                   if r["stats"].get("settle_time_s") is not None),
        "settled": sum(r["stats"].get("settle_time_s") is not None for r in ok),
        "final_speed": summarize(r["stats"].get("final_speed") for r in ok
                                 if r["stats"].get("final_speed") is not None),
        "clearance_m": stats[0]["clearance_m"] if stats else None,
        "time_share": {k: summarize(s["time_share"][k] for s in stats)["mean"] for k in TIME_PARTS},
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
             f"(time limit {config.time_limit:g} s, {_switches(config)}, seeds {config.seed}..)",
             "", "| | " + " | ".join(c[0] for c in cols) + " |", "|---|" + "---|" * len(cols)]
    for row, key in (("mean", "mean"), ("σ", "std"), ("median", "median"), ("p90", "p90"), ("max", "max")):
        lines.append(f"| {row} | " + " | ".join(_fmt(t[c[1]][key], c[2]) for c in cols) + " |")
    share = t["time_share"]
    lines += ["", "| | Steering method | Collision checking | Neighbor search | Selection of the best path "
              "| Geometric lead |", "|---|---|---|---|---|---|",
              "| % of total time | " + " | ".join(
                  _fmt(100 * share[k] if share[k] is not None else None, 1) for k in TIME_PARTS) + " |"]
    lines.append("")
    if t["min_clearance_m"]["min"] is not None:
        lines.append(f"Safety margin {t['clearance_m']:g} m; minimum clearance of the plans (robot shapes to "
                     f"obstacles along the motion): smallest {t['min_clearance_m']['min']:.3f} m, median "
                     f"{t['min_clearance_m']['median']:.3f} m.")
    planning = t["planning_time_success_s"]
    if planning["n"]:
        lines.append(f"Planning time of the successes: p90 {planning['p90']:.2f} s, max {planning['max']:.2f} s.")
    lines.append(f"Median planning time over all runs (failures count their full budget): "
                 f"{_fmt(t['planning_time_s']['median'])} s.")
    if "trajectory_time_before_shortcut_s" in t:
        lines.append(f"Shortcutting: trajectory time {_fmt(t['trajectory_time_before_shortcut_s']['mean'])} → "
                     f"{_fmt(t['trajectory_time_s']['mean'])} s, path length "
                     f"{_fmt(t['path_length_before_shortcut_m']['mean'])} → "
                     f"{_fmt(t['path_length_m']['mean'])} m (means).")
    if "replay_max_tip_deviation_m" in t:
        lines.append(f"Re-execution of every plan from its 10 ms samples: max tip deviation from the prediction "
                     f"{t['replay_max_tip_deviation_m']:.1e} m, "
                     f"{'all valid (collision-free, within bounds)' if t['replay_all_valid'] else 'NOT all valid'}.")
    if t["successes"] and t["final_speed"]["n"]:
        settle = t["settle_time_s"]
        lines.append(f"End of the plans: {t['settled']}/{t['successes']} end with the whole robot at rest (no "
                     f"velocity above {config.rest_speed:g} m/s or rad/s; largest final "
                     f"{t['final_speed']['max']:.1e}); it rests "
                     f"{_fmt(settle['median'])} s (median; max {_fmt(settle['max'])} s) after the tip arrives.")
    if t["failures"]:
        lines.append("Failures: " + ", ".join(f"{k} ({v})" for k, v in t["failures"].items()) + ".")
    return "\n".join(lines) + "\n"


def write_csv(path: Path, records: list[dict]) -> None:
    fields = ["seed", "success", "planning_time_s", "iterations", "accepted_nodes", "rejected_nodes",
              "partial_extensions", "trajectory_time_s", "path_length_m", *(f"share_{k}" for k in TIME_PARTS),
              "replay_max_tip_deviation_m", "replay_valid", "failure_reason"]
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
