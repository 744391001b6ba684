"""`aerial-cap`: the command line of aerial_cap_planner (planning, benchmarks, the demo).

Each subcommand lives in aerial_cap_planner.commands.<name> with `add_arguments(parser)` and
`run(args) -> int`; those modules import the core inside `run`, so `--help` stays fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = {
    "plan": ("plan", "one control-aware planning query: DIR/plan.json and plots"),
    "benchmark": ("benchmark", "N planning runs over all cores: Table I (Markdown, CSV) and figures"),
    "simulate": ("simulate", "hover, then a task-space manoeuvre on the inspection surface; plots to --out"),
    "bench-sim": ("bench_sim", "cost of one closed-loop step (controller + plant + collision every 10 ms)"),
    "robot-info": ("robot_info", "actuation figures of the robot: allocation rank and conditioning, hover thrusts"),
    "demo": ("demo",
             "the main job: simulator, controller and planner nodes as processes, plan, execute, compare"),
    "bench-ros": ("bench_ros",
                  "ROS targets: executed vs predicted tip, real-time factor, plan service overhead, memory, "
                  "node vs CLI search time"),
    "load-test": ("load_test", "a command (default: the demo) run N times beside CPU-bound processes and a "
                               "compiling burst: how the nodes hold up on a loaded machine"),
    "warm-up": ("warm_up", "compile the numba kernels into their cache (make install runs it; colcon users too)"),
    "compare": ("compare",
                "control-aware planner versus NSB, kinematic and kinodynamic baselines: one Markdown report"),
    "bench-physics": ("bench_physics", "plans executed through the three nodes on the MuJoCo plant in lockstep, "
                                       "per scene and disturbance level: tip error, contact force, collisions"),
    "replay": ("replay", "the figures of a run recorded with `demo --record BAG`, from the bag alone"),
    "view": ("view", "a plan in 3-D as one self-contained HTML page: scene, tree, paths, the robot animated"),
    "mission": ("mission", "an inspection mission (contact points on several surfaces): DIR/mission.json, the legs "
                           "in the plan format, a figure"),
    "replan-demo": ("replan_demo", "an obstacle put on the robot's way while it executes a plan: it stops, replans "
                                   "and reaches the goal; stop and replan latencies, the executed motion's clearance"),
    "mission-bench": ("mission_bench", "a mission over N seeds in the given, optimized and random orders: completion, "
                                       "time to the first leg, planning time, planned duration"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aerial-cap", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(module=module)
        importlib.import_module(f"aerial_cap_planner.commands.{module}").add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    module = importlib.import_module(f"aerial_cap_planner.commands.{args.module}")
    try:
        return module.run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
