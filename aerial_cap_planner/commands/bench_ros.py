"""`aerial-cap bench-ros`: the ROS targets of the node suite, measured through the three node processes.

1. Executed versus predicted: a plan from the current state to the goal (default the scenario's), executed by
   the controller (the client republishes planned_trajectory); max |executed tip - predicted tip| over the
   motion (target <= 1 cm on pipe at real-time factor 1), and the simulator's real-time factor meanwhile.
2. N consecutive plan requests (nearby goals around the current tip, not executed): plan service overhead =
   response time measured by the client minus the planner's own core time (search + shortcutting; target
   <= 50 ms), the planner process's resident size (VmRSS of /proc/<pid>/status) after a warm-up and after the
   N requests (target: grows by < 20 MB over 100), and the simulator's real-time factor while the planner plans
   back to back (target >= 0.95).

Progress on stderr, one JSON document on stdout (and in --out when given).
"""
from __future__ import annotations

import argparse
import json
import re
import signal
import sys
import time
from pathlib import Path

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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, default="pipe")
    parser.add_argument("--goal", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                        help="goal of the executed plan (default: the scenario's goal)")
    parser.add_argument("--requests", type=int, default=100, help="consecutive plan requests for overhead and memory")
    parser.add_argument("--warmup", type=int, default=3, help="requests before the first memory reading")
    parser.add_argument("--skip-execution", action="store_true", help="only the request series (part 2)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="node-then-CLI pairs of the search-speed query, alternating (default 1); the ratio "
                             "reported is the median over the pairs, which sub-second searches beside the running "
                             "nodes need (they scatter 0.55-2.3 x run to run)")
    add_parameter_arguments(parser, declared(PlannerConfig, "time_limit"), defaults={"time_limit": None})
    parser.add_argument("--startup-timeout", type=float, default=120.0)
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    add_lockstep_argument(parser)


def say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def run(args) -> int:
    from aerial_cap_planner.ros.launcher import ros_environment
    if args.requests < 0 or args.warmup < 0:
        fail("--requests and --warmup must be >= 0")
    if args.repeat <= 0:
        fail("--repeat must be > 0")
    scenario = load_scenario_from_args(args)
    goal = args.goal if args.goal is not None else scenario.goal
    if goal is None and not args.skip_execution:
        fail(f"scenario {scenario.name!r} has no default goal: give --goal X Y Z")
    env = ros_environment()
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        result = _bench(args, scenario, goal, env)
    except KeyboardInterrupt:
        say("interrupted: the nodes were stopped")
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(json.dumps(result, indent=1, default=float))
    if args.out is not None:
        write_json(args.out, result)
    return 0 if result.get("error") is None else 1


def _at_predicted_instants(client, predicted_msg, execution, lockstep: bool) -> dict:
    """client.compare_at_predicted_instants with its target: < 0.01 mm in lockstep, < 1 mm on the wall clock."""
    from aerial_cap_planner.ros.client import compare_at_predicted_instants
    target = 1e-5 if lockstep else 1e-3
    figures = {"mode": "lockstep" if lockstep else "wall clock",
               **compare_at_predicted_instants(client, predicted_msg, execution), "target_max_m": target}
    figures["met"] = bool(figures["samples"] and figures["max_m"] < target)
    say(f"  executed vs predicted at the predicted instants ({figures['mode']}): max {figures['max_m'] * 1000:.4f} mm, "
        f"rms {figures['rms_m'] * 1000:.4f} mm over {figures['samples']} instants (target < {target * 1000:g} mm)")
    return figures


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _bench(args, scenario, goal, env) -> dict:
    import tempfile

    from aerial_cap_planner.ros.client import DemoClient
    from aerial_cap_planner.ros.launcher import DemoError, NodeLauncher
    from aerial_cap_planner.commands.demo import node_overrides
    result = {"scenario": scenario.name, "ros": env, "error": None}
    log_dir = Path(tempfile.mkdtemp(prefix="bench_ros_"))
    result["logs"] = str(log_dir)
    launcher = NodeLauncher(log_dir, node_overrides(args, scenario))
    client = None
    given = parameter_values(args, declared(PlannerConfig, "time_limit"))
    time_limit = given.get("time_limit", PlannerConfig().time_limit)      # the planner node's own default
    try:
        planner = _start_nodes(args, launcher)
        client = DemoClient("bench_client", record_state=False)
        _connect(args, client, launcher, planner, env)
        if not args.skip_execution:
            result.update(_plan_and_execute(args, client, launcher, goal, time_limit))
            result["search_speed"] = _search_speed(args, scenario, goal, result["executed_vs_predicted"]["plan"],
                                                   client, launcher, time_limit)
        if args.requests > 0:
            result.update(_request_series(args, scenario, client, launcher, planner, time_limit))
    except DemoError as exc:
        result["error"] = str(exc)
        say(f"bench-ros: FAILED: {exc}\n{launcher.logs(1500)}")
    finally:
        if client is not None:
            client.close()
        result["node_exit_status"] = launcher.stop_all()
    return result


