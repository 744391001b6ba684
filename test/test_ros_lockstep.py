"""simulator_node in lockstep with controller_node (separate processes): commands matched to states by stamp,
no step ever dropped, a stale stamp rejected and counted, the controller killed and restarted mid-execution
(fail-safe, no state lost, the simulator keeps serving), the latched controller_status, and graph changes
(short-lived ROS processes joining and leaving) while the loop runs. Every wait is on an event, with generous
limits (a loaded 2-core machine)."""
from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from aerial_cap_planner.ros import conversions as C  # noqa: E402
from ros_helpers import (REPO, Processes, Recorder, executed_error, latest_status, publish_until, ros_env,  # noqa: E402
                         seconds, status_of, surface_move, tip_position, wait_for_subscribers, wait_until)

pytestmark = pytest.mark.ros

STARTUP = 90.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def recorder_for(context, name: str) -> Recorder:
    recorder = Recorder(context, name)
    for msg_type, topic in ((Odometry, "odom"), (PoseStamped, "end_effector_pose"), (Clock, "/clock"),
                            (JointState, "actuator_commands_stamped"), (Vector3Stamped, "tracking_error"),
                            (DiagnosticStatus, "controller_status"), (DiagnosticStatus, "simulator_status")):
        recorder.record(msg_type, topic)
    return recorder


def sim_status(recorder: Recorder) -> dict:
    return status_of(recorder.last("simulator_status"))


def wait_sim(recorder: Recorder, predicate, what: str, timeout: float = 60.0) -> dict:
    return wait_until(lambda: recorder.last("simulator_status") is not None and predicate(sim_status(recorder))
                      and sim_status(recorder), timeout, what=what)


def wait_controller(recorder: Recorder, since: float, message: str, timeout: float = 60.0) -> dict:
    def found():
        for _, m in recorder.get("controller_status", since):
            if m.message == message:
                return status_of(m)
        return None
    return wait_until(found, timeout, what=f"controller_status {message!r}")


def sim_now(recorder: Recorder) -> float:
    return seconds(recorder.last("/clock").clock)


def start_lockstep(processes: Processes, recorder: Recorder, rtf: float = 0.0, timeout: float = 1.0, **controller):
    processes.start("simulator_node", {"lockstep": "true", "real_time_factor": rtf, "lockstep_timeout": timeout},
                    name="simulator")
    processes.start("controller_node", controller, name="controller")
    # Running in lockstep: commands received and the fail-safe of the start-up released.
    wait_sim(recorder, lambda s: s["lockstep"] == "true" and int(s["commands_received"]) > 50
             and s["failsafe"] == "inactive", "the simulator in lockstep with the controller", STARTUP)


def send_move(recorder: Recorder, publisher, loop, displacement, duration: float, delay: float = 0.5):
    reference = surface_move(loop, tip_position(recorder.last("end_effector_pose")), displacement, 0.1, duration, 0.3)
    origin = sim_now(recorder) + delay
    sent = time.perf_counter()
    publisher.publish(C.reference_to_msg(reference, loop.task_space.controller_task(), stamp=origin))
    return reference, origin, sent


