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
    planner_status      diagnostic_msgs/DiagnosticStatus, reliable, transient local, depth 1: one per request
                        (and `ready` at start-up, once the state has come, once the search process is ready);
                        message = outcome or reason, values = the planning statistics
    planning_tree       visualization_msgs/MarkerArray, transient local: the search tree of every search
    predicted_path      nav_msgs/Path, transient local: predicted tip frame of the plan's closed-loop motion
    predicted_base_path nav_msgs/Path, transient local: predicted vehicle pose
Subscribes
    odom, joint_states  best effort, latest only (the current state)
Actions
    plan_and_execute    aerial_cap_interfaces/action/PlanAndExecute: plan, then execute through the controller
    execute_mission     aerial_cap_interfaces/action/ExecuteMission: a mission, leg after leg (mission_server.py)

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
resolved by `planner` (its namespace and remaps, e.g. `-r plan:=other`, apply). The search itself runs in a
search process (search_worker.py, `search_niceness` nicer): in this process it fought the executor threads for
the GIL and ran 1.6-3 x slower than the CLI. The status is published before the response; the large messages
(planned_trajectory, tree, predicted paths) are built and published by a publishing thread right after the
response is sent, in that order. Every interface of the node goes through `_served_request`.

A request from the current state that finds no state yet (or a stale one) waits for it within its budget
(`time_limit`); a robot moving faster than `max_start_speed` is refused (the tree's root is at rest, Algorithm 1
line 1). planner_status is latched and says in every message whether the current state has been received and
whether the search process is ready.
"""
from __future__ import annotations

import math
import queue
import threading
import time

from dataclasses import dataclass, field, replace

import numpy as np
from aerial_cap_interfaces.action import PlanAndExecute
from aerial_cap_interfaces.msg import ErrorCode
from aerial_cap_interfaces.srv import PlanTaskTrajectory
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from nav_msgs.srv import GetPlan
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
from aerial_cap_planner.core.control.controllers import ControllerState
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, GoalError, PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig
from aerial_cap_planner.core.replanning import prediction_loop
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.parameters import PLANNER, PLANNER_READ_ONLY
from aerial_cap_planner.ros.execution_monitor import ExecutionMonitor
from aerial_cap_planner.ros.mission_server import MissionServer
from aerial_cap_planner.ros.point_cloud_input import PointCloudInput
from aerial_cap_planner.ros.replanning import EarlyReplan, ReplanContext
from aerial_cap_planner.ros.scene_server import SceneServer
from aerial_cap_planner.ros.task_execution import TaskExecutionClient
from aerial_cap_planner.ros.node_runtime import (
    LATCHED,
    CompanionNode,
    OneGoalAtATime,
    LATEST,
    NodeConfigError,
    check_changes,
    declare_parameters,
    declare_scenario,
    load_scenario_parameters,
    run,
)
from aerial_cap_planner.ros.search_worker import ScenarioSource, SearchJob, SearchWorker, SearchWorkerError

FLEXIBLE = next(p for p in PLANNER if p.name == "flexible").choices     # PlannerConfig's declaration
AFTER_RESPONSE_DELAY = 0.02     # s the publishing thread waits after a response before building large messages
STATE_POLL = 0.02               # s between looks at the state while a request waits for a fresh one


LATE_START = 0.01       # s: a controller origin this much after the planned one is a late start (the monitor follows)


class RequestError(ValueError):
    """A plan request that is refused before any search; str() is the reason, `code` its ErrorCode value."""

    def __init__(self, reason: str, code: int = ErrorCode.INVALID_REQUEST):
        super().__init__(reason)
        self.code = code


class _NoStateYet(RequestError):
    """No usable current state yet (none received, or stale): worth waiting for within the budget."""

    def __init__(self, reason: str):
        super().__init__(reason, ErrorCode.NO_STATE)


@dataclass
class PlanRequest:
    """What every plan interface asks (GetPlan: the first three; 0 / -1 / "" = the node's parameter)."""
    goal: object                      # geometry_msgs/PoseStamped
    start: object                     # geometry_msgs/PoseStamped; empty frame = the current state
    tolerance: float = 0.0
    time_limit: float = 0.0
    seed: int = -1
    flexible: str = ""
    max_iterations: int = 0
    state: object = None              # a core ClosedLoopState to plan from instead (a predicted one), or None
    origin: float = 0.0               # > 0: the plan's time origin [s, node clock] instead of now + execution_delay

    @classmethod
    def of(cls, msg, start=None) -> "PlanRequest":
        """From a GetPlan / PlanTaskTrajectory request or a PlanAndExecute goal (start: the current state)."""
        extra = {k: getattr(msg, k) for k in ("time_limit", "seed", "flexible", "max_iterations") if hasattr(msg, k)}
        return cls(msg.goal, getattr(msg, "start", start), msg.tolerance, **extra)


@dataclass
class Outcome:
    """The result of one plan request, whatever interface asked."""
    code: int
    message: str
    values: dict = field(default_factory=dict)      # planner_status values (the statistics among them)
    plan: object = None                             # core Plan (success only)
    path: object = None                             # nav_msgs/Path of the desired tip (success only)
    reference: object = None                        # core TaskReference + its task (success only)
    task: object = None
    origin: float = 0.0
    offset: float = 0.0
    stride: int = 1


class PlannerNode(Node):
    """The control-aware planner (Algorithm 1) as a node: the `plan` service (nav_msgs/GetPlan) from the robot's
    current state, with the plan's trajectory, predicted path and search tree as topics."""

    NODE_NAME = "planner"

    def __init__(self, **kwargs):
        """kwargs go to rclpy.node.Node (context, parameter_overrides, ...), for in-process use."""
        super().__init__(self.NODE_NAME, **kwargs)
        scenario = self._declare_parameters()
        self._build(scenario)
        self._create_interfaces()
        self._start_workers(scenario)

    def _declare_parameters(self):
        """The scenario and the search parameters (ros/parameters.py); the scenario, validated later."""
        declare_scenario(self)
        declare_parameters(self, PLANNER, read_only=False)
        read_only = declare_parameters(self, PLANNER_READ_ONLY)
        self._lost_timeout = read_only["execution_lost_timeout"]
        self._search_niceness = read_only["search_niceness"]
        scenario = load_scenario_parameters(self)
        return scenario

    def _build(self, scenario) -> None:
        """The closed loop of the scenario (validated), the request state and the search process."""
        self._scenario = scenario
        self._loop = ClosedLoop.build(scenario)
        self._prediction_loop = prediction_loop(scenario)      # the early replan's (replanning.py), in its thread
        self._any_surface = None                               # (scene version, its checker): _any_surface_contact
        self._robot = self._loop.plant_model
        self._workspace = (scenario.limits.workspace_min.copy(), scenario.limits.workspace_max.copy())
        try:
            self._loop.start_state()          # the scenario itself must be valid
        except StartStateError as exc:
            raise NodeConfigError(str(exc)) from exc
        self._state_lock = threading.Lock()
        self._odom = None
        self._joints = None
        self._has_state = threading.Event()   # set once both odom and joint_states have arrived
        self._busy = threading.Lock()         # held while a request is served
        self._active = None                   # (request id, wall time it began)
        self._count_lock = threading.Lock()
        self._requests = 0
        self._served = 0                      # id of the last request whose callback has returned
        self._stop = threading.Event()
        self._jobs: queue.Queue = queue.Queue()
        # The search process builds its planner and loads the kernels while the node starts (search_worker.py).
        clearance = float(self.get_parameter("clearance").value)
        source = ScenarioSource(scenario.name, self.get_parameter("scenario_file").value,
                                clearance if clearance >= 0 else None)
        self._worker = SearchWorker(source, self._search_niceness)
        self._worker_watch = threading.Thread(target=self._report_worker_ready, name="planner-worker-ready",
                                              daemon=True)
        self._publisher = threading.Thread(target=self._publisher_loop, name="planner-publisher", daemon=True)

    def _create_interfaces(self) -> None:
        """Topics, the plan services and the plan_and_execute action, the controller's action client."""
        self._pub_trajectory = self.create_publisher(MultiDOFJointTrajectory, "planned_trajectory", LATCHED)
        # Latched: a subscriber that joins after a request (`ros2 topic echo --once`) sees its outcome.
        self._pub_status = self.create_publisher(DiagnosticStatus, "planner_status", LATCHED)
        self._pub_tree = self.create_publisher(MarkerArray, "planning_tree", LATCHED)
        self._pub_predicted = self.create_publisher(Path, "predicted_path", LATCHED)
        self._pub_predicted_base = self.create_publisher(Path, "predicted_base_path", LATCHED)
        self.create_subscription(Odometry, "odom", self._on_odom, LATEST)
        self.create_subscription(JointState, "joint_states", self._on_joints, LATEST)
        # The services and the action live on a companion node `<name>_server` with an executor of its own
        # (four threads: one plans, one answers `busy`, one serves the actions' goal/cancel requests while an
        # execution is followed, one follows a mission), so a search never blocks this node's executor (state,
        # /clock, parameters).
        # Their names are resolved here: the remaps and the namespace of this node apply to them.
        self._service_name = self.resolve_service_name("plan")
        self._companion = CompanionNode(self, "server", threads=4)
        self._server = self._companion.node
        group = ReentrantCallbackGroup()
        self._server.create_service(GetPlan, self._service_name, self._on_plan, callback_group=group)
        self._task_service_name = self.resolve_service_name("plan_task_trajectory")
        self._server.create_service(PlanTaskTrajectory, self._task_service_name, self._on_plan_task_trajectory,
                                    callback_group=group)
        self._action_name = self.resolve_service_name("plan_and_execute")
        gate = OneGoalAtATime(self.get_logger(), "plan_and_execute")
        self._action_server = ActionServer(
            self._server, PlanAndExecute, self._action_name, goal_callback=gate.on_goal,
            execute_callback=gate.serving(self._plan_and_execute, self._plan_and_execute_failed),
            cancel_callback=lambda goal: CancelResponse.ACCEPT, callback_group=group)
        # The live scene (scene_server.py): apply_scene / get_scene / collision_object; plans use its snapshot.
        self._scene = SceneServer(self, self._scenario, self._robot, lambda: (self._odom, self._joints))
        self._clouds = PointCloudInput(self, self._scene, self._robot)      # point_cloud_topic: the OcTree object
        self._monitor = ExecutionMonitor(self._scene, self._robot, self._loop.checker.margin, self._now,
                                         self.get_logger())   # scene changes against the motion being executed
        self._replan_context = ReplanContext(
            self._served_request, lambda: self._measured_state(check_speed=False), self._now,
            lambda: (self._scene.use_in(self._prediction_loop), self._prediction_loop)[1])
        # The controller's action client on a node and thread of its own (`<name>_execution`).
        self._execution = TaskExecutionClient(self, self.resolve_service_name("execute_task_trajectory"))
        # Missions (mission_server.py): execute_mission plans leg after leg and executes through the controller.
        self._missions = MissionServer(
            self._server, self.resolve_service_name("execute_mission"), self._scenario, self._robot,
            lambda deadline: self._current_state(deadline, any_surface=True), self._execution, self._settings,
            self._now, self._publish_paths, self._stop,
            self.get_logger(), self._lost_timeout, group)

    def _start_workers(self, scenario) -> None:
        """Run-time parameter checks, the start-up log, then the publisher, watcher and server threads."""
        self.add_on_set_parameters_callback(self._on_parameters)
        if not self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is false: with simulator_node set use_sim_time:=true (the "
                                      "shipped parameter file does), or states will look stale and plan stamps "
                                      "will be on another clock than the controller's")
        s = self._settings()
        self.get_logger().info(
            f"scenario {scenario.name!r}: serving {self._service_name}, {self._task_service_name} and the action "
            f"{self._action_name} (time limit {s['time_limit']:g} s, seed {s['seed']}, "
            f"flexible {s['flexible']}, {s['shortcut_attempts']} shortcut attempts); one request at a time, "
            f"others answered busy; search in process {self._worker.pid}")
        self._publisher.start()
        self._worker_watch.start()
        self._companion.start()
        self._publish_status("ready", "ok", {"outcome": "ready", "request": 0, "service": self._service_name})

    def _report_worker_ready(self) -> None:
        try:
            if self._worker.wait_ready():
                self.get_logger().info(f"search process ready (planner built, kernels loaded in "
                                       f"{self._worker.warm_up_s:.2f} s)")
                self._publish_status("ready: search process ready", "ok",
                                     {"outcome": "ready", "request": 0, "service": self._service_name,
                                      "search_warm_up_s": self._worker.warm_up_s})
        except SearchWorkerError as exc:
            if not self._stop.is_set():
                self.get_logger().error(str(exc))

    # ------------------------------------------------------------------------------------ parameters / state
    def _on_parameters(self, params):
        return check_changes(PLANNER, params)

    def _settings(self) -> dict:
        return {p.name: p.convert(self.get_parameter(p.name).value) for p in PLANNER}

    def _on_odom(self, msg: Odometry) -> None:
        with self._state_lock:
            self._odom = msg
            complete = self._joints is not None
        self._note_state(complete)

    def _on_joints(self, msg: JointState) -> None:
        with self._state_lock:
            self._joints = msg
            complete = self._odom is not None
        self._note_state(complete)

    def _note_state(self, complete: bool) -> None:
        """The first complete state is reported (planner_status `ready: current state received`): a client
        that plans from the current state can wait for it."""
        if complete and not self._has_state.is_set():
            self._has_state.set()
            self.get_logger().info("current state received (odom and joint_states)")
            self._publish_status("ready: current state received", "ok", {"outcome": "ready", "request": 0,
                                                                         "service": self._service_name})

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------------------------ the service
    def _on_plan(self, request, response):
        """GetPlan: the desired tip Path; the messages of the plan are published after the response."""
        outcome, rid = self._served_request(PlanRequest.of(request))
        response.plan = outcome.path if outcome.code == ErrorCode.SUCCESS else self._empty_path()
        if outcome.code == ErrorCode.SUCCESS:
            self._after_response(rid, self._publish_trajectory, outcome.reference, outcome.task, outcome.origin,
                                 outcome.stride)
            self._after_response(rid, self._publish_prediction, outcome.plan, outcome.offset)
        return response

    def _on_plan_task_trajectory(self, request, response):
        """PlanTaskTrajectory: the task trajectory, the predicted paths and the statistics in the response; the
        same messages are published on the topics after it."""
        outcome, rid = self._served_request(PlanRequest.of(request))
        response.error_code.val = outcome.code
        response.message = outcome.message
        response.statistics = C.statistics_msg(outcome.values)
        for name in ("predicted_tip_path", "predicted_base_path"):
            getattr(response, name).header.frame_id = C.WORLD_FRAME
        response.trajectory.header.frame_id = C.WORLD_FRAME
        if outcome.code == ErrorCode.SUCCESS:
            response.trajectory = C.reference_to_msg(outcome.reference, outcome.task, stamp=outcome.origin,
                                                     stride=outcome.stride)
            response.predicted_tip_path, response.predicted_base_path = C.predicted_paths(
                outcome.plan.motion, self._robot, outcome.offset)
            self._after_response(rid, self._pub_trajectory.publish, response.trajectory)
            self._after_response(rid, self._publish_paths, response.predicted_tip_path, response.predicted_base_path)
        return response

    def _served_request(self, request: PlanRequest, should_stop=None, progress=None) -> tuple[Outcome, int]:
        """One request under the one-at-a-time policy: BUSY at once when another is being served; any
        unexpected error is an INTERNAL_ERROR outcome. (outcome, request id)."""
        received = time.perf_counter()
        with self._count_lock:
            self._requests += 1
            rid = self._requests
        if not self._busy.acquire(blocking=False):
            active = self._active
            running = f" (request {active[0]}, running for {received - active[1]:.1f} s)" if active else ""
            reason = f"busy: another plan is being computed{running}; request {rid} not served, send it again later"
            self.get_logger().warning(reason)
            self._publish_status(reason, "warn", {"outcome": "busy", "request": rid, "reason": reason,
                                                  "response_time_s": time.perf_counter() - received})
            return Outcome(ErrorCode.BUSY, reason), rid
        try:
            self._active = (rid, received)
            try:
                return self._serve(request, rid, received, should_stop, progress), rid
            except Exception as exc:  # noqa: BLE001 - the node keeps serving whatever happens
                reason = f"internal error: {exc!r}"
                self.get_logger().error(f"request {rid}: {reason}")
                self._publish_status(reason, "error", {"outcome": "error", "request": rid, "reason": reason})
                return Outcome(ErrorCode.INTERNAL_ERROR, reason), rid
        finally:
            self._active = None
            self._served = rid
            self._busy.release()

    def _serve(self, request: PlanRequest, rid: int, received: float, should_stop=None, progress=None) -> Outcome:
        """check the request -> search in the search process -> the outcome, failed or successful."""
        values = {"request": rid}
        try:
            settings, goal, config, planner, start, start_kind, deadline = self._prepare(request, values, received)
        except RequestError as exc:
            reason = f"rejected: {exc}"
            self.get_logger().warning(f"request {rid} {reason}")
            values.update(outcome="rejected", reason=str(exc), response_time_s=time.perf_counter() - received)
            self._publish_status(reason, "error", values)
            return Outcome(exc.code, reason, values)
        values.update(start=start_kind, goal_tolerance=config.goal_tolerance, seed=config.seed,
                      time_limit=config.time_limit)
        # The budget counts from the request's arrival: time spent waiting for the state is part of it.
        budget = max(deadline - time.perf_counter(), 1e-3)
        config = replace(config, time_limit=budget)
        self.get_logger().info(f"request {rid}: planning from the {start_kind.replace('_', ' ')} to "
                               f"{np.round(goal, 3).tolist()} (budget {budget:.3g} s)")
        stop = self._stop.is_set if should_stop is None else (lambda: self._stop.is_set() or should_stop())
        shortcut_config = (ShortcutConfig(attempts=settings["shortcut_attempts"],
                                          time_budget=settings["shortcut_time_limit"], seed=settings["seed"])
                           if settings["shortcut_attempts"] > 0 else None)
        result = self._worker.search(SearchJob(start, goal, config, shortcut_config, self._scene.held(self._loop)),
                                     stop, progress)
        plan, core_time = result.plan, result.core_time_s
        values.update(self._statistics(plan, result.search_time_s, core_time))
        now = self._now()
        origin = now + settings["execution_delay"] if settings["execution_delay"] > 0 else 0.0
        if request.origin > 0.0:
            origin = request.origin
        if not plan.success:
            return self._failed(plan, config, stop, rid, origin, values, received)
        return self._succeeded(plan, planner, settings, rid, origin, core_time, values, received)

    def _prepare(self, request: PlanRequest, values: dict, received: float):
        """The request's settings, goal, planner configuration and start state; RequestError says why not."""
        settings = self._request_settings(request)
        values["scene_version"] = self._scene.use_in(self._loop).version    # planned and checked in this scene
        deadline = received + settings["time_limit"]
        goal = self._goal(request.goal)
        values.update(goal_x=goal[0], goal_y=goal[1], goal_z=goal[2])
        tolerance = self._tolerance(request.tolerance, settings["goal_tolerance"])
        config = PlannerConfig(time_limit=settings["time_limit"], max_iterations=settings["max_iterations"],
                               seed=settings["seed"], flexible=settings["flexible"], goal_tolerance=tolerance)
        planner = ControlAwarePlanner(self._loop, config)
        start, start_kind = self._start(request.start, planner, deadline, request.state)
        return settings, goal, config, planner, start, start_kind, deadline

    def _failed(self, plan, config, stop, rid: int, origin: float, values: dict, received: float) -> Outcome:
        """A search without a plan: its error code (a goal refused before the search is INVALID_GOAL)."""
        reason = plan.failure_reason or "planning failed"
        # No tree: the core refused the goal before searching (GoalError), a request problem like the above.
        searched = plan.tree_vertices is not None
        if not searched:
            code = ErrorCode.INVALID_GOAL
        elif stop():
            code = ErrorCode.PLANNING_FAILED
            reason = f"interrupted ({'node shutting down' if self._stop.is_set() else 'canceled'}): {reason}"
        elif plan.stats.iterations < config.max_iterations:
            code = ErrorCode.TIMED_OUT
        else:
            code = ErrorCode.PLANNING_FAILED
        outcome = "failed" if searched else "rejected"
        if searched:
            self._after_response(rid, self._publish_tree, plan, origin)
        self.get_logger().warning(f"request {rid} {outcome}: {reason}")
        values.update(outcome=outcome, reason=reason, response_time_s=time.perf_counter() - received)
        self._publish_status(f"{outcome}: {reason}", "error", values)
        return Outcome(code, f"{outcome}: {reason}", values)

    def _succeeded(self, plan, planner, settings: dict, rid: int, origin: float, core_time: float, values: dict,
                   received: float) -> Outcome:
        """A plan: its Path, its reference in the controller's format and the statistics."""
        t0 = float(plan.trajectory.t[0])
        offset = origin - t0
        path = C.planned_path(plan.trajectory, self._scenario.pointing, offset, settings["path_period"])
        reference, task = C.planned_reference(plan.trajectory, plan.motion, planner.space, self._robot)
        stride = max(1, int(round(settings["trajectory_period"] / planner.dt)))
        samples = reference.t.shape[0]
        points = -(-samples // stride) + (0 if (samples - 1) % stride == 0 else 1)
        self._after_response(rid, self._publish_tree, plan, origin)
        stats = plan.stats
        values.update(outcome="success", reason="", origin=origin, trajectory_points=points,
                      path_poses=len(path.poses), task="+".join(task.names), trajectory_start=t0,
                      response_time_s=time.perf_counter() - received)
        values["overhead_s"] = values["response_time_s"] - core_time
        text = (f"success: {stats.path_length_m:.3f} m, {stats.trajectory_time_s:.2f} s of motion, planned in "
                f"{core_time:.2f} s")
        self.get_logger().info(f"request {rid} {text} (origin t = {origin:.3f} s, {points} points)")
        self._publish_status(text, "ok", values)
        return Outcome(ErrorCode.SUCCESS, text, values, plan, path, reference, task, origin, offset, stride)

    def _request_settings(self, request: PlanRequest) -> dict:
        """The parameters in force, with the request's own values (0 / negative / empty = the parameter's)."""
        settings = self._settings()
        overrides = {"time_limit": request.time_limit, "max_iterations": request.max_iterations}
        for name, value in overrides.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value)) or value < 0:
                raise RequestError(f"{name} must be >= 0 (0: the node's {settings[name]:g}), got {value}")
            if value > 0:
                settings[name] = type(settings[name])(value)
        if request.seed >= 0:
            settings["seed"] = int(request.seed)
        if request.flexible:
            if request.flexible not in FLEXIBLE:
                raise RequestError(f"flexible must be one of {', '.join(FLEXIBLE)} (empty: the node's "
                                   f"{settings['flexible']}), got {request.flexible!r}")
            settings["flexible"] = request.flexible
        return settings

    @staticmethod
    def _empty_path() -> Path:
        path = Path()
        path.header.frame_id = C.WORLD_FRAME
        return path

    # ------------------------------------------------------------------------------------ plan and execute
    def _plan_and_execute_failed(self, goal_handle, exc):
        goal_handle.abort()
        return self._action_result(ErrorCode.INTERNAL_ERROR, f"internal error: {exc!r}")

    @staticmethod
    def _action_result(code: int, message: str, values: dict | None = None, trajectory=None, execution=None):
        result = PlanAndExecute.Result()
        result.error_code.val = code
        result.message = message
        result.statistics = C.statistics_msg(values or {})
        if trajectory is not None:
            result.trajectory = trajectory
        if execution is not None:
            result.max_tracking_error = execution.max_tracking_error
            result.executed_duration = execution.executed_duration
        return result

    def _plan_and_execute(self, goal_handle):
        """Plan, execute under the execution monitor; with `replan`, a plan a scene change invalidated is planned
        again from the stopped robot in the new scene, at most `replan_attempts` times."""
        began = time.perf_counter()
        feedback = PlanAndExecute.Feedback(phase="planning")
        settings = self._settings()
        replans = settings["replan_attempts"] if settings["replan"] else 0
        history = []                        # why each earlier plan was given up
        early = None                        # the replan begun while the robot brakes (replanning.py)

        def planning_progress():
            feedback.planning_time = time.perf_counter() - began
            goal_handle.publish_feedback(feedback)
        while True:
            feedback.phase = "planning"
            planning_progress()
            request = PlanRequest.of(goal_handle.request, start=PoseStamped())
            planned = self._early_plan(early) if early is not None else None
            if planned is None:
                planned = self._served_request(request, should_stop=lambda: goal_handle.is_cancel_requested,
                                               progress=planning_progress)
            outcome, rid = planned
            before = f"replanned {len(history)} time(s) after: {'; '.join(history)}; " if history else ""
            if outcome.code != ErrorCode.SUCCESS:
                if goal_handle.is_cancel_requested:
                    goal_handle.canceled()
                    return self._action_result(ErrorCode.CANCELED, f"{before}canceled while planning: "
                                               f"{outcome.message}", outcome.values)
                goal_handle.abort()
                return self._action_result(outcome.code, before + outcome.message, outcome.values)
            trajectory = C.reference_to_msg(outcome.reference, outcome.task, stamp=outcome.origin,
                                            stride=outcome.stride)
            tip_path, base_path = C.predicted_paths(outcome.plan.motion, self._robot, outcome.offset)
            self._after_response(rid, self._pub_trajectory.publish, trajectory)
            self._after_response(rid, self._publish_paths, tip_path, base_path)
            feedback.phase = "executing"
            feedback.planning_time = time.perf_counter() - began

            horizon = settings["replan_horizon"] if len(history) < replans else 0.0
            early = (EarlyReplan(self._replan_context, request, outcome, horizon,
                                 self._loop.simulator.control_period) if horizon > 0.0 else None)

            timed = {"done": False}

            def execution_progress(fb, early=early, origin=outcome.origin, timed=timed):
                for name in ("state", "time_from_start", "duration", "fraction", "tracking_error",
                             "max_tracking_error"):
                    setattr(feedback, name, getattr(fb, name))
                goal_handle.publish_feedback(feedback)
                if not timed["done"] and fb.state in ("waiting", "executing"):
                    # The controller starts a trajectory whose origin is past on receipt: its feedback's time from
                    # the start gives the origin it uses (within the feedback's transport, a few ms).
                    timed["done"] = True
                    delay = self._now() - fb.time_from_start - origin
                    if delay > LATE_START:
                        watch.shift(delay)
                        if early is not None:
                            early.started_late(delay)
                        self.get_logger().warning(f"plan_and_execute: the controller started the plan {delay:.3f} s "
                                                  f"after its origin (it arrived late): monitored on that clock")
                if early is not None and watch.invalid.is_set():
                    early.on_feedback(fb)
            with self._monitor.watching(outcome.plan.motion, outcome.offset, outcome.values["scene_version"]) as watch:
                execution = self._execution.execute(
                    trajectory, feedback=execution_progress, lost_timeout=self._lost_timeout,
                    should_cancel=lambda: (goal_handle.is_cancel_requested or self._stop.is_set()
                                           or watch.invalid.is_set()),
                    should_abandon=lambda: (early is not None and watch.invalid.is_set()
                                            and not goal_handle.is_cancel_requested and early.usable()))
            if watch.invalid.is_set() and not goal_handle.is_cancel_requested:      # stopped by the monitor: why
                execution.code = ErrorCode.MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE
                execution.message = f"{watch.reason}; the controller stopped the robot: {execution.message}"
                if len(history) < replans and not self._stop.is_set():
                    history.append(watch.reason)
                    self.get_logger().info(f"plan_and_execute: replanning ({len(history)}/{replans}) from the "
                                           f"stopped robot: {watch.reason}")
                    continue
            if early is not None:
                early.close()
            message = (f"{before}planned: {outcome.message}; executed: {C.error_name(execution.code)}: "
                       f"{execution.message}")
            result = self._action_result(execution.code, message, outcome.values, trajectory, execution)
            if execution.code == ErrorCode.SUCCESS:
                goal_handle.succeed()
            elif execution.code == ErrorCode.CANCELED and goal_handle.is_cancel_requested:
                goal_handle.canceled()
            else:
                goal_handle.abort()
            self.get_logger().info(f"plan_and_execute: {message}")
            return result

    def _early_plan(self, early: EarlyReplan):
        """The replan made while the robot braked, (outcome, request id), when usable now; else None."""
        measured = None
        if not early.taken:             # taken: sent while the robot brakes, on the verdict given then
            try:
                measured = self._measured_state(check_speed=False)
            except RequestError as exc:
                early.why_not = str(exc)
        result = early.ready(measured) if early.taken or measured is not None else None
        early.close()
        if result is None:
            self.get_logger().info(f"plan_and_execute: planning from the resting robot ({early.why_not})")
            return None
        self.get_logger().info(f"plan_and_execute: the plan made while the robot braked starts at t = "
                               f"{early.root.time:.3f} s")
        return result, early.rid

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
        self._publish_paths(*C.predicted_paths(plan.motion, self._robot, offset))

    def _publish_paths(self, tip_path, base_path) -> None:
        self._pub_predicted.publish(tip_path)
        self._pub_predicted_base.publish(base_path)

    def _publish_tree(self, plan, origin: float) -> None:
        if plan.tree_vertices is None:
            return
        self._pub_tree.publish(C.tree_markers(plan.tree_vertices, plan.tree_parents, plan.tree_edges,
                                              plan.trajectory.tip[::10] if plan.success else None, plan.goal, origin))

    # ------------------------------------------------------------------------------------ request checks
    def _pose(self, pose, what: str) -> np.ndarray:
        code = ErrorCode.INVALID_GOAL if what == "goal" else ErrorCode.INVALID_START
        frame = pose.header.frame_id
        if frame != C.WORLD_FRAME:
            raise RequestError(f"{what}.header.frame_id is {frame!r}, expected {C.WORLD_FRAME!r}", code)
        try:
            p = C.pose_position(pose, what)
        except ValueError as exc:
            raise RequestError(str(exc), code) from None
        low, high = self._workspace
        if np.any(p < low) or np.any(p > high):
            raise RequestError(f"the {what} {np.round(p, 3).tolist()} is outside the workspace "
                               f"{low.tolist()} .. {high.tolist()}", code)
        return p

    def _goal(self, pose) -> np.ndarray:
        return self._pose(pose, "goal")

    @staticmethod
    def _tolerance(value: float, default: float) -> float:
        if not math.isfinite(value) or value < 0:
            raise RequestError(f"tolerance must be >= 0 (0: the default {default:g} m), got {value}")
        return float(value) if value > 0 else default

    def _start(self, pose, planner: ControlAwarePlanner, deadline: float, state=None) -> tuple[ClosedLoopState, str]:
        if state is not None:
            problem = self._loop.state_problem(state.q)
            if problem:
                raise RequestError(f"the predicted start is not valid: {problem}", ErrorCode.INVALID_START)
            return state, "predicted_state"
        if pose.header.frame_id == "":
            return self._current_state(deadline), "current_state"
        tip = self._pose(pose, "start")
        try:
            planner.goal_point(tip)          # the same checks as a goal: on the surface, in the region, free
        except GoalError as exc:
            raise RequestError(str(exc).replace("the goal", "the start", 1), ErrorCode.INVALID_START) from None
        try:
            state = self._loop.rest_state(tip)
        except StartStateError as exc:
            raise RequestError(f"no rest state at the start: {exc}", ErrorCode.INVALID_START) from None
        problem = self._loop.state_problem(state.q)
        if problem:
            raise RequestError(f"the robot cannot rest at the start: {problem}", ErrorCode.INVALID_START)
        return state, "given_start"

    def _current_state(self, deadline: float, any_surface: bool = False) -> ClosedLoopState:
        """The latest measured state; missing or stale ones are waited for until `deadline` (perf_counter),
        the end of the request's budget: a request sent right after start-up is served once the state comes.
        `any_surface`: the tip may touch any of the scene's inspection surfaces (a mission's start), not only the
        default one."""
        began = time.perf_counter()
        while True:
            try:
                return self._measured_state(any_surface=any_surface)
            except _NoStateYet as exc:
                if time.perf_counter() + STATE_POLL > deadline or self._stop.is_set():
                    raise _NoStateYet(f"{exc} (waited {time.perf_counter() - began:.1f} s, the request's "
                                      f"budget)") from None
                time.sleep(STATE_POLL)

    def _measured_state(self, check_speed: bool = True, any_surface: bool = False) -> ClosedLoopState:
        with self._state_lock:
            odom, joints = self._odom, self._joints
        if odom is None or joints is None:
            raise _NoStateYet("no current state: no odom and joint_states received yet (is simulator_node running?)")
        try:
            q, v = C.state_from_msgs(odom, joints, self._robot.arm_joint_names)
        except ValueError as exc:
            raise RequestError(f"unusable current state: {exc}", ErrorCode.NO_STATE) from None
        t = C.seconds(odom.header.stamp)
        age = self._now() - t
        settings = self._settings()
        timeout = settings["state_timeout"]
        if age > timeout:
            hint = " (stamps on another clock: set use_sim_time:=true)" if age > 1e6 else ""
            raise _NoStateYet(f"the current state is {age:.3f} s old (state_timeout {timeout:g} s){hint}")
        problem = self._loop.state_problem(q)
        if problem and any_surface:
            problem = self._loop.arm_problem(q) or self._any_surface_contact(q)
        if problem:
            raise RequestError(f"the current state is not a valid start: {problem}", ErrorCode.INVALID_START)
        # Algorithm 1 starts its tree at rest in the task (line 1): from a moving robot the root's closed-loop
        # state and its task state would disagree, so such a request is refused rather than planned wrongly.
        speed = float(np.max(np.abs(v)))
        if check_speed and speed > settings["max_start_speed"]:
            worst = int(np.argmax(np.abs(v)))
            raise RequestError(f"the robot is moving (|v[{worst}]| = {speed:.3f} > max_start_speed "
                               f"{settings['max_start_speed']:g}): plan from the current state once it rests "
                               f"(controller idle or finished), or give a start pose", ErrorCode.INVALID_START)
        return ClosedLoopState(t, q, v, ControllerState.at(q, v))

    def _any_surface_contact(self, q: np.ndarray) -> str | None:
        """The contact problem of q when the tip may touch every inspection surface of the scene (the node's loop
        lets it touch the default one only); its checker built once per scene version."""
        version = self._scene.use_in(self._loop).version
        if self._any_surface is None or self._any_surface[0] != version:
            self._any_surface = (version, self._loop.checker.with_inspection(self._scenario.surface_names))
        contact = self._any_surface[1].check(q)
        return None if contact is None else str(contact)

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
        values["clearance_m"] = s.clearance_m
        for key in ("min_clearance_m", "settle_time_s", "final_speed"):
            value = getattr(s, key)
            values[key] = float("nan") if value is None else value
        if s.shortcut:
            values["shortcut_accepted"] = s.shortcut["accepted"]
            values["shortcut_attempts"] = s.shortcut["attempts"]
        return values

    def _publish_status(self, message: str, level: str, values: dict) -> None:
        values = {**values, "current_state": "received" if self._has_state.is_set() else "none",
                  "search_process": "ready" if self._worker.ready else "starting"}
        try:
            self._pub_status.publish(C.diagnostic_status("planner", message, values, level,
                                                         hardware_id=self._scenario.name))
        except Exception:  # noqa: BLE001 - the context may be shutting down
            pass

    # ------------------------------------------------------------------------------------ shutdown
    def close(self) -> None:
        """Stop a search in progress (it ends at its next iteration) and wait for it (at most 10 s)."""
        self._stop.set()
        self._worker.cancel()
        if self._busy.acquire(timeout=10.0):
            self._busy.release()
        self._jobs.put(None)
        self._worker.close()
        self._publisher.join(timeout=5.0)
        self._worker_watch.join(timeout=5.0)
        self._execution.close()
        self._clouds.close()
        self._scene.close()
        self._companion.close(self._action_server, self._missions.action_server)


def main(args=None):
    raise SystemExit(run(PlannerNode, args))


if __name__ == "__main__":
    main()
