"""planner_node: the core's control-aware planner (ControlAwarePlanner + shortcutting) behind a GetPlan service.

Node `planner`. No mathematics here: the search, the goal checks and the closed-loop prediction are the
core's, every message layout is conversions.py's.

Service
    plan                nav_msgs/srv/GetPlan
        goal            the tip's goal in `world` (orientation ignored: the task fixes it)
        start           empty header.frame_id: from the current state (latest odom + joint_states, the
                        controller state taken at that measurement); otherwise a tip pose in `world`, the robot
                        at rest there in the scenario's nominal posture (ClosedLoop.rest_state)
        tolerance       goal tolerance [m]; 0 = the `goal_tolerance` parameter
        -> plan         the desired tip every `path_period` s (nav_msgs/Path in world), empty on failure
Publishes
    planned_trajectory  trajectory_msgs/MultiDOFJointTrajectory, reliable, transient local, depth 1: the full
                        task trajectory of every successful plan in the controller's reference format
    planner_status      diagnostic_msgs/DiagnosticStatus, reliable, volatile: one per request (and `ready`
                        once at start-up); message = outcome or reason, values = the planning statistics
    planning_tree       visualization_msgs/MarkerArray, transient local: the search tree of every search
    predicted_path      nav_msgs/Path, transient local: predicted tip frame of the plan's closed-loop motion
    predicted_base_path nav_msgs/Path, transient local: predicted vehicle pose
Subscribes
    odom, joint_states  best effort, latest only (the current state)

Time base of everything a plan publishes: the plan's time origin T = (node clock at publication) +
`execution_delay` (0 when the delay is 0). planned_trajectory carries header.stamp = T, so delivered to the
controller (remap `planned_trajectory:=reference_trajectory`) it starts at T exactly; the Path poses and the
predicted paths are stamped T + (t - t_start), i.e. at the instants they are due or predicted when the plan is
executed from T. A client republishing the reference with another stamp T' shifts all of them by T' - T.

One plan at a time: a request arriving while another one is being planned is answered at once with an empty
Path and a `busy` status (not queued). Every request is checked first (frames, NaN/inf, workspace, the core's
goal checks: surface, region, obstacles, a valid rest at the goal); a bad one gets an empty Path and a status
naming the reason, and the node goes on serving.

Threads: the node `planner` (state subscriptions, /clock, parameters, publishers) spins on the executable's
executor (`executor`, default events). The service is served by a companion node `planner_server` in the same
process, spun by a multi-threaded executor of its own (reentrant group, two threads): one thread plans, the
other answers `busy`, and the `planner` node's executor is never blocked by a search. The service name is
resolved by `planner` (its namespace and remaps, e.g. `-r plan:=other`, apply). The search itself runs on a
thread of lower CPU priority (`search_niceness`). The status is published before the response; the large
messages (planned_trajectory, tree, predicted paths) are built and published by a publishing thread right after
the response is sent, in that order.
"""
from __future__ import annotations

import math
import os
import queue
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from nav_msgs.srv import GetPlan
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
from aerial_cap_planner.core.control.controllers import ControllerState
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, GoalError, PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.parameters import PLANNER, PLANNER_READ_ONLY
from aerial_cap_planner.ros.node_runtime import (
    LATCHED,
    LATEST,
    STREAM,
    NodeConfigError,
    check_changes,
    declare_parameters,
    declare_scenario,
    load_scenario_parameters,
    run,
)

AFTER_RESPONSE_DELAY = 0.02     # s the publishing thread waits after a response before building large messages


class RequestError(ValueError):
    """A plan request that is refused before any search; str() is the reason."""


