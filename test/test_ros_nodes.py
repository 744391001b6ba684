"""simulator_node and controller_node: in-process (nodes constructed directly, rclpy executors) and as the real
executables in separate processes (always stopped at the end, even on failure).

Timing on a loaded 2-core machine: generous timeouts, rates measured over seconds of wall time against loose
bounds. Each class owns its nodes (class-scoped fixtures end them before the next class starts), so two
simulators never share this session's ROS domain.
"""
from __future__ import annotations

import contextlib
import time
import warnings

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402): without rclpy this module is skipped,
# not an import error.
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop  # noqa: E402
from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.ros import conversions as C  # noqa: E402
from ros_helpers import (ExecutorThread, Processes, Recorder, executed_error, latest_status,  # noqa: E402
                         publish_until, rate_over, seconds, status_of, stop_in_process, surface_move, tip_position,
                         wait_for_subscribers, wait_until)

pytestmark = pytest.mark.ros

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STARTUP = 90.0       # s: a node process imports rclpy, Pinocchio, numba kernels and builds the closed loop


def record_all(recorder: Recorder) -> Recorder:
    for msg_type, topic in ((Odometry, "odom"), (JointState, "joint_states"), (PoseStamped, "end_effector_pose"),
                            (Clock, "/clock"), (Vector3Stamped, "tracking_error"),
                            (Float64MultiArray, "actuator_commands"),
                            (DiagnosticStatus, "controller_status"), (DiagnosticStatus, "simulator_status")):
        recorder.record(msg_type, topic)
    return recorder


def wait_running(recorder: Recorder, timeout: float = STARTUP) -> None:
    """Until the controller commands and every stream the tests read has been received."""
    topics = ("tracking_error", "end_effector_pose", "odom", "/clock", "controller_status", "simulator_status")
    wait_until(lambda: all(recorder.get(t) for t in topics), timeout, what="the simulator and controller running")


def sim_now(recorder: Recorder) -> float:
    return seconds(recorder.last("/clock").clock)


def observe(recorder: Recorder, duration: float, timeout: float = 60.0) -> float:
    """Let `duration` s of simulated time pass (waits for the /clock that shows it, however long a loaded machine
    takes) instead of sleeping; returns the wall time it began."""
    began = time.perf_counter()
    t0 = sim_now(recorder)
    wait_until(lambda: sim_now(recorder) >= t0 + duration, timeout, what=f"{duration} s of simulated time")
    return began


def current_tip(recorder: Recorder) -> np.ndarray:
    return tip_position(recorder.last("end_effector_pose"))


def statuses(recorder: Recorder, topic: str, since: float) -> list[dict]:
    return [status_of(m) for _, m in recorder.get(topic, since)]


def wait_status(recorder: Recorder, since: float, message: str, timeout: float = 30.0, reason: str | None = None):
    """The first controller_status after `since` with this message (and reason substring)."""
    def found():
        for s in statuses(recorder, "controller_status", since):
            if s["message"] == message and (reason is None or reason in s["reason"]):
                return s
        return None
    return wait_until(found, timeout, what=f"controller_status {message!r}" + (f" ({reason})" if reason else ""))


def wait_finished(recorder: Recorder, since: float, timeout: float) -> dict:
    """The first `finished` controller_status after `since`; fails at once, with the controller's reason, when it
    gives the execution up instead (idle with a reason after executing: a state jump or a stale state)."""
    def found():
        executing = False
        for s in statuses(recorder, "controller_status", since):
            if s["message"] == "finished":
                return s
            if s["message"] == "executing":
                executing = True
            elif executing and s["message"] == "idle" and s["reason"]:
                raise AssertionError(f"the controller gave the execution up: {s['reason']}")
        return None
    return wait_until(found, timeout, what="controller_status 'finished'")


def tip_drift(recorder: Recorder, since: float) -> float:
    tips = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose", since)])
    assert tips.shape[0] > 10, "no end_effector_pose recorded"
    return float(np.linalg.norm(tips - tips[0], axis=1).max())