def _start_nodes(args, launcher):
    """The three node processes; the planner's."""
    launcher.start("simulator_node", simulator_parameters(args))
    launcher.start("controller_node")
    return launcher.start("planner_node", {"time_limit": args.time_limit} if args.time_limit is not None else {})


def _connect(args, client, launcher, planner, env) -> None:
    """Until the nodes stream and the planner has the state; then a first request, answered at once."""
    from aerial_cap_planner.ros.client import request_plan, wait_ready
    wait_ready(client, launcher, args.startup_timeout, say)
    say(f"nodes up (ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']}); planner pid {planner.pid}, RSS {rss_mb(planner.pid):.1f} MB")
    # One request answered at once (a goal in another frame) first: the service connection is established
    # before anything is timed.
    request_plan(client, launcher, [0.0, 0.0, 0.0], 30.0, say, frame="warm-up")


def _plan_and_execute(args, client, launcher, goal, time_limit: float) -> dict:
    """Part 1: a plan to the goal from the current state, executed; executed vs predicted, real-time factor."""
    from aerial_cap_planner.ros.launcher import DemoError
    from aerial_cap_planner.ros.client import compare_execution, execute_plan, real_time_factor, request_plan, wait_for
    say(f"part 1: plan to {[round(float(x), 4) for x in goal]} and execute it")
    began = time.perf_counter()
    response, response_time, status = request_plan(client, launcher, goal, time_limit + 60.0, say)
    if not response.plan.poses:
        raise DemoError(f"the plan failed: {status.get('message')}")
    stamp = response.plan.header.stamp.sec + 1e-9 * response.plan.header.stamp.nanosec
    predicted = wait_for(lambda: client.latched_with_stamp("predicted_path", stamp), 20.0, "predicted_path",
                         launcher)
    execution = execute_plan(client, launcher, response, say)
    time.sleep(0.5)
    comparison = compare_execution(client, predicted, execution)
    rtf = real_time_factor(client, began, time.perf_counter())
    core = float(status["core_time_s"])
    say(f"  max deviation {comparison['max_m'] * 1000:.2f} mm, real-time factor {rtf['overall']:.4f}")
    at_instants = _at_predicted_instants(client, predicted, execution, lockstep=not args.wall_clock)
    return {
        "executed_vs_predicted": {
            "max_tip_deviation_m": comparison["max_m"], "rms_tip_deviation_m": comparison["rms_m"],
            "final_tip_deviation_m": comparison["final_m"], "samples": comparison["samples"],
            "motion_s": comparison["span_s"], "target_max_m": 0.01, "met": comparison["max_m"] <= 0.01,
            "controller_max_tracking_error_m": float(execution.final_status.get("max_tracking_error", "nan")),
            "plan": {"planning_time_s": float(status["planning_time_s"]), "core_time_s": core,
                     "response_time_s": response_time, "overhead_s": response_time - core,
                     "node_side_overhead_s": float(status.get("overhead_s", "nan")),
                     "trajectory_time_s": float(status["trajectory_time_s"]),
                     "path_length_m": float(status["path_length_m"]), "iterations": int(status["iterations"]),
                     "seed": int(status["seed"])},
            "at_predicted_instants": at_instants,
        },
        "real_time_factor_plan_and_execute": {**rtf, "target": 0.95, "met": bool(rtf["overall"] >= 0.95)},
    }


