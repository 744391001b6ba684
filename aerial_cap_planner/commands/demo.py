"""`aerial-cap demo`: the main job. The three nodes as separate processes, a plan from the current state to the
scenario's goal through the `plan_task_trajectory` service (aerial_cap_interfaces/PlanTaskTrajectory), its
execution through the controller's `execute_task_trajectory` action (its feedback printed as progress), the
executed motion compared with the planner's prediction; statistics on the terminal, plots and a JSON report
in --out."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from aerial_cap_planner.commands.interrupt import run_interruptible
from aerial_cap_planner.commands.options import (
    add_lockstep_argument,
    add_parameter_arguments,
    add_scenario_arguments,
    fail,
    load_scenario_from_args,
    parameter_values,
    simulator_parameters,
    write_json,
)
from aerial_cap_planner.core.parameters import declared
from aerial_cap_planner.core.planning.planner import PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig
from aerial_cap_planner.ros.parameters import PLANNER, SIMULATOR_RUN_TIME


DEMO_PLANNER = (declared(PlannerConfig, "time_limit", "seed")
                + declared(ShortcutConfig, "attempts", rename={"attempts": "shortcut"}))
DEMO_SIMULATOR = SIMULATOR_RUN_TIME


def _node_parameters(args, options, node_parameters) -> dict:
    """-p overrides of a node: the given options under the node's parameter names (the same declared fields)."""
    name = {(p.owner, p.field): p.name for p in node_parameters}
    return {name[p.owner, p.field]: getattr(args, p.name) for p in options if getattr(args, p.name) is not None}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, default="pipe")
    parser.add_argument("--goal", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                        help="tip goal on the inspection surface (world) [m]; default: the scenario's goal")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output directory (default out)")
    # The planner node's and simulator's parameters under the CLI's names; None: planner_node.yaml's value. The
    # demo's search budget is 60 s, not the planner's 30: the demo wants a plan (pipe needs a few s).
    add_parameter_arguments(parser, DEMO_PLANNER, defaults={"time_limit": 60.0, "seed": None, "shortcut": None})
    add_parameter_arguments(parser, DEMO_SIMULATOR, defaults={"real_time_factor": None})
    add_lockstep_argument(parser)
    parser.add_argument("--start-delay", type=float, default=0.5,
                        help="the plan starts this long after it is sent [s of simulated time]")
    parser.add_argument("--startup-timeout", type=float, default=120.0, help="s to wait for the nodes")
    parser.add_argument("--record", type=Path, default=None, metavar="PATH",
                        help="write a rosbag2 MCAP bag of the run to the new directory PATH (`aerial-cap replay PATH` "
                             "redraws the figures from it)")


def node_overrides(args, scenario) -> dict:
    """-p overrides every node gets: the scenario (a name, or an absolute file path)."""
    if args.scenario_file is not None:
        return {"scenario_file": str(Path(args.scenario_file).resolve())}
    return {"scenario": scenario.name}


def say(text: str) -> None:
    print(text, flush=True)


def run(args) -> int:
    from aerial_cap_planner.ros.launcher import ros_environment
    scenario = load_scenario_from_args(args)
    goal = args.goal if args.goal is not None else scenario.goal
    if goal is None:
        fail(f"scenario {scenario.name!r} has no default goal: give --goal X Y Z")
    parameter_values(args, DEMO_PLANNER + DEMO_SIMULATOR)
    simulator_parameters(args)
    env = ros_environment()
    # SIGTERM ends the demo like Ctrl-C: the nodes are stopped on the way out.
    return run_interruptible(lambda: _demo(args, scenario, [float(x) for x in goal], env))