def execute_reference(recorder: Recorder, publisher, reference, task, delay: float = 0.5, timeout: float = 60.0):
    """Send `reference` (of `task`), starting `delay` s of sim time ahead; wait for `finished` and for the poses
    past its end. Returns (origin, the `executing` status, the final status); origin is the start the controller
    reports: a reference that arrives after its stamp (this process starved on a loaded machine, its last pose
    old) starts on arrival."""
    origin = sim_now(recorder) + delay
    sent = time.perf_counter()
    publisher.publish(C.reference_to_msg(reference, task, stamp=origin))
    executing = wait_status(recorder, sent, "executing", timeout=30.0)
    final = wait_finished(recorder, sent, timeout)
    reported = float(executing.get("reference_origin", 0.0))
    origin = reported if reported > 0.0 else origin
    # The poses up to a little past the reference's end (executed_error's margin) may still be on their way.
    wait_until(lambda: (sim_now(recorder) or 0.0) >= origin + reference.t[-1] + 0.25, timeout,
               what="end_effector_pose past the reference's end")
    return origin, executing, final


def execute(recorder: Recorder, publisher, loop, displacement, duration: float, hover: float = 0.2,
            settle: float = 0.3, delay: float = 0.5, timeout: float = 60.0):
    """A surface move from the current tip through `execute_reference`; returns (reference, origin, the final
    status)."""
    reference = surface_move(loop, current_tip(recorder), displacement, hover, duration, settle)
    origin, _, final = execute_reference(recorder, publisher, reference, loop.task_space.controller_task(),
                                         delay, timeout)
    return reference, origin, final


# ====================================================================================================== in-process
# The tests that track a reference run the simulator in lockstep (as `make demo` does): they check the execution,
# and in one process the test's recorder, the simulator and the controller share the GIL, so on a loaded machine
# the wall-clock schedule drops steps and slows the controller (measured: 56 Hz, 19 mm). The wall clock is tested
# by the other in-process tests, by the process tests below and by test_ros_lockstep.py.
LOCKSTEP = (Parameter("lockstep", value=True), Parameter("lockstep_timeout", value=5.0))


@contextlib.contextmanager
def nodes_in_process(context, name: str, common=(), simulator=()):
    """A simulator and a controller (on sim time) constructed in this process, each spun by its own executor
    thread, and a recorder of their streams; stopped at the end, even on failure."""
    from aerial_cap_planner.ros.controller_node import ControllerNode
    from aerial_cap_planner.ros.simulator_node import SimulatorNode
    sim = SimulatorNode(context=context, parameter_overrides=[*common, *simulator])
    controller = ControllerNode(context=context,
                                parameter_overrides=[*common, Parameter("use_sim_time", value=True)])
    spinners = [ExecutorThread(context, [sim]), ExecutorThread(context, [controller])]
    recorder = record_all(Recorder(context, name))
    try:
        wait_running(recorder)
        yield sim, controller, recorder
    finally:
        stop_in_process(recorder, spinners, (controller, sim))
        assert all(s.error is None for s in spinners), [s.error for s in spinners]


@pytest.fixture(scope="class")
def inprocess(context):
    with nodes_in_process(context, "inprocess_recorder") as nodes:
        yield nodes


@pytest.fixture(scope="class")
def inprocess_lockstep(context):
    with nodes_in_process(context, "inprocess_lockstep_recorder", simulator=LOCKSTEP) as nodes:
        yield nodes


