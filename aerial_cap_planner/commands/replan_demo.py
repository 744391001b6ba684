"""`aerial-cap replan-demo`: an obstacle appears on the way while the robot executes a plan; it stops, plans again
from where it stopped and reaches the goal.

The three nodes as processes (the simulator in lockstep with the controller by default), the planner with
`replan: true`. Per run: the simulator reset to the scenario's start (`/simulator/reset`), `plan_and_execute` to the
scenario's goal, and at a seeded random instant of the execution a box put through `apply_scene` on the predicted
tip path ahead of the robot; the execution monitor stops the robot (the controller holds), the planner plans again
from the stopped robot and executes the new plan; the box is removed at the end. Measured per run: the goal reached
(the executed tip within --tolerance of the goal), the scene change (apply_scene answered) to the stop command (the
controller's `idle` status "canceled: holding ...") and to the new plan executing (its time origin reached), on the
wall clock and on the simulated one (the latest odom stamp the client holds when it sees each event),
the replan's planning time, and the recorded executed states (odom + joint_states) checked against the scene in
force at each instant with the plans' safety margin (core/scene/executed_clearance.py). The distribution over the
runs on the terminal and in DIR/replan_demo_<scenario>.json.
"""
from __future__ import annotations

import argparse
import os
import struct
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerial_cap_planner.commands.interrupt import run_interruptible
from aerial_cap_planner.commands.options import add_lockstep_argument, fail, write_json


@dataclass(frozen=True)
class Blocker:
    """The box a run inserts: its size [m] and where it goes on the predicted tip path."""
    size: tuple[float, float, float]
    ahead: float           # m of predicted tip path from the tip at the insertion to the box's centre
    on_floor: bool         # the box stands on the floor under that path point (else centred on it)
    gap: float             # m: the box at least this far from every other obstacle but the inspected one


# pipe: a clamp across the pipe (as test_ros_monitor); cluttered: a small crate on the inspected floor, lower than
# the vehicle. `ahead` leaves the controller's hold room to brake (the monitor sees a robot shape meet the box
# about 0.3-0.5 s ahead at the scenarios' speeds). `gap` keeps a way around the box: on pipe a box 0.14 m from the
# valve (the arm between them, the wall side of the valve behind) left no plan at the 0.05 m margin within 30 s.
BLOCKERS = {"pipe": Blocker((0.06, 0.12, 0.12), 0.25, False, 0.3),
            "cluttered": Blocker((0.25, 0.25, 0.3), 0.40, True, 0.3)}
MOVING = 0.05          # m of path behind the tip before an insertion: the robot is under way
# m: every robot shape at least this far from the box when it appears, else the box goes farther along the path
# (the arm may reach ahead of the tip: a box 0.25 m ahead of the tip was met by link2 0.02 s later, too late to brake)
ROOM = 0.2
PLACING_ATTEMPTS = 5   # places tried again when the robot came within ROOM of the chosen one while choosing it
GOAL_KEEPOUT = 0.5     # m: the box's centre at least this far from the goal (the goal stays a valid rest)
SETTLE = 0.5           # s of simulated time recorded past the result (the final tip at rest)
REST_SPEED = 0.01      # m/s, rad/s: the robot rests after a reset below this (the controller's rest_speed)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="pipe", metavar="NAME",
                        help=f"{' or '.join(BLOCKERS)} (default pipe)")
    parser.add_argument("--runs", type=int, default=1, help="runs (default 1)")
    parser.add_argument("--seed", type=int, default=0,
                        help="run k uses seed + k: the insertion instant and the plans' seeds (default 0)")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output directory (default out)")
    parser.add_argument("--replan-attempts", type=int, default=3, help="planner replan_attempts (default 3)")
    parser.add_argument("--time-limit", type=float, default=None,
                        help="planner time_limit per plan [s]; default the node's parameter file")
    parser.add_argument("--tolerance", type=float, default=0.03,
                        help="the executed final tip within this of the goal counts as reached [m] (default 0.03: "
                             "the planner's goal_tolerance 0.02 plus tracking)")
    parser.add_argument("--run-timeout", type=float, default=600.0, help="s of wall clock per run (default 600)")
    parser.add_argument("--startup-timeout", type=float, default=180.0, help="s to wait for the nodes")
    add_lockstep_argument(parser)


def say(text: str) -> None:
    print(text, flush=True)


def load() -> float:
    return os.getloadavg()[0]


def run(args) -> int:
    if args.scenario not in BLOCKERS:
        fail(f"unknown scenario {args.scenario!r} for replan-demo: one of {', '.join(BLOCKERS)}")
    if args.runs < 1:
        fail(f"--runs must be >= 1, got {args.runs}")
    if args.replan_attempts < 1:
        fail(f"--replan-attempts must be >= 1, got {args.replan_attempts}")
    if args.time_limit is not None and not args.time_limit > 0:
        fail(f"--time-limit must be > 0, got {args.time_limit}")
    if not args.tolerance > 0:
        fail(f"--tolerance must be > 0, got {args.tolerance}")
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.ros.launcher import ros_environment
    scenario = load_scenario(args.scenario)
    env = ros_environment()
    return run_interruptible(lambda: _campaign(args, scenario, env))


