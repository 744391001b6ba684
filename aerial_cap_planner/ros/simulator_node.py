"""simulator_node: the plant of the core integrated at 1 kHz, paced against the wall clock.

Node `simulator`. A dedicated thread integrates `core.plant.Plant` (the scenario's true model, saturating
inputs) with the latest actuator command held, on an absolute wall-clock schedule scaled by
`real_time_factor`; it stamps and publishes everything with the simulated time, so the rest of the system
runs on `use_sim_time`. The executor thread only receives commands and serves `~/reset`; they meet under a
lock.

Publishes
    /clock              rosgraph_msgs/Clock           every 1/clock_rate of simulated time
    odom                nav_msgs/Odometry             publish_rate; pose of base_link in world, body twist
    joint_states        sensor_msgs/JointState        publish_rate; arm joints, effort = applied torque
    end_effector_pose   geometry_msgs/PoseStamped     publish_rate; tip frame in world
    robot_description   std_msgs/String               once, transient local (the URDF)
    scene_markers       visualization_msgs/MarkerArray once, transient local
    simulator_status    diagnostic_msgs/DiagnosticStatus  1 Hz: real-time factor, command counters, fail-safe
Subscribes
    actuator_commands   std_msgs/Float64MultiArray    rotor thrusts then joint torques (conversions.py)
Service
    ~/reset             std_srvs/Trigger              back to the scenario's initial state

Commands: a command with the wrong length, a foreign layout label or NaN/inf is rejected (throttled warning,
counter), the previous one stays in force. A command outside the input bounds is applied saturated by the
plant and counted (throttled warning). A command is held for at most `command_timeout` s of simulated time;
without a fresh one (and before the first one, and for `command_timeout` after a reset) the fail-safe acts:
`failsafe: hold` runs the core TaskController on the nominal model holding the tip (position and pointing)
where it was when the fail-safe engaged; `failsafe: hover` applies the hover inputs of that configuration
(which does not stop a moving robot). Each engagement and each recovery is logged once.
"""
from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
from aerial_cap_planner.core.simulation.plant import INTEGRATORS, Plant
from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.simulation.simulator import SimulationConfig
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.node_runtime import (
    LATCHED,
    QUEUED,
    STREAM,
    NodeConfigError,
    declare,
    declare_scenario,
    load_scenario_parameters,
    run,
)

FAILSAFES = ("hold", "hover")
MAX_LAG = 0.05          # s of wall time the schedule may fall behind before the backlog is dropped
MAX_BATCH = 20          # steps integrated without looking at the clock again


