"""`aerial-cap plan`: one control-aware planning query; writes DIR/plan.json and plots."""
from __future__ import annotations

import argparse
from pathlib import Path

from aerial_cap_planner.commands.options import (
    add_parameter_arguments,
    add_scenario_arguments,
    fail,
    load_scenario_from_args,
    parameter_values,
)


def planner_parameters():
    """The planner's options: PlannerConfig's budgets, seed and flexibility, and --shortcut (attempts)."""
    from aerial_cap_planner.core.parameters import declared
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    from aerial_cap_planner.core.planning.shortcut import ShortcutConfig
    return (declared(PlannerConfig, "seed", "time_limit", "max_iterations", "flexible", "guide",
                     "guide_stall", "guide_narrow", "guide_posture", "auto_posture", "lead", "nearest",
                     "nearest_candidates", "nearest_exact_below", "partial_edges", "sealed_check")
            + declared(ShortcutConfig, "attempts", rename={"attempts": "shortcut"}))


def add_planner_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--goal", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                        help="tip goal on the inspection surface (world) [m]; default: the scenario's goal")
    add_parameter_arguments(parser, planner_parameters())
    parser.add_argument("--clearance", type=float, default=None, metavar="M",
                        help="safety margin every robot shape keeps from the obstacles [m]; "
                             "default: the scenario's task.clearance (0.05 when it gives none)")
    parser.add_argument("--yaw", choices=("nominal", "follow", "free"), default=None,
                        help="the vehicle's yaw in the task: nominal (held at the scenario's base_yaw), follow (turned "
                             "with the surface so that the arm's plane holds the normal) or free (planned); default: "
                             "the scenario's task.yaw (nominal when it gives none)")


def apply_clearance(scenario, clearance: float | None, yaw: str | None = None):
    """The scenario with `--clearance` and `--yaw` in force (unchanged where an option is not given)."""
    from dataclasses import replace

    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.scene.scenario import with_yaw
    if yaw is not None:
        try:
            scenario = with_yaw(scenario, yaw)
        except ConfigError as exc:
            fail(f"--yaw {yaw}: {exc}")
    if clearance is None:
        return scenario
    if not clearance >= 0:
        fail(f"--clearance must be >= 0, got {clearance}")
    return replace(scenario, clearance=float(clearance))


def planner_config_from_args(args):
    """The PlannerConfig the options give (--shortcut is read by the caller); exits 2 on a bad value."""
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    given = parameter_values(args, planner_parameters())
    given.pop("attempts")
    return PlannerConfig(**given)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, default=None)
    add_planner_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="output directory")


def run(args) -> int:
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
    from aerial_cap_planner.core.plan.file_format import write_plan
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
    from aerial_cap_planner.plots import plan_figure, tracking_figure

    scenario = apply_clearance(load_scenario_from_args(args), args.clearance, args.yaw)
    config = planner_config_from_args(args)
    goal = args.goal if args.goal is not None else scenario.goal
    if goal is None:
        fail(f"scenario {scenario.name!r} has no default goal: give --goal X Y Z")
    loop = ClosedLoop.build(scenario)
    try:
        start = loop.start_state()
    except StartStateError as exc:
        fail(str(exc))
    planner = ControlAwarePlanner(loop, config)
    _warm_up(planner, start)
    print(f"planning on {scenario.name!r} to {list(goal)} (seed {config.seed}, budget {config.time_limit:.1f} s) ...",
          flush=True)
    plan = planner.solve(start, goal)
    if plan.success and args.shortcut > 0:
        plan = shortcut(planner, plan, ShortcutConfig(attempts=args.shortcut, seed=config.seed))
    out = args.out
    write_plan(out / "plan.json", plan, scenario, config)
    plan_figure(out / "plan_tree.png", scenario, plan, f"{scenario.name}: search tree and solution")
    print(summary(plan))
    if not plan.success:
        print(f"wrote {out / 'plan.json'} and {out / 'plan_tree.png'}")
        print(f"aerial-cap: planning failed: {plan.failure_reason}", flush=True)
        return 2
    m = plan.motion
    tracking_figure(out / "plan_tracking.png", m.t, m.tip, m.tip_desired, m.q, m.u,
                    (loop.plant_model.actuation.f_min, loop.plant_model.actuation.f_max),
                    loop.plant_model.arm_joint_names,
                    f"{scenario.name}: predicted execution of the plan")
    print(f"wrote {out / 'plan.json'}, {out / 'plan_tree.png'} and {out / 'plan_tracking.png'}")
    return 0


def _warm_up(planner, start) -> None:
    """Kernels compiled (or loaded from numba's cache) before the planning clock starts."""
    import time
    began = time.perf_counter()
    planner.warm_up(start)
    spent = time.perf_counter() - began
    # Loading cached kernels takes well under a second; longer means they were compiled now.
    if spent > COMPILED_AFTER:
        print(f"compiled the kernels in {spent:.1f} s (not part of the planning time; `aerial-cap warm-up` "
              f"or `make install` does it once)", flush=True)


COMPILED_AFTER = 1.0    # s of warm-up above which the kernels were compiled rather than loaded


def summary(plan) -> str:
    s = plan.stats
    share = s.time_share
    lines = [
        f"{'success' if plan.success else 'FAILED'} after {s.planning_time_s:.2f} s, {s.iterations} iterations: "
        f"{s.accepted_nodes} accepted ({s.partial_extensions} partial), {s.rejected_nodes} rejected nodes",
        "time share: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in share.items()),
    ]
    if s.rejections:
        lines.append("violations met: " + ", ".join(f"{k} {v}" for k, v in sorted(s.rejections.items())))
    if s.enlargements:
        lines.append("search space: " + "; ".join(_space_change(e) for e in s.enlargements))
    if plan.success:
        lines.append(f"trajectory {s.trajectory_time_s:.2f} s, tip path {s.path_length_m:.2f} m")
        if s.shortcut:
            c = s.shortcut
            lines.append(f"shortcutting: {c['accepted']}/{c['attempts']} accepted in {c['time_s']:.2f} s, "
                         f"trajectory {c['trajectory_time_before_s']:.2f} -> {c['trajectory_time_after_s']:.2f} s, "
                         f"path {c['path_length_before_m']:.2f} -> {c['path_length_after_m']:.2f} m")
    return "\n".join(lines)


def _space_change(change: dict) -> str:
    """One flexible-task change of the search space, as the plan summary prints it."""
    if change["kind"] == "shrink":
        return f"back to the original task at iteration {change['iteration']}"
    added = "+".join(change["components"])
    why = " (the lead's postures)" if change["kind"] == "lead" else ""
    return f"+{added}{why} at iteration {change['iteration']}"