def _demo(args, scenario, goal, env) -> int:
    """launch -> request -> execute -> report; the nodes are stopped and the report written whatever happens."""
    from aerial_cap_planner.ros.launcher import DemoError, NodeLauncher
    out = Path(args.out)
    name = scenario.name
    log_dir = out / f"demo_{name}_logs"
    began = time.perf_counter()
    report = {"scenario": name, "goal": goal, "ros": env, "success": False, "logs": str(log_dir)}
    launcher = NodeLauncher(log_dir, node_overrides(args, scenario))
    client = None
    status = 1
    try:
        say(f"demo on {name!r} (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
            f"discovery {env['ROS_AUTOMATIC_DISCOVERY_RANGE']}); "
            f"node logs in {log_dir}/")
        client = _launch(args, launcher, scenario)
        plan_began = time.perf_counter()
        response, tree_msg = _request(args, client, launcher, goal, report)
        execution, comparison = _execute(args, client, response, plan_began, report)
        report["files"] = _figures(out, scenario, client, comparison, execution, response,
                                   response.predicted_tip_path, response.predicted_base_path, tree_msg)
        report["success"] = True
        status = 0
    except DemoError as exc:
        say(f"aerial-cap demo: FAILED: {exc}")
        report["failure"] = str(exc)
        if launcher.nodes:
            say(launcher.logs(1500))
    finally:
        if client is not None:
            client.close()
        if launcher.nodes:
            say("stopping the nodes ...")
            codes = launcher.stop_all()
            report["node_exit_status"] = codes
            say("stopped: " + ", ".join(f"{k} {v}" for k, v in codes.items()))
        report["wall_time_s"] = time.perf_counter() - began
        path = out / f"demo_{name}.json"
        write_json(path, report)
        say(f"wrote {path}" + (f", {', '.join(report['files'].values())}" if report.get("files") else ""))
    return status


def _launch(args, launcher, scenario):
    """The three node processes, a client node, and the robot resting at the start with the controller holding."""
    from aerial_cap_planner.ros.client import DemoClient, wait_for, wait_ready
    planner_parameters = _node_parameters(args, DEMO_PLANNER, PLANNER)
    for executable, parameters in (("simulator_node", simulator_parameters(args)), ("controller_node", {}),
                                   ("planner_node", planner_parameters)):
        node = launcher.start(executable, parameters)
        say(f"started {executable} (pid {node.pid})")
    client = DemoClient(record=args.record)
    if client.bag is not None:
        client.bag.custom_data.update(scenario_custom_data(args, scenario))
        say(f"recording to {args.record}/")
    try:
        ready = wait_ready(client, launcher, args.startup_timeout, say)
        say(f"nodes up after {ready:.1f} s: simulator streaming, controller holding, plan services and "
            f"execute_task_trajectory ready")
        # The robot rests at the scenario's start with the controller holding it: the simulator's fail-safe
        # released (it flaps while a CPU-starved controller starts) and a few simulated seconds behind it.
        wait_for(lambda: (client.last_status("simulator_status") or {}).get("failsafe") == "inactive"
                 and (client.sim_now() or 0.0) > 3.0, 60.0, "the controller holding the robot", launcher)
    except BaseException:
        client.close()
        raise
    return client


def _request(args, client, launcher, goal, report):
    """PlanTaskTrajectory from the current state; the response and the plan's search tree."""
    from aerial_cap_interfaces.msg import ErrorCode

    from aerial_cap_planner.ros.client import request_task_plan, wait_for
    from aerial_cap_planner.ros.conversions import error_name, statistics_values
    from aerial_cap_planner.ros.launcher import DemoError
    tip = client.tip_now()
    say(f"planning from the current state (tip at {[round(float(x), 3) for x in tip]}) to {goal} ...")
    response, response_time = request_task_plan(client, launcher, goal, args.time_limit + 60.0, say)
    plan_status = statistics_values(response.statistics)
    plan_status.update(error_code=error_name(response.error_code.val), message=response.message,
                       outcome="success" if response.error_code.val == ErrorCode.SUCCESS else "failed",
                       trajectory_points=len(response.trajectory.points))
    report["planning"] = _numbers(plan_status)
    report["planning"]["response_time_s"] = response_time
    _print_planning(plan_status, response_time)
    if response.error_code.val != ErrorCode.SUCCESS:
        raise DemoError(f"no plan: {error_name(response.error_code.val)}: {response.message}")
    planned_origin = _stamp(response.trajectory)
    tree_msg = wait_for(lambda: client.latched_with_stamp("planning_tree", planned_origin), 20.0,
                        "planning_tree of the plan", launcher)
    return response, tree_msg


