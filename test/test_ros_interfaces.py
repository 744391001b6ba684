"""The aerial_cap_interfaces service and actions, across processes (simulator, controller and planner as the real
executables, always stopped at the end): plan_task_trajectory round trip with the full task trajectory, every
error code a bad request reaches, BUSY while planning, execute_task_trajectory feedback rate, result, the second
goal rejected, cancel braking the tip to rest on its path, plan_and_execute across both phases and a controller
restarted during it.
NO_STATE and INTERNAL_ERROR need a planner without state and a fault: in-process nodes, isolated by remaps.

Goals stay 0.3 m along the pipe from wherever the tip is, so that searches are short; generous timeouts, events
waited on, no tight timing asserts (a loaded 2-core machine).
"""
from __future__ import annotations

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from aerial_cap_interfaces.action import ExecuteTaskTrajectory, PlanAndExecute  # noqa: E402
from aerial_cap_interfaces.msg import ErrorCode  # noqa: E402
from aerial_cap_interfaces.srv import PlanTaskTrajectory  # noqa: E402
from action_msgs.msg import GoalStatus  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from aerial_cap_planner.core.control.braking import BrakingReference  # noqa: E402
from aerial_cap_planner.ros import conversions as C  # noqa: E402
from aerial_cap_planner.ros.node_runtime import call_on_executor  # noqa: E402
from ros_helpers import (ExecutorThread, Processes, Recorder, latest_status, seconds, status_of,  # noqa: E402
                         surface_move, tip_position, wait_until)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STARTUP = 180.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TIP_Z = 1.615                       # pipe: tip centre height on the pipe's top line
START_TIP = np.array([-1.0, 0.0, TIP_Z])
FAR_GOAL = [1.0, -0.11, 1.57]       # the scenario's goal, past the valve (a search of seconds)
VALVE = [0.0, 0.0, 1.615]           # under the valve actuator: inside it


class System:
    """The three node processes, the recorder and the clients of the service and the actions."""

    def __init__(self, processes: Processes, recorder: Recorder):
        self.processes = processes
        self.recorder = recorder
        node = recorder.node
        self.execute = ActionClient(node, ExecuteTaskTrajectory, "execute_task_trajectory")
        self.plan_and_execute = ActionClient(node, PlanAndExecute, "plan_and_execute")
        self.plan_clients = [node.create_client(PlanTaskTrajectory, "plan_task_trajectory") for _ in range(2)]

    # ---------------------------------------------------------------------------------------- state
    def tip(self) -> np.ndarray:
        return tip_position(self.recorder.last("end_effector_pose"))

    def sim_now(self) -> float:
        return seconds(self.recorder.last("end_effector_pose").header.stamp)

    def near_goal(self) -> list:
        """0.3 m along the pipe from the tip, towards the middle of the free stretch [-1.0, -0.4]."""
        x = self.tip()[0]
        return [x + 0.3 if x < -0.7 else x - 0.3, 0.0, TIP_Z]

    def tip_at(self, stamp: float) -> np.ndarray:
        rows = [(abs(seconds(m.header.stamp) - stamp), tip_position(m))
                for _, m in self.recorder.get("end_effector_pose")]
        gap, tip = min(rows, key=lambda r: r[0])
        assert gap < 0.02, f"no end_effector_pose within 20 ms of t = {stamp:.3f} s"
        return tip

    def reset(self) -> None:
        """The simulator back at the scenario's start and the controller holding there: every execution test
        starts from the same rest, whatever the one before left."""
        response = self.recorder.call(Trigger, "/simulator/reset", Trigger.Request())
        assert response.success, response.message
        after = time.perf_counter()
        wait_until(lambda: np.linalg.norm(self.tip() - START_TIP) < 0.01, 60.0, what="the tip back at the start")
        wait_until(lambda: any(status_of(m)["message"] == "idle"
                               for _, m in self.recorder.get("controller_status", after)), 60.0,
                   what="the controller holding after the reset")
        self.wait_sim_time(self.sim_now() + 1.0)
        assert np.linalg.norm(self.tip() - START_TIP) < 0.01

    def wait_sim_time(self, t: float, timeout: float = 60.0) -> None:
        wait_until(lambda: self.sim_now() >= t, timeout, what=f"simulated time {t:.2f} s")

    # ---------------------------------------------------------------------------------------- calls
    def plan(self, goal=None, client: int = 0, timeout: float = 120.0, **fields):
        return wait_until_done(self.plan_async(goal, client, **fields), timeout, "plan_task_trajectory")

    def plan_async(self, goal=None, client: int = 0, **fields):
        request = PlanTaskTrajectory.Request()
        request.goal = pose(goal if goal is not None else self.near_goal(), fields.pop("frame", "world"))
        for name, value in fields.items():
            setattr(request, name, value)
        return self.plan_clients[client].call_async(request)

    def send(self, action_client, goal, feedback: list):
        """send_goal_async on the recorder's spinning thread (node_runtime.call_on_executor says why)."""
        future = self.on_executor(action_client.send_goal_async, goal, feedback_callback=lambda m: feedback.append(
            (time.perf_counter(), m.feedback)))
        return wait_until_done(future, 60.0, "the goal response")

    def on_executor(self, fn, *args, **kwargs):
        return call_on_executor(self.recorder.spinner.executor, fn, *args, **kwargs)

    def result_of(self, handle, timeout: float = 120.0):
        return wait_until_done(self.on_executor(handle.get_result_async), timeout, "the action's result")