def _campaign(args, scenario, env) -> int:
    """launch -> runs -> summary; the nodes are stopped and the report written whatever happens."""
    from aerial_cap_planner.ros.launcher import DemoError, NodeLauncher
    out = Path(args.out)
    log_dir = out / f"replan_demo_{scenario.name}_logs"
    blocker = BLOCKERS[scenario.name]
    report = {"scenario": scenario.name, "goal": [float(x) for x in scenario.goal], "runs_requested": args.runs,
              "seed": args.seed, "lockstep": not args.wall_clock, "ros": env, "margin_m": scenario.clearance,
              "tolerance_m": args.tolerance, "blocker": {"size_m": list(blocker.size), "ahead_m": blocker.ahead,
                                                         "on_floor": blocker.on_floor},
              "load_average_start": load(), "logs": str(log_dir), "runs": []}
    launcher = NodeLauncher(log_dir, {"scenario": scenario.name})
    client = None
    began = time.perf_counter()
    try:
        say(f"replan-demo on {scenario.name!r}, {args.runs} run(s) (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
            f"{'wall clock' if args.wall_clock else 'lockstep'}, load {load():.1f}); node logs in {log_dir}/")
        client = _launch(args, launcher, scenario.robot)
        for k in range(args.runs):
            record = _guarded_run(args, client, launcher, scenario, blocker, k)
            report["runs"].append(record)
            say(_run_line(record, k, args.runs))
    except DemoError as exc:
        say(f"aerial-cap replan-demo: FAILED: {exc}")
        report["failure"] = str(exc)
        if launcher.nodes:
            say(launcher.logs(1500))
    finally:
        if client is not None:
            client.close()
        if launcher.nodes:
            say("stopping the nodes ...")
            report["node_exit_status"] = launcher.stop_all()
        report["load_average_end"] = load()
        report["wall_time_s"] = time.perf_counter() - began
        report["summary"] = summary(report["runs"], args.runs)
        for line in summary_lines(report["summary"]):
            say(line)
        path = out / f"replan_demo_{scenario.name}.json"
        write_json(path, report)
        say(f"wrote {path}")
    done = report["summary"]
    return 0 if done["successes"] == args.runs and done["collisions"] == 0 and done["margin_kept"] == args.runs else 1


def _launch(args, launcher, robot):
    """The three nodes (the planner replanning), a client, the robot resting with the controller holding."""
    from aerial_cap_planner.ros.client import wait_ready
    planner = {"replan": True, "replan_attempts": args.replan_attempts}
    if args.time_limit is not None:
        planner["time_limit"] = args.time_limit
    # lockstep_timeout 5 s (test_ros_monitor's): on this loaded machine a starting process stalls the others for
    # hundreds of ms, which would put a lockstep simulator on its fail-safe.
    simulator = {"lockstep": not args.wall_clock, "lockstep_timeout": 5.0}
    for executable, parameters in (("simulator_node", simulator), ("controller_node", {}),
                                   ("planner_node", planner)):
        node = launcher.start(executable, parameters)
        say(f"started {executable} (pid {node.pid})")
    client = ReplanClient(robot)
    try:
        ready = wait_ready(client.demo, launcher, args.startup_timeout, say)
        client.wait_action(launcher, args.startup_timeout)
        say(f"nodes up after {ready:.1f} s")
    except BaseException:
        client.close()
        raise
    return client