class TestInProcess:
    """Simulator and controller nodes constructed in this process."""

    def test_topics_rates_and_latched_messages(self, inprocess, loop):
        simulator, controller, recorder = inprocess
        start = observe(recorder, 3.0)
        odom = recorder.get("odom", start)
        assert rate_over(odom, 2.5) >= 100.0
        assert rate_over(recorder.get("joint_states", start), 2.5) >= 100.0
        assert rate_over(recorder.get("end_effector_pose", start), 2.5) >= 100.0
        msg = odom[-1][1]
        assert (msg.header.frame_id, msg.child_frame_id) == ("world", "base_link")
        joints = recorder.last("joint_states")
        assert list(joints.name) == list(loop.plant_model.arm_joint_names) and len(joints.effort) == 2
        assert recorder.last("end_effector_pose").header.frame_id == "world"
        # stamps are simulated time and agree between the state topics
        assert seconds(joints.header.stamp) > 0
        clocks = recorder.get("/clock", start)
        (w0, c0), (w1, c1) = clocks[0], clocks[-1]
        assert 0.5 < (seconds(c1.clock) - seconds(c0.clock)) / (w1 - w0) < 1.5
        # latched: a subscriber joining now still gets them
        recorder.record(String, "robot_description", LATCHED)
        recorder.record(MarkerArray, "scene_markers", LATCHED)
        description = wait_until(lambda: recorder.last("robot_description"), 30.0, what="robot_description")
        assert "<robot" in description.data and "arm_joint_1" in description.data
        markers = wait_until(lambda: recorder.last("scene_markers"), 30.0, what="scene_markers")
        assert len(markers.markers) == len(loop.scenario.obstacles)

    def test_holds_without_reference(self, inprocess):
        _, _, recorder = inprocess
        start = observe(recorder, 3.0)
        assert tip_drift(recorder, start) < 0.01
        assert recorder.last("controller_status").message == "idle"

    def test_real_time_factor_changes_at_run_time(self, inprocess):
        simulator, _, recorder = inprocess
        refused = simulator.set_parameters([Parameter("real_time_factor", value=0.0)])[0]
        assert not refused.successful
        assert simulator.set_parameters([Parameter("real_time_factor", value=0.5)])[0].successful
        try:
            observe(recorder, 0.25)
            start = observe(recorder, 1.5)               # 3 s of wall clock at 0.5
            clocks = recorder.get("/clock", start)
            (w0, c0), (w1, c1) = clocks[0], clocks[-1]
            assert 0.3 < (seconds(c1.clock) - seconds(c0.clock)) / (w1 - w0) < 0.7
        finally:
            simulator.set_parameters([Parameter("real_time_factor", value=1.0)])


class TestInProcessLockstep:
    """Simulator (in lockstep) and controller nodes constructed in this process: a reference executed."""

    def test_reference_then_reset(self, inprocess_lockstep, loop):
        _, _, recorder = inprocess_lockstep
        publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
        wait_for_subscribers(publisher)
        start_tip = current_tip(recorder)
        reference, origin, final = execute(recorder, publisher, loop, (0.15, 0.0), 1.0)
        _, error = executed_error(recorder.get("end_effector_pose"), reference, origin)
        assert error.size > 50 and error.max() < 0.01
        assert float(final["max_tracking_error"]) < 0.01
        assert np.linalg.norm(current_tip(recorder) - start_tip) > 0.1
        # ~/reset: back to the initial state; the controller sees the jump and holds there.
        response = recorder.call(Trigger, "/simulator/reset", Trigger.Request())
        assert response.success, response.message
        after = time.perf_counter()
        wait_until(lambda: np.linalg.norm(current_tip(recorder) - start_tip) < 0.01, 30.0,
                   what="the tip back at the start")
        wait_status(recorder, after, "idle", reason="state jump")
        observe(recorder, 2.0)
        assert np.linalg.norm(current_tip(recorder) - start_tip) < 0.01
        # Taken at once, although the service blocks the executor that delivers the awaited command.
        since = time.perf_counter()
        sim = wait_until(lambda: (statuses(recorder, "simulator_status", since) or [None])[-1], 30.0,
                         what="a simulator_status")
        assert int(sim["resets"]) == 1 and int(sim["lockstep_timeouts"]) == 0 and sim["failsafe"] == "inactive"