def reference_msg(reference, loop) -> MultiDOFJointTrajectory:
    return C.reference_to_msg(reference, loop.task_space.controller_task())


def pose(xyz, frame: str = "world") -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in xyz)
    msg.pose.orientation.w = 1.0
    return msg


def wait_until_done(future, timeout: float, what: str):
    wait_until(future.done, timeout, what=what)
    return future.result()


@pytest.fixture(scope="module")
def system(context, tmp_path_factory):
    processes = Processes(tmp_path_factory.mktemp("interface_nodes"))
    recorder = None
    try:
        # The interfaces' mechanics, without the safety margin: with it the scenario's goal past the valve is a
        # search of minutes, not seconds (docs/planner.md), and the busy test needs one that succeeds.
        for executable in ("simulator_node", "controller_node", "planner_node"):
            processes.start(executable, {"clearance": 0.0}, name=executable.split("_")[0])
        recorder = Recorder(context, "interfaces_recorder")
        recorder.record(PoseStamped, "end_effector_pose")
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        recorder.record(DiagnosticStatus, "controller_status", reliable)
        recorder.record(MultiDOFJointTrajectory, "planned_trajectory", LATCHED)
        system = System(processes, recorder)
        with processes.explain():
            wait_until(lambda: recorder.get("end_effector_pose") and recorder.get("controller_status"), STARTUP,
                       what="the simulator and the controller")
            assert system.execute.wait_for_server(timeout_sec=STARTUP)
            assert system.plan_and_execute.wait_for_server(timeout_sec=STARTUP)
            for client in system.plan_clients:
                assert client.wait_for_service(timeout_sec=STARTUP)
            # the controller holding (a state published after its start), before the first plan from the state
            wait_until(lambda: latest_status(recorder, "controller_status").get("message") == "idle", STARTUP,
                       what="the controller holding")
            # the planner has the current state (a one-iteration request that is not answered NO_STATE)
            wait_until(lambda: system.plan(system.tip(), max_iterations=1).error_code.val != ErrorCode.NO_STATE,
                       STARTUP, what="the planner receiving the state")
        yield system
    finally:
        processes.stop_all()
        if recorder is not None:
            recorder.close()


def points_equal(a: MultiDOFJointTrajectory, b: MultiDOFJointTrajectory) -> None:
    assert a.header.stamp == b.header.stamp and a.header.frame_id == b.header.frame_id
    assert list(a.joint_names) == list(b.joint_names) and len(a.points) == len(b.points)
    for p, q in zip(a.points, b.points):
        assert p.time_from_start == q.time_from_start
        assert list(p.transforms) == list(q.transforms)
        assert list(p.velocities) == list(q.velocities)
        assert list(p.accelerations) == list(q.accelerations)