class StateRecorder:
    """odom and joint_states as received, serialized (a raw subscription: no message built per sample), on a node
    and thread of their own: on this loaded machine the demo client's thread, deserializing four 200 Hz streams,
    fell up to 0.7 s behind the simulator, and a box placed from that old state landed on the arm. Deserialized
    when asked: the latest state, or the states of a run."""

    def __init__(self, context, robot):
        import threading

        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        self.robot = robot
        self.Odometry, self.JointState = Odometry, JointState
        self.lock = threading.Lock()
        self.rows = {"odom": [], "joint_states": []}          # (wall, stamp, serialized message)
        self.node = Node("replan_demo_states", context=context)
        qos = QoSProfile(depth=400, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic, msg_type in (("odom", Odometry), ("joint_states", JointState)):
            self.node.create_subscription(msg_type, topic, lambda raw, t=topic: self._on_raw(t, raw), qos, raw=True)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="replan-demo-states", daemon=True)
        self._thread.start()

    def _on_raw(self, topic: str, raw: bytes) -> None:
        # header.stamp opens both messages: after the 4-byte CDR encapsulation, int32 sec and uint32 nanosec
        # (little endian, as rmw_fastrtps writes them).
        sec, nanosec = STAMP.unpack_from(raw, 4)
        with self.lock:
            self.rows[topic].append((time.perf_counter(), sec + 1e-9 * nanosec, raw))

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutting down
                if self._stop.is_set():
                    return
                raise

    def sim_now(self) -> float | None:
        """Simulated time of the latest state received."""
        with self.lock:
            return self.rows["odom"][-1][1] if self.rows["odom"] else None

    def past(self, stamp: float) -> bool:
        """Both streams have a message stamped after `stamp`."""
        with self.lock:
            return all(rows and rows[-1][1] > stamp for rows in self.rows.values())

    def sim_at_wall(self, wall: float) -> float:
        """The simulated time this client held at `wall`: the stamp of the latest odom received by then."""
        with self.lock:
            rows = self.rows["odom"]
            for row in reversed(rows):
                if row[0] <= wall:
                    return row[1]
            return rows[0][1]

    def wall_at_stamp(self, stamp: float) -> float | None:
        """Wall time the first odom stamped at or after `stamp` was received (None: not yet)."""
        with self.lock:
            found = None
            for row in reversed(self.rows["odom"]):
                if row[1] < stamp:
                    break
                found = row[0]
            return found

    def states(self, since: float = -np.inf, until: float = np.inf, last: bool = False):
        """(stamps, q, v) of the odom + joint_states pairs of the same stamp within [since, until] (last: the
        latest pair only)."""
        from rclpy.serialization import deserialize_message

        from aerial_cap_planner.ros.conversions import state_from_msgs
        with self.lock:
            odom = [r for r in (self.rows["odom"][-40:] if last else self.rows["odom"]) if since <= r[1] <= until]
            joints = {r[1]: r[2] for r in (self.rows["joint_states"][-40:] if last else self.rows["joint_states"])
                      if since <= r[1] <= until}
        pairs = [(r[1], r[2], joints[r[1]]) for r in odom if r[1] in joints]
        if last:
            pairs = pairs[-1:]
        t, q, v = [], [], []
        for stamp, o, j in pairs:
            qk, vk = state_from_msgs(deserialize_message(o, self.Odometry), deserialize_message(j, self.JointState),
                                     self.robot.arm_joint_names)
            t.append(stamp)
            q.append(qk)
            v.append(vk)
        n = self.robot.model.nq
        return np.array(t), np.array(q).reshape(-1, n), np.array(v).reshape(-1, self.robot.model.nv)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