def _execute(args, client, response, plan_began, report):
    """ExecuteTaskTrajectory with its feedback, then the executed tip against the prediction."""
    from aerial_cap_planner.ros.client import (compare_at_predicted_instants, compare_execution, execute_task_plan,
                                               real_time_factor)
    execution, result, arrivals = execute_task_plan(client, response.trajectory, say, start_delay=args.start_delay)
    client.record_reference(execution.message, execution.origin)
    # Every stream past the predicted motion's end: the comparison and the figure then use all of the motion (the
    # same samples `aerial-cap replay` finds in a recorded bag).
    from aerial_cap_planner.ros.client import wait_for
    from aerial_cap_planner.ros.conversions import path_arrays
    end = float(path_arrays(response.predicted_tip_path)[0][-1]) + execution.shift
    wait_for(lambda: client.streams_past(end), 30.0, "the streams past the end of the motion")
    comparison = compare_execution(client, response.predicted_tip_path, execution)
    instants = compare_at_predicted_instants(client, response.predicted_tip_path, execution)
    rtf = real_time_factor(client, plan_began, time.perf_counter())
    controller = execution.final_status
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
    report["execution"] = {
        "delivery": "execute_task_trajectory action (aerial_cap_interfaces/ExecuteTaskTrajectory)",
        "result": {"error_code": result.name, "message": result.message,
                   "max_tracking_error_m": result.max_tracking_error,
                   "executed_duration_s": result.executed_duration},
        "feedback": {"messages": result.feedbacks,
                     "rate_hz": (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]) if len(arrivals) > 1 else 0.0,
                     "max_gap_s": max(gaps) if gaps else None},
        "origin_sim_s": execution.origin, "duration_s": execution.duration, "points": len(execution.message.points),
        "wall_time_s": execution.wall_time,
        "executed_vs_predicted_tip": {k: comparison[k] for k in (
            "max_m", "rms_m", "mean_m", "final_m", "samples", "span_s", "coverage")},
        "executed_vs_predicted_tip_at_predicted_instants": instants,
        "target_max_m": 0.01, "within_target": comparison["max_m"] <= 0.01,
        "controller": _numbers({k: controller.get(k) for k in ("max_tracking_error", "rate", "saturated_steps",
                                                               "reference_duration")}),
        "simulator_real_time_factor": rtf,
    }
    say(f"executed vs predicted tip: max {comparison['max_m'] * 1000:.2f} mm, "
        f"rms {comparison['rms_m'] * 1000:.2f} mm, "
        f"final {comparison['final_m'] * 1000:.2f} mm over {comparison['samples']} poses "
        f"({comparison['span_s']:.2f} s; target max 10 mm: {'met' if comparison['max_m'] <= 0.01 else 'MISSED'})")
    say(f"controller: max tracking error {float(controller.get('max_tracking_error', 'nan')) * 1000:.2f} mm at "
        f"{controller.get('rate')} Hz; simulator real-time factor {rtf['overall']:.3f} "
        f"(1 s windows: min {rtf['window_min']:.3f})")
    return execution, comparison


def tracking_title(name: str) -> str:
    return f"{name} through the ROS nodes: executed tip (lines) vs the planner's prediction (circles)"


def scenario_custom_data(args, scenario) -> dict:
    """What `aerial-cap replay` needs besides the messages: the scenario (its name, or the file's absolute path)."""
    if args.scenario_file is not None:
        return {"aerial_cap_planner.scenario_file": str(Path(args.scenario_file).resolve())}
    return {"aerial_cap_planner.scenario": scenario.name}


def _stamp(path_msg) -> float:
    return path_msg.header.stamp.sec + 1e-9 * path_msg.header.stamp.nanosec


def _numbers(values: dict) -> dict:
    out = {}
    for key, value in values.items():
        try:
            out[key] = float(value) if key not in ("message", "outcome", "reason", "start", "task", "rejections",
                                                   "enlargements", "error_code") else value
        except (TypeError, ValueError):
            out[key] = value
    return out


