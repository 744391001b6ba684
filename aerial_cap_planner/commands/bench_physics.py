"""`aerial-cap bench-physics`: plans executed through the three node processes on the MuJoCo plant in lockstep.

Per scene and disturbance level: the three nodes are started (simulator_node with `engine: mujoco`, `lockstep:
true`, `real_time_factor: 0` and the level's friction, wind, sensing errors and model error), a plan from the
current state to the scene's goal is asked of `plan_task_trajectory` and executed through
`execute_task_trajectory`, and the run reports: executed vs predicted tip (max, rms), the share of the plan's
duration (the tip is meant to be on the surface throughout) with a positive normal force from
`tip_contact_wrench` (normal = the surface's at the tip), peak normal and tangential force, the collisions
simulator_status counted during the execution, the simulator's real-time factor. One figure per scene (tip error
and normal force over the plan's time, a curve per level) and a JSON report in --out.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from aerial_cap_planner.commands.options import fail, suite_scenarios, write_json

START_ATTEMPTS = 10
# The tip commanded 0.05 mm into the surface (core/physics/preload.py; docs/physics.md "Contact preload").
PRELOAD = 0.00005
# Disturbance levels (simulator_node parameters). Wind along (1, 1, 0)/sqrt(2): across most paths.
DIAGONAL = 0.7071067811865476
LEVELS = {
    "none": {"contact_friction": 0.0},
    "low": {"contact_friction": 0.2, "wind_velocity": [DIAGONAL, DIAGONAL, 0.0], "wind_gust_std": 0.25,
            "odom_position_noise": 0.0005, "odom_attitude_noise": 0.0005},
    "target": {"contact_friction": 0.2, "wind_velocity": [2 * DIAGONAL, 2 * DIAGONAL, 0.0], "wind_gust_std": 0.5,
               "odom_position_noise": 0.001, "odom_attitude_noise": 0.001},
    "high": {"contact_friction": 0.3, "wind_velocity": [4 * DIAGONAL, 4 * DIAGONAL, 0.0], "wind_gust_std": 1.0,
             "odom_position_noise": 0.002, "odom_attitude_noise": 0.002, "odom_velocity_noise": 0.01,
             "joint_position_noise": 0.001, "sensor_latency": 0.005, "mass_scale": 1.05,
             "com_offset": [0.005, 0.0, 0.0]},
}

# planner_node parameters per level: at `high` the noisy hold jitters (arm joints at 0.06-0.07 rad/s measured),
# which the planner's default max_start_speed (0.05) refuses as a moving start.
PLANNER_AT_LEVEL = {"high": {"max_start_speed": 0.2}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenarios", nargs="+", metavar="NAME", default=None,
                        help="shipped scenarios (default: the suites given by --suites)")
    parser.add_argument("--suites", nargs="+", metavar="NAME", default=["shipped", "hard"],
                        help="suites whose scenarios are run (config/suites/NAME.yaml; default shipped hard)")
    parser.add_argument("--levels", nargs="+", choices=tuple(LEVELS), default=list(LEVELS),
                        help="disturbance levels (default all): " + "; ".join(
                            f"{k}: {', '.join(f'{a}={b}' for a, b in v.items())}" for k, v in LEVELS.items()))
    parser.add_argument("--engine", choices=("mujoco", "native"), default="mujoco",
                        help="simulator_node engine (native: the same runs on the planner's own model, for comparison; "
                             "friction does not apply there)")
    parser.add_argument("--contact-preload", type=float, default=PRELOAD, metavar="M",
                        help=f"controller_node contact_preload: the tip commanded this deep [m] into the surface "
                             f"(default {PRELOAD:g}; 0: the plan's reference, the paper's, as an ablation)")
    parser.add_argument("--seed", type=int, default=1, help="planner seed and disturbance seed")
    parser.add_argument("--time-limit", type=float, default=30.0, help="planning budget per plan [s]")
    parser.add_argument("--startup-timeout", type=float, default=120.0, help="s to wait for the nodes")
    parser.add_argument("--out", type=Path, default=Path("out/bench_physics"), help="output directory")


def say(text: str) -> None:
    print(text, flush=True)


def run(args) -> int:
    from aerial_cap_planner.ros.launcher import ros_environment
    scenarios = args.scenarios or [s for suite in args.suites for s in suite_scenarios(suite)]
    if args.time_limit <= 0:
        fail("--time-limit must be > 0")
    if not 0.0 <= args.contact_preload <= 0.005:
        fail("--contact-preload must be in [0, 0.005] m")
    env = ros_environment()
    out = Path(args.out)
    report = {"ros": env, "levels": {k: LEVELS[k] for k in args.levels}, "seed": args.seed,
              "contact_preload_m": args.contact_preload, "runs": []}
    began = time.perf_counter()
    try:
        for name in dict.fromkeys(scenarios):
            runs = [_one_run(args, name, level, out) for level in args.levels]
            report["runs"] += [r["summary"] for r in runs]
            report.setdefault("figures", {})[name] = str(_figure(out / f"physics_{name}.png", name, runs))
            write_json(out / "bench_physics.json", report)
    except KeyboardInterrupt:
        say("interrupted: the nodes were stopped")
        return 130
    report["wall_time_s"] = time.perf_counter() - began
    write_json(out / "bench_physics.json", report)
    say(f"wrote {out / 'bench_physics.json'}")
    _print_table(report["runs"])
    return 0


def _one_run(args, name: str, level: str, out: Path) -> dict:
    """Launch, plan, execute, measure; the nodes are stopped whatever happens. {summary, series}."""
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.ros.launcher import DemoError, NodeLauncher
    scenario = load_scenario(name)
    summary = {"scenario": name, "level": level, "engine": args.engine, "contact_preload_m": args.contact_preload,
               "success": False}
    series = {}
    launcher = NodeLauncher(out / "logs" / f"{name}_{level}", {"scenario": name})
    client = None
    began = time.perf_counter()
    try:
        simulator = {"engine": args.engine, "lockstep": True, "real_time_factor": 0.0, "disturbance_seed": args.seed,
                     **{k: _param(v) for k, v in LEVELS[level].items()}}
        controller = {"contact_preload": _param(args.contact_preload)}
        for executable, parameters in (("simulator_node", simulator), ("controller_node", controller),
                                       ("planner_node", {"time_limit": args.time_limit, "seed": args.seed,
                                                         **PLANNER_AT_LEVEL.get(level, {})})):
            launcher.start(executable, parameters)
        client, wrenches = _client(launcher, args.startup_timeout)
        summary.update(_plan_and_execute(client, launcher, scenario, wrenches, series, args.time_limit))
        summary["success"] = True
    except DemoError as exc:
        summary["failure"] = str(exc).splitlines()[0]
        say(f"{name} / {level}: FAILED: {summary['failure']}")
    finally:
        if client is not None:
            client.close()
        summary["node_exit_status"] = launcher.stop_all()
        summary["wall_time_s"] = time.perf_counter() - began
    if summary["success"]:
        s = summary
        say(f"{name} / {level}: tip max {s['tip_error_max_m'] * 1000:.2f} mm, "
            f"rms {s['tip_error_rms_m'] * 1000:.2f} mm; "
            f"normal force > 0 in {100 * s['positive_normal_share']:.1f} % of the plan; peak normal "
            f"{s['peak_normal_N']:.2f} N, tangential {s['peak_tangential_N']:.2f} N; collisions {s['collisions']}; "
            f"real-time factor {s['real_time_factor']:.2f}")
    return {"summary": summary, "series": series}


def _param(value) -> str:
    return "[" + ", ".join(f"{float(x)!r}" for x in value) + "]" if isinstance(value, (list, tuple)) else str(value)


def _client(launcher, timeout: float):
    """The demo's client node plus a tip_contact_wrench recording; waits for the nodes and the hold."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from aerial_cap_planner.ros.client import DemoClient, wait_for, wait_ready
    from aerial_cap_planner.ros.conversions import seconds
    client = DemoClient("bench_physics_client")
    wrenches = []

    def on_wrench(msg):
        f, tau = msg.wrench.force, msg.wrench.torque
        with client.lock:
            wrenches.append((seconds(msg.header.stamp), f.x, f.y, f.z, tau.x, tau.y, tau.z))
    client.node.create_subscription(WrenchStamped, "tip_contact_wrench", on_wrench,
                                    QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT))
    try:
        wait_ready(client, launcher, timeout, lambda text: None)
        wait_for(lambda: (client.last_status("simulator_status") or {}).get("failsafe") == "inactive"
                 and (client.sim_now() or 0.0) > 3.0, 60.0, "the controller holding the robot", launcher)
    except BaseException:
        client.close()
        raise
    return client, wrenches