class ReplanClient:
    """The demo's client node (ros/client.py DemoClient: statuses, latched topics, the streams' readiness) with the
    plan_and_execute action, apply_scene, the simulator's reset, the `scene` topic and a StateRecorder."""

    def __init__(self, robot):
        from aerial_cap_interfaces.action import PlanAndExecute
        from aerial_cap_interfaces.msg import Scene
        from aerial_cap_interfaces.srv import ApplyScene
        from rclpy.action import ActionClient
        from std_srvs.srv import Trigger

        from aerial_cap_planner.ros.client import DemoClient
        from aerial_cap_planner.ros.node_runtime import LATCHED
        self.demo = DemoClient("replan_demo_client", record_state=False)
        self.states = StateRecorder(self.demo.context, robot)
        self.robot = robot
        self._data = robot.create_data()
        self.scenes = []                # (wall, Scene message)
        self.feedback = []              # (wall, PlanAndExecute.Feedback)
        node = self.demo.node
        node.create_subscription(Scene, "scene", self._on_scene, LATCHED)
        self.action = ActionClient(node, PlanAndExecute, "plan_and_execute")
        self.apply_client = self.demo.service_node.create_client(ApplyScene, "apply_scene")
        self.reset_client = self.demo.service_node.create_client(Trigger, "/simulator/reset")
        self.PlanAndExecute, self.ApplyScene, self.Trigger = PlanAndExecute, ApplyScene, Trigger

    def _on_scene(self, msg) -> None:
        with self.demo.lock:
            self.scenes.append((time.perf_counter(), msg))

    def _on_feedback(self, msg) -> None:
        with self.demo.lock:
            self.feedback.append((time.perf_counter(), msg.feedback))

    def wait_action(self, launcher, timeout: float) -> None:
        from aerial_cap_planner.ros.client import wait_for
        wait_for(lambda: self.action.server_is_ready() and self.apply_client.service_is_ready()
                 and self.reset_client.service_is_ready() and self.states.sim_now() is not None, timeout,
                 "plan_and_execute, apply_scene, /simulator/reset and the state", launcher)

    def call(self, client, request, launcher, timeout: float, what: str):
        """A service call; (response, wall time it was sent, wall time it was answered)."""
        from aerial_cap_planner.ros.client import wait_for
        answered = []
        sent = time.perf_counter()
        future = client.call_async(request)
        future.add_done_callback(lambda _: answered.append(time.perf_counter()))
        wait_for(lambda: future.done() and answered, timeout, what, launcher, period=0.002)
        return future.result(), sent, answered[0]

    def send_goal(self, goal, seed: int, launcher):
        """plan_and_execute to `goal` (world); (goal handle, wall time sent)."""
        from aerial_cap_planner.ros.client import wait_for
        from aerial_cap_planner.ros.launcher import DemoError
        from aerial_cap_planner.ros.node_runtime import call_on_executor
        request = self.PlanAndExecute.Goal(seed=int(seed))
        request.goal.header.frame_id = "world"
        p = request.goal.pose.position
        p.x, p.y, p.z = (float(x) for x in goal)
        request.goal.pose.orientation.w = 1.0
        sent = time.perf_counter()
        future = call_on_executor(self.demo.executor, self.action.send_goal_async, request,
                                  feedback_callback=self._on_feedback)
        handle = wait_for(lambda: future.done() and future.result(), 60.0, "the goal response", launcher)
        if not handle.accepted:
            raise DemoError("plan_and_execute rejected the goal")
        return handle, sent

    def result_future(self, handle):
        from aerial_cap_planner.ros.node_runtime import call_on_executor
        return call_on_executor(self.demo.executor, handle.get_result_async)

    def scene_of_version(self, version: int):
        """The Scene message of `version` received on `scene`, or None."""
        with self.demo.lock:
            for _, msg in reversed(self.scenes):
                if msg.version == version:
                    return msg
        return None

    def status_after(self, topic: str, since: float, match):
        """The first (wall, values) of `topic` received after `since` (wall) for which match(values) holds."""
        with self.demo.lock:
            return _first_after(self.demo.status[topic], since, lambda row: match(row[1]))

    def latched_after(self, topic: str, since: float):
        """The first (wall, message) of a latched topic received after `since` (wall)."""
        with self.demo.lock:
            return _first_after(self.demo.latched[topic], since, lambda row: True)

    def feedback_after(self, since: float, phase: str):
        """Wall time of the first plan_and_execute feedback in `phase` received after `since`."""
        with self.demo.lock:
            found = _first_after(self.feedback, since, lambda row: row[1].phase == phase)
        return found[0] if found else None

    def state_now(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of the latest state."""
        from aerial_cap_planner.ros.launcher import DemoError
        _, q, v = self.states.states(last=True)
        if not q.shape[0]:
            raise DemoError("no odom and joint_states of the same stamp received")
        return q[0], v[0]

    def tip_of(self, q: np.ndarray) -> np.ndarray:
        return np.array(self.robot.end_effector(self._data, q).position, dtype=float)

    def close(self) -> None:
        self.states.close()
        self.demo.close()


STAMP = struct.Struct("<iI")


# ------------------------------------------------------------------------------------------------ one run
def _guarded_run(args, client, launcher, scenario, blocker, k: int) -> dict:
    """One run; a run that cannot go on is recorded as failed with the reason (the campaign goes on), a dead node
    ends the campaign."""
    from aerial_cap_planner.ros.launcher import DemoError
    record = {"run": k + 1, "seed": args.seed + k, "success": False, "failure": None, "load_average": load()}
    try:
        _one_run(args, client, launcher, scenario, blocker, record)
    except DemoError as exc:
        launcher.check_alive()
        record["failure"] = str(exc)
        _tidy_up(client, launcher, record)
    record["load_average_end"] = load()
    return record


def _tidy_up(client, launcher, record) -> None:
    """After a failed run: the box out of the scene (if in), the goal canceled (if running)."""
    from aerial_cap_planner.ros.launcher import DemoError
    from aerial_cap_planner.ros.client import wait_for
    from aerial_cap_planner.ros.node_runtime import call_on_executor
    goal = record.pop("_goal", None)
    if goal is not None:        # the goal canceled and ended: the next run's goal would be rejected meanwhile
        handle, result = goal
        try:
            call_on_executor(client.demo.executor, handle.cancel_goal_async)
            wait_for(result.done, 120.0, "the canceled goal's result", launcher)
        except (TimeoutError, DemoError) as exc:
            record["failure"] += f"; canceling the goal: {exc}"
    if record.get("box_version") is not None and not record.get("box_removed"):
        try:
            _remove_box(client, launcher, record)
        except DemoError as exc:
            record["failure"] += f"; removing the box: {exc}"


def _first_after(rows: list, since: float, match):
    """The first row (wall time first) received at or after `since` that matches: scanned from the end (the lists
    grow over a campaign; the waits poll them every few ms)."""
    found = None
    for row in reversed(rows):
        if row[0] < since:
            break
        if match(row):
            found = row
    return found


def _one_run(args, client, launcher, scenario, blocker, record: dict) -> None:
    """reset -> plan_and_execute -> the box inserted ahead -> stop, replan, goal -> the box removed -> the executed
    motion checked; every figure into `record`."""
    from aerial_cap_interfaces.msg import ErrorCode

    from aerial_cap_planner.ros.conversions import error_name
    from aerial_cap_planner.ros.launcher import DemoError
    deadline = time.perf_counter() + args.run_timeout
    goal = np.asarray(scenario.goal, dtype=float)
    _reset(client, launcher, deadline)
    start_sim = client.states.sim_now()
    handle, sent = client.send_goal(goal, record["seed"], launcher)
    result = client.result_future(handle)
    record["_goal"] = (handle, result)
    waiter = _Waiter(client, launcher, result, deadline)
    path, origin = _first_plan(client, waiter, sent)
    record["events_sim_s"] = {"goal_sent": start_sim, "first_plan_origin": origin}
    others = [o for o in scenario.obstacles if o.bounded and not o.inspection]
    change = _insert(client, launcher, waiter, blocker, scenario.robot, others, path, origin, goal,
                     np.random.default_rng(record["seed"]), record)
    stop = waiter.until(lambda: client.status_after("controller_status", change["answered"], _is_cancel_hold),
                        "the controller stopping the robot", on_result="none")
    if stop is not None:
        _after_stop(client, waiter, change, stop[0], record)
    else:
        record["stopped"] = False
    waiter.until(result.done, "the plan_and_execute result", on_result="wait")
    outcome = result.result().result
    end_sim = client.states.sim_now() + SETTLE
    record["events_sim_s"]["end"] = end_sim
    waiter.until(lambda: client.states.past(end_sim), "the states past the result", on_result="wait")
    final = client.tip_of(client.state_now()[0])
    record.pop("_goal", None)
    statistics = outcome.statistics
    record.update(
        result=error_name(outcome.error_code.val), result_message=outcome.message,
        replans=_replans(outcome.message), final_tip=final.tolist(),
        goal_distance_m=float(np.linalg.norm(final - goal)),
        last_plan={"planning_time_s": statistics.planning_time, "core_time_s": statistics.core_time,
                   "scene_version": int(statistics.scene_version), "planned_min_clearance_m": statistics.min_clearance,
                   "trajectory_time_s": statistics.trajectory_time, "path_length_m": statistics.path_length},
    )
    if "change_to_new_plan_wall_s" in record:           # the last plan is the replan, and it was executed
        record["replan_planning_time_s"] = statistics.planning_time
    record["success"] = bool(outcome.error_code.val == ErrorCode.SUCCESS
                             and record["goal_distance_m"] <= args.tolerance)
    if not record["success"]:
        record["failure"] = (f"{record['result']}: {outcome.message}" if outcome.error_code.val != ErrorCode.SUCCESS
                             else f"the tip ended {1000 * record['goal_distance_m']:.1f} mm from the goal")
    _remove_box(client, launcher, record)
    record["executed"] = _executed_check(client, waiter, scenario, change, start_sim, end_sim,
                                         record["events_sim_s"].get("new_plan_origin", np.inf))
    if stop is None and record["success"]:
        raise DemoError("the robot was not stopped: the box was inserted on its way and it went on to the goal")


class _Waiter:
    """Waits within the run's deadline; a plan_and_execute result that comes first ends the wait (DemoError)."""

    def __init__(self, client, launcher, result, deadline: float):
        self.client, self.launcher, self.result, self.deadline = client, launcher, result, deadline

    def until(self, predicate, what: str, on_result: str = "raise", period: float = 0.002):
        """predicate()'s first truthy value; when the result comes first: DemoError (on_result "raise"), None
        ("none"), or go on waiting ("wait": the result is what is waited for)."""
        from aerial_cap_planner.ros.client import wait_for
        from aerial_cap_planner.ros.launcher import DemoError

        def settled():
            value = predicate()
            if value:
                return (value,)
            if on_result != "wait" and self.result.done():
                if on_result == "none":
                    return (None,)
                outcome = self.result.result().result
                raise DemoError(f"plan_and_execute ended before {what}: {outcome.message}")
            return None
        return wait_for(settled, max(self.deadline - time.perf_counter(), 0.1), what, self.launcher,
                        period=period)[0]


def _is_cancel_hold(status: dict) -> bool:
    return status["message"] == "idle" and status.get("reason", "").startswith("canceled")


def _replans(message: str) -> int:
    import re
    found = re.match(r"replanned (\d+) time", message)
    return int(found.group(1)) if found else 0


def _reset(client, launcher, deadline: float) -> None:
    """The simulator back at the scenario's start, the controller holding it, the robot at rest."""
    from aerial_cap_planner.ros.client import wait_for
    from aerial_cap_planner.ros.launcher import DemoError
    response, _, answered = client.call(client.reset_client, client.Trigger.Request(), launcher, 30.0,
                                        "/simulator/reset")
    if not response.success:
        raise DemoError(f"/simulator/reset failed: {response.message}")
    reset_sim = client.states.sim_now()

    def resting():
        held = client.status_after("controller_status", answered, lambda s: s["message"] == "idle")
        released = client.status_after("simulator_status", answered, lambda s: s.get("failsafe") == "inactive")
        if not (held and released and client.states.sim_now() >= reset_sim + 1.0):
            return False
        return float(np.max(np.abs(client.state_now()[1]))) < REST_SPEED
    wait_for(resting, max(deadline - time.perf_counter(), 0.1), "the robot resting at the start after the reset",
             launcher)


def _first_plan(client, waiter, sent: float):
    """The first plan executing: its predicted tip path (stamps, positions) and the controller's time origin."""
    from aerial_cap_planner.ros.conversions import path_arrays
    executing = waiter.until(lambda: client.status_after("controller_status", sent,
                                                         lambda s: s["message"] == "executing"),
                             "the first plan executing")[1]
    message = waiter.until(lambda: client.latched_after("predicted_path", sent), "the plan's predicted_path")[1]
    t, xyz, _ = path_arrays(message)
    return (t - t[0], xyz), _origin(executing, t[0])


def _origin(executing: dict, stamped: float) -> float:
    """The time origin the controller executes a plan from: its header.stamp, unless the controller reports
    another one (a stamp already past on receipt; reference_origin has 6 significant digits)."""
    try:
        reported = float(executing.get("reference_origin", "nan"))
    except ValueError:
        return stamped
    return reported if np.isfinite(reported) and abs(reported - stamped) > max(0.005, 1e-5 * abs(stamped)) \
        else stamped


def _insert(client, launcher, waiter, blocker: Blocker, robot, obstacles, path, origin: float, goal: np.ndarray,
            rng, record: dict) -> dict:
    """At a random instant of the predicted motion (the robot under way, the box's place far enough from the goal
    and from the `obstacles`), the box on the predicted tip path `blocker.ahead` m ahead of the tip; {sent,
    answered: wall; sent_sim, answered_sim; version}."""
    from aerial_cap_interfaces.msg import ErrorCode

    from aerial_cap_planner.ros.conversions import error_name
    from aerial_cap_planner.ros.launcher import DemoError
    t, xyz = path
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    ahead = np.minimum(np.searchsorted(arc, arc + blocker.ahead), len(arc) - 1)
    room = ((arc >= MOVING) & (arc + blocker.ahead <= arc[-1])
            & (np.linalg.norm(xyz[ahead] - goal, axis=1) >= GOAL_KEEPOUT))
    clear = np.array([_gap(obstacles, _centre(blocker, p), blocker.size) >= blocker.gap for p in xyz])
    candidates = np.flatnonzero(room & clear[ahead])
    if not candidates.size:
        raise DemoError(f"the plan ({arc[-1]:.2f} m) leaves no room for the box {blocker.ahead} m ahead, "
                        f"{GOAL_KEEPOUT} m from the goal and {blocker.gap} m from the other obstacles")
    chosen = int(rng.choice(candidates))
    waiter.until(lambda: client.states.sim_now() >= origin + t[chosen], "the insertion instant")
    began, now = time.perf_counter(), client.states.sim_now()
    # The place is checked against the state read last, right before apply_scene: the robot moves meanwhile.
    robot_distance = _RobotDistance(robot, blocker.size)
    centre, distance = None, 0.0
    for _ in range(PLACING_ATTEMPTS):
        here = min(int(np.searchsorted(t, client.states.sim_now() - origin)), len(t) - 1)
        q = client.state_now()[0]
        for k in range(int(np.searchsorted(arc, arc[here] + blocker.ahead)), len(arc)):
            if np.linalg.norm(xyz[k] - goal) < GOAL_KEEPOUT:
                break
            if clear[k] and robot_distance(q, _centre(blocker, xyz[k])) >= ROOM:
                centre = _centre(blocker, xyz[k])
                break
        if centre is None:
            break
        q = client.state_now()[0]
        distance = robot_distance(q, centre)
        if distance >= ROOM:
            break
        centre = None
    if centre is None:
        raise DemoError(f"no place for the box ahead of the robot ({ROOM} m from it, {GOAL_KEEPOUT} m from the "
                        f"goal, {blocker.gap} m from the other obstacles)")
    record["insertion"] = {"planned_at_s": float(t[chosen]), "fraction_of_motion": float(t[chosen] / t[-1]),
                           "at_s": float(now - origin), "tip": client.tip_of(q).tolist(),
                           "box_centre": centre.tolist(), "box_size": list(blocker.size),
                           "robot_to_box_m": distance, "placing_s": time.perf_counter() - began}
    request = client.ApplyScene.Request(objects=[_box_msg(BOX_ID, centre, blocker.size)])
    sent_sim = client.states.sim_now()
    response, sent, answered = client.call(client.apply_client, request, launcher, 30.0, "apply_scene")
    if response.error_code.val != ErrorCode.SUCCESS:
        raise DemoError(f"apply_scene refused the box: {error_name(response.error_code.val)}: {response.message}")
    record["box_version"] = int(response.version)
    record["events_sim_s"].update(change_sent=sent_sim, change_answered=client.states.sim_at_wall(answered))
    change = {"sent": sent, "answered": answered, "sent_sim": sent_sim,
              "answered_sim": client.states.sim_at_wall(answered), "version": int(response.version)}
    record["insertion"]["apply_round_trip_s"] = answered - sent
    return change


BOX_ID = "replan_demo_box"


def _centre(blocker: Blocker, point: np.ndarray) -> np.ndarray:
    """The box's centre for a point of the tip path."""
    centre = np.array(point, dtype=float)
    if blocker.on_floor:
        centre[2] = 0.5 * blocker.size[2]
    return centre


def _box(centre, size):
    import pinocchio as pin

    from aerial_cap_planner.core.scene.collision import Obstacle
    return Obstacle(BOX_ID, "box", pin.SE3(np.eye(3), np.asarray(centre, dtype=float)), tuple(size))


class _RobotDistance:
    """Smallest distance from any robot shape at q to the box centred at `centre` (core collision checker): one
    checker of the box at the origin for every place, the robot moved by -centre (the box is axis-aligned and
    the vehicle's position is q[:3], so the distance is the same); a check costs microseconds, not the
    checker's construction (tens of ms on this machine, hundreds of places along a path)."""

    def __init__(self, robot, size):
        from aerial_cap_planner.core.scene.collision import CollisionChecker
        # No broad phase: one obstacle, every pair is the one to measure.
        self._checker = CollisionChecker(robot, (_box(np.zeros(3), size),), broad_phase=False)

    def __call__(self, q: np.ndarray, centre) -> float:
        moved = np.array(q, dtype=float)
        moved[:3] -= np.asarray(centre, dtype=float)
        return self._checker.clearance_at(moved)[0]


def _gap(obstacles, centre: np.ndarray, size) -> float:
    """Smallest distance from the box (axis-aligned, at `centre`) to the obstacles given."""
    import coal
    box, where = coal.Box(*size), coal.Transform3s(np.eye(3), np.asarray(centre, dtype=float))
    smallest = np.inf
    for o in obstacles:
        result = coal.DistanceResult()
        coal.distance(o.geometry(), coal.Transform3s(o.placement.rotation, o.placement.translation), box, where,
                      coal.DistanceRequest(), result)
        smallest = min(smallest, result.min_distance)
    return float(smallest)


def _box_msg(oid: str, centre, size):
    from aerial_cap_interfaces.msg import CollisionObject
    from geometry_msgs.msg import Point
    from shape_msgs.msg import SolidPrimitive
    msg = CollisionObject(id=oid, operation=CollisionObject.ADD)
    msg.header.frame_id = "world"
    msg.pose.position = Point(x=float(centre[0]), y=float(centre[1]), z=float(centre[2]))
    msg.pose.orientation.w = 1.0
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[float(s) for s in size])]
    return msg


