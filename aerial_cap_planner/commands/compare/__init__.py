"""`aerial-cap compare`: the control-aware planner against the baselines the paper argues against, on the same
robot, scenes, controller gains and simulator; one Markdown report with figures.

Methods (core/baselines): `control-aware` (ControlAwarePlanner + control-aware shortcut), `nsb` (reactive
null-space-based behavioural control), `kinematic` (OMPL constrained RRTConnect, time-parameterized, executed
as a task reference by the core's controller), `kinematic-joint` (the same plan executed as a configuration
trajectory by the dynamic controller alone), optionally `kinematic+vehicle` (task reference extended by the
planned vehicle height and yaw), and `kinodynamic-RRT`, `kinodynamic-KPIECE1`, `kinodynamic-EST` (OMPL control
planners in the full state space). Scenarios: u_trap, cluttered, pipe by default.

Runs: `--runs` seeds per method and scenario (NSB is deterministic: one nominal run, and one perturbed run
per seed); the kinodynamic planners get `--kinodynamic-runs` seeds each (default 5: 3 planners x 20 runs x
60 s x 3 scenarios would be 3 hours of CPU for a result that the first runs already show), with a
`--kinodynamic-budget` of 60 s. Every found plan is executed twice: on the nominal plant and on a perturbed
one (core/baselines/robustness.py: mass +-10 %, inertia +-20 %, CoM 1 cm, constant wrench), both without stopping at
the first violation so that everything is measured. Jobs run in separate processes over all cores
(runs.run_parallel) with a progress bar.

Outcomes are reported, not asserted: the report states what was measured, including where a baseline does
better than the paper says.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from aerial_cap_planner.commands.compare.selection import METHODS, OPTIONAL_METHODS, SCENARIOS
from aerial_cap_planner.commands.options import (
    add_parameter_arguments,
    fail,
    parameter_values,
    suite_scenarios,
    write_json,
)
from aerial_cap_planner.runs import add_backend_arguments

__all__ = ["METHODS", "OPTIONAL_METHODS", "SCENARIOS", "add_arguments", "run"]


def _planner_parameters():
    """The control-aware planner's budgets (as --planner-time-limit, --planner-max-iterations) and --shortcut."""
    from aerial_cap_planner.core.parameters import declared
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    from aerial_cap_planner.core.planning.shortcut import ShortcutConfig
    return (declared(PlannerConfig, "time_limit", "max_iterations")
            + declared(ShortcutConfig, "attempts", rename={"attempts": "shortcut"}))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=20, help="seeds per method and scenario (default 20)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--scenarios", nargs="+", default=None, metavar="NAME",
                        help=f"shipped scenarios (default: {' '.join(SCENARIOS)})")
    parser.add_argument("--suite", default=None, metavar="NAME",
                        help="every scenario of a suite (config/suites/NAME.yaml: hard, shipped) instead")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS + OPTIONAL_METHODS,
                        metavar="METHOD", help=f"default: {' '.join(METHODS)}; also: {' '.join(OPTIONAL_METHODS)}")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    add_backend_arguments(parser)
    group = parser.add_argument_group("budgets")
    add_parameter_arguments(group, _planner_parameters()[:2], defaults={"time_limit": 60.0}, prefix="planner_")
    add_parameter_arguments(group, _planner_parameters()[2:])
    group.add_argument("--clearance", type=float, default=None, metavar="M",
                       help="safety margin every robot shape keeps from the obstacles [m], for every method's plans "
                            "and executions; default: each scenario's task.clearance (0.05 when it gives none)")
    group.add_argument("--kinematic-budget", type=float, default=30.0, help="RRTConnect budget [s]")
    group.add_argument("--kinematic-margin", type=float, default=None, metavar="M",
                       help="obstacle clearance the kinematic planner keeps [m]; default: the safety margin the "
                            "control-aware planner keeps (each scenario's, or --clearance): like with like")
    group.add_argument("--kinodynamic-runs", type=int, default=5, help="seeds per kinodynamic planner (default 5)")
    group.add_argument("--kinodynamic-budget", type=float, default=60.0, help="per kinodynamic query [s]")
    group.add_argument("--nsb-duration", type=float, default=60.0, help="longest NSB run [s of motion]")
    group.add_argument("--no-nsb-sweep", action="store_true",
                       help="skip the NSB parameter sweep on u_trap (influence distance, gains, composition)")
    group = parser.add_argument_group("perturbation (robustness runs)")
    group.add_argument("--force", type=float, default=1.0, help="horizontal disturbance force [N]")
    group.add_argument("--torque", type=float, default=0.05, help="disturbance torque [N m]")