def _print_planning(s: dict, response_time: float) -> None:
    if s.get("error_code") != "SUCCESS":
        say(f"planner: {s.get('error_code')}: {s.get('message')}")
        return
    shares = ", ".join(f"{k[len('time_share_'):]} {100 * float(v):.1f} %" for k, v in s.items()
                       if k.startswith("time_share_"))
    say(f"planner: success after {float(s['planning_time_s']):.2f} s of search (+{float(s['shortcut_time_s']):.2f} s "
        f"shortcutting; response in {response_time:.2f} s), {s['iterations']} iterations: {s['accepted_nodes']} "
        f"accepted ({s['partial_extensions']} partial), {s['rejected_nodes']} rejected nodes")
    say(f"  time share: {shares}")
    if s.get("rejections"):
        say(f"  violations met: {s['rejections']}")
    if s.get("enlargements"):
        say(f"  search space enlarged: {s['enlargements']}")
    say(f"  trajectory {float(s['trajectory_time_s']):.2f} s, tip path {float(s['path_length_m']):.3f} m, "
        f"{s['trajectory_points']} reference points")


def _figures(out: Path, scenario, client, comparison, execution, response, predicted_msg, base_msg, tree_msg) -> dict:
    """tracking (executed vs predicted tip, error, vehicle, joints, thrusts), the plan tree figure and the 3-D page."""
    from aerial_cap_planner.ros.tracking import tracking_series
    _, odom, joints, commands = client.arrays()
    series = tracking_series(comparison, execution.origin, odom, joints, commands, scenario.robot)
    return write_run_figures(out, f"demo_{scenario.name}", scenario, series, comparison, response.trajectory,
                             predicted_msg, base_msg, tree_msg,
                             ("planning_tree, the PlanTaskTrajectory response", "the demo through the ROS nodes"))


def write_run_figures(out: Path, prefix: str, scenario, series, comparison, trajectory_msg, predicted_msg, base_msg,
                      tree_msg, sources: tuple[str, str]) -> dict:
    """OUT/PREFIX_tracking.png (+ its arrays, _tracking.npz), _plan.png and _view.html (the 3-D page) of an executed
    run: what the demo writes live and `aerial-cap replay` from a bag. `sources` name where the plan figure's and the
    page's data came from (their titles)."""
    from types import SimpleNamespace

    import numpy as np

    from aerial_cap_planner.plots import plan_figure
    from aerial_cap_planner.ros.conversions import path_arrays, trajectory_tip_positions, tree_from_markers
    from aerial_cap_planner.viz.run_view import RunRecord, write_run_page
    name = scenario.name
    files = {}
    files["tracking"] = str(series.figure(out / f"{prefix}_tracking.png", scenario.robot, tracking_title(name)))
    files["tracking_data"] = str(series.save(out / f"{prefix}_tracking.npz"))
    tree = tree_from_markers(tree_msg) if tree_msg is not None else {"vertices": None, "edges": [], "goal": None}
    path_xyz = trajectory_tip_positions(trajectory_msg)
    base_xyz = path_arrays(base_msg)[1] if base_msg is not None else np.zeros((0, 3))
    plan_like = SimpleNamespace(tree_vertices=tree["vertices"], tree_parents=None, tree_edges=tree["edges"],
                                success=True, trajectory=SimpleNamespace(tip=path_xyz),
                                motion=SimpleNamespace(q=base_xyz if base_xyz.shape[0] else path_xyz),
                                goal=tree["goal"])
    files["plan"] = str(plan_figure(out / f"{prefix}_plan.png", scenario, plan_like,
                                    f"{name}: search tree and plan ({sources[0]})"))
    predicted_tip = path_arrays(predicted_msg)[1] if predicted_msg is not None else path_xyz
    run = RunRecord(series.t, series.q, series.executed, predicted_tip, base_xyz, tree["vertices"], tree["edges"],
                    tree["goal"])
    files["view"] = str(write_run_page(
        out / f"{prefix}_view.html", scenario, run, f"{name}: {sources[1]}",
        (f"executed (robot, black tip path) vs predicted tip (red): max {1000 * comparison['max_m']:.3f} mm",
         "Drag to rotate, scroll to zoom, click a legend entry to hide it; play, pause and the slider move the "
         "robot along the executed motion.")).path)
    return files
