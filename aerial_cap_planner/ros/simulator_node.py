"""simulator_node: the plant of the core integrated at 1 kHz, on the wall clock or in lockstep with the controller.

Node `simulator`. A dedicated thread integrates the plant (`engine: native`: `core.simulation.plant.Plant`, the
scenario's true model; `engine: mujoco`: the URDF and the scene in MuJoCo with contact; both saturate the inputs;
simulator_engine.py, with the wind and the sensing errors of `core.physics.disturbances`) and stamps and publishes
everything with the simulated time, so the rest of the system runs on `use_sim_time`. Wall clock (`lockstep:
false`): an absolute wall-clock schedule scaled by `real_time_factor`, the latest actuator command held. Lockstep
(`lockstep: true`, as PX4 SITL / Gazebo): each control period (the robot's `controller.rate`) is integrated only
once the command stamped with the period's state has arrived on `actuator_commands_stamped`, u held over its plant
steps as in the planner's closed loop; paced to the wall clock, or as fast as possible with `real_time_factor: 0`;
never a step dropped. The executor thread only receives commands and serves `~/reset`; they meet under a lock.

Publishes
    /clock              rosgraph_msgs/Clock           every 1/clock_rate of simulated time
    odom                nav_msgs/Odometry             publish_rate; pose of base_link in world, body twist (measured)
    joint_states        sensor_msgs/JointState        publish_rate; arm joints, effort = applied torque (measured)
    end_effector_pose   geometry_msgs/PoseStamped     publish_rate; tip frame in world (true)
    tip_contact_wrench  geometry_msgs/WrenchStamped   publish_rate, engine mujoco: the surface's wrench on the tip
    robot_description   std_msgs/String               once, transient local (the URDF)
    scene_markers       visualization_msgs/MarkerArray once, transient local
    simulator_status    diagnostic_msgs/DiagnosticStatus  1 Hz: real-time factor, command counters, fail-safe
Subscribes
    actuator_commands   std_msgs/Float64MultiArray    rotor thrusts then joint torques (conversions.py); wall clock
    actuator_commands_stamped  sensor_msgs/JointState  the same, stamped with the state used; lockstep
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
from dataclasses import dataclass

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.simulation.simulator import SimulationConfig
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.parameters import SIMULATOR, SIMULATOR_RUN_TIME
from aerial_cap_planner.ros.scene_server import SceneMirror
from aerial_cap_planner.ros.simulator_engine import EngineError, SimulationEngine
from aerial_cap_planner.ros.node_runtime import (
    LATCHED,
    QUEUED,
    STREAM,
    NodeConfigError,
    declare_parameters,
    declare_scenario,
    load_scenario_parameters,
    run,
)

MAX_LAG = 0.05          # s of wall time the schedule may fall behind before the backlog is dropped
MAX_BATCH = 20          # steps integrated without looking at the clock again


@dataclass(frozen=True)
class SimulatorSettings:
    """The node's parameters, as declared."""
    rate: float
    real_time_factor: float
    publish_rate: float
    clock_rate: float
    command_timeout: float
    failsafe: str
    integrator: str
    model_error: ModelError
    disturbance: tuple[float, ...]
    status_period: float
    rtf_log_period: float
    lockstep: bool
    lockstep_timeout: float
    engine: str
    contact_friction: float
    disturbances: DisturbanceConfig