class TestLockstep:
    """simulator_node in lockstep with controller_node, as separate processes."""

    def test_every_command_matches_its_state_and_a_stale_stamp_is_rejected(self, context, tmp_path, loop):
        processes = Processes(tmp_path)
        recorder = recorder_for(context, "lockstep_recorder")
        try:
            with processes.explain():
                start_lockstep(processes, recorder, rtf=0.0, status_rate=0.05)
                publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
                wait_for_subscribers(publisher)
                running = sim_status(recorder)
                reference, origin, sent = send_move(recorder, publisher, loop, (0.3, 0.0), 2.0)
                final = wait_controller(recorder, sent, "finished")
                finished = time.perf_counter()
                wait_until(lambda: any(w > finished for w, _ in recorder.get("simulator_status")), 10.0,
                           what="a simulator status after the execution")
                before = sim_status(recorder)
                # Every command carries the stamp of a period's state (on the controller's grid), each once,
                # and every one was the awaited one: none stale or rejected, no step dropped, no timeout.
                period = round(1e9 / loop.plant_model.gains.rate)
                commands = [C.stamp_nanoseconds(m.header.stamp)
                            for w, m in recorder.get("actuator_commands_stamped", sent) if w <= finished]
                assert len(commands) > 100 and all(c % period == 0 for c in commands)
                assert len(set(commands)) == len(commands) and commands == sorted(commands)
                for counter in ("commands_stale", "commands_rejected", "steps_dropped", "lockstep_timeouts",
                                "failsafe_engagements"):
                    assert before[counter] == running[counter], counter
                assert int(before["commands_received"]) - int(running["commands_received"]) >= len(commands)
                # As fast as possible, the reference may arrive after its stamp: the origin the controller used.
                origin = float(final["reference_origin"])
                _, error = executed_error(recorder.get("end_effector_pose"), reference, origin)
                assert error.size > 50 and error.max() < 0.01 and float(final["max_tracking_error"]) < 0.01

                # A command for an old state: rejected and counted, the lockstep goes on.
                stale = recorder.publisher(JointState, "actuator_commands_stamped")
                wait_for_subscribers(stale)
                names = C.input_names(loop.plant_model)
                message = C.actuator_command_stamped_msg(np.zeros(len(names)), names, C.time_msg(0.001))
                # The subscription is best effort: a first message right after matching may be lost; resent after
                # each simulator status that does not count it.
                stale_before = int(before["commands_stale"])
                after = publish_until(stale, message, recorder, "simulator_status",
                                      lambda: int(sim_status(recorder)["commands_stale"]) > stale_before
                                      and sim_status(recorder), 60.0, what="the stale command counted")
                assert "stale" in after["last_rejection"]
                t0 = sim_now(recorder)
                wait_until(lambda: sim_now(recorder) > t0 + 1.0, 30.0, what="simulated time going on")
                assert sim_status(recorder)["failsafe"] == "inactive"

                # controller_status is latched: a subscriber joining now gets the last outcome at once (the
                # periodic status is every 20 s here).
                late = Recorder(context, "late_subscriber")
                try:
                    late.record(DiagnosticStatus, "controller_status", qos=LATCHED)
                    got = wait_until(lambda: late.last("controller_status"), 10.0, what="the latched status")
                    assert got.message == "finished"
                finally:
                    late.close()
        finally:
            processes.stop_all()
            recorder.close()

    def test_controller_killed_mid_execution_and_restarted(self, context, tmp_path, loop):
        processes = Processes(tmp_path)
        recorder = recorder_for(context, "lockstep_restart_recorder")
        try:
            with processes.explain():
                start_lockstep(processes, recorder, rtf=1.0)
                publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
                wait_for_subscribers(publisher)
                send_move(recorder, publisher, loop, (0.5, 0.0), 3.0)
                wait_until(lambda: latest_status(recorder, "controller_status").get("message") == "executing"
                           and float(latest_status(recorder, "controller_status")["elapsed"]) > 1.0, 60.0,
                           what="the execution under way")
                resets = int(sim_status(recorder)["resets"])
                # The engagement this kill causes: at or after the simulated time seen just before the kill (the
                # recorder lags the simulator, never leads it; a status may be a second old). Read after the kill,
                # on a loaded machine this process may come back only once the fail-safe has held for a while.
                t_kill = sim_now(recorder)
                processes.started[1].kill()
                killed = time.perf_counter()
                status = wait_sim(recorder, lambda s: s["failsafe"] == "hold" and int(s["lockstep_timeouts"]) >= 1
                                  and float(s["failsafe_since"]) >= t_kill, "the lockstep timeout and the fail-safe")
                engaged = float(status["failsafe_since"])
                # The simulator keeps serving on its fail-safe: time goes on, the state streams.
                t0 = sim_now(recorder)
                wait_until(lambda: sim_now(recorder) > max(t0, engaged) + 1.0, 30.0, what="simulated time going on")
                processes.start("controller_node", name="controller-restarted")
                restarted = time.perf_counter()
                wait_controller(recorder, restarted, "idle", timeout=STARTUP)
                wait_sim(recorder, lambda s: s["failsafe"] == "inactive",
                         "the new controller's commands back in lockstep")
                took_over = time.perf_counter()
                t1 = sim_now(recorder)
                wait_until(lambda: sim_now(recorder) > t1 + 2.0, 60.0, what="2 s of lockstep after the restart")
                final = sim_status(recorder)
                poses = sorted((seconds(m.header.stamp), tip_position(m)) for _, m in
                               recorder.get("end_effector_pose", killed - 5.0))
                t = np.array([p[0] for p in poses])
                tips = np.array([p[1] for p in poses])
                held = t >= engaged
                assert held.any() and t[held][0] - engaged < 0.05, "no pose recorded at the fail-safe's engagement"
                # No state lost: no reset, no jump anywhere in the motion (the pipe move is below 0.3 m/s), and
                # the fail-safe holds the tip where it was when the command stopped (braking only).
                speed = np.linalg.norm(np.diff(tips, axis=0), axis=1) / np.maximum(np.diff(t), 1e-9)
                braking = float(np.linalg.norm(tips[held] - tips[held][0], axis=1).max())
                after = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose", took_over)])
                handover = float(np.linalg.norm(after - after[0], axis=1).max())
                print(f"\nlockstep restart: fail-safe from t = {engaged:.3f} s, tip within {braking * 1000:.1f} mm of "
                      f"where it was then; {handover * 1000:.2f} mm across the handover; max speed "
                      f"{speed.max():.3f} m/s; {final['lockstep_timeouts']} lockstep timeouts")
                assert int(final["resets"]) == resets and int(final["steps_dropped"]) == 0
                assert speed.max() < 1.0 and braking < 0.02 and handover < 0.01
                assert processes.started[0].alive()
        finally:
            processes.stop_all()
            recorder.close()