def _remove_box(client, launcher, record: dict) -> None:
    from aerial_cap_interfaces.msg import CollisionObject, ErrorCode

    from aerial_cap_planner.ros.launcher import DemoError
    request = client.ApplyScene.Request(objects=[CollisionObject(id=BOX_ID, operation=CollisionObject.REMOVE)])
    response = client.call(client.apply_client, request, launcher, 30.0, "apply_scene (removing the box)")[0]
    if response.error_code.val != ErrorCode.SUCCESS:
        raise DemoError(f"removing the box: {response.message}")
    record["box_removed"] = True


def _after_stop(client, waiter, change: dict, stopped: float, record: dict) -> None:
    """The stop, the replan beginning (the robot at rest), the new plan executing: their instants after the
    change."""
    record["stopped"] = True
    record["change_to_stop_wall_s"] = stopped - change["answered"]
    record["change_to_stop_sim_s"] = client.states.sim_at_wall(stopped) - change["answered_sim"]
    record["events_sim_s"]["stop"] = client.states.sim_at_wall(stopped)
    record["request_to_stop_wall_s"] = stopped - change["sent"]
    # The result may come first (no new plan: the replan failed); the run then goes on to its checks.
    replanning = waiter.until(lambda: client.feedback_after(stopped, "planning"), "the replan starting",
                              on_result="none")
    if replanning is None:
        return
    record["stop_to_replanning_wall_s"] = replanning - stopped
    # After the stop, not after the replanning feedback: the action's feedback may arrive after the controller's
    # status of the new plan (seen once in 20 runs on pipe: the new plan's instants were missed).
    executing = waiter.until(lambda: client.status_after("controller_status", stopped,
                                                         lambda s: s["message"] == "executing"),
                             "the new plan executing", on_result="none")
    trajectory = client.latched_after("planned_trajectory", stopped)
    if executing is None or trajectory is None:
        return
    stamp = trajectory[1].header.stamp.sec + 1e-9 * trajectory[1].header.stamp.nanosec
    origin = _origin(executing[1], stamp)
    began = waiter.until(lambda: client.states.wall_at_stamp(origin), "the new plan's time origin", on_result="wait")
    record["change_to_new_plan_wall_s"] = began - change["answered"]
    record["change_to_new_plan_sim_s"] = origin - change["answered_sim"]
    record["events_sim_s"]["new_plan_origin"] = origin