def _command(args) -> list[str]:
    """Every option with its value: the report's command line reproduces the run."""
    parts = [f"--runs {args.runs}", f"--out {args.out}", "--scenarios " + " ".join(args.scenarios),
             "--methods " + " ".join(args.methods), f"--seed {args.seed}"]
    for name in ("planner_time_limit", "planner_max_iterations", "shortcut", "kinematic_budget",
                 "kinodynamic_runs", "kinodynamic_budget", "nsb_duration", "force", "torque"):
        parts.append(f"--{name.replace('_', '-')} {getattr(args, name):g}")
    for name in ("kinematic_margin", "clearance"):
        if getattr(args, name) is not None:
            parts.append(f"--{name.replace('_', '-')} {getattr(args, name):g}")
    if args.no_nsb_sweep:
        parts.append("--no-nsb-sweep")
    return parts


def run(args) -> int:
    """Load the scenarios, run every job over the worker pool, summarize, draw, write compare.md and .json."""
    from aerial_cap_planner.commands.compare import figures, report, runs, summary
    from aerial_cap_planner.runs import run_parallel
    if args.runs <= 0 or args.kinodynamic_runs < 0:
        fail("--runs must be > 0 and --kinodynamic-runs >= 0")
    if args.kinematic_margin is not None and not args.kinematic_margin >= 0:
        fail(f"--kinematic-margin must be >= 0, got {args.kinematic_margin}")
    parameter_values(args, _planner_parameters()[:2], prefix="planner_")
    parameter_values(args, _planner_parameters()[2:])
    if args.suite is not None and args.scenarios is not None:
        fail("give --scenarios or --suite, not both")
    args.scenarios = (suite_scenarios(args.suite) if args.suite is not None
                      else args.scenarios if args.scenarios is not None else list(SCENARIOS))
    args.argv = _command(args)
    scenarios = _load_scenarios(args.scenarios, args.clearance)
    options = {k: getattr(args, k) for k in ("planner_time_limit", "planner_max_iterations", "shortcut",
                                             "kinematic_budget", "kinematic_margin", "kinodynamic_budget",
                                             "nsb_duration", "force", "torque", "clearance")}
    began = time.perf_counter()
    results = run_parallel(runs.jobs(args), runs.init_worker, (options,), runs.work, "compare", note=runs.note,
                           processes=args.processes, backend=args.backend, address=args.address)
    wall = time.perf_counter() - began
    records = [r for res in results for r in res["records"] if r["method"] != "nsb-sweep"]
    sweep = [r for res in results for r in res["records"] if r["method"] == "nsb-sweep"]
    order = {m: i for i, m in enumerate(METHODS + OPTIONAL_METHODS)}
    methods = sorted(args.methods, key=lambda m: order[m])
    summaries = [summary.summarize(records, m, s) for s in args.scenarios for m in methods]
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    drawn = figures.write_figures(out, scenarios, args.scenarios, records, methods)
    path = report.write_report(out, args, summaries, records, sweep, drawn, wall)
    light = [{k: v for k, v in r.items() if not k.startswith("trace")} for r in records]
    write_json(out / "compare.json", {"summaries": summaries, "records": light,
                                      "nsb_sweep": [{k: v for k, v in r.items() if k != "trace"} for r in sweep],
                                      "wall_s": wall, "options": options, "argv": args.argv})
    print(summary.nominal_table(summaries))
    print(summary.perturbed_table(summaries))
    print(f"wrote {path} (+ compare.json and {len(drawn)} figures) in {wall / 60:.1f} min")
    return 0


def _load_scenarios(names: list[str], clearance: float | None) -> dict:
    """The scenarios by name (with `--clearance` in force), each with a default goal; a clear error otherwise."""
    from aerial_cap_planner.commands.plan import apply_clearance
    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.scene.scenario import load_scenario
    scenarios = {}
    for name in names:
        try:
            scenarios[name] = apply_clearance(load_scenario(name), clearance)
        except ConfigError as exc:
            fail(f"invalid scenario: {exc}")
        if scenarios[name].goal is None:
            fail(f"scenario {name!r} has no default goal")
    return scenarios