# ====================================================================================================== service
class TestPlanTaskTrajectory:
    """plan_task_trajectory: the round trip, the error codes, busy."""

    def test_round_trip_returns_the_full_task_trajectory(self, system):
        recorder = system.recorder
        with system.processes.explain():
            goal = system.near_goal()
            began = time.perf_counter()
            response = system.plan(goal, tolerance=0.0, seed=3)
            took = time.perf_counter() - began
            assert response.error_code.val == ErrorCode.SUCCESS, response.message
            trajectory = response.trajectory
            print(f"\nplan_task_trajectory: {took:.2f} s, {len(trajectory.points)} points, {response.message}")
            assert trajectory.header.frame_id == "world" and trajectory.joint_names[0] == C.TIP_JOINT
            assert len(trajectory.points) > 50
            # velocities and accelerations: present in every point, not all zero, and exactly the plan's as the
            # planner publishes it on planned_trajectory (the controller's reference format)
            assert all(len(p.velocities) == len(p.transforms) == len(p.accelerations) for p in trajectory.points)
            speeds = [np.hypot(p.velocities[0].linear.x, p.velocities[0].linear.y) for p in trajectory.points]
            accelerations = [abs(p.accelerations[0].linear.x) for p in trajectory.points]
            assert max(speeds) > 0.05 and max(accelerations) > 0.05
            origin = seconds(trajectory.header.stamp)
            latched = wait_until(lambda: next((m for _, m in reversed(recorder.get("planned_trajectory"))
                                               if seconds(m.header.stamp) == origin), None), 30.0,
                                 what="planned_trajectory of the plan")
            points_equal(trajectory, latched)
            # the plan reaches the goal, the predicted paths cover the motion from the origin on
            end = trajectory.points[-1].transforms[0].translation
            assert np.linalg.norm(np.array([end.x, end.y, end.z]) - goal) < 0.02 + 1e-6
            for path in (response.predicted_tip_path, response.predicted_base_path):
                assert path.header.frame_id == "world" and len(path.poses) > 50
                assert abs(seconds(path.poses[0].header.stamp) - origin) < 0.05
            stats = response.statistics
            assert stats.iterations >= 1 and stats.accepted_nodes >= 1 and stats.planning_time > 0
            assert abs(stats.path_length - 0.3) < 0.1 and stats.trajectory_time > 0.5
            duration = seconds(trajectory.points[-1].time_from_start)
            assert stats.trajectory_time <= duration + 1e-6
            # the search's own timers within its wall times: the search, then shortcutting, inside core_time
            assert stats.planning_time + stats.shortcut_time <= stats.core_time
            # each share in its field: simulating the closed loop of an edge costs more than checking its samples
            # for collisions and than finding the nearest vertex
            assert stats.time_share_steering > max(stats.time_share_collision, stats.time_share_neighbor)
            assert all(0.0 <= share < 1.0 for share in (stats.time_share_steering, stats.time_share_collision,
                                                        stats.time_share_neighbor, stats.time_share_path,
                                                        stats.time_share_guide))
            # the plan keeps the margin (this system's: none) and ends with the whole robot at rest
            assert stats.clearance == 0.0 and 0.0 <= stats.min_clearance < 5.0
            assert 0.0 <= stats.settle_time < 10.0 and stats.final_speed <= 1e-3

    def test_each_error_code_from_a_bad_request(self, system):
        cases = [
            (ErrorCode.INVALID_GOAL, {"goal": [-0.7, 0.0, TIP_Z], "frame": "map"}, "frame_id"),
            (ErrorCode.INVALID_GOAL, {"goal": [5.0, 0.0, TIP_Z]}, "outside the workspace"),
            (ErrorCode.INVALID_GOAL, {"goal": VALVE}, ""),
            (ErrorCode.INVALID_START, {"start": pose(VALVE)}, "start"),
            (ErrorCode.INVALID_START, {"start": pose([-0.7, 0.0, TIP_Z], "map")}, "start.header.frame_id"),
            (ErrorCode.INVALID_REQUEST, {"tolerance": -1.0}, "tolerance"),
            (ErrorCode.INVALID_REQUEST, {"time_limit": float("nan")}, "time_limit"),
            (ErrorCode.INVALID_REQUEST, {"flexible": "sideways"}, "flexible"),
            (ErrorCode.INVALID_REQUEST, {"max_iterations": -5}, "max_iterations"),
            (ErrorCode.TIMED_OUT, {"goal": FAR_GOAL, "time_limit": 0.001}, "budget"),
            (ErrorCode.PLANNING_FAILED, {"goal": FAR_GOAL, "max_iterations": 1}, "1 iterations"),
        ]
        with system.processes.explain():
            for code, fields, text in cases:
                fields = dict(fields)
                response = system.plan(fields.pop("goal", None), **fields)
                assert response.error_code.val == code, (C.error_name(code), fields, response.message)
                assert text in response.message, (fields, response.message)
                assert len(response.trajectory.points) == 0 and len(response.predicted_tip_path.poses) == 0
            # and the node goes on serving
            assert system.plan().error_code.val == ErrorCode.SUCCESS

    def test_busy_while_planning(self, system):
        with system.processes.explain():
            sent = time.perf_counter()
            far = system.plan_async(FAR_GOAL, client=0, max_iterations=20000, time_limit=60.0)
            near = system.plan_async(None, client=1)
            answered = {}
            for name, future in (("far", far), ("near", near)):
                future.add_done_callback(lambda _, name=name: answered.setdefault(name, time.perf_counter() - sent))
            responses = {"far": wait_until_done(far, 120.0, "far"), "near": wait_until_done(near, 120.0, "near")}
            wait_until(lambda: len(answered) == 2, 10.0, what="both done callbacks")
            codes = {k: r.error_code.val for k, r in responses.items()}
            busy = [k for k, c in codes.items() if c == ErrorCode.BUSY]
            assert len(busy) == 1, {k: (C.error_name(c), responses[k].message) for k, c in codes.items()}
            other = "far" if busy[0] == "near" else "near"
            assert codes[other] == ErrorCode.SUCCESS, responses[other].message
            assert "busy" in responses[busy[0]].message
            assert answered[busy[0]] < answered[other]                 # answered at once, not queued
            print(f"\nbusy answered after {answered[busy[0]]:.3f} s, the plan after {answered[other]:.2f} s")