class SimulatorNode(Node):
    """The plant (dynamics (1)) as a node: integrates actuator commands, publishes the state and the /clock."""

    NODE_NAME = "simulator"

    def __init__(self, **kwargs):
        """kwargs go to rclpy.node.Node (context, parameter_overrides, ...), for in-process use."""
        super().__init__(self.NODE_NAME, **kwargs)
        declare_scenario(self)
        rate = declare(self, "rate", 1000.0, "integration rate [Hz] (plant step 1/rate of simulated time)")
        rtf = declare(self, "real_time_factor", 1.0, "simulated seconds per wall-clock second (> 0)", read_only=False)
        publish_rate = declare(self, "publish_rate", 250.0, "odom, joint_states, end_effector_pose rate [Hz, sim]")
        clock_rate = declare(self, "clock_rate", 250.0,
                             "/clock rate [Hz, simulated time]; at least the rate of any timer on use_sim_time")
        self._timeout = declare(self, "command_timeout", 0.1, "a command is held this long [s, sim], then fail-safe")
        failsafe = declare(self, "failsafe", "hold", "stale-command behaviour: hold (tip pose) or hover")
        integrator = declare(self, "integrator", "euler", "plant integrator: euler or rk4")
        mass_scale = declare(self, "mass_scale", 1.0, "plant model error: every body's mass x this")
        inertia_scale = declare(self, "inertia_scale", 1.0, "plant model error: vehicle rotational inertia x this")
        com_offset = declare(self, "com_offset", [0.0, 0.0, 0.0], "plant model error: vehicle CoM offset [m]")
        disturbance = declare(self, "disturbance", [0.0] * 6, "constant world wrench on the vehicle [N, N m]")
        status_period = declare(self, "status_period", 1.0, "simulator_status period [s, wall]")
        self._rtf_log_period = declare(self, "rtf_log_period", 10.0,
                                       "log the achieved real-time factor every [s, wall]")

        if not rate > 0 or not rtf > 0 or not self._timeout > 0 or not status_period > 0:
            raise NodeConfigError("rate, real_time_factor, command_timeout and status_period must be > 0")
        if not 0 < publish_rate <= rate or not 0 < clock_rate <= rate:
            raise NodeConfigError("publish_rate and clock_rate must be in (0, rate]")
        if failsafe not in FAILSAFES:
            raise NodeConfigError(f"failsafe must be one of {FAILSAFES}, got {failsafe!r}")
        if integrator not in INTEGRATORS:
            raise NodeConfigError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if len(com_offset) != 3 or len(disturbance) != 6:
            raise NodeConfigError("com_offset has 3 components, disturbance 6")

        scenario = load_scenario_parameters(self)
        error = ModelError(float(mass_scale), float(inertia_scale), tuple(float(x) for x in com_offset))
        config = SimulationConfig(dt=1.0 / rate, integrator=integrator,
                                  disturbance=tuple(float(x) for x in disturbance))
        self._loop = ClosedLoop.build(scenario, plant_error=error, config=config)
        try:
            self._start = self._loop.start_state()
        except StartStateError as exc:
            raise NodeConfigError(str(exc)) from exc
        robot = self._loop.plant
        self._robot = robot
        self._plant = Plant(robot, config.disturbance, integrator)
        self._failsafe_controller = self._loop.controller      # nominal model: the robot's own fail-safe
        self._data = robot.create_data()
        self._names = C.input_names(robot)
        self._failsafe_mode = failsafe
        self._dt = 1.0 / rate
        self._publish_every = max(1, int(round(rate / publish_rate)))
        self._clock_every = max(1, int(round(rate / clock_rate)))

        # State owned by the integration thread; the fields below the lock are shared with callbacks.
        self._q = self._start.q.copy()
        self._v = self._start.v.copy()
        self._u_applied = np.zeros(robot.nu)
        self._k = 0                    # steps since start (simulated time = k dt, never reset)
        self._failsafe_active = False
        self._failsafe_u = None
        self._failsafe_reference = None
        self._lock = threading.Lock()
        self._t = 0.0
        self._command = None           # latest valid u
        self._command_time = -np.inf   # simulated time of its receipt
        self._ignore_until = 0.0       # commands are ignored (fail-safe) until then: after a reset
        self._reset_request = None     # threading.Event of a pending ~/reset
        self._rtf = float(rtf)
        self._rebase = True
        self._counters = dict(commands_received=0, commands_rejected=0, commands_saturated=0,
                              failsafe_engagements=0, resets=0, steps_dropped=0)
        self._last_rejection = ""
        self._last_saturation = ""
        self._state_problem = ""
        self._achieved_rtf = float("nan")
        self._overall_rtf = float("nan")

        self._pub_clock = self.create_publisher(Clock, "/clock", STREAM)
        self._pub_odom = self.create_publisher(Odometry, "odom", STREAM)
        self._pub_joints = self.create_publisher(JointState, "joint_states", STREAM)
        self._pub_tip = self.create_publisher(PoseStamped, "end_effector_pose", STREAM)
        self._pub_status = self.create_publisher(DiagnosticStatus, "simulator_status", STREAM)
        self._pub_description = self.create_publisher(String, "robot_description", LATCHED)
        self._pub_markers = self.create_publisher(MarkerArray, "scene_markers", LATCHED)
        self._pub_description.publish(C.robot_description_msg(robot.urdf))
        self._pub_markers.publish(C.scene_markers(scenario))
        self.create_subscription(Float64MultiArray, "actuator_commands", self._on_command, QUEUED)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(status_period, self._publish_status)
        self.add_on_set_parameters_callback(self._on_parameters)

        self.get_logger().info(
            f"scenario {scenario.name!r}: integrating at {rate:g} Hz ({integrator}), real-time factor {rtf:g}, "
            f"state at {rate / self._publish_every:g} Hz, /clock at {rate / self._clock_every:g} Hz; "
            f"inputs [{C.actuator_label(self._names)}]; fail-safe {failsafe!r} until the first command")
        self._stop = threading.Event()
        self._publish_state(0.0)
        self._pub_clock.publish(C.clock_msg(0.0))
        self._thread = threading.Thread(target=self._run, name="simulator-integration", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------------------------ callbacks
    def _on_parameters(self, params):
        for p in params:
            if p.name == "real_time_factor":
                if not isinstance(p.value, (int, float)) or not p.value > 0:
                    return SetParametersResult(successful=False, reason="real_time_factor must be > 0")
        for p in params:
            if p.name == "real_time_factor":
                with self._lock:
                    self._rtf = float(p.value)
                    self._rebase = True
                self.get_logger().info(f"real-time factor set to {p.value:g}")
        return SetParametersResult(successful=True)

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            u = C.actuator_command_from_msg(msg, self._names)
        except ValueError as exc:
            with self._lock:
                self._counters["commands_rejected"] += 1
                self._last_rejection = str(exc)
                count = self._counters["commands_rejected"]
            self.get_logger().warning(f"actuator command rejected ({count} so far), previous one kept: {exc}",
                                      throttle_duration_sec=1.0)
            return
        robot = self._robot
        excess = np.maximum(robot.u_min - u, u - robot.u_max)
        worst = int(np.argmax(excess))
        with self._lock:
            self._command = u
            self._command_time = self._t
            self._counters["commands_received"] += 1
            if excess[worst] > 1e-9:
                self._counters["commands_saturated"] += 1
                count = self._counters["commands_saturated"]
                self._last_saturation = (f"{self._names[worst]} = {u[worst]:.3f} outside "
                                         f"[{robot.u_min[worst]:g}, {robot.u_max[worst]:g}]")
            else:
                count = 0
        if count:
            self.get_logger().warning(f"actuator command outside the input bounds, saturated by the plant "
                                      f"({count} so far): {self._last_saturation}", throttle_duration_sec=1.0)

    def _on_reset(self, request, response):
        done = threading.Event()
        with self._lock:
            self._reset_request = done
        if not done.wait(timeout=5.0):
            response.success = False
            response.message = "the integration thread did not reset within 5 s (wall)"
            return response
        with self._lock:
            t = self._t
        response.success = True
        response.message = (f"reset to the initial state of {self._loop.scenario.name!r} at t = {t:.3f} s; "
                            f"commands ignored for {self._timeout:g} s")
        self.get_logger().info(response.message)
        return response

    def _publish_status(self) -> None:
        with self._lock:
            values = dict(sim_time=self._t, real_time_factor=self._achieved_rtf,
                          real_time_factor_overall=self._overall_rtf, real_time_factor_target=self._rtf,
                          **self._counters, failsafe=self._failsafe_mode if self._failsafe_active else "inactive",
                          last_rejection=self._last_rejection, last_saturation=self._last_saturation,
                          state_problem=self._state_problem or "none")
        message = "failsafe" if self._failsafe_active else "running"
        slow = values["real_time_factor"] < 0.95 * values["real_time_factor_target"]
        level = "warn" if self._failsafe_active or slow or self._state_problem else "ok"
        try:
            self._pub_status.publish(C.diagnostic_status("simulator", message, values, level,
                                                         hardware_id=self._loop.scenario.name))
        except Exception:  # noqa: BLE001 - the context may be shutting down
            pass

    # ------------------------------------------------------------------------------------ integration thread
    def _run(self) -> None:
        try:
            self._integrate()
        except Exception as exc:  # noqa: BLE001
            if rclpy.ok(context=self.context) and not self._stop.is_set():
                self.get_logger().fatal(f"integration thread stopped: {exc!r}")
                raise

    def _integrate(self) -> None:
        dt = self._dt
        wall_base = time.perf_counter()
        step_base = 0
        rtf = self._rtf
        log_wall, log_k = wall_base, 0
        window_wall, window_k = wall_base, 0
        start_wall = wall_base
        while not self._stop.is_set():
            if self._rebase:
                with self._lock:
                    rtf, self._rebase = self._rtf, False
                wall_base, step_base = time.perf_counter(), self._k
            now = time.perf_counter()
            behind = step_base + int((now - wall_base) * rtf / dt) - self._k
            if behind <= 0:
                wake = wall_base + (self._k + 1 - step_base) * dt / rtf
                time.sleep(max(0.0, wake - now))
                continue
            if behind * dt / rtf > MAX_LAG:
                # Cannot keep up (CPU starved): drop the backlog rather than run fast afterwards.
                with self._lock:
                    self._counters["steps_dropped"] += behind - 1
                self.get_logger().warning(f"integration {behind * dt / rtf * 1000:.0f} ms behind the wall clock at "
                                          f"t = {self._k * dt:.3f} s: {behind - 1} steps dropped (CPU starved?)",
                                          throttle_duration_sec=1.0)
                wall_base, step_base = now, self._k - 1
                behind = 1
            for _ in range(min(behind, MAX_BATCH)):
                self._step()
            if now - window_wall >= 1.0:
                achieved = (self._k - window_k) * dt / (now - window_wall)
                overall = self._k * dt / (now - start_wall)
                with self._lock:
                    self._achieved_rtf, self._overall_rtf = achieved, overall
                window_wall, window_k = now, self._k
            if now - log_wall >= self._rtf_log_period:
                achieved = (self._k - log_k) * dt / (now - log_wall)
                self.get_logger().info(f"real-time factor {achieved:.4f} over the last {now - log_wall:.1f} s "
                                       f"(target {rtf:g}; {self._k * dt:.1f} s simulated; "
                                       f"{self._counters['steps_dropped']} steps dropped)")
                log_wall, log_k = now, self._k

    def _step(self) -> None:
        with self._lock:
            reset, self._reset_request = self._reset_request, None
            command, command_time = self._command, self._command_time
            t = self._t
            if reset is not None:
                self._command = command = None
                self._ignore_until = t + self._timeout
                self._counters["resets"] += 1
            ignore_until = self._ignore_until
        if reset is not None:
            self._q, self._v = self._start.q.copy(), self._start.v.copy()
            self._failsafe_active = False
            reset.set()
        stale = command is None or t - command_time > self._timeout or t < ignore_until
        if stale:
            if not self._failsafe_active:
                self._engage_failsafe(t, command is None)
            u = self._failsafe_input()
        else:
            if self._failsafe_active:
                self._failsafe_active = False
                self.get_logger().info(f"actuator commands resumed at t = {t:.3f} s: fail-safe released")
            u = command
        self._q, self._v, _, self._u_applied = self._plant.step(self._q, self._v, u, self._dt)
        self._k += 1
        t = self._k * self._dt
        with self._lock:
            self._t = t
        if self._k % self._publish_every == 0:
            self._publish_state(t)
        if self._k % self._clock_every == 0:
            self._pub_clock.publish(C.clock_msg(t))

    def _engage_failsafe(self, t: float, never: bool) -> None:
        q, v = self._q, self._v
        self._failsafe_active = True
        with self._lock:
            self._counters["failsafe_engagements"] += 1
        if self._failsafe_mode == "hold":
            ctrl = self._failsafe_controller
            ctrl.reset(q, v)
            y = ctrl.measure_task(self._data, q)
            self._failsafe_reference = np.concatenate([y, np.zeros_like(y), np.zeros_like(y)])
        else:
            self._failsafe_u = self._robot.hover_inputs(self._data, q)
        why = ("no actuator command yet" if never else
               f"no actuator command for {self._timeout:g} s")
        tip = self._robot.end_effector(self._data, q).position
        self.get_logger().warning(f"{why} at t = {t:.3f} s: fail-safe {self._failsafe_mode!r} engaged "
                                  f"(tip at {np.round(tip, 4).tolist()})")

    def _failsafe_input(self) -> np.ndarray:
        if self._failsafe_mode == "hold":
            u, _ = self._failsafe_controller.step(self._q, self._v, self._failsafe_reference, self._dt)
            return u
        return self._failsafe_u

    def _publish_state(self, t: float) -> None:
        q, v, robot = self._q, self._v, self._robot
        self._pub_odom.publish(C.odometry_msg(q, v, t))
        self._pub_joints.publish(C.joint_state_msg(robot.arm_joint_names, q[7:], v[6:],
                                                   self._u_applied[robot.n_rotors:], t))
        tip = robot.end_effector(self._data, q)
        self._pub_tip.publish(C.pose_stamped_msg(tip.position, tip.rotation, t))
        problem = self._plant.bounds_violation(q, v, t)
        pair = self._loop.checker.first_collision(q)
        text = str(problem) if problem else (f"collision at t={t:.3f} s: {pair[0]} touches {pair[1]}" if pair else "")
        if text and text.split(" at t=")[0] != self._state_problem.split(" at t=")[0]:
            self.get_logger().warning(f"state: {text}", throttle_duration_sec=1.0)
        with self._lock:
            self._state_problem = text

    # ------------------------------------------------------------------------------------ shutdown
    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)


def main(args=None):
    raise SystemExit(run(SimulatorNode, args))


if __name__ == "__main__":
    main()