def _plan_and_execute(client, launcher, scenario, wrenches, series: dict, time_limit: float) -> dict:
    import numpy as np
    from aerial_cap_interfaces.msg import ErrorCode

    from aerial_cap_planner.ros.client import compare_execution, execute_task_plan, real_time_factor, request_task_plan
    from aerial_cap_planner.ros.conversions import error_name
    from aerial_cap_planner.ros.launcher import DemoError
    # With sensing noise the controller's hold jitters, and the planner refuses a start it measures moving
    # (max_start_speed): asked again, up to START_ATTEMPTS times, then the run fails with that reason.
    for attempt in range(START_ATTEMPTS):
        response, response_time = request_task_plan(client, launcher, list(scenario.goal), time_limit + 60.0,
                                                    lambda text: None)
        if response.error_code.val != ErrorCode.INVALID_START or "moving" not in response.message:
            break
        time.sleep(0.5)
    if response.error_code.val != ErrorCode.SUCCESS:
        raise DemoError(f"no plan: {error_name(response.error_code.val)}: {response.message}")
    before = _collisions(client)
    sent = time.perf_counter()
    execution, result, _ = execute_task_plan(client, response.trajectory, lambda text: None)
    # The statuses and poses past the end: one simulator_status after the motion (1 s of wall clock).
    status = _status_after(client, time.perf_counter())
    comparison = compare_execution(client, response.predicted_tip_path, execution)
    rtf = real_time_factor(client, sent, time.perf_counter())
    with client.lock:
        w = np.array(wrenches) if wrenches else np.zeros((0, 7))
    t0, t1 = execution.origin, execution.origin + execution.duration
    inside = (w[:, 0] >= t0) & (w[:, 0] <= t1)
    w = w[inside]
    tip, _, _, _ = client.arrays()
    normal, tangential = _split(scenario.tip_surface, w, tip)
    error = comparison["error"]
    series.update(t=comparison["t"] - t0, error=error, force_t=w[:, 0] - t0, normal=normal)
    return {
        "planning_time_s": response_time, "plan_duration_s": execution.duration, "plan_requests": attempt + 1,
        "tip_error_max_m": float(error.max()), "tip_error_rms_m": float(np.sqrt(np.mean(error ** 2))),
        "within_10mm": bool(error.max() <= 0.01), "execution_result": result.name,
        "wrench_samples": int(w.shape[0]),
        "positive_normal_share": float((normal > 0).mean()) if normal.size else 0.0,
        "peak_normal_N": float(normal.max()) if normal.size else 0.0,
        "peak_tangential_N": float(tangential.max()) if tangential.size else 0.0,
        "collisions": int(float(status.get("collisions", 0))) - before,
        "last_collision": status.get("last_collision", "none"),
        "real_time_factor": rtf["overall"],
    }