# ====================================================================================================== controller
class TestExecuteTaskTrajectory:
    """execute_task_trajectory: feedback, result, the second goal, cancel."""

    def test_feedback_result_and_second_goal_rejected(self, system):
        with system.processes.explain():
            system.reset()
            response = system.plan()
            assert response.error_code.val == ErrorCode.SUCCESS, response.message
            trajectory = response.trajectory
            duration = seconds(trajectory.points[-1].time_from_start)
            feedback, second_feedback = [], []
            sent = time.perf_counter()
            handle = system.send(system.execute, ExecuteTaskTrajectory.Goal(trajectory=trajectory), feedback)
            assert handle.accepted
            # a second goal while the first executes: rejected, the first goes on
            wait_until(lambda: feedback, 30.0, what="the first feedback")
            second = system.send(system.execute, ExecuteTaskTrajectory.Goal(trajectory=trajectory), second_feedback)
            assert not second.accepted
            outcome = system.result_of(handle)
            assert outcome.status == GoalStatus.STATUS_SUCCEEDED, outcome.result.message
            result = outcome.result
            assert result.error_code.val == ErrorCode.SUCCESS, result.message
            assert duration <= result.executed_duration <= duration + 0.5
            # The origin is the stamp when it was in the future on receipt, else the receipt (the plan's stamp is
            # its start state's time, past after planning): then the first feedback, sent once the goal is
            # accepted, is at or after the origin on the controller's clock. Either way no feedback is further from
            # the origin than the simulated time since the goal was sent (at most real time, plus the simulator's
            # 50 ms catch-up and 0.5 s for the controller's clock lagging the simulation's).
            origin, stamp = seconds(result.origin), seconds(trajectory.header.stamp)
            if abs(origin - stamp) > 1e-6:
                assert origin > stamp and feedback[0][1].state == "executing"
                assert all(m.time_from_start >= 0.0 for _, m in feedback)
            assert all(m.time_from_start <= w - sent + 0.55 for w, m in feedback)
            assert not second_feedback
            # feedback at >= 5 Hz over the whole execution (10 Hz configured), with its fields consistent
            times = np.array([w for w, _ in feedback])
            rate = (len(times) - 1) / (times[-1] - times[0])
            gaps = np.diff(times)
            print(f"\nfeedback: {len(times)} messages, {rate:.1f} Hz, max gap {gaps.max() * 1000:.0f} ms; "
                  f"max tracking error {result.max_tracking_error * 1000:.2f} mm")
            assert rate >= 5.0 and gaps.max() < 1.0
            messages = [m for _, m in feedback]
            assert {m.state for m in messages} <= {"waiting", "executing"} and messages[-1].state == "executing"
            fractions = [m.fraction for m in messages]
            assert all(b >= a for a, b in zip(fractions, fractions[1:])) and fractions[-1] > 0.8
            assert all(m.duration == pytest.approx(duration) for m in messages)
            assert result.max_tracking_error >= max(m.max_tracking_error for m in messages)
            assert result.max_tracking_error < 0.05

    @staticmethod
    def move_under_way(system, loop):
        """From the reset start, a 0.5 m move along the pipe executing 1.4 s in: (reference, handle, feedback, its
        displacement)."""
        system.reset()
        tip = system.tip()
        displacement = 0.5 if tip[0] < -0.75 else -0.5
        reference = surface_move(loop, tip, (displacement, 0.0), 0.1, 3.0, 0.5)
        feedback = []
        handle = system.send(system.execute, ExecuteTaskTrajectory.Goal(trajectory=reference_msg(reference, loop)),
                             feedback)
        assert handle.accepted
        wait_until(lambda: feedback and feedback[-1][1].time_from_start > 1.4, 60.0, what="the move under way")
        return reference, handle, feedback, displacement

    def test_cancel_mid_execution_brakes_along_the_path_and_holds(self, system, loop):
        recorder = system.recorder
        with system.processes.explain():
            reference, handle, feedback, _ = self.move_under_way(system, loop)
            cancel = wait_until_done(system.on_executor(handle.cancel_goal_async), 30.0, "the cancel response")
            assert cancel.return_code == 0 and len(cancel.goals_canceling) == 1
            outcome = system.result_of(handle, 60.0)
            done = time.perf_counter()
            assert outcome.status == GoalStatus.STATUS_CANCELED, outcome.result.message
            result = outcome.result
            assert result.error_code.val == ErrorCode.CANCELED and "at rest" in result.message, result.message
            canceled_at = seconds(result.origin) + result.executed_duration
            # the reference braked from the cancel along its own path: the tip rests where the braked reference
            # does (core BrakingReference), far from the move's end, and stays within 1 cm of it
            braking = BrakingReference.of(reference, result.executed_duration, slice(0, 3),
                                          loop.simulator.control_period)
            held = braking.interpolate(braking.duration)[0][:3]
            end = reference.y[-1, :3]
            assert np.linalg.norm(held - end) > 0.1
            system.wait_sim_time(system.sim_now() + 1.0)
            after = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose", done)])
            during = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose")
                               if seconds(m.header.stamp) >= canceled_at])
            overshoot = np.linalg.norm(during - held, axis=1).max()
            drift = np.linalg.norm(after - held, axis=1)
            print(f"\ncancel at {result.executed_duration:.2f} s of {reference.t[-1]:.2f} s: braking overshoot "
                  f"{overshoot * 1000:.1f} mm, then at rest within {drift.max() * 1000:.2f} mm of where the braked "
                  f"reference rests (final {drift[-1] * 1000:.2f} mm; braking time {braking.duration:.2f} s)")
            assert drift.max() < 0.01
            assert status_of(recorder.last("controller_status"))["message"] == "idle"

    def test_a_goal_sent_while_stopping_takes_over_from_the_braking(self, system, loop):
        """Cancel a move; while the canceled goal waits for rest, a goal stamped ahead that starts where the braking
        rests is accepted at once: the canceled goal ends CANCELED saying so, the braking goes on until the new
        origin (the tip never leaves the braked path), and the new goal executes to its end."""
        recorder = system.recorder
        with system.processes.explain():
            reference, handle, feedback, displacement = self.move_under_way(system, loop)
            second_feedback = []
            wait_until_done(system.on_executor(handle.cancel_goal_async), 30.0, "the cancel response")
            stopping = wait_until(lambda: next((m for _, m in feedback if m.state == "stopping"), None), 30.0,
                                  what="the stopping feedback")
            braking = BrakingReference.of(reference, stopping.time_from_start, slice(0, 3),
                                          loop.simulator.control_period)
            held = braking.interpolate(braking.duration)[0][:3]
            # on along the move (not back towards the start: the next test's reset must be a state jump)
            back = surface_move(loop, held, (0.2 * displacement, 0.0), 0.1, 2.0, 0.5)
            message = reference_msg(back, loop)
            origin = system.sim_now() + 1.0
            message.header.stamp = C.time_msg(origin)
            second = system.send(system.execute, ExecuteTaskTrajectory.Goal(trajectory=message), second_feedback)
            assert second.accepted
            first = system.result_of(handle, 60.0)
            assert first.status == GoalStatus.STATUS_CANCELED
            assert "took over" in first.result.message, first.result.message
            outcome = system.result_of(second, 120.0)
            assert outcome.status == GoalStatus.STATUS_SUCCEEDED, outcome.result.message
            assert seconds(outcome.result.origin) == pytest.approx(origin)
            # until the new origin the tip stays on the braked path: within 1 cm of where the braking rests
            canceled_at = seconds(first.result.origin) + first.result.executed_duration
            waiting = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose")
                                if canceled_at + braking.duration <= seconds(m.header.stamp) < origin])
            assert waiting.size and np.linalg.norm(waiting - held, axis=1).max() < 0.01
            assert outcome.result.max_tracking_error < 0.01
            final = system.tip()
            assert np.linalg.norm(final - back.y[-1, :3]) < 0.01