SUMMARY_LINE = re.compile(r"(success|FAILED) after ([0-9.]+) s, ([0-9]+) iterations")


def _search_speed(args, scenario, goal, node_plan: dict, client, launcher, time_limit: float) -> dict:
    """The same query through `aerial-cap plan` in a process of its own while the nodes keep running: search
    time node / CLI. Two node figures: part 1's plan from the measured state (a root off the CLI's by the
    simulator's settling, hence another tree), and a request from the scenario's start tip (`start` given: the
    node then builds the CLI's very root, so both grow the same tree and the ratio compares like with like)."""
    import subprocess
    import tempfile

    import numpy as np

    from aerial_cap_planner.ros.client import request_plan
    from aerial_cap_planner.ros.launcher import DemoError
    where = (["--scenario-file", str(Path(args.scenario_file).resolve())] if args.scenario_file is not None
             else ["--scenario", scenario.name])
    command = [sys.executable, "-m", "aerial_cap_planner.cli", "plan", *where, "--goal", *map(str, goal),
               "--seed", str(node_plan["seed"]), "--time-limit", str(time_limit), "--shortcut", "0",
               "--out", tempfile.mkdtemp(prefix="bench_ros_cli_")]
    runs = []
    for k in range(args.repeat):
        pair = f" (pair {k + 1} of {args.repeat})" if args.repeat > 1 else ""
        say(f"search speed: the same query from the scenario's start through the node (not executed){pair}")
        response, _, status = request_plan(client, launcher, goal, time_limit + 60.0, say, start=scenario.start_tip)
        run = {"node_search_s": float(status["planning_time_s"]), "node_iterations": int(status["iterations"]),
               "node_success": bool(response.plan.poses)}
        say(f"search speed: the same query through `aerial-cap plan` (the nodes still running){pair}")
        done = subprocess.run(command, capture_output=True, text=True, timeout=time_limit + 300)
        found = SUMMARY_LINE.search(done.stdout)
        if found is None:
            raise DemoError(f"aerial-cap plan printed no summary (exit {done.returncode}): {done.stderr[-800:]}")
        run.update(cli_search_s=float(found.group(2)), cli_iterations=int(found.group(3)),
                   cli_success=found.group(1) == "success")
        run.update(same_tree=run["node_iterations"] == run["cli_iterations"],
                   ratio=run["node_search_s"] / run["cli_search_s"])
        runs.append(run)
        if args.repeat > 1:
            say(f"  node {run['node_search_s']:.2f} s ({run['node_iterations']} iterations), CLI "
                f"{run['cli_search_s']:.2f} s ({run['cli_iterations']} iterations): {run['ratio']:.2f}")
    node_s = float(np.median([r["node_search_s"] for r in runs]))
    cli_s = float(np.median([r["cli_search_s"] for r in runs]))
    ratios = np.array([r["ratio"] for r in runs])
    ratio = float(np.median(ratios))
    same_tree = all(r["same_tree"] for r in runs)
    node_iterations, cli_iterations = runs[0]["node_iterations"], runs[0]["cli_iterations"]
    per_iteration = float(np.median([(r["node_search_s"] / r["node_iterations"])
                                     / (r["cli_search_s"] / r["cli_iterations"]) for r in runs]))
    node_time = node_plan["planning_time_s"]
    measured_ratio = node_time / cli_s
    spread = f", {ratios.min():.2f}-{ratios.max():.2f} over {len(runs)} pairs" if len(runs) > 1 else ""
    median = "median " if len(runs) > 1 else ""
    say(f"  search from the scenario's start: node {median}{node_s:.2f} s ({node_iterations} iterations), CLI "
        f"{median}{cli_s:.2f} s ({cli_iterations} iterations{', the same tree' if same_tree else ', ANOTHER TREE'}):"
        f" node / CLI = {median}{ratio:.2f}{spread} (per iteration {per_iteration:.2f}; target <= 1.3)")
    say(f"  part 1's search from the measured state: node {node_time:.2f} s ({node_plan['iterations']} iterations): "
        f"{measured_ratio:.2f} x the CLI's time")
    return {"node_search_s": node_s, "node_iterations": node_iterations,
            "node_success": all(r["node_success"] for r in runs), "cli_search_s": cli_s,
            "cli_iterations": cli_iterations, "cli_success": all(r["cli_success"] for r in runs),
            "same_tree": same_tree, "ratio": ratio, "ratio_per_iteration": per_iteration, "target": 1.3,
            "met": bool(same_tree and ratio <= 1.3), "pairs": runs,
            "from_measured_state": {"node_search_s": node_time, "node_iterations": node_plan["iterations"],
                                    "ratio_to_cli": measured_ratio},
            "cli_command": " ".join(command[1:])}