class TestInProcessFlexibleTask:
    """low_passage: the vehicle height is a flexible component, carried by a base_link entry of the reference."""

    def test_base_height_from_the_reference(self, context):
        from aerial_cap_planner.core.planning.task_space import hover_then_move
        scenario = [Parameter("scenario", value="low_passage")]
        with nodes_in_process(context, "flexible_recorder", common=scenario, simulator=LOCKSTEP) as (_, _, recorder):
            loop = ClosedLoop.build(load_scenario("low_passage"))
            task_space = loop.task_space.with_extra("base_height")
            odom = recorder.last("odom")
            height = odom.pose.pose.position.z
            x0 = np.append(loop.search_point(current_tip(recorder)), height)
            reference = hover_then_move(task_space, x0, x0 + np.array([0.2, 0.0, -0.12]), 0.2, 1.5, dt=0.01,
                                        settle=0.3)
            publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
            wait_for_subscribers(publisher)
            task = task_space.controller_task()
            assert C.reference_to_msg(reference, task).joint_names == ["end_effector", "base_link"]
            origin, executing, final = execute_reference(recorder, publisher, reference, task)
            assert executing["task"] == "tip_position+base_height"
            _, error = executed_error(recorder.get("end_effector_pose"), reference, origin)
            assert error.size > 50 and error.max() < 0.01 and float(final["max_tracking_error"]) < 0.01
            observe(recorder, 1.0)
            assert recorder.last("odom").pose.pose.position.z == pytest.approx(height - 0.12, abs=0.01)


# ====================================================================================================== processes
@pytest.fixture(scope="class")
def system(context, tmp_path_factory):
    processes = Processes(tmp_path_factory.mktemp("nodes"))
    recorder = None
    try:
        processes.start("simulator_node", name="simulator")
        processes.start("controller_node", name="controller")
        recorder = record_all(Recorder(context, "process_recorder"))
        with processes.explain():
            wait_running(recorder)
        yield processes, recorder
    finally:
        processes.stop_all()
        if recorder is not None:
            recorder.close()