# ====================================================================================================== planner action
class TestPlanAndExecute:
    """plan_and_execute: both phases, the controller restarted."""

    def test_feedback_across_both_phases(self, system):
        with system.processes.explain():
            system.reset()
            goal = PlanAndExecute.Goal(goal=pose(system.near_goal()))
            feedback = []
            handle = system.send(system.plan_and_execute, goal, feedback)
            assert handle.accepted
            outcome = system.result_of(handle)
            assert outcome.status == GoalStatus.STATUS_SUCCEEDED, outcome.result.message
            result = outcome.result
            assert result.error_code.val == ErrorCode.SUCCESS, result.message
            assert result.statistics.iterations >= 1 and len(result.trajectory.points) > 50
            phases = [m.phase for _, m in feedback]
            assert phases[0] == "planning" and phases[-1] == "executing"
            assert phases == sorted(phases, key=lambda p: p == "executing")       # planning, then executing
            executing = [m for _, m in feedback if m.phase == "executing"]
            assert executing[-1].fraction > 0.8 and executing[-1].planning_time > 0
            assert np.linalg.norm(system.tip() - np.array([goal.goal.pose.position.x, goal.goal.pose.position.y,
                                                           goal.goal.pose.position.z])) < 0.03

    def test_controller_restarted_mid_action_gives_an_aborted_result(self, system):
        processes = system.processes
        with processes.explain():
            system.reset()
            goal = PlanAndExecute.Goal(goal=pose(system.near_goal()))
            feedback = []
            handle = system.send(system.plan_and_execute, goal, feedback)
            assert handle.accepted
            wait_until(lambda: feedback and feedback[-1][1].phase == "executing"
                       and feedback[-1][1].state == "executing", 120.0, what="the execution under way")
            controller = next(p for p in processes.started if p.name == "controller" and p.alive())
            controller.kill()
            killed = time.perf_counter()
            restarted = processes.start("controller_node", name="controller")
            outcome = system.result_of(handle, 120.0)
            took = time.perf_counter() - killed
            result = outcome.result
            print(f"\ncontroller killed during plan_and_execute: {C.error_name(result.error_code.val)} after "
                  f"{took:.1f} s: {result.message}")
            assert outcome.status == GoalStatus.STATUS_ABORTED
            assert result.error_code.val == ErrorCode.CONTROLLER_LOST, result.message
            assert len(result.trajectory.points) > 0
            # the restarted controller takes over (holding), and serves the action again
            since = time.perf_counter()
            wait_until(lambda: any(status_of(m)["message"] == "idle"
                                   for _, m in system.recorder.get("controller_status", since)) and restarted.alive(),
                       STARTUP, what="the restarted controller holding")
            assert system.execute.wait_for_server(timeout_sec=STARTUP)