class PlannerNode(Node):
    """The control-aware planner (Algorithm 1) as a node: the `plan` service (nav_msgs/GetPlan) from the robot's
    current state, with the plan's trajectory, predicted path and search tree as topics."""

    NODE_NAME = "planner"

    def __init__(self, **kwargs):
        """kwargs go to rclpy.node.Node (context, parameter_overrides, ...), for in-process use."""
        super().__init__(self.NODE_NAME, **kwargs)
        declare_scenario(self)
        declare_parameters(self, PLANNER, read_only=False)
        self._search_niceness = declare_parameters(self, PLANNER_READ_ONLY)["search_niceness"]
        scenario = load_scenario_parameters(self)
        self._scenario = scenario
        self._loop = ClosedLoop.build(scenario)
        self._robot = self._loop.plant
        self._workspace = (scenario.limits.workspace_min.copy(), scenario.limits.workspace_max.copy())
        try:
            start = self._loop.start_state()          # the scenario itself must be valid
        except StartStateError as exc:
            raise NodeConfigError(str(exc)) from exc
        # Kernels compiled now, not inside the first request's budget (about 15 s on a cold numba cache).
        ControlAwarePlanner(self._loop).warm_up(start)

        self._state_lock = threading.Lock()
        self._odom = None
        self._joints = None
        self._busy = threading.Lock()         # held while a request is served
        self._active = None                   # (request id, wall time it began)
        self._count_lock = threading.Lock()
        self._requests = 0
        self._served = 0                      # id of the last request whose callback has returned
        self._stop = threading.Event()
        self._jobs: queue.Queue = queue.Queue()
        self._searches: queue.Queue = queue.Queue()
        self._search_thread = threading.Thread(target=self._search_loop, name="planner-search", daemon=True)
        self._publisher = threading.Thread(target=self._publisher_loop, name="planner-publisher", daemon=True)

        self._pub_trajectory = self.create_publisher(MultiDOFJointTrajectory, "planned_trajectory", LATCHED)
        self._pub_status = self.create_publisher(DiagnosticStatus, "planner_status", STREAM)
        self._pub_tree = self.create_publisher(MarkerArray, "planning_tree", LATCHED)
        self._pub_predicted = self.create_publisher(Path, "predicted_path", LATCHED)
        self._pub_predicted_base = self.create_publisher(Path, "predicted_base_path", LATCHED)
        self.create_subscription(Odometry, "odom", self._on_odom, LATEST)
        self.create_subscription(JointState, "joint_states", self._on_joints, LATEST)
        # The service lives on a companion node `<name>_server` with an executor of its own (two threads: one
        # plans, the other answers `busy`), so a search never blocks this node's executor (state, /clock,
        # parameters). Its name is resolved here: the remaps and the namespace of this node apply to it.
        self._service_name = self.resolve_service_name("plan")
        self._server = Node(f"{self.get_name()}_server", namespace=self.get_namespace(), context=self.context,
                            use_global_arguments=False, start_parameter_services=False,
                            parameter_overrides=[Parameter("use_sim_time", value=False)])
        self._server.create_service(GetPlan, self._service_name, self._on_plan,
                                    callback_group=ReentrantCallbackGroup())
        self._server_executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self._server_executor.add_node(self._server)
        self._server_thread = threading.Thread(target=self._spin_server, name="planner-server", daemon=True)
        self.add_on_set_parameters_callback(self._on_parameters)
        if not self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is false: with simulator_node set use_sim_time:=true (the "
                                      "shipped parameter file does), or states will look stale and plan stamps "
                                      "will be on another clock than the controller's")
        s = self._settings()
        self.get_logger().info(
            f"scenario {scenario.name!r}: serving {self._service_name} "
            f"(time limit {s['time_limit']:g} s, seed {s['seed']}, "
            f"flexible {s['flexible']}, {s['shortcut_attempts']} shortcut attempts); one request at a time, "
            f"others answered busy")
        self._publisher.start()
        self._search_thread.start()
        self._server_thread.start()
        self._publish_status("ready", "ok", {"outcome": "ready", "request": 0, "service": self._service_name})

    # ------------------------------------------------------------------------------------ parameters / state
    def _on_parameters(self, params):
        return check_changes(PLANNER, params)

    def _settings(self) -> dict:
        return {p.name: p.convert(self.get_parameter(p.name).value) for p in PLANNER}

    def _on_odom(self, msg: Odometry) -> None:
        with self._state_lock:
            self._odom = msg

    def _on_joints(self, msg: JointState) -> None:
        with self._state_lock:
            self._joints = msg

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------------------------ the service
    def _spin_server(self) -> None:
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            try:
                self._server_executor.spin_once(timeout_sec=0.1)
            except Exception as exc:  # noqa: BLE001 - _on_plan catches everything; this is shutdown
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    return
                self.get_logger().error(f"plan service executor: {exc!r}")

    def _on_plan(self, request, response):
        received = time.perf_counter()
        with self._count_lock:
            self._requests += 1
            rid = self._requests
        response.plan = Path()
        response.plan.header.frame_id = C.WORLD_FRAME
        if not self._busy.acquire(blocking=False):
            active = self._active
            running = f" (request {active[0]}, running for {received - active[1]:.1f} s)" if active else ""
            reason = f"busy: another plan is being computed{running}; request {rid} not served, send it again later"
            self.get_logger().warning(reason)
            self._publish_status(reason, "warn", {"outcome": "busy", "request": rid, "reason": reason,
                                                  "response_time_s": time.perf_counter() - received})
            return response
        try:
            self._active = (rid, received)
            try:
                self._serve(request, response, rid, received)
            except Exception as exc:  # noqa: BLE001 - the node keeps serving whatever happens
                reason = f"internal error: {exc!r}"
                self.get_logger().error(f"request {rid}: {reason}")
                response.plan = Path()
                response.plan.header.frame_id = C.WORLD_FRAME
                self._publish_status(reason, "error", {"outcome": "error", "request": rid, "reason": reason})
        finally:
            self._active = None
            self._served = rid
            self._busy.release()
        return response

    def _serve(self, request, response, rid: int, received: float) -> None:
        settings = self._settings()
        values = {"request": rid}
        try:
            goal = self._goal(request.goal)
            values.update(goal_x=goal[0], goal_y=goal[1], goal_z=goal[2])
            tolerance = self._tolerance(request.tolerance, settings["goal_tolerance"])
            config = PlannerConfig(time_limit=settings["time_limit"], max_iterations=settings["max_iterations"],
                                   seed=settings["seed"], flexible=settings["flexible"], goal_tolerance=tolerance)
            planner = ControlAwarePlanner(self._loop, config)
            start, start_kind = self._start(request.start, planner)
        except RequestError as exc:
            reason = f"rejected: {exc}"
            self.get_logger().warning(f"request {rid} {reason}")
            values.update(outcome="rejected", reason=str(exc), response_time_s=time.perf_counter() - received)
            self._publish_status(reason, "error", values)
            return
        values.update(start=start_kind, goal_tolerance=tolerance, seed=config.seed, time_limit=config.time_limit)
        self.get_logger().info(f"request {rid}: planning from the {start_kind.replace('_', ' ')} to "
                               f"{np.round(goal, 3).tolist()} (budget {config.time_limit:g} s)")
        plan, search_time, core_time = self._in_search_thread(self._search, planner, start, goal, settings)
        values.update(self._statistics(plan, search_time, core_time))
        now = self._now()
        origin = now + settings["execution_delay"] if settings["execution_delay"] > 0 else 0.0
        if not plan.success:
            reason = plan.failure_reason or "planning failed"
            if self._stop.is_set():
                reason = f"interrupted (node shutting down): {reason}"
            # No tree: the core refused the goal before searching (GoalError), a request problem like the above.
            outcome = "failed" if plan.tree_vertices is not None else "rejected"
            if plan.tree_vertices is not None:
                self._after_response(rid, self._publish_tree, plan, origin)
            self.get_logger().warning(f"request {rid} {outcome}: {reason}")
            values.update(outcome=outcome, reason=reason, response_time_s=time.perf_counter() - received)
            self._publish_status(f"{outcome}: {reason}", "error", values)
            return
        t0 = float(plan.trajectory.t[0])
        offset = origin - t0
        path = C.planned_path(plan.trajectory, self._scenario.pointing, offset, settings["path_period"])
        reference, task = C.planned_reference(plan.trajectory, plan.motion, planner.space, self._robot)
        stride = max(1, int(round(settings["trajectory_period"] / planner.dt)))
        samples = reference.t.shape[0]
        points = -(-samples // stride) + (0 if (samples - 1) % stride == 0 else 1)
        self._after_response(rid, self._publish_trajectory, reference, task, origin, stride)
        self._after_response(rid, self._publish_prediction, plan, offset)
        self._after_response(rid, self._publish_tree, plan, origin)
        response.plan = path
        stats = plan.stats
        values.update(outcome="success", reason="", origin=origin, trajectory_points=points,
                      path_poses=len(path.poses), task="+".join(task.names), trajectory_start=t0,
                      response_time_s=time.perf_counter() - received)
        values["overhead_s"] = values["response_time_s"] - core_time
        text = (f"success: {stats.path_length_m:.3f} m, {stats.trajectory_time_s:.2f} s of motion, planned in "
                f"{core_time:.2f} s")
        self.get_logger().info(f"request {rid} {text} (origin t = {origin:.3f} s, {points} points)")
        self._publish_status(text, "ok", values)

    def _search(self, planner, start, goal, settings):
        """The core's work for one request: the search, then shortcutting; (plan, search s, total s)."""
        began = time.perf_counter()
        plan = planner.solve(start, goal, should_stop=self._stop.is_set)
        search_time = time.perf_counter() - began
        if plan.success and settings["shortcut_attempts"] > 0 and not self._stop.is_set():
            plan = shortcut(planner, plan, ShortcutConfig(attempts=settings["shortcut_attempts"],
                                                          time_budget=settings["shortcut_time_limit"],
                                                          seed=settings["seed"]))
        return plan, search_time, time.perf_counter() - began

    # ------------------------------------------------------------------------------------ the search thread
    def _in_search_thread(self, job, *args):
        """job(*args) on the search thread (lower CPU priority, `search_niceness`); the caller waits for it."""
        box, done = {}, threading.Event()
        self._searches.put((job, args, box, done))
        done.wait()
        if "error" in box:
            raise box["error"]
        return box["result"]

    def _search_loop(self) -> None:
        niceness = self._search_niceness
        if niceness > 0:
            try:
                # Linux: the nice value is per thread. The simulator and the controller keep their CPU share
                # when a search competes with them for the machine's cores.
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), os.getpriority(os.PRIO_PROCESS, 0)
                               + niceness)
            except (OSError, AttributeError) as exc:
                self.get_logger().warning(f"could not lower the search thread's priority: {exc}")
        while True:
            item = self._searches.get()
            if item is None:
                return
            job, args, box, done = item
            try:
                box["result"] = job(*args)
            except BaseException as exc:  # noqa: BLE001 - handed to the service thread
                box["error"] = exc
            finally:
                done.set()

    # ------------------------------------------------------------------------------------ after the response
    def _after_response(self, rid: int, job, *args) -> None:
        """Run job(*args) on the publishing thread once the callback of request `rid` has returned (the tree
        and the predicted paths are large messages: building them first would delay the response)."""
        self._jobs.put((rid, job, args))

    def _publisher_loop(self) -> None:
        waited = 0
        while True:
            item = self._jobs.get()
            if item is None:
                return
            rid, job, args = item
            if rid != waited:
                # Wait for the service callback to return and its response to be sent.
                while self._served < rid and not self._stop.is_set():
                    time.sleep(0.002)
                time.sleep(AFTER_RESPONSE_DELAY)
                waited = rid
            try:
                job(*args)
            except Exception as exc:  # noqa: BLE001 - the context may be shutting down
                if not self._stop.is_set():
                    self.get_logger().error(f"publishing after a plan failed: {exc!r}")

    def _publish_trajectory(self, reference, task, origin: float, stride: int) -> None:
        self._pub_trajectory.publish(C.reference_to_msg(reference, task, stamp=origin, stride=stride))

    def _publish_prediction(self, plan, offset: float) -> None:
        tip_path, base_path = C.predicted_paths(plan.motion, self._robot, offset)
        self._pub_predicted.publish(tip_path)
        self._pub_predicted_base.publish(base_path)

    def _publish_tree(self, plan, origin: float) -> None:
        if plan.tree_vertices is None:
            return
        self._pub_tree.publish(C.tree_markers(plan.tree_vertices, plan.tree_parents, plan.tree_edges,
                                              plan.trajectory.tip[::10] if plan.success else None, plan.goal, origin))

    # ------------------------------------------------------------------------------------ request checks
    def _pose(self, pose, what: str) -> np.ndarray:
        frame = pose.header.frame_id
        if frame != C.WORLD_FRAME:
            raise RequestError(f"{what}.header.frame_id is {frame!r}, expected {C.WORLD_FRAME!r}")
        try:
            p = C.pose_position(pose, what)
        except ValueError as exc:
            raise RequestError(str(exc)) from None
        low, high = self._workspace
        if np.any(p < low) or np.any(p > high):
            raise RequestError(f"the {what} {np.round(p, 3).tolist()} is outside the workspace "
                               f"{low.tolist()} .. {high.tolist()}")
        return p

    def _goal(self, pose) -> np.ndarray:
        return self._pose(pose, "goal")

    @staticmethod
    def _tolerance(value: float, default: float) -> float:
        if not math.isfinite(value) or value < 0:
            raise RequestError(f"tolerance must be >= 0 (0: the default {default:g} m), got {value}")
        return float(value) if value > 0 else default

    def _start(self, pose, planner: ControlAwarePlanner) -> tuple[ClosedLoopState, str]:
        if pose.header.frame_id == "":
            return self._current_state(), "current_state"
        tip = self._pose(pose, "start")
        try:
            planner.goal_point(tip)          # the same checks as a goal: on the surface, in the region, free
        except GoalError as exc:
            raise RequestError(str(exc).replace("the goal", "the start", 1)) from None
        try:
            state = self._loop.rest_state(tip)
        except StartStateError as exc:
            raise RequestError(f"no rest state at the start: {exc}") from None
        problem = self._loop.state_problem(state.q)
        if problem:
            raise RequestError(f"the robot cannot rest at the start: {problem}")
        return state, "given_start"

    def _current_state(self) -> ClosedLoopState:
        with self._state_lock:
            odom, joints = self._odom, self._joints
        if odom is None or joints is None:
            raise RequestError("no current state: no odom and joint_states received yet (is simulator_node running?)")
        try:
            q, v = C.state_from_msgs(odom, joints, self._robot.arm_joint_names)
        except ValueError as exc:
            raise RequestError(f"unusable current state: {exc}") from None
        t = C.seconds(odom.header.stamp)
        age = self._now() - t
        timeout = self._settings()["state_timeout"]
        if age > timeout:
            hint = " (stamps on another clock: set use_sim_time:=true)" if age > 1e6 else ""
            raise RequestError(f"the current state is {age:.3f} s old (state_timeout {timeout:g} s){hint}")
        problem = self._loop.state_problem(q)
        if problem:
            raise RequestError(f"the current state is not a valid start: {problem}")
        return ClosedLoopState(t, q, v, ControllerState.at(q, v))

    # ------------------------------------------------------------------------------------ status
    @staticmethod
    def _statistics(plan, search_time: float, core_time: float) -> dict:
        s = plan.stats
        values = dict(planning_time_s=s.planning_time_s, search_wall_time_s=search_time,
                      shortcut_time_s=(s.shortcut or {}).get("time_s", 0.0), core_time_s=core_time,
                      iterations=s.iterations, accepted_nodes=s.accepted_nodes, rejected_nodes=s.rejected_nodes,
                      partial_extensions=s.partial_extensions, trajectory_time_s=s.trajectory_time_s,
                      path_length_m=s.path_length_m)
        for key, share in s.time_share.items():
            values[f"time_share_{key}"] = share
        values["closest_goal_distance_m"] = (s.closest_goal_distance_m if math.isfinite(s.closest_goal_distance_m)
                                             else float("nan"))
        values["rejections"] = ", ".join(f"{k}={v}" for k, v in sorted(s.rejections.items()))
        values["enlargements"] = "; ".join(f"+{'+'.join(e['components'])}@{e['iteration']}" for e in s.enlargements)
        if s.shortcut:
            values["shortcut_accepted"] = s.shortcut["accepted"]
            values["shortcut_attempts"] = s.shortcut["attempts"]
        return values

    def _publish_status(self, message: str, level: str, values: dict) -> None:
        try:
            self._pub_status.publish(C.diagnostic_status("planner", message, values, level,
                                                         hardware_id=self._scenario.name))
        except Exception:  # noqa: BLE001 - the context may be shutting down
            pass

    # ------------------------------------------------------------------------------------ shutdown
    def close(self) -> None:
        """Stop a search in progress (it ends at its next iteration) and wait for it (at most 10 s)."""
        self._stop.set()
        if self._busy.acquire(timeout=10.0):
            self._busy.release()
        self._jobs.put(None)
        self._searches.put(None)
        self._publisher.join(timeout=5.0)
        self._search_thread.join(timeout=5.0)
        self._server_thread.join(timeout=5.0)
        try:
            self._server_executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001
            pass
        self._server.destroy_node()


def main(args=None):
    raise SystemExit(run(PlannerNode, args))


if __name__ == "__main__":
    main()