class TestProcesses:
    """Simulator and controller as separate executables."""

    def test_topic_types_rates_and_latched_description(self, system, loop):
        processes, recorder = system
        with processes.explain():
            start = observe(recorder, 3.0)
            for topic in ("odom", "joint_states", "end_effector_pose"):
                assert rate_over(recorder.get(topic, start), 2.5) >= 100.0, topic
            clocks = recorder.get("/clock", start)
            (w0, c0), (w1, c1) = clocks[0], clocks[-1]
            rtf = (seconds(c1.clock) - seconds(c0.clock)) / (w1 - w0)
            assert 0.7 < rtf < 1.3
            controller_rate = rate_over(recorder.get("actuator_commands", start), 2.5)
            assert controller_rate >= 0.6 * loop.plant_model.gains.rate        # the robot's controller.rate
            recorder.record(String, "robot_description", LATCHED)
            description = wait_until(lambda: recorder.last("robot_description"), 30.0, what="robot_description")
            assert "<robot" in description.data
            recorder.record(MarkerArray, "scene_markers", LATCHED)
            wait_until(lambda: recorder.last("scene_markers"), 30.0, what="scene_markers")
            sim = status_of(recorder.last("simulator_status"))
            ctl = status_of(recorder.last("controller_status"))
            print(f"\nclock rtf {rtf:.3f}, simulator rtf {sim['real_time_factor']}, controller rate "
                  f"{ctl['rate']} Hz (commands {controller_rate:.1f} Hz wall)")

    def test_holds_still_without_reference(self, system):
        processes, recorder = system
        with processes.explain():
            start = observe(recorder, 3.0)
            assert tip_drift(recorder, start) < 0.01
            assert recorder.last("controller_status").message == "idle"
            assert status_of(recorder.last("simulator_status"))["failsafe"] == "inactive"

    def test_reference_executed_end_to_end(self, system, loop):
        processes, recorder = system
        with processes.explain():
            publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
            wait_for_subscribers(publisher)
            start = time.perf_counter()
            reference, origin, final = execute(recorder, publisher, loop, (0.3, 0.0), 2.0)
            t, error = executed_error(recorder.get("end_effector_pose"), reference, origin)
            assert t.size > 200 and t[-1] - t[0] > reference.duration
            sim = status_of(recorder.last("simulator_status"))
            print(f"\nend to end: max tip error {error.max() * 1000:.3f} mm, rms "
                  f"{np.sqrt(np.mean(error ** 2)) * 1000:.3f} mm over {t.size} samples; controller max "
                  f"{float(final['max_tracking_error']) * 1000:.3f} mm at {final['rate']} Hz; simulator rtf "
                  f"{sim['real_time_factor']}")
            assert error.max() < 0.01
            assert float(final["max_tracking_error"]) < 0.01
            assert float(final["reference_duration"]) == pytest.approx(reference.duration, abs=1e-6)
            assert rate_over(recorder.get("odom", start), 3.0) >= 100.0

    def test_malformed_references_are_rejected_and_the_robot_keeps_holding(self, system, loop):
        processes, recorder = system
        with processes.explain():
            publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
            wait_for_subscribers(publisher)
            start = time.perf_counter()
            task = loop.task_space.controller_task()

            def good():
                reference = surface_move(loop, current_tip(recorder), (0.1, 0.0), 0.1, 1.0, 0.1)
                return C.reference_to_msg(reference, task)

            def non_increasing(m):
                m.points[5].time_from_start = m.points[4].time_from_start

            def nan(m):
                m.points[7].transforms[0].translation.z = float("nan")

            def wrong_frame(m):
                m.header.frame_id = "map"

            def far(m):
                for point in m.points:
                    point.transforms[0].translation.z += 0.2

            def wrong_joint(m):
                m.joint_names = ["tool0"]

            cases = ((non_increasing, "not strictly increasing"), (nan, "NaN or inf"), (wrong_frame, "frame_id"),
                     (far, "from the current tip"), (wrong_joint, "joint_names"))
            for damage, reason in cases:
                msg = good()
                damage(msg)
                sent = time.perf_counter()
                publisher.publish(msg)
                status = wait_status(recorder, sent, "rejected", reason=reason)
                assert status["state"] == "rejected"
            observe(recorder, 1.0)
            assert recorder.last("controller_status").message == "rejected"
            assert all(s["message"] != "executing" for s in statuses(recorder, "controller_status", start))
            assert tip_drift(recorder, start) < 0.01

    def test_malformed_actuator_commands_are_rejected(self, system):
        processes, recorder = system
        with processes.explain():
            publisher = recorder.publisher(Float64MultiArray, "actuator_commands")
            wait_for_subscribers(publisher, 2)          # the simulator and this recorder
            before = status_of(recorder.last("simulator_status"))
            start = time.perf_counter()
            last = recorder.last("actuator_commands")
            nan = list(last.data)
            nan[2] = float("nan")
            saturating = list(last.data)
            saturating[0] = -0.5                                                            # below f_min = 0
            # One malformed command after the other, each seen rejected with its own reason (the controller's
            # valid commands in between reject nothing), then a saturating one seen saturated.
            malformed = ((Float64MultiArray(data=[1.0, 2.0, 3.0]), "expected 8 values"),
                         (Float64MultiArray(layout=last.layout, data=nan), "NaN"))
            for k, (message, reason) in enumerate(malformed):
                def rejected(reason=reason, count=int(before["commands_rejected"]) + k + 1):
                    s = status_of(recorder.last("simulator_status"))
                    return int(s["commands_rejected"]) >= count and reason in s["last_rejection"] and s
                publish_until(publisher, message, recorder, "simulator_status", rejected, 30.0,
                              what=f"the command rejected for {reason!r}")

            def saturated():
                s = status_of(recorder.last("simulator_status"))
                return int(s["commands_saturated"]) > int(before["commands_saturated"]) and s
            sim = publish_until(publisher, Float64MultiArray(layout=last.layout, data=saturating), recorder,
                                "simulator_status", saturated, 30.0, what="the saturating command counted")
            assert "NaN" in sim["last_rejection"] and "rotor_1" in sim["last_saturation"]
            assert all(p.alive() for p in processes.started)
            observe(recorder, 1.0)                                                          # still integrating
            assert tip_drift(recorder, start) < 0.01