class SimulatorNode(Node):
    """The plant (dynamics (1)) as a node: integrates actuator commands, publishes the state and the /clock."""

    NODE_NAME = "simulator"

    def __init__(self, **kwargs):
        """kwargs go to rclpy.node.Node (context, parameter_overrides, ...), for in-process use."""
        super().__init__(self.NODE_NAME, **kwargs)
        settings = self._declare_parameters()
        scenario = load_scenario_parameters(self)
        self._build_plant(scenario, settings)
        self._init_state(settings)
        self._create_interfaces(scenario, settings)
        mode = (f"lockstep with the controller every {self._control_every * self._dt * 1000:g} ms "
                f"(timeout {settings.lockstep_timeout:g} s wall)" if settings.lockstep else "on the wall clock")
        self.get_logger().info(
            f"scenario {scenario.name!r}: {settings.engine} engine at {settings.rate:g} Hz ({settings.integrator}) "
            f"{mode}, "
            f"real-time factor {settings.real_time_factor:g}, state at {settings.rate / self._publish_every:g} Hz, "
            f"/clock at {settings.rate / self._clock_every:g} Hz; inputs [{C.actuator_label(self._names)}]; "
            f"fail-safe {settings.failsafe!r} until the first command")
        self._start_worker()

    def _declare_parameters(self) -> SimulatorSettings:
        declare_scenario(self)
        p = declare_parameters(self, SIMULATOR)
        rtf = declare_parameters(self, SIMULATOR_RUN_TIME, read_only=False)["real_time_factor"]
        if not (rtf > 0 or (p["lockstep"] and rtf == 0)):
            raise NodeConfigError("real_time_factor must be > 0 (0, as fast as possible, only with lockstep)")
        if not p["publish_rate"] <= p["rate"] or not p["clock_rate"] <= p["rate"]:
            raise NodeConfigError("publish_rate and clock_rate must be in [0, rate] (0: the controller's rate)")
        return SimulatorSettings(
            rate=p["rate"], real_time_factor=rtf, publish_rate=p["publish_rate"], clock_rate=p["clock_rate"],
            command_timeout=p["command_timeout"], failsafe=p["failsafe"], integrator=p["integrator"],
            model_error=ModelError(p["mass_scale"], p["inertia_scale"], p["com_offset"]),
            disturbance=p["disturbance"], status_period=p["status_period"], rtf_log_period=p["rtf_log_period"],
            lockstep=p["lockstep"], lockstep_timeout=p["lockstep_timeout"], engine=p["engine"],
            contact_friction=p["contact_friction"],
            disturbances=DisturbanceConfig(**{k: p[k] for k in DisturbanceConfig.__dataclass_fields__}))

    def _build_plant(self, scenario, settings: SimulatorSettings) -> None:
        config = SimulationConfig(dt=1.0 / settings.rate, integrator=settings.integrator,
                                  disturbance=settings.disturbance)
        try:
            self._loop = ClosedLoop.build(scenario, plant_error=settings.model_error, config=config)
            self._start = self._loop.start_state()
        except (StartStateError, ValueError) as exc:
            raise NodeConfigError(str(exc)) from exc
        robot = self._loop.plant_model
        self._robot = robot
        try:
            self._engine = SimulationEngine.build(settings.engine, scenario, robot, config.disturbance,
                                                  settings.integrator, settings.model_error, settings.disturbances,
                                                  config.dt, settings.contact_friction)
        except (EngineError, ValueError) as exc:
            raise NodeConfigError(str(exc)) from exc
        self._plant = self._engine.plant
        self._failsafe_controller = self._loop.controller      # nominal model: the robot's own fail-safe
        self._data = robot.create_data()
        self._names = C.input_names(robot)
        self._dt = config.dt
        self._control_every = self._loop.simulator.control_every    # plant steps per control period
        control_rate = 1.0 / self._loop.simulator.control_period
        self._publish_every = max(1, int(round(settings.rate / (settings.publish_rate or control_rate))))
        self._clock_every = max(1, int(round(settings.rate / (settings.clock_rate or control_rate))))
        if settings.lockstep and (self._publish_every != self._control_every
                                  or self._control_every % self._clock_every):
            raise NodeConfigError(f"lockstep needs the state published at the controller's rate {control_rate:g} Hz "
                                  f"(publish_rate) and /clock at a multiple of it (clock_rate)")

    def _init_state(self, settings: SimulatorSettings) -> None:
        robot = self._robot
        self._failsafe_mode = settings.failsafe
        self._timeout = settings.command_timeout
        self._rtf_log_period = settings.rtf_log_period
        self._lockstep = settings.lockstep
        self._lockstep_timeout = settings.lockstep_timeout
        # State owned by the integration thread; the fields below the lock are shared with callbacks.
        self._q = self._start.q.copy()
        self._v = self._start.v.copy()
        self._u_applied = np.zeros(robot.nu)
        self._k = 0                    # steps since start (simulated time = k dt, never reset)
        self._failsafe_active = False
        self._failsafe_since = float("nan")      # simulated time of the last engagement
        self._failsafe_u = None
        self._failsafe_reference = None
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)     # lockstep: the awaited command arrived
        self._t = 0.0
        self._command = None           # latest valid u
        self._command_time = -np.inf   # simulated time of its receipt
        self._awaited = None           # lockstep: stamp [ns] of the state whose command is awaited
        self._awaited_command = None   # lockstep: the command stamped `_awaited`
        self._ignore_until = 0.0       # commands are ignored (fail-safe) until then: after a reset
        self._reset_request = None     # threading.Event of a pending ~/reset
        self._rtf = float(settings.real_time_factor)
        self._rebase = True
        self._counters = dict(commands_received=0, commands_rejected=0, commands_stale=0, commands_saturated=0,
                              failsafe_engagements=0, lockstep_timeouts=0, resets=0, steps_dropped=0)
        self._last_rejection = ""
        self._last_saturation = ""
        self._state_problem = ""
        self._achieved_rtf = float("nan")
        self._overall_rtf = float("nan")
        self._gaps = dict(step=0.0, command=0.0)     # max wall gaps [s] since the last status
        self._last_command_wall = None

    def _on_scene(self, snapshot) -> None:
        note = self._engine.use_scene(snapshot.obstacles, snapshot.version)
        if note:
            self.get_logger().info(note)

    def _create_interfaces(self, scenario, settings: SimulatorSettings) -> None:
        self._pub_clock = self.create_publisher(Clock, "/clock", STREAM)
        self._pub_odom = self.create_publisher(Odometry, "odom", STREAM)
        self._pub_joints = self.create_publisher(JointState, "joint_states", STREAM)
        self._pub_tip = self.create_publisher(PoseStamped, "end_effector_pose", STREAM)
        self._pub_status = self.create_publisher(DiagnosticStatus, "simulator_status", STREAM)
        self._pub_description = self.create_publisher(String, "robot_description", LATCHED)
        self._pub_markers = self.create_publisher(MarkerArray, "scene_markers", LATCHED)
        self._pub_wrench = (self.create_publisher(WrenchStamped, "tip_contact_wrench", STREAM)
                            if settings.engine == "mujoco" else None)
        self._pub_description.publish(C.robot_description_msg(self._robot.urdf))
        self._pub_markers.publish(C.scene_markers(scenario))
        # The planner's live scene: the native collision check uses it, the MuJoCo plant is compiled with it.
        self._scene = SceneMirror(self, loop=self._loop, markers=self._pub_markers, on_scene=self._on_scene)
        # Lockstep matches commands to states by stamp: only the stamped topic can advance it.
        if settings.lockstep:
            self.create_subscription(JointState, "actuator_commands_stamped", self._on_stamped_command, QUEUED)
        else:
            self.create_subscription(Float64MultiArray, "actuator_commands", self._on_command, QUEUED)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(settings.status_period, self._publish_status)
        self.add_on_set_parameters_callback(self._on_parameters)

    def _start_worker(self) -> None:
        self._stop = threading.Event()
        if self._lockstep:
            self._expect_command(0.0)
        self._publish_state(0.0)
        self._pub_clock.publish(C.clock_msg(0.0))
        self._publish_observed(0.0)
        target = self._run_lockstep if self._lockstep else self._run
        self._thread = threading.Thread(target=target, name="simulator-integration", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------------------------ callbacks
    def _on_parameters(self, params):
        for p in params:
            if p.name == "real_time_factor":
                if (isinstance(p.value, bool) or not isinstance(p.value, (int, float))
                        or not (p.value > 0 or (self._lockstep and p.value == 0))):
                    return SetParametersResult(successful=False, reason="real_time_factor must be > 0 (or 0 with "
                                                                        "lockstep: as fast as possible)")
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
            self._reject_command(str(exc))
            return
        self._accept_command(u)

    def _on_stamped_command(self, msg: JointState) -> None:
        """Lockstep: the command for the state stamped `_awaited`; an older stamp is stale (rejected, counted),
        a newer one cannot come from a state the simulator published (rejected)."""
        try:
            u, stamp = C.actuator_command_from_stamped_msg(msg, self._names)
        except ValueError as exc:
            self._reject_command(str(exc))
            return
        with self._lock:
            awaited = self._awaited
        if awaited is None or stamp != awaited:
            stale = awaited is None or stamp < awaited
            what = "stale" if stale else "ahead of the simulation"
            self._reject_command(f"stamp {stamp * 1e-9:.6f} s {what} (awaiting the command for "
                                 f"{(awaited or 0) * 1e-9:.6f} s)", stale=stale)
            return
        self._accept_command(u, stamp)

    def _reject_command(self, reason: str, stale: bool = False) -> None:
        with self._lock:
            self._counters["commands_stale" if stale else "commands_rejected"] += 1
            self._last_rejection = reason
            count = self._counters["commands_stale"] + self._counters["commands_rejected"]
        kept = "the period's fail-safe or held command stays" if self._lockstep else "previous one kept"
        self.get_logger().warning(f"actuator command rejected ({count} so far), {kept}: {reason}",
                                  throttle_duration_sec=1.0)

    def _accept_command(self, u: np.ndarray, stamp: int | None = None) -> None:
        robot = self._robot
        excess = np.maximum(robot.u_min - u, u - robot.u_max)
        worst = int(np.argmax(excess))
        wall = time.perf_counter()
        with self._lock:
            if self._last_command_wall is not None:
                self._gaps["command"] = max(self._gaps["command"], wall - self._last_command_wall)
            self._last_command_wall = wall
            self._command = u
            self._command_time = self._t
            self._counters["commands_received"] += 1
            if stamp is not None:
                self._awaited_command = u
                self._arrived.notify_all()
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
            # Lockstep: the integration thread may be awaiting a command that this executor, blocked here, would
            # deliver; woken, it takes the reset at once (commands are ignored after a reset anyway).
            self._arrived.notify_all()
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
                          failsafe_since=self._failsafe_since,
                          last_rejection=self._last_rejection, last_saturation=self._last_saturation,
                          state_problem=self._state_problem or "none", lockstep=str(self._lockstep).lower(),
                          max_step_gap_ms=1000.0 * self._gaps["step"],
                          max_command_gap_ms=1000.0 * self._gaps["command"], scene_version=self._scene.version,
                          **self._engine.status_values())
            self._gaps = dict(step=0.0, command=0.0)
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

    def _run_lockstep(self) -> None:
        try:
            self._integrate_lockstep()
        except Exception as exc:  # noqa: BLE001
            if rclpy.ok(context=self.context) and not self._stop.is_set():
                self.get_logger().fatal(f"integration thread stopped: {exc!r}")
                raise

    def _integrate(self) -> None:
        """Wall-clock mode: steps on an absolute schedule, the latest command held; a backlog beyond MAX_LAG
        is dropped (counted)."""
        dt = self._dt
        wall_base = time.perf_counter()
        step_base = 0
        rtf = self._rtf
        meter = _RateMeter(wall_base, self._rtf_log_period)
        last_wall = wall_base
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
            self._note_step_gap(now - last_wall)
            last_wall = now
            for _ in range(min(behind, MAX_BATCH)):
                self._take_reset()
                self._step(self._select_input(self._t))
            self._measure_rate(meter, now, rtf)

    def _integrate_lockstep(self) -> None:
        """Lockstep: at each control period's start the state stamped t_k is out; the period is integrated
        with the command stamped t_k once it has arrived (never dropping a step), or with the fail-safe after
        `lockstep_timeout`. Paced to the wall clock at real_time_factor (0: as fast as possible); while the
        fail-safe acts the period's wait is its wall-clock slot (at real-time factor 1 when 0), so that a
        restarted controller finds the loop serving and is taken back as soon as it answers in time. A ~/reset
        requested while a command is awaited is taken at once: the period then starts from the initial state."""
        dt, n = self._dt, self._control_every
        wall_base, step_base = time.perf_counter(), 0
        meter = _RateMeter(wall_base, self._rtf_log_period)
        last_wall = wall_base
        while not self._stop.is_set():
            with self._lock:
                if self._rebase:
                    self._rebase = False
                    wall_base, step_base = time.perf_counter(), self._k
                rtf = self._rtf
            slot = n * dt / (rtf or 1.0)
            wait = slot if self._failsafe_active else self._lockstep_timeout
            u = self._await_command(wait)
            if self._stop.is_set():
                break
            t = self._t
            if self._take_reset():
                u = None        # the period starts from the initial state; commands ignored for a while
            elif u is None and not self._failsafe_active and self._counters["commands_received"]:
                with self._lock:
                    self._counters["lockstep_timeouts"] += 1
                self.get_logger().error(f"lockstep: no command for the state at t = {t:.3f} s within "
                                        f"{self._lockstep_timeout:g} s (wall): controller gone?")
            ignored = t < self._ignore_until
            for _ in range(n):
                self._step(self._lockstep_input(None if ignored else u, t))
            now = time.perf_counter()
            self._note_step_gap(now - last_wall)
            last_wall = now
            if rtf > 0:
                wake = wall_base + (self._k - step_base) * dt / rtf
                if wake - now < -MAX_LAG:      # behind: never drop a step, and do not sprint afterwards
                    wall_base, step_base = now, self._k
                else:
                    time.sleep(max(0.0, wake - now))
            self._measure_rate(meter, now, rtf)

    def _await_command(self, timeout: float) -> np.ndarray | None:
        """Lockstep: the command stamped with the state just published (at t = k dt), or None after timeout or
        when a reset is pending."""
        deadline = time.perf_counter() + timeout
        with self._lock:
            while self._awaited_command is None and self._reset_request is None and not self._stop.is_set():
                left = deadline - time.perf_counter()
                if left <= 0 or not self._arrived.wait(min(left, 0.1)):
                    if time.perf_counter() >= deadline:
                        break
            return self._awaited_command

    def _expect_command(self, t: float) -> None:
        """Lockstep: from now on the command stamped t is awaited (set before the state of t goes out, so
        that no answer can come first)."""
        with self._lock:
            self._awaited, self._awaited_command = C.stamp_nanoseconds(C.time_msg(t)), None

    def _lockstep_input(self, command: np.ndarray | None, t: float) -> np.ndarray:
        if command is None:
            if not self._failsafe_active:
                self._engage_failsafe(t, self._counters["commands_received"] == 0)
            return self._failsafe_input()
        if self._failsafe_active:
            self._failsafe_active = False
            self.get_logger().info(f"actuator commands resumed at t = {t:.3f} s: fail-safe released")
        return command

    def _take_reset(self) -> bool:
        """Carry out a pending ~/reset: the initial state, commands ignored for command_timeout."""
        with self._lock:
            reset, self._reset_request = self._reset_request, None
            if reset is None:
                return False
            self._command = None
            self._ignore_until = self._t + self._timeout
            self._counters["resets"] += 1
        self._q, self._v = self._start.q.copy(), self._start.v.copy()
        self._engine.reset()
        self._failsafe_active = False
        reset.set()
        return True

    def _select_input(self, t: float) -> np.ndarray:
        """Wall-clock mode: the latest command while fresh, otherwise the fail-safe."""
        with self._lock:
            command, command_time, ignore_until = self._command, self._command_time, self._ignore_until
        if command is None or t - command_time > self._timeout or t < ignore_until:
            if not self._failsafe_active:
                self._engage_failsafe(t, command is None)
            return self._failsafe_input()
        if self._failsafe_active:
            self._failsafe_active = False
            self.get_logger().info(f"actuator commands resumed at t = {t:.3f} s: fail-safe released")
        return command

    def _step(self, u: np.ndarray) -> None:
        """One plant step with input u, then the state and /clock when due."""
        self._q, self._v, self._u_applied = self._engine.step(self._q, self._v, u, self._k * self._dt)
        self._k += 1
        t = self._k * self._dt
        with self._lock:
            self._t = t
        if self._lockstep and self._k % self._control_every == 0:
            # A reset takes effect on the state of the period's start: the command awaited is computed on it.
            self._take_reset()
            self._expect_command(t)
        state_due = self._k % self._publish_every == 0
        if state_due:
            self._publish_state(t)
        if self._k % self._clock_every == 0:
            self._pub_clock.publish(C.clock_msg(t))
        if state_due:
            # After the /clock: in lockstep the controller has what it needs (odom, joint_states, /clock) and
            # computes the command while this thread publishes what only observers read.
            self._publish_observed(t)

    def _note_step_gap(self, gap: float) -> None:
        with self._lock:
            self._gaps["step"] = max(self._gaps["step"], gap)

    def _measure_rate(self, meter: "_RateMeter", now: float, rtf: float) -> None:
        window, log = meter.update(now, self._k * self._dt)
        if window is not None:
            with self._lock:
                self._achieved_rtf, self._overall_rtf = window
        if log is not None:
            self.get_logger().info(f"real-time factor {log[0]:.4f} over the last {log[1]:.1f} s "
                                   f"(target {rtf:g}{' = as fast as possible' if rtf == 0 else ''}; "
                                   f"{self._k * self._dt:.1f} s simulated; "
                                   f"{self._counters['steps_dropped']} steps dropped)")

    def _engage_failsafe(self, t: float, never: bool) -> None:
        q, v = self._q, self._v
        self._failsafe_active = True
        with self._lock:
            self._counters["failsafe_engagements"] += 1
            self._failsafe_since = t
        if self._failsafe_mode == "hold":
            ctrl = self._failsafe_controller
            ctrl.reset(q, v)
            y = ctrl.measure_task(self._data, q)
            self._failsafe_reference = np.concatenate([y, np.zeros_like(y), np.zeros_like(y)])
        else:
            self._failsafe_u = self._robot.hover_inputs(self._data, q)
        if never:
            why = "no actuator command yet"
        elif t < self._ignore_until:
            why = "commands ignored after a reset"
        elif self._lockstep:
            why = f"no command for the period within lockstep_timeout ({self._lockstep_timeout:g} s wall)"
        else:
            why = f"no actuator command for {self._timeout:g} s"
        tip = self._robot.end_effector(self._data, q).position
        self.get_logger().warning(f"{why} at t = {t:.3f} s: fail-safe {self._failsafe_mode!r} engaged "
                                  f"(tip at {np.round(tip, 4).tolist()})")

    def _failsafe_input(self) -> np.ndarray:
        if self._failsafe_mode == "hold":
            u, _ = self._failsafe_controller.step(self._q, self._v, self._failsafe_reference, self._dt)
            return u
        return self._failsafe_u

    def _publish_state(self, t: float) -> None:
        """odom and joint_states (the measured state): what the controller computes its command from."""
        q, v, robot = self._q, self._v, self._robot
        q_measured, v_measured = self._engine.measured(q, v)
        self._pub_odom.publish(C.odometry_msg(q_measured, v_measured, t))
        self._pub_joints.publish(C.joint_state_msg(robot.arm_joint_names, q_measured[7:], v_measured[6:],
                                                   self._u_applied[robot.n_rotors:], t))

    def _publish_observed(self, t: float) -> None:
        """The true tip pose and contact wrench, and the state's check (bounds, collisions)."""
        q, v, robot = self._q, self._v, self._robot
        tip = robot.end_effector(self._data, q)
        self._pub_tip.publish(C.pose_stamped_msg(tip.position, tip.rotation, t))
        contact = self._engine.tip_contact()
        if contact is not None:
            # The wrench about the tip centre, i.e. the origin of the end_effector frame, in world axes.
            self._pub_wrench.publish(C.wrench_stamped_msg(contact.force, contact.torque, t))
        problem = self._plant.bounds_violation(q, v, t)
        text = str(problem) if problem else self._engine.collision_text(q, t, self._loop.checker)
        if text and text.split(" at t=")[0] != self._state_problem.split(" at t=")[0]:
            self.get_logger().warning(f"state: {text}", throttle_duration_sec=1.0)
        with self._lock:
            self._state_problem = text

    # ------------------------------------------------------------------------------------ shutdown
    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)


class _RateMeter:
    """Achieved real-time factor over 1 s windows (and overall), and over the log period."""

    def __init__(self, wall: float, log_period: float):
        self._start = self._window = self._log = wall
        self._window_t = self._log_t = 0.0
        self._log_period = log_period

    def update(self, wall: float, t: float):
        """((window, overall) or None, (log-period factor, its length) or None)."""
        window = log = None
        if wall - self._window >= 1.0:
            window = ((t - self._window_t) / (wall - self._window), t / (wall - self._start))
            self._window, self._window_t = wall, t
        if wall - self._log >= self._log_period:
            log = ((t - self._log_t) / (wall - self._log), wall - self._log)
            self._log, self._log_t = wall, t
        return window, log


def main(args=None):
    raise SystemExit(run(SimulatorNode, args))


if __name__ == "__main__":
    main()