def _executed_check(client, waiter, scenario, change: dict, start_sim: float, end_sim: float,
                    new_origin: float) -> dict:
    """The recorded odom + joint_states from the goal sent to the end, each state against the scene in force then:
    the one before the change, and from the instant apply_scene was sent the one with the box (the scenes as the
    planner published them on `scene`); over the whole motion and in its phases: before the change, the stop and
    hold (the change to the new plan's origin: what no plan predicted), the new plan."""
    from aerial_cap_planner.core.scene.executed_clearance import ScenePhase, motion_clearance
    from aerial_cap_planner.ros.conversions.live_scene import snapshot_from_scene_msg
    before = waiter.until(lambda: client.scene_of_version(change["version"] - 1), "the scene before the change",
                          on_result="wait")
    after = waiter.until(lambda: client.scene_of_version(change["version"]), "the scene with the box",
                         on_result="wait")
    phases = [ScenePhase(-np.inf, snapshot_from_scene_msg(before).obstacles),
              ScenePhase(change["sent_sim"], snapshot_from_scene_msg(after).obstacles)]
    stamps, q, _ = client.states.states(start_sim, end_sim)
    found = motion_clearance(scenario.robot, phases, stamps, q, scenario.clearance)
    gaps = np.diff(stamps)
    return {**found.within(), "span_s": float(stamps[-1] - stamps[0]) if stamps.size else 0.0,
            "max_gap_s": float(gaps.max()) if gaps.size else 0.0, "margin_m": found.margin_m,
            "phases": {"before_change": found.within(until=change["sent_sim"]),
                       "stop_and_hold": found.within(change["sent_sim"], new_origin),
                       "new_plan": found.within(since=new_origin)}}


