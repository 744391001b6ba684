"""controller_node: the core's TaskController (Gamma_IK + Gamma_DY) on the measured state.

Node `controller`. A timer at `rate` on the node's clock (simulated time with `use_sim_time`, as the shipped
parameter file sets) takes the latest `odom` + `joint_states`, evaluates the reference at the current time
and publishes the inputs the controller requires (the plant saturates them). No mathematics here: the
controller, the task space and the interpolation are the core's, the message layouts conversions.py's.

Subscribes
    odom, joint_states          best effort, latest only
    reference_trajectory        trajectory_msgs/MultiDOFJointTrajectory (reliable, VOLATILE on purpose: a
                                restarted controller never replays an old reference)
Publishes
    actuator_commands           std_msgs/Float64MultiArray (conversions.py: thrusts then torques, labelled)
    tracking_error              geometry_msgs/Vector3Stamped: p^d - p of the tip in world, stamped with the
                                measurement's time and evaluated at that time
    controller_status           diagnostic_msgs/DiagnosticStatus, `status_rate` and on every change: message =
                                idle | executing | finished | rejected; values: state, reason, max_tracking_error
                                (this execution / hold), tracking_error, reference_duration, reference_points,
                                reference_origin, elapsed, task, rate (per simulated s), rate_wall,
                                saturated_steps, last_rejection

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

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.simulation.compiled_loop import main_task_values
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.node_runtime import (
    COMMAND,
    LATEST,
    STREAM,
    NodeConfigError,
    declare,
    declare_scenario,
    load_scenario_parameters,
    run,
)

IDLE, EXECUTING, FINISHED, REJECTED = "idle", "executing", "finished", "rejected"


class ControllerNode(Node):
    """The core's task controller (paper Sec. V) as a node: executes reference trajectories on the simulator's state
    and publishes actuator commands."""

    NODE_NAME = "controller"

    def __init__(self, **kwargs):
        """kwargs go to rclpy.node.Node (context, parameter_overrides, ...), for in-process use."""
        super().__init__(self.NODE_NAME, **kwargs)
        declare_scenario(self)
        rate = declare(self, "rate", 250.0, "control rate [Hz, node clock]")
        self._max_start_deviation = declare(self, "max_start_deviation", 0.05,
                                            "reject a reference whose first tip position is farther [m]")
        self._max_start_angle = declare(self, "max_start_angle", 0.3,
                                        "reject a pointing reference whose first axis is farther [rad]")
        self._continuity = declare(self, "continuity_tolerance", 0.002,
                                   "keep the controller state when a reference starts this close to the hold [m]")
        self._max_start_delay = declare(self, "max_start_delay", 30.0,
                                        "reject a reference stamped more than this in the future [s]")
        self._state_timeout = declare(self, "state_timeout", 0.1,
                                      "stop commanding when the latest state is older than this [s, node clock]")
        self._max_state_jump = declare(self, "max_state_jump", 0.05,
                                       "re-hold when the vehicle is this far from the controller's reference [m]")
        status_rate = declare(self, "status_rate", 10.0, "controller_status rate [Hz, node clock]")
        if not rate > 0 or not status_rate > 0:
            raise NodeConfigError("rate and status_rate must be > 0")
        scenario = load_scenario_parameters(self)
        self._loop = ClosedLoop.build(scenario)
        self._base_task_space = self._loop.task_space
        self._flexible = tuple(c.name for c in scenario.flexible)
        # Holding keeps every flexible component where it is too (a vehicle lowered under an obstacle stays low).
        self._hold_task_space = self._base_task_space
        for name in self._flexible:
            self._hold_task_space = self._hold_task_space.with_extra(name)
        self._ctrl = self._loop.controller
        self._robot = self._ctrl.robot
        self._data = self._robot.create_data()
        self._names = C.input_names(self._robot)
        self._period = 1.0 / rate

        self._odom = None
        self._joints = None
        self._t_last = None             # node-clock time of the last control step
        self._active = False            # the controller state is initialized on the current state stream
        self._mode = IDLE
        self._reason = "waiting for odom and joint_states"
        self._reference = None          # TaskReference being executed / held at its end
        self._origin = 0.0              # its time origin [s, node clock]
        self._hold = None               # packed hold row when no reference is active
        self._max_error = 0.0
        self._error = 0.0
        self._saturated = 0
        self._ticks = []                # (wall, node clock) of recent control steps, for the achieved rate
        self._rate_wall = float("nan")
        self._rate_clock = float("nan")
        self._last_rejection = ""

        self._pub_command = self.create_publisher(Float64MultiArray, "actuator_commands", STREAM)
        self._pub_error = self.create_publisher(Vector3Stamped, "tracking_error", STREAM)
        self._pub_status = self.create_publisher(DiagnosticStatus, "controller_status", STREAM)
        self.create_subscription(Odometry, "odom", self._on_odom, LATEST)
        self.create_subscription(JointState, "joint_states", self._on_joints, LATEST)
        self.create_subscription(MultiDOFJointTrajectory, "reference_trajectory", self._on_reference, COMMAND)
        self.create_timer(self._period, self._tick)
        self.create_timer(1.0 / status_rate, self._publish_status)
        if not self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is false: the controller runs on the system clock; with "
                                      "simulator_node set use_sim_time:=true (the shipped parameter file does)")
        self.get_logger().info(f"scenario {scenario.name!r}: task {'+'.join(self._ctrl.task.names)} at {rate:g} Hz; "
                               f"holding the tip until a reference arrives")

    # ------------------------------------------------------------------------------------ inputs
    def _on_odom(self, msg: Odometry) -> None:
        self._odom = msg

    def _on_joints(self, msg: JointState) -> None:
        self._joints = msg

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
        now = self._now()
        measured = self._measured()
        try:
            if measured is None or not self._active:
                raise C.ReferenceRejected("the controller is not running yet (waiting for state and clock)")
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
        except C.ReferenceRejected as exc:
            self._reject(str(exc))
            return
        held = self._current_reference_row(now)
        continuous = (self._active and self._mode != EXECUTING and task == self._ctrl.task and held is not None
                      and float(np.max(np.abs(held[:task.dim] - reference.y[0]))) <= self._continuity)
        if task != self._ctrl.task:
            self._loop.set_task_space(task_space)
        if not continuous:
            self._ctrl.reset(q, v)
        self._active = True
        self._reference, self._origin, self._hold = reference, origin, None
        self._set_mode(EXECUTING, "")
        self._max_error = 0.0
        self.get_logger().info(f"executing a {reference.duration:.3f} s reference ({reference.t.shape[0]} points) "
                               f"from t = {origin + reference.t[0]:.3f} s"
                               f"{' (continuous with the hold)' if continuous else ' (controller reset)'}")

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
            else:
                gap = abs(float((d[0] - m[0] + np.pi) % (2 * np.pi) - np.pi))
                what, setting = "first base yaw from the vehicle's", "max_start_angle"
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
        self._reference = None
        self._active = True
        self._max_error = 0.0
        self._set_mode(mode, reason)

    def _current_reference_row(self, t: float):
        """Packed [y, y_dot, y_ddot] at time t (node clock) of what is being tracked."""
        if self._reference is not None:
            y, yd, ydd = self._reference.interpolate(t - self._origin)
            return np.concatenate([y, yd, ydd])
        return self._hold

    # ------------------------------------------------------------------------------------ control
    def _tick(self) -> None:
        now = self._now()
        measured = self._measured()
        if measured is None:
            return
        q, v, stamp = measured
        if now - stamp > self._state_timeout:
            age = now - stamp
            hint = " (stamps on another clock: set use_sim_time:=true)" if age > 1e6 else ""
            if self._active:
                self.get_logger().warning(f"state is {age:.3f} s old{hint}: not commanding until it is fresh")
                self._active = False
                self._set_mode(IDLE, "state stale")
            else:
                self.get_logger().warning(f"state is {age:.3f} s old{hint}: not commanding",
                                          throttle_duration_sec=5.0)
            return
        if self._t_last is not None and now < self._t_last:
            self.get_logger().warning("the clock went backwards (simulator restarted?): holding")
            self._active = False
        if not self._active:
            self._start_hold(q, v, "" if self._t_last is None else "re-initialized on the measured state")
            dt = self._period
        else:
            dt = now - self._t_last
            if dt <= 0.0:
                return
            dt = min(dt, 4.0 * self._period)
            jump = float(np.linalg.norm(self._ctrl.state.q_d[:3] - q[:3]))
            if jump > self._max_state_jump:
                self.get_logger().warning(f"the vehicle is {jump:.3f} m from the controller's reference "
                                          f"(reset or disturbance?): holding where it is")
                self._start_hold(q, v, f"state jump of {jump:.3f} m")
        self._t_last = now
        row = self._current_reference_row(now)
        u, worst = self._ctrl.step(q, v, row, dt)
        if worst >= 0:
            self._saturated += 1
        self._pub_command.publish(C.actuator_command_msg(u, self._names))

        # Tracking error at the measurement's instant: p^d(stamp) - p(q).
        desired = self._current_reference_row(stamp)[:3]
        tip = self._ctrl.measure_task(self._data, q)[:3]
        error = desired - tip
        self._error = float(np.linalg.norm(error))
        self._max_error = max(self._max_error, self._error)
        self._pub_error.publish(C.vector3_stamped_msg(error, stamp))
        if self._mode == EXECUTING and now - self._origin > self._reference.t[-1]:
            self.get_logger().info(f"reference finished; max tracking error {self._max_error * 1000:.2f} mm")
            self._set_mode(FINISHED, "")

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
                    f"a /clock slower than the rate: simulator clock_rate)", throttle_duration_sec=10.0)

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
            saturated_steps=self._saturated, last_rejection=self._last_rejection,
        )
        level = "warn" if mode == REJECTED or (mode == IDLE and reason) else "ok"
        try:
            self._pub_status.publish(C.diagnostic_status("controller", mode, values, level,
                                                         hardware_id=self._loop.scenario.name))
        except Exception:  # noqa: BLE001 - the context may be shutting down
            pass

    def close(self) -> None:
        pass


def main(args=None):
    raise SystemExit(run(ControllerNode, args))


if __name__ == "__main__":
    main()