def _collisions(client) -> int:
    return int(float((client.last_status("simulator_status") or {}).get("collisions", 0)))


def _status_after(client, wall: float) -> dict:
    from aerial_cap_planner.ros.client import wait_for
    return wait_for(lambda: (client.statuses("simulator_status", wall) or [None])[-1], 10.0,
                    "a simulator_status after the execution")


def _split(surface, wrenches, tip_records):
    """Normal (along the surface's outward normal at the tip, from the signed distance's gradient) and tangential
    force of each wrench sample; the tip at the same stamp from end_effector_pose."""
    import numpy as np
    if wrenches.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    stamps = tip_records[:, 1]
    order = np.argsort(stamps)
    index = np.clip(np.searchsorted(stamps[order], wrenches[:, 0]), 0, len(order) - 1)
    tips = tip_records[order[index], 2:5]
    h = 1e-6
    normals = np.stack([(surface.signed_distance(tips + h * e) - surface.signed_distance(tips - h * e)) / (2 * h)
                        for e in np.eye(3)], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    force = wrenches[:, 1:4]
    normal = np.einsum("ij,ij->i", force, normals)
    tangential = np.linalg.norm(force - normal[:, None] * normals, axis=1)
    return normal, tangential


def _figure(path: Path, name: str, runs: list[dict]) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for r in runs:
        s, label = r["series"], r["summary"]["level"]
        if not s:
            continue
        top.plot(s["t"], s["error"] * 1000.0, label=label, lw=1)
        bottom.plot(s["force_t"], s["normal"], label=label, lw=0.8)
    top.axhline(10.0, color="k", ls="--", lw=0.8)
    top.set_ylabel("executed - predicted tip [mm]")
    top.legend(fontsize=8, title="disturbance level", title_fontsize=8)
    bottom.set_ylabel("normal force on the tip [N]")
    bottom.set_xlabel("time since the plan's start [s]")
    fig.suptitle(f"{name}: plans executed on MuJoCo (lockstep through the nodes)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _print_table(runs: list[dict]) -> None:
    say("| scene | level | tip max [mm] | tip rms [mm] | normal > 0 | peak normal [N] | peak tangential [N] | "
        "collisions | RTF |")
    say("|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        if not r["success"]:
            say(f"| {r['scenario']} | {r['level']} | failed: {r.get('failure', '')} |||||||")
            continue
        say(f"| {r['scenario']} | {r['level']} | {r['tip_error_max_m'] * 1000:.2f} | "
            f"{r['tip_error_rms_m'] * 1000:.2f} | "
            f"{100 * r['positive_normal_share']:.1f} % | {r['peak_normal_N']:.2f} | {r['peak_tangential_N']:.2f} | "
            f"{r['collisions']} | {r['real_time_factor']:.2f} |")