# ------------------------------------------------------------------------------------------------ report
METRICS = (("change_to_stop_wall_s", "scene change -> stop command, wall", 1000.0, "ms"),
           ("change_to_stop_sim_s", "scene change -> stop command, simulated", 1000.0, "ms"),
           ("change_to_new_plan_wall_s", "scene change -> new plan executing, wall", 1.0, "s"),
           ("change_to_new_plan_sim_s", "scene change -> new plan executing, simulated", 1.0, "s"),
           ("stop_to_replanning_wall_s", "stop -> replanning (robot at rest), wall", 1.0, "s"),
           ("replan_planning_time_s", "replan's planning time", 1.0, "s"),
           ("min_clearance_m", "min clearance along the executed motion", 1000.0, "mm"),
           ("goal_distance_m", "final tip to goal", 1000.0, "mm"))


def _value(record: dict, key: str):
    if key == "min_clearance_m":
        return (record.get("executed") or {}).get("min_clearance_m")
    return record.get(key)


def distribution(values) -> dict:
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if values.size == 0:
        return {"n": 0}
    return {"n": int(values.size), "median": float(np.median(values)), "p90": float(np.percentile(values, 90)),
            "max": float(values.max()), "min": float(values.min())}


def summary(runs: list[dict], requested: int) -> dict:
    """Successes, collisions, the margin kept, each metric's distribution, the targets met or not."""
    executed = [r.get("executed") for r in runs]
    out = {"runs": len(runs), "requested": requested, "successes": sum(bool(r["success"]) for r in runs),
           "stopped": sum(bool(r.get("stopped")) for r in runs),
           "collisions": sum(e["collisions"] for e in executed if e),
           "margin_kept": sum(bool(e) and e["margin_violations"] == 0 for e in executed),
           "checked": sum(bool(e) for e in executed)}
    for key, _, _, _ in METRICS:
        out[key] = distribution(_value(r, key) for r in runs)
    stop = out["change_to_stop_wall_s"].get("median")
    replan = out["change_to_new_plan_wall_s"].get("median")
    out["targets"] = {
        "change_to_stop_wall_median_le_0.05_s": stop is not None and stop <= 0.05,
        "change_to_new_plan_wall_median_le_1.5_s": replan is not None and replan <= 1.5,
        "all_reach_the_goal": out["successes"] == requested,
        "no_collision_and_margin_kept": out["collisions"] == 0 and out["margin_kept"] == requested,
    }
    return out