def start_controller_that_takes_over(processes: Processes, recorder: Recorder, attempts: int = 2):
    """A new controller process that reports itself idle and whose commands release the simulator's fail-safe.

    One CI run (of every stop's) had the controller started after the SIGKILL receive nothing for 90 s: it
    logged its start, then no status and no command ever came (Fast DDS 2.14.5, LOCALHOST discovery with its
    shared-memory transport; a SIGKILLed participant leaves its shared-memory port behind). 60 kill-and-restart
    cycles against one simulator all connected here, in 2.1-4.2 s. Another process is therefore started once
    (a warning in the test summary, with the first one's log); a controller that never takes over still fails the
    test."""
    def take_over(attempt: int):
        process = processes.start("controller_node", name=f"controller-restarted-{attempt}")
        started = time.perf_counter()
        wait_status(recorder, started, "idle", timeout=STARTUP)
        wait_until(lambda: status_of(recorder.last("simulator_status"))["failsafe"] == "inactive", 30.0,
                   what="the new controller's commands")
        return process

    for attempt in range(1, attempts):
        try:
            return take_over(attempt)
        except AssertionError as exc:
            process = processes.started[-1]
            # a warning, not a print: the test summary shows it even when the second attempt passes
            warnings.warn(f"restart attempt {attempt} did not take over ({exc}); its log:\n{process.log()}")
            process.stop()
    return take_over(attempts)


class TestProcessRestart:
    """A controller process killed and restarted while the simulator runs."""

    def test_controller_killed_during_execution_and_restarted(self, context, tmp_path, loop):
        processes = Processes(tmp_path)
        recorder = None
        try:
            processes.start("simulator_node", name="simulator")
            processes.start("controller_node", name="controller")
            recorder = record_all(Recorder(context, "restart_recorder"))
            recorder.record(JointState, "actuator_commands_stamped")
            with processes.explain():
                wait_running(recorder)
                publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
                wait_for_subscribers(publisher)
                reference = surface_move(loop, current_tip(recorder), (0.5, 0.0), 0.1, 3.0, 0.5)
                sent = time.perf_counter()
                publisher.publish(C.reference_to_msg(reference, loop.task_space.controller_task()))
                wait_status(recorder, sent, "executing")
                wait_until(lambda: float(latest_status(recorder, "controller_status").get("elapsed", 0.0)) > 1.0, 30.0,
                           what="the execution under way")
                processes.started[1].kill()
                killed = time.perf_counter()
                # The simulator keeps running on its fail-safe.
                wait_until(lambda: status_of(recorder.last("simulator_status"))["failsafe"] == "hold", 30.0,
                           what="the simulator's fail-safe")
                engaged = float(status_of(recorder.last("simulator_status"))["failsafe_since"])
                observe(recorder, 1.0)                          # the simulation goes on without a controller
                assert rate_over(recorder.get("odom", killed), 1.0) >= 100.0
                restarted = start_controller_that_takes_over(processes, recorder)
                took_over = observe(recorder, 3.0)
                # Where the tip was at the state the dead controller's last command was computed from, in
                # simulated time (stamps): the test process's own latest pose lags it when the machine is loaded.
                last_command = max(seconds(m.header.stamp) for _, m in
                                   recorder.get("actuator_commands_stamped", killed - 5.0)
                                   if seconds(m.header.stamp) <= engaged)
                poses = [(seconds(m.header.stamp), tip_position(m))
                         for _, m in recorder.get("end_effector_pose", killed - 5.0)]

                def moved_since(t0: float) -> float:
                    """How far the tip got, from t0 on, from where it was at t0 (stamps: simulated time)."""
                    at_t0 = min(poses, key=lambda pose: abs(pose[0] - t0))[1]
                    return np.linalg.norm(np.array([tip for stamp, tip in poses if stamp >= t0]) - at_t0,
                                          axis=1).max()
                drift, stop_distance = moved_since(last_command), moved_since(engaged)
                held = engaged - last_command
                handover = tip_drift(recorder, took_over - 0.5)
                print(f"\nrestart: tip within {drift * 1000:.1f} mm of where it was at the last command "
                      f"(moving; fail-safe {held:.3f} s of simulated time later), within "
                      f"{stop_distance * 1000:.1f} mm of where it was at the engagement; "
                      f"{handover * 1000:.2f} mm of motion across the handover")
                # The robot was moving at ~0.3 m/s. The last command is held for command_timeout (0.1 s of
                # simulated time after it arrived, which on a loaded machine is later than the state it was
                # computed from), then the fail-safe stops the tip near where it engaged; the new controller
                # then holds it where it is. How far the tip got before the engagement (`drift`) depends on
                # that lag, the stop does not.
                assert 0.1 - 1e-6 <= held < 1.0
                assert stop_distance < 0.03
                assert handover < 0.01
                assert recorder.last("controller_status").message == "idle"
                assert processes.started[0].alive() and restarted.alive()
        finally:
            processes.stop_all()
            if recorder is not None:
                recorder.close()


