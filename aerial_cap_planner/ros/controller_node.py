"""controller_node: the core's TaskController (Gamma_IK + Gamma_DY) on the measured state.

Node `controller`. A timer at the robot's `controller.rate` (the rate the planner's closed loop predicts
with) on the node's clock (simulated time with `use_sim_time`, as the shipped parameter file sets) makes a
control step due; it runs on the first state of one instant (odom + joint_states with equal stamps) stamped
at or after the tick, at that state's time, and the command is published plain and stamped with that state's
stamp (what a lockstep simulator matches). No mathematics here: the controller, the task space and the
interpolation are the core's, the message layouts conversions.py's.

Subscribes
    odom, joint_states          best effort, latest only
    reference_trajectory        trajectory_msgs/MultiDOFJointTrajectory (reliable, VOLATILE on purpose: a
                                restarted controller never replays an old reference)
Publishes
    actuator_commands           std_msgs/Float64MultiArray (conversions.py: thrusts then torques, labelled)
    actuator_commands_stamped   sensor_msgs/JointState: the same u (effort), header.stamp = the state's stamp
    tracking_error              geometry_msgs/Vector3Stamped: p^d - p of the tip in world, stamped with the
                                measurement's time and evaluated at that time
    controller_status           diagnostic_msgs/DiagnosticStatus, `status_rate` and on every change: message =
                                idle | executing | finished | rejected; values: state, reason, max_tracking_error
                                (this execution / hold), tracking_error, reference_duration, reference_points,
                                reference_origin, elapsed, task, rate (per simulated s), rate_wall,
                                saturated_steps, last_rejection
Action
    execute_task_trajectory     aerial_cap_interfaces/action/ExecuteTaskTrajectory (served by the companion
                                node `<name>_action` with a thread of its own; the name is resolved by this
                                node): the same reference, checked the same way, with feedback every
                                `feedback_period` s (wall), a result (error code, max tracking error, executed
                                duration, origin) and cancel. One goal at a time: a goal arriving while one
                                executes is REJECTED (the running one goes on). Cancel = the reference braked
                                to rest along its own path (core BrakingReference), then held there; the
                                CANCELED result is sent once the robot is at rest (tip within `rest_tolerance`
                                of the held point, vehicle and joint speeds below `rest_speed`; or after
                                `rest_timeout`). A goal arriving while a canceled one waits for rest takes over
                                (the braking goes on until the new origin; the stopping goal's CANCELED result
                                says so at once: plan_and_execute's replan made while the robot brakes). A
                                reference_trajectory message accepted meanwhile replaces the goal's
                                trajectory (ABORTED), as does a hold forced by a stale state or a state jump.

Reference: checked on receipt (frame `world`, joint names, strictly increasing times, finite numbers, first
value within `max_start_deviation` [m] / `max_start_angle` [rad] of the measured one); a bad one is rejected
with its reason (warning + `rejected` status) and the robot keeps doing what it did (holding, or the
reference it is executing). Time origin: header.stamp when it is non-zero and in the future (at most
`max_start_delay` ahead), else the receipt time; point i is due at origin + time_from_start[i]. Between
points the reference is the quintic Hermite interpolant of the samples (TaskReference.interpolate); after the
last point it holds the final value (`finished`). A base_link entry feeds the scenario's flexible components
(vehicle height / yaw), ignored when the scenario has none.

Holding (no reference yet, or after a state jump / stale state / clock going backwards): the tip at the
surface coordinates of the measured tip (TaskSpace.hold), the flexible components at their measured values.
The controller state is reset at the measured state when holding starts and on every accepted reference,
except when a reference starts within `continuity_tolerance` of the value being held (no bump: the integral
and the IK state carry over). A vehicle farther than `max_state_jump` from the controller's own reference
(the simulator was reset, ...) makes it hold where it is.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from aerial_cap_interfaces.action import ExecuteTaskTrajectory
from aerial_cap_interfaces.msg import ErrorCode
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import rclpy
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aerial_cap_planner.core.control.braking import BrakingReference
from aerial_cap_planner.core.control.continuity import task_gap
from aerial_cap_planner.core.physics.preload import press_task
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.planning.search_space import flexible_components
from aerial_cap_planner.core.simulation.compiled_loop import main_task_values
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.parameters import CONTROLLER
from aerial_cap_planner.ros.scene_server import SceneMirror
from aerial_cap_planner.ros.node_runtime import (
    COMMAND,
    LATCHED,
    CompanionNode,
    InputWatchdog,
    OneGoalAtATime,
    LATEST,
    STREAM,
    declare_parameters,
    declare_scenario,
    load_scenario_parameters,
    run,
)

IDLE, EXECUTING, FINISHED, REJECTED = "idle", "executing", "finished", "rejected"
CHECK_PERIOD = 0.02     # s of wall clock between the action thread's looks at the execution (cancel, end)


class ControllerNode(Node):
    """The core's task controller (paper Sec. V) as a node: executes reference trajectories on the simulator's state
    and publishes actuator commands."""

    NODE_NAME = "controller"

    def __init__(self, **kwargs):
        """kwargs go to rclpy.node.Node (context, parameter_overrides, ...), for in-process use."""
        super().__init__(self.NODE_NAME, **kwargs)
        status_rate = self._declare_parameters()
        scenario = load_scenario_parameters(self)
        self._build_controller(scenario)
        self._init_state()
        self._create_interfaces(status_rate)
        self.get_logger().info(f"scenario {scenario.name!r}: task {'+'.join(self._ctrl.task.names)} at "
                               f"{1.0 / self._period:g} Hz (robot controller.rate); holding the tip until a "
                               f"reference arrives")

    def _declare_parameters(self) -> float:
        """Declare the parameters (the rate is the robot's `controller.rate`, the planner's: not a parameter)."""
        declare_scenario(self)
        p = declare_parameters(self, CONTROLLER)
        self._max_start_deviation = p["max_start_deviation"]
        self._max_start_angle = p["max_start_angle"]
        self._continuity = p["continuity_tolerance"]
        self._max_start_delay = p["max_start_delay"]
        self._state_timeout = p["state_timeout"]
        self._max_state_jump = p["max_state_jump"]
        self._feedback_period = p["feedback_period"]
        self._rest_speed = p["rest_speed"]
        self._rest_tolerance = p["rest_tolerance"]
        self._rest_timeout = p["rest_timeout"]
        self._preload = p["contact_preload"]
        return p["status_rate"]

    def _build_controller(self, scenario) -> None:
        self._loop = ClosedLoop.build(scenario)
        self._base_task_space = self._loop.task_space
        # task.yaw free: the yaw first, as the planner's search space orders them
        self._flexible = tuple(c.name for c in flexible_components(scenario))
        # Holding keeps every flexible component where it is too (a vehicle lowered under an obstacle stays low).
        self._hold_task_space = self._base_task_space
        for name in self._flexible:
            self._hold_task_space = self._hold_task_space.with_extra(name)
        self._ctrl = self._loop.controller
        self._robot = self._ctrl.robot
        self._data = self._robot.create_data()
        self._names = C.input_names(self._robot)
        self._period = self._loop.simulator.control_period
        self._warm_up()

    def _warm_up(self) -> None:
        """One control step and one task measurement at the scenario's start, so that the compiled kernels are
        loaded (or compiled) before the first state arrives: a lockstep simulator waits for every command."""
        start = self._loop.start_state()
        self._ctrl.reset(start.q, start.v)
        tip = self._robot.end_effector(self._data, start.q).position
        row = self._loop.task_space.hold(np.zeros(1), self._loop.search_point(tip, start.q)).packed()[0]
        self._ctrl.step(start.q, start.v, row, self._period)
        self._ctrl.measure_task(self._data, start.q)

    def _init_state(self) -> None:
        self._odom = None
        self._joints = None
        self._due = None                # node-clock time of a control step waiting for its state
        self._t_last = None             # state time of the last control step
        self._active = False            # the controller state is initialized on the current state stream
        self._mode = IDLE
        self._reason = "waiting for odom and joint_states"
        self._reference = None          # TaskReference being executed / held at its end
        self._origin = 0.0              # its time origin [s, node clock]
        self._hold = None               # packed hold row when no reference is active
        self._braking = None            # BrakingReference of a canceled reference (instead of the hold row)
        self._braking_origin = 0.0      # its cancel time [s, node clock]
        # The last goal was canceled (it may still wait for rest): a new goal may take over from it. Cleared when a
        # reference is accepted, not when the canceled goal ends, so that none arriving as it ends is rejected.
        self._stopping = False
        self._max_error = 0.0
        self._error = 0.0
        self._saturated = 0
        self._ticks = []                # (wall, node clock) of recent control steps, for the achieved rate
        self._rate_wall = float("nan")
        self._rate_clock = float("nan")
        self._last_rejection = ""
        # The control callbacks (this node's executor) and the action's thread share the controller state.
        self._lock = threading.RLock()
        self._stop = threading.Event()

    def _create_interfaces(self, status_rate: float) -> None:
        self._pub_command = self.create_publisher(Float64MultiArray, "actuator_commands", STREAM)
        self._pub_stamped = self.create_publisher(JointState, "actuator_commands_stamped", STREAM)
        self._pub_error = self.create_publisher(Vector3Stamped, "tracking_error", STREAM)
        # Latched: a late subscriber sees the last outcome at once (it is also published on every change).
        self._pub_status = self.create_publisher(DiagnosticStatus, "controller_status", LATCHED)
        self.create_subscription(Odometry, "odom", self._on_odom, LATEST)
        self.create_subscription(JointState, "joint_states", self._on_joints, LATEST)
        self.create_subscription(MultiDOFJointTrajectory, "reference_trajectory", self._on_reference, COMMAND)
        self.create_timer(self._period, self._tick)
        self.create_timer(1.0 / status_rate, self._publish_status)
        self._watchdog = InputWatchdog(self, ("odom", "joint_states", "/clock"))
        # The planner's live scene: its version reported (the planner checks motions against it, scene_server.py).
        self._scene = SceneMirror(self)
        # The action on a companion node with an executor and thread of its own: an execution waits (feedback
        # loop) without ever blocking the control timer. Its name is resolved here (remaps, namespace).
        self._action_name = self.resolve_service_name("execute_task_trajectory")
        # Three threads: a goal being stopped, the goal taking over from it, and the goal / cancel callbacks.
        self._companion = CompanionNode(self, "action", threads=3)
        gate = OneGoalAtATime(self.get_logger(), "execute_task_trajectory", replaceable=lambda: self._stopping)
        self._action_server = ActionServer(
            self._companion.node, ExecuteTaskTrajectory, self._action_name, goal_callback=gate.on_goal,
            execute_callback=gate.serving(self._run_goal, lambda goal_handle, exc: self._finish(
                goal_handle, "abort", ErrorCode.INTERNAL_ERROR, f"internal error: {exc!r}")),
            cancel_callback=lambda goal: CancelResponse.ACCEPT, callback_group=ReentrantCallbackGroup())
        self._companion.start()
        if not self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is false: the controller runs on the system clock; with "
                                      "simulator_node set use_sim_time:=true (the shipped parameter file does)")

    # ------------------------------------------------------------------------------------ inputs
    def _on_odom(self, msg: Odometry) -> None:
        self._watchdog.received()
        with self._lock:
            self._odom = msg
            self._control_if_ready()

    def _on_joints(self, msg: JointState) -> None:
        with self._lock:
            self._joints = msg
            self._control_if_ready()

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _measured(self):
        """(q, v, stamp) of the latest state, or None (with the reason logged) when there is none usable."""
        if self._odom is None or self._joints is None:
            return None
        try:
            q, v = C.state_from_msgs(self._odom, self._joints, self._robot.arm_joint_names)
        except ValueError as exc:
            self.get_logger().warning(f"unusable state: {exc}", throttle_duration_sec=1.0)
            return None
        return q, v, C.seconds(self._odom.header.stamp)

    # ------------------------------------------------------------------------------------ reference
    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        with self._lock:
            try:
                self._accept(msg)
            except C.ReferenceRejected as exc:
                self._reject(str(exc))

    def _accept(self, msg: MultiDOFJointTrajectory):
        """Check a reference and execute it (the accepted TaskReference is returned); ReferenceRejected with the
        reason otherwise (the caller reports it). Called with the lock held."""
        now = self._now()
        measured = self._measured()
        if measured is None or not self._active:
            raise NotRunning("the controller is not running yet (waiting for state and clock)")
        parsed = C.reference_from_msg(msg, self._base_task_space.controller_task(), self._flexible)
        q, v, _ = measured
        task_space = self._base_task_space
        if parsed.has_base and self._flexible:
            for name in self._flexible:
                task_space = task_space.with_extra(name)
        task = task_space.controller_task()
        reference = parsed.reference
        self._check_start(task, reference.y[0], q)
        origin = now
        if parsed.stamp > 0.0 and parsed.stamp > now:
            if parsed.stamp - now > self._max_start_delay:
                raise C.ReferenceRejected(f"header.stamp is {parsed.stamp - now:.1f} s in the future "
                                          f"(max_start_delay {self._max_start_delay:g} s; clock mismatch?)")
            origin = parsed.stamp
        # Continuous with what is tracked at the new origin: a braking still running goes on until then.
        held = self._current_reference_row(origin)
        # (the yaw compared as the controller tracks it, modulo 2 pi: otherwise a follow yaw's branch reset the
        # controller, and its integral's contact push with it, at the start of every plan: task_gap)
        continuous = (self._active and self._mode != EXECUTING and task == self._ctrl.task and held is not None
                      and task_gap(task, held, reference.y[0]) <= self._continuity)
        if task != self._ctrl.task:
            self._loop.set_task_space(task_space)
        if not continuous:
            self._ctrl.reset(q, v)
        self._active = True
        braking = self._braking if continuous and origin > now else None
        self._reference, self._origin, self._hold, self._braking = reference, origin, None, braking
        self._stopping = False
        self._set_mode(EXECUTING, "")
        self._max_error = 0.0
        self.get_logger().info(f"executing a {reference.duration:.3f} s reference ({reference.t.shape[0]} points) "
                               f"from t = {origin + reference.t[0]:.3f} s"
                               f"{' (continuous with the hold)' if continuous else ' (controller reset)'}")
        return reference

    def _check_start(self, task, y0: np.ndarray, q: np.ndarray) -> None:
        """ReferenceRejected when the reference's first value is far from the measured task value."""
        tip = self._robot.end_effector(self._data, q)
        measured = main_task_values(task.codes, task.dim, tip.position, tip.rotation, q)
        for name in task.names:
            d, m = y0[task.slice(name)], measured[task.slice(name)]
            if name == "tip_position":
                gap, what = float(np.linalg.norm(d - m)), "first point from the current tip"
                setting = "max_start_deviation"
            elif name == "tip_pointing":
                gap = float(np.arccos(np.clip(d @ m, -1.0, 1.0)))
                what, setting = "first pointing axis from the current last link", "max_start_angle"
            elif name == "base_height":
                gap, what = abs(float(d[0] - m[0])), "first base height from the vehicle's"
                setting = "max_start_deviation"
            else:   # base_yaw, base_pitch, base_roll
                gap = abs(float((d[0] - m[0] + np.pi) % (2 * np.pi) - np.pi))
                what, setting = f"first base {name[5:]} from the vehicle's", "max_start_angle"
            limit = self._max_start_deviation if setting == "max_start_deviation" else self._max_start_angle
            if gap > limit:
                head, tail = what.split(" from ")
                shown = f"{gap * 1000:.1f} mm" if setting == "max_start_deviation" else f"{gap:.3f} rad"
                raise C.ReferenceRejected(f"{head} {shown} from {tail} ({setting} {limit:g})")

    def _reject(self, reason: str) -> None:
        self._last_rejection = reason
        self.get_logger().warning(f"reference rejected: {reason}")
        if self._mode == EXECUTING:
            # The reference being executed goes on; say so in a one-off status.
            self._publish_status(override=(REJECTED, reason))
        else:
            self._set_mode(REJECTED, reason)

    def _set_mode(self, mode: str, reason: str) -> None:
        changed = mode != self._mode or reason != self._reason
        self._mode, self._reason = mode, reason
        if changed:
            self._publish_status()

    def _start_hold(self, q, v, reason: str, mode: str = IDLE) -> None:
        """Reset at the measured state and hold the tip at its surface coordinates (TaskSpace.hold), and the
        scenario's flexible components (vehicle height / yaw) at their measured values."""
        if self._ctrl.task != self._hold_task_space.controller_task():
            self._loop.set_task_space(self._hold_task_space)
        self._ctrl.reset(q, v)
        tip = self._robot.end_effector(self._data, q).position
        x = self._loop.search_point(tip, q)
        self._hold = self._loop.task_space.hold(np.zeros(1), x).packed()[0]
        self._reference, self._braking = None, None
        self._active = True
        self._max_error = 0.0
        self._set_mode(mode, reason)

    def _brake(self, now: float) -> None:
        """The reference being executed braked to rest along its own path from now (node clock), then held where
        it rests; the controller state carries over (the braked reference is C2 at the cancel: no bump). Not the
        hold row: its step of the reference velocity to zero saturates the rotors and swings the vehicle
        (core/control/braking.py)."""
        task = self._ctrl.task
        self._braking = BrakingReference.of(self._reference, now - self._origin, task.slice("tip_position"),
                                            self._period)
        self._braking_origin = now
        self._reference, self._hold = None, None
        self._max_error = 0.0
        self._set_mode(IDLE, f"canceled: holding the tip where the reference brakes to rest "
                             f"({self._braking.duration:.2f} s)")

    def _current_reference_row(self, t: float):
        """Packed [y, y_dot, y_ddot] at time t (node clock) of what is being tracked: before the origin of a
        reference accepted during a braking, the braking."""
        waiting = self._reference is not None and t < self._origin + float(self._reference.t[0])
        if self._reference is not None and not (waiting and self._braking is not None):
            y, yd, ydd = self._reference.interpolate(t - self._origin)
            return np.concatenate([y, yd, ydd])
        if self._braking is not None:
            y, yd, ydd = self._braking.interpolate(t - self._braking_origin)
            return np.concatenate([y, yd, ydd])
        return self._hold

    # ------------------------------------------------------------------------------------ control
    def _tick(self) -> None:
        """Timer at the control rate: a control step is due now; it runs on the first complete state stamped
        at or after now, at that state's time, and the command carries that state's stamp (lockstep)."""
        with self._lock:
            self._due_now()

    def _due_now(self) -> None:
        now = self._now()
        if self._odom is not None and self._state_stale(now, C.seconds(self._odom.header.stamp)):
            self._due = None
            return
        self._due = now
        self._control_if_ready()

    def _state_stale(self, now: float, stamp: float) -> bool:
        if now - stamp <= self._state_timeout:
            return False
        age = now - stamp
        hint = " (stamps on another clock: set use_sim_time:=true)" if age > 1e6 else ""
        if self._active:
            self.get_logger().warning(f"state is {age:.3f} s old{hint}: not commanding until it is fresh")
            self._active = False
            self._set_mode(IDLE, "state stale")
        else:
            self.get_logger().warning(f"state is {age:.3f} s old{hint}: not commanding", throttle_duration_sec=5.0)
        return True

    def _control_if_ready(self) -> None:
        """Run the due control step once odom and joint_states of one instant (equal stamps) at or after the
        due time have arrived and were not used yet."""
        if self._due is None or self._odom is None or self._joints is None:
            return
        stamp = self._odom.header.stamp
        if C.stamp_nanoseconds(stamp) != C.stamp_nanoseconds(self._joints.header.stamp):
            return
        t = C.seconds(stamp)
        if t < self._due - 1e-9 or t == self._t_last:
            return
        measured = self._measured()
        if measured is None:
            return
        self._due = None
        q, v, _ = measured
        self._control_step(q, v, t, stamp)

    def _control_step(self, q: np.ndarray, v: np.ndarray, t: float, stamp) -> None:
        """One control period on the state (q, v) of time t: (re-)initialize if needed, u, publish."""
        if self._t_last is not None and t < self._t_last:
            self.get_logger().warning("the clock went backwards (simulator restarted?): holding")
            self._active = False
        if not self._active:
            self._start_hold(q, v, "" if self._t_last is None else "re-initialized on the measured state")
            dt = self._period
        else:
            dt = min(t - self._t_last, 4.0 * self._period)
            jump = float(np.linalg.norm(self._ctrl.state.q_d[:3] - q[:3]))
            if jump > self._max_state_jump:
                self.get_logger().warning(f"the vehicle is {jump:.3f} m from the controller's reference "
                                          f"(reset or disturbance?): holding where it is")
                self._start_hold(q, v, f"state jump of {jump:.3f} m")
        self._t_last = t
        row = self._current_reference_row(t)
        if self._preload:       # the tip commanded into the surface (contact_preload); tracked: the plan's
            row = press_task(row, self._ctrl.task, self._loop.task_space.surface, self._preload)
        u, worst = self._ctrl.step(q, v, row, dt)
        if worst >= 0:
            self._saturated += 1
        self._pub_stamped.publish(C.actuator_command_stamped_msg(u, self._names, stamp))
        self._pub_command.publish(C.actuator_command_msg(u, self._names))
        self._track(q, t)
        self._measure_rate(t)

    def _track(self, q: np.ndarray, t: float) -> None:
        """Tracking error at the measurement's instant, p^d(t) - p(q), and the end of the reference."""
        desired = self._current_reference_row(t)[:3]
        tip = self._ctrl.measure_task(self._data, q)[:3]
        error = desired - tip
        self._error = float(np.linalg.norm(error))
        self._max_error = max(self._max_error, self._error)
        self._pub_error.publish(C.vector3_stamped_msg(error, t))
        if self._mode == EXECUTING and t - self._origin > self._reference.t[-1]:
            self.get_logger().info(f"reference finished; max tracking error {self._max_error * 1000:.2f} mm")
            self._set_mode(FINISHED, "")

    def _measure_rate(self, now: float) -> None:
        wall = time.perf_counter()
        self._ticks.append((wall, now))
        if wall - self._ticks[0][0] >= 2.0:
            (w0, c0), n = self._ticks[0], len(self._ticks) - 1
            self._rate_wall = n / (wall - w0)
            self._rate_clock = n / (now - c0) if now > c0 else float("nan")
            self._ticks = self._ticks[-1:]
            if self._rate_clock < 0.9 / self._period:
                self.get_logger().warning(
                    f"control rate {self._rate_clock:.0f} Hz below the target {1.0 / self._period:.0f} Hz (CPU, or "
                    f"a /clock or state slower than the rate: simulator clock_rate, publish_rate)",
                    throttle_duration_sec=10.0)

    def _publish_status(self, override=None) -> None:
        mode, reason = override if override else (self._mode, self._reason)
        reference = self._reference
        values = dict(
            state=mode, reason=reason,
            max_tracking_error=self._max_error, tracking_error=self._error,
            reference_duration=reference.duration if reference is not None else 0.0,
            reference_points=reference.t.shape[0] if reference is not None else 0,
            reference_origin=self._origin if reference is not None else 0.0,
            elapsed=(self._now() - self._origin) if reference is not None else 0.0,
            task="+".join(self._ctrl.task.names), rate=self._rate_clock, rate_wall=self._rate_wall,
            saturated_steps=self._saturated, last_rejection=self._last_rejection, scene_version=self._scene.version,
        )
        level = "warn" if mode == REJECTED or (mode == IDLE and reason) else "ok"
        try:
            self._pub_status.publish(C.diagnostic_status("controller", mode, values, level,
                                                         hardware_id=self._loop.scenario.name))
        except Exception:  # noqa: BLE001 - the context may be shutting down
            pass

    # ------------------------------------------------------------------------------------ the action
    def _finish(self, goal_handle, how: str, code: int, message: str, max_error: float = 0.0,
                executed: float = 0.0, origin: float = 0.0):
        if goal_handle.is_active:
            {"succeed": goal_handle.succeed, "abort": goal_handle.abort, "cancel": goal_handle.canceled}[how]()
        result = ExecuteTaskTrajectory.Result()
        result.error_code.val = code
        result.message = message
        result.max_tracking_error = float(max_error)
        result.executed_duration = float(max(0.0, executed))
        result.origin = C.time_msg(origin)
        text = f"execute_task_trajectory: {C.error_name(code)}: {message}"
        if code == ErrorCode.SUCCESS:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        return result

    def _run_goal(self, goal_handle):
        with self._lock:
            try:
                reference = self._accept(goal_handle.request.trajectory)
            except NotRunning as exc:
                return self._finish(goal_handle, "abort", ErrorCode.NO_STATE, str(exc))
            except C.ReferenceRejected as exc:
                self._reject(str(exc))
                return self._finish(goal_handle, "abort", ErrorCode.INVALID_TRAJECTORY, f"rejected: {exc}")
            origin, duration = self._origin, float(reference.t[-1])
        feedback = ExecuteTaskTrajectory.Feedback(duration=duration)
        wake = threading.Event()
        next_feedback = 0.0
        while True:
            with self._lock:
                now, mode, current = self._now(), self._mode, self._reference is reference
                error, max_error = self._error, self._max_error
            elapsed = now - origin
            if self._stop.is_set() or not rclpy.ok(context=self.context):
                return self._finish(goal_handle, "abort", ErrorCode.ABORTED, "the controller is shutting down",
                                    max_error, elapsed, origin)
            if goal_handle.is_cancel_requested:
                return self._cancel(goal_handle, reference, origin, max_error)
            if not current or mode not in (EXECUTING, FINISHED):
                why = (self._reason or "state stale") if current else (
                    self._reason or "a reference_trajectory message replaced it")
                return self._finish(goal_handle, "abort", ErrorCode.ABORTED, f"execution ended early: {why}",
                                    max_error, elapsed, origin)
            if mode == FINISHED:
                return self._finish(goal_handle, "succeed", ErrorCode.SUCCESS,
                                    f"executed {duration:.3f} s; max tracking error {max_error * 1000:.2f} mm",
                                    max_error, elapsed, origin)
            wall = time.perf_counter()
            if wall >= next_feedback:
                feedback.state = "waiting" if elapsed < 0 else "executing"
                feedback.time_from_start = elapsed
                feedback.fraction = float(np.clip(elapsed / duration, 0.0, 1.0)) if duration > 0 else 1.0
                feedback.tracking_error, feedback.max_tracking_error = error, max_error
                goal_handle.publish_feedback(feedback)
                next_feedback = wall + self._feedback_period
            wake.wait(CHECK_PERIOD)     # cancel and the end are noticed within this

    def _cancel(self, goal_handle, reference, origin: float, max_error: float):
        """Brake the reference to rest along its path and hold it there; the result once the robot is at rest (or
        after rest_timeout)."""
        with self._lock:
            canceled_at = self._now()
            if self._reference is reference and self._measured() is not None and self._active:
                self._brake(canceled_at)
            self._stopping = True
        feedback = ExecuteTaskTrajectory.Feedback(state="stopping", duration=float(reference.t[-1]))
        wake = threading.Event()
        superseded = False
        while not self._stop.is_set():
            with self._lock:
                now, error, at_rest = self._now(), self._error, self._at_rest()
                superseded = self._reference is not None      # a new goal (or reference) took over
            if at_rest or superseded or now - canceled_at > self._rest_timeout:
                break
            feedback.time_from_start = canceled_at - origin
            feedback.fraction = float(np.clip(feedback.time_from_start / feedback.duration, 0.0, 1.0))
            feedback.tracking_error, feedback.max_tracking_error = error, max_error
            goal_handle.publish_feedback(feedback)
            wake.wait(self._feedback_period)
        rest = ("at rest" if at_rest else "a new trajectory took over while stopping" if superseded
                else f"not at rest after rest_timeout {self._rest_timeout:g} s")
        return self._finish(goal_handle, "cancel", ErrorCode.CANCELED,
                            f"canceled at t = {canceled_at - origin:.3f} s of the trajectory; holding the tip, {rest}",
                            max_error, canceled_at - origin, origin)

    def _at_rest(self) -> bool:
        measured = self._measured()
        if measured is None:
            return False
        _, v, _ = measured
        return (self._error < self._rest_tolerance and float(np.linalg.norm(v[:3])) < self._rest_speed
                and float(np.max(np.abs(v[6:]), initial=0.0)) < self._rest_speed)

    def close(self) -> None:
        self._stop.set()
        self._companion.close(self._action_server)


class NotRunning(C.ReferenceRejected):
    """A reference arriving before the controller runs (no state or clock yet)."""


def main(args=None):
    raise SystemExit(run(ControllerNode, args))


if __name__ == "__main__":
    main()