def summary_lines(s: dict) -> list[str]:
    lines = [f"successes {s['successes']}/{s['requested']} (stopped {s['stopped']}, executed motion checked "
             f"{s['checked']}: {s['collisions']} samples in collision, margin kept in {s['margin_kept']})"]
    for key, label, scale, unit in METRICS:
        d = s[key]
        if d["n"]:
            lines.append(f"  {label}: median {d['median'] * scale:.3f} {unit}, p90 {d['p90'] * scale:.3f}, max "
                         f"{d['max'] * scale:.3f}, min {d['min'] * scale:.3f} ({d['n']} runs)")
    lines.append("targets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in s["targets"].items()))
    return lines


def _run_line(r: dict, k: int, n: int) -> str:
    head = f"run {k + 1}/{n} (seed {r['seed']}, load {r['load_average']:.1f}): "
    if r.get("failure") and "executed" not in r:
        return head + f"FAILED: {r['failure']}"
    e = r["executed"]
    parts = ["goal reached" if r["success"] else f"FAILED: {r['failure']}"]
    if r.get("stopped"):
        parts.append(f"stop {1000 * r['change_to_stop_wall_s']:.0f} ms wall / {1000 * r['change_to_stop_sim_s']:.0f}"
                     f" ms sim after the change")
        if "change_to_new_plan_wall_s" in r:
            parts.append(f"new plan executing after {r['change_to_new_plan_wall_s']:.2f} s wall / "
                         f"{r['change_to_new_plan_sim_s']:.2f} s sim, replan planned in "
                         f"{r['replan_planning_time_s']:.2f} s")
        else:
            parts.append("no new plan executed")
    else:
        parts.append("NOT stopped")
    parts.append(f"executed: {e['collisions']} collisions, {e['margin_violations']} margin violations, min "
                 f"clearance {1000 * e['min_clearance_m']:.1f} mm ({e['min_clearance_pair']})")
    return head + "; ".join(parts)