# ====================================================================================================== in-process
@pytest.fixture(scope="class")
def isolated(context):
    """A planner and a controller in this process, in namespace /isolated with their state topics remapped to
    ones nobody publishes: the current state never arrives."""
    from aerial_cap_planner.ros.controller_node import ControllerNode
    from aerial_cap_planner.ros.planner_node import PlannerNode
    remaps = ["--ros-args", "-r", "__ns:=/isolated", "-r", "odom:=/isolated/none/odom", "-r",
              "joint_states:=/isolated/none/joint_states"]
    planner = PlannerNode(context=context, cli_args=remaps)
    controller = ControllerNode(context=context, cli_args=remaps)
    spinner = ExecutorThread(context, [planner, controller])
    recorder = Recorder(context, "isolated_recorder")
    try:
        yield planner, controller, recorder
    finally:
        recorder.close()
        spinner.stop()
        for node in (planner, controller):
            node.close()
            node.destroy_node()


class TestWithoutState:
    """In-process nodes without state: NO_STATE from both, INTERNAL_ERROR from an injected fault."""

    def test_no_state_and_internal_error(self, isolated, monkeypatch):
        planner, _, recorder = isolated
        # The planner waits for a state within the request's budget: a short one here.
        request = PlanTaskTrajectory.Request(goal=pose([-0.7, 0.0, TIP_Z]), time_limit=3.0)
        response = recorder.call(PlanTaskTrajectory, "/isolated/plan_task_trajectory", request, timeout=60.0)
        assert response.error_code.val == ErrorCode.NO_STATE and "no current state" in response.message
        request.time_limit = 0.0

        # a fault inside the node: INTERNAL_ERROR, and the node goes on serving
        def broken(*args, **kwargs):
            raise RuntimeError("injected fault")
        # (the search runs in the planner's search process: the fault is injected where the node calls it)
        monkeypatch.setattr(planner._worker, "search", broken)
        request.start = pose(START_TIP)
        response = recorder.call(PlanTaskTrajectory, "/isolated/plan_task_trajectory", request, timeout=60.0)
        assert response.error_code.val == ErrorCode.INTERNAL_ERROR and "injected fault" in response.message
        monkeypatch.undo()
        response = recorder.call(PlanTaskTrajectory, "/isolated/plan_task_trajectory", request, timeout=120.0)
        assert response.error_code.val == ErrorCode.SUCCESS, response.message

    def test_controller_without_state_answers_no_state(self, isolated, loop):
        _, _, recorder = isolated
        client = ActionClient(recorder.node, ExecuteTaskTrajectory, "/isolated/execute_task_trajectory")
        try:
            assert client.wait_for_server(timeout_sec=60.0)
            reference = surface_move(loop, np.array([-1.0, 0.0, TIP_Z]), (0.3, 0.0), 0.1, 2.0, 0.5)
            goal = ExecuteTaskTrajectory.Goal(trajectory=reference_msg(reference, loop))
            executor = recorder.spinner.executor
            handle = wait_until_done(call_on_executor(executor, client.send_goal_async, goal), 30.0,
                                     "the goal response")
            assert handle.accepted
            outcome = wait_until_done(call_on_executor(executor, handle.get_result_async), 30.0, "the result")
            assert outcome.status == GoalStatus.STATUS_ABORTED
            assert outcome.result.error_code.val == ErrorCode.NO_STATE, outcome.result.message
        finally:
            client.destroy()