class TestInputWatchdog:
    """A controller that receives nothing says so on the wall clock (its timers run on /clock, which never comes)."""

    def test_a_controller_without_a_simulator_warns_naming_its_inputs(self, tmp_path):
        processes = Processes(tmp_path)
        try:
            controller = processes.start("controller_node", name="lonely_controller")
            with processes.explain():
                wait_until(lambda: "holding the tip" in controller.log(), STARTUP, period=0.1,
                           what="the controller's start")
                started = time.perf_counter()
                log = wait_until(lambda: "no input for" in controller.log() and controller.log(), 30.0, period=0.1,
                                 what="the no-input warning")
                warned = time.perf_counter()
                line = next(x for x in log.splitlines() if "no input for" in x)
                for topic in ("odom: ", "joint_states: ", "/clock: ", "ROS_DOMAIN_ID"):
                    assert topic in line
                assert warned - started > 5.0          # 10 s after the node's start (its log line came first)
                assert controller.alive()
        finally:
            processes.stop_all()


class TestProcessParameters:
    """Parameter files, overrides and bad values given to the executables."""

    def test_params_file_with_overrides_and_a_bad_value(self, context, tmp_path):
        processes = Processes(tmp_path)
        recorder = None
        try:
            processes.start("simulator_node", {"real_time_factor": 0.5, "publish_rate": 100}, name="slow_simulator")
            bad = processes.start("simulator_node", {"failsafe": "explode"}, name="bad_simulator")
            recorder = Recorder(context, "parameter_recorder")
            recorder.record(Clock, "/clock")
            recorder.record(Odometry, "odom")
            with processes.explain():
                wait_until(lambda: len(recorder.get("/clock")) > 10, STARTUP, what="/clock")
                start = observe(recorder, 1.5)           # 3 s of wall clock at 0.5
                clocks = recorder.get("/clock", start)
                (w0, c0), (w1, c1) = clocks[0], clocks[-1]
                assert 0.35 < (seconds(c1.clock) - seconds(c0.clock)) / (w1 - w0) < 0.65
                assert 35.0 < rate_over(recorder.get("odom", start), 2.5) < 65.0      # 100 Hz sim x 0.5
                assert bad.process.wait(timeout=STARTUP) == 2
                assert "failsafe must be one of" in bad.log()
        finally:
            processes.stop_all()
            if recorder is not None:
                recorder.close()