def _request_series(args, scenario, client, launcher, planner, time_limit: float) -> dict:
    """Part 2: N consecutive plan requests to nearby goals: overhead, memory, real-time factor."""
    import numpy as np

    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    from aerial_cap_planner.ros.client import real_time_factor, request_plan
    loop = ClosedLoop.build(scenario)
    s0 = loop.task_space.coordinates(client.tip_now())
    toward = -1.0 if s0[0] > 0 else 1.0
    offsets = [(0.3, 0.0), (0.25, 0.2), (0.3, -0.2), (0.2, 0.1)]
    goals = [scenario.tip_surface.point(np.array([s0[0] + toward * a, s0[1] + b])) for a, b in offsets]
    say(f"part 2: {args.warmup} + {args.requests} consecutive plan requests (nearby goals, not executed)")
    rows, rss_trace = [], []
    rss_before = None
    began = None
    for i in range(args.warmup + args.requests):
        if i == args.warmup:
            rss_before = rss_mb(planner.pid)
            began = time.perf_counter()
        response, response_time, status = request_plan(client, launcher, goals[i % len(goals)],
                                                       time_limit + 60.0, lambda text: None)
        if i >= args.warmup:
            core = float(status.get("core_time_s", "nan"))
            rows.append((response_time, core, status.get("outcome"), float(status.get("overhead_s", "nan"))))
            k = i - args.warmup + 1
            if k % 10 == 0 or k == args.requests:
                rss_trace.append((k, rss_mb(planner.pid)))
                say(f"  {k}/{args.requests}: RSS {rss_trace[-1][1]:.1f} MB, last response {response_time:.3f} s "
                    f"(core {core:.3f} s)")
    ended = time.perf_counter()
    rss_after = rss_mb(planner.pid)
    response_times = np.array([r[0] for r in rows])
    overhead = np.array([r[0] - r[1] for r in rows])
    node_overhead = np.array([r[3] for r in rows])
    outcomes = {}
    for r in rows:
        outcomes[r[2]] = outcomes.get(r[2], 0) + 1
    rtf = real_time_factor(client, began, ended)
    return {
        "plan_service_overhead": {
            "requests": len(rows), "outcomes": outcomes,
            "overhead_median_s": float(np.median(overhead)), "overhead_p90_s": float(np.percentile(overhead, 90)),
            "overhead_max_s": float(overhead.max()),
            "node_side_median_s": float(np.nanmedian(node_overhead)),
            "response_time_median_s": float(np.median(response_times)),
            "target_s": 0.05, "met": bool(np.median(overhead) <= 0.05),
        },
        # The node process's resident size (the search process has its own and is reused across requests).
        "planner_memory": {"requests": len(rows), "rss_before_mb": rss_before, "rss_after_mb": rss_after,
                           "growth_mb": rss_after - rss_before, "trace": rss_trace, "target_mb": 20.0,
                           "met": bool(rss_after - rss_before < 20.0)},
        "real_time_factor_planning_back_to_back": {**rtf, "target": 0.95, "met": bool(rtf["overall"] >= 0.95)},
    }