# A short-lived ROS process as a command line tool is one: create a node, look at the graph, subscribe once,
# call a service, exit.
CLI_LIKE = textwrap.dedent("""
    import sys, time, rclpy
    from nav_msgs.msg import Odometry
    from std_srvs.srv import Trigger
    from rcl_interfaces.srv import ListParameters
    rclpy.init()
    node = rclpy.create_node(f"cli_like_{sys.argv[1]}")
    deadline = time.time() + 30.0
    while time.time() < deadline and not any(n == "/odom" for n, _ in node.get_topic_names_and_types()):
        rclpy.spin_once(node, timeout_sec=0.05)
    got = []
    node.create_subscription(Odometry, "odom", got.append, 1)
    while time.time() < deadline and not got:
        rclpy.spin_once(node, timeout_sec=0.05)
    client = node.create_client(ListParameters, "/simulator/list_parameters")
    client.wait_for_service(timeout_sec=20.0)
    future = client.call_async(ListParameters.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    print(bool(got), future.result() is not None)
    node.destroy_node()
    rclpy.shutdown()
""")


@pytest.mark.parametrize("lockstep", [False, True])
def test_graph_changes_do_not_disturb_the_loop(context, tmp_path, lockstep):
    processes = Processes(tmp_path)
    recorder = recorder_for(context, f"graph_recorder_{int(lockstep)}")
    try:
        with processes.explain():
            if lockstep:
                # A stall of the controller shorter than lockstep_timeout costs wall time only; 5 s: generous on a
                # loaded machine, where starting a Python process alone stalls the others by hundreds of ms.
                start_lockstep(processes, recorder, rtf=1.0, timeout=5.0)
            else:
                processes.start("simulator_node", name="simulator")
                processes.start("controller_node", name="controller")
                wait_sim(recorder, lambda s: int(s["commands_received"]) > 50 and s["failsafe"] == "inactive",
                         "the simulator and the controller running", STARTUP)
            # Baseline: the same figures over ten statuses without graph changes (the machine's own load).
            quiet = time.perf_counter()
            wait_until(lambda: len(recorder.get("simulator_status", quiet)) >= 10, 60.0, what="ten statuses")
            baseline = [status_of(m) for _, m in recorder.get("simulator_status", quiet)][1:]
            before = sim_status(recorder)
            began = time.perf_counter()
            for i in range(5):
                done = subprocess.run([sys.executable, "-c", CLI_LIKE, str(i)], env=ros_env(), cwd=str(REPO),
                                      capture_output=True, text=True, timeout=120)
                assert done.returncode == 0 and done.stdout.split() == ["True", "True"], done.stderr[-2000:]
            ended = time.perf_counter()
            wait_until(lambda: any(w > ended for w, _ in recorder.get("simulator_status")), 10.0,
                       what="a status after the graph changes")
            during = [status_of(m) for w, m in recorder.get("simulator_status", began)]
            after = sim_status(recorder)
            step_gap = max(float(s["max_step_gap_ms"]) for s in during)
            command_gap = max(float(s["max_command_gap_ms"]) for s in during)
            quiet_step = max(float(s["max_step_gap_ms"]) for s in baseline)
            quiet_command = max(float(s["max_command_gap_ms"]) for s in baseline)
            print(f"\n{'lockstep' if lockstep else 'wall clock'}: five CLI-like processes in {ended - began:.1f} s: "
                  f"max integration step gap {step_gap:.1f} ms, max command gap {command_gap:.1f} ms, "
                  f"steps dropped {int(after['steps_dropped']) - int(before['steps_dropped'])}; without them "
                  f"({len(baseline)} s): {quiet_step:.1f} ms, {quiet_command:.1f} ms, steps dropped "
                  f"{int(before['steps_dropped']) - int(baseline[0]['steps_dropped'])}")
            assert float(after["sim_time"]) > float(before["sim_time"])
            if lockstep:
                # The loop never lost the controller and never dropped a step; on the wall clock the figures above
                # are a measurement (load-dependent), not an assertion.
                assert after["failsafe"] == "inactive" and int(after["steps_dropped"]) == 0
                assert int(after["failsafe_engagements"]) == int(before["failsafe_engagements"])
                assert int(after["lockstep_timeouts"]) == 0
    finally:
        processes.stop_all()
        recorder.close()
