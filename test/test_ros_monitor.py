"""Execution monitoring (ros/execution_monitor.py): simulator, controller and planner as processes; while
plan_and_execute executes a plan along the pipe, an obstacle is inserted ahead of the robot through apply_scene:
the execution stops (the controller holds), the action ends with MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE and
a message naming the obstacle, and the tip rests before the obstacle; with `replan` the stopped robot is planned
again in the new scene and reaches the goal around the obstacle."""
from __future__ import annotations

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402).
from aerial_cap_interfaces.action import PlanAndExecute  # noqa: E402
from aerial_cap_interfaces.msg import CollisionObject, ErrorCode  # noqa: E402
from aerial_cap_interfaces.srv import ApplyScene  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from shape_msgs.msg import SolidPrimitive  # noqa: E402

from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.ros.node_runtime import call_on_executor  # noqa: E402
from ros_helpers import Processes, Recorder, status_of, tip_position, wait_until  # noqa: E402

STARTUP = 180.0
STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ALONG_GOAL = [-0.5, 0.0, 1.615]                    # pipe: 0.5 m along the top from the start (-1.0, 0, 1.615)
BLOCKER_SIZE = [0.06, 0.12, 0.12]                  # on top of the pipe, across the tip's way


@pytest.fixture(scope="module")
def system(context, tmp_path_factory):
    processes = Processes(tmp_path_factory.mktemp("monitor_nodes"))
    recorder = None
    try:
        # The simulator in lockstep with the controller: on a loaded machine the run slows down but the closed loop
        # (a control period per command, no step dropped) stays the one of 200 Hz; on the wall clock the
        # controller ran at 65-110 Hz at load 15-17 and its hold from ~0.4 m/s diverged. lockstep_timeout 5 s:
        # starting a Python process alone stalls the others by hundreds of ms here.
        processes.start("simulator_node", {"clearance": 0.0, "lockstep": "true", "lockstep_timeout": 5.0},
                        name="simulator")
        for executable in ("controller_node", "planner_node"):
            processes.start(executable, {"clearance": 0.0}, name=executable.split("_")[0])
        recorder = Recorder(context, "monitor_recorder")
        recorder.record(PoseStamped, "end_effector_pose")
        recorder.record(DiagnosticStatus, "controller_status", STATUS)
        recorder.record(DiagnosticStatus, "planner_status", STATUS)
        recorder.record(Path, "predicted_path", STATUS)
        with processes.explain():
            wait_until(lambda: any(status_of(m).get("current_state") == "received" and status_of(m).get(
                "search_process") == "ready" for _, m in recorder.get("planner_status")), STARTUP,
                what="the planner ready with the current state")
            wait_until(lambda: recorder.get("controller_status")
                       and status_of(recorder.last("controller_status"))["message"] == "idle", STARTUP,
                       what="the controller holding")
        yield processes, recorder
    finally:
        processes.stop_all()
        if recorder is not None:
            recorder.close()


def box_msg(oid: str, position, size) -> CollisionObject:
    msg = CollisionObject(id=oid, operation=CollisionObject.ADD)
    msg.header.frame_id = "world"
    msg.pose.position = Point(x=float(position[0]), y=float(position[1]), z=float(position[2]))
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[float(s) for s in size])]
    return msg


def insert_ahead_while_executing(recorder, client, name: str, ahead: float = 0.25):
    """Send plan_and_execute to ALONG_GOAL, insert a blocker on the predicted tip path `ahead` m (arc length) before
    the tip once it moves; (goal handle, blocker position, tip at insertion, perf_counter at insertion, applied
    version)."""
    executor = recorder.spinner.executor
    goal = PlanAndExecute.Goal(seed=0)
    goal.goal.header.frame_id = "world"
    goal.goal.pose.position = Point(x=ALONG_GOAL[0], y=ALONG_GOAL[1], z=ALONG_GOAL[2])
    feedback = []
    asked = time.perf_counter()
    sent = call_on_executor(executor, client.send_goal_async, goal,
                            feedback_callback=lambda m: feedback.append(m.feedback))
    handle = wait_until(lambda: sent.done() and sent.result(), 60.0, what="the goal response")
    assert handle.accepted
    start = tip_position(recorder.last("end_effector_pose"))
    wait_until(lambda: feedback and feedback[-1].phase == "executing"
               and tip_position(recorder.last("end_effector_pose"))[0] > start[0] + 0.03, 300.0,
               what="the robot moving along the plan")
    tip = tip_position(recorder.last("end_effector_pose"))
    path = wait_until(lambda: recorder.get("predicted_path", asked), 30.0, what="the plan's predicted path")[-1][1]
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    here = int(np.argmin(np.linalg.norm(xyz - tip, axis=1)))
    ahead_k = min(int(np.searchsorted(arc, arc[here] + ahead)), len(xyz) - 1)
    blocker = xyz[ahead_k].tolist()             # centred on the path: the tip would pass through it
    inserted = time.perf_counter()
    response = recorder.call(ApplyScene, "apply_scene", ApplyScene.Request(objects=[box_msg(name, blocker,
                                                                                            BLOCKER_SIZE)]))
    assert response.error_code.val == ErrorCode.SUCCESS, response.message
    return handle, blocker, tip, inserted, response.version


def result_of(recorder, handle, timeout: float = 300.0):
    future = call_on_executor(recorder.spinner.executor, handle.get_result_async)
    return wait_until(lambda: future.done() and future.result(), timeout, what="the result").result


def remove(recorder, name: str) -> None:
    request = ApplyScene.Request(objects=[CollisionObject(id=name, operation=CollisionObject.REMOVE)])
    assert recorder.call(ApplyScene, "apply_scene", request).error_code.val == ErrorCode.SUCCESS


def wait_holding(recorder, since: float) -> None:
    wait_until(lambda: any(status_of(m)["message"] == "idle" for _, m in recorder.get("controller_status", since)),
               60.0, what="the controller holding")


@pytest.mark.ros
def test_an_inserted_obstacle_stops_the_executing_robot(system):
    processes, recorder = system
    with processes.explain():
        client = ActionClient(recorder.node, PlanAndExecute, "plan_and_execute")
        assert client.wait_for_server(timeout_sec=60.0)
        handle, blocker, tip, inserted, _ = insert_ahead_while_executing(recorder, client, "blocker")
        result = result_of(recorder, handle)
        ended = time.perf_counter()
        assert result.error_code.val == ErrorCode.MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE, result.message
        assert "blocker" in result.message and "ahead on the motion being executed" in result.message
        # the robot brakes and rests before the blocker (the controller brakes the plan along its path, holds)
        wait_holding(recorder, time.perf_counter())
        held_at = stamp_of(recorder.last("end_effector_pose"))
        wait_until(lambda: stamp_of(recorder.last("end_effector_pose")) > held_at + 2.0, 120.0,
                   what="two more simulated seconds of the hold")
        after = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose", inserted)])
        front = blocker[0] - BLOCKER_SIZE[0] / 2 - load_scenario("pipe").tip_radius
        print(f"\nblocker at x = {blocker[0]:.3f} inserted with the tip at x = {tip[0]:.3f}; result after "
              f"{ended - inserted:.2f} s ({result.message}); the tip went no further than x = {after[:, 0].max():.3f}"
              f" ({front - after[:, 0].max():.3f} m before the blocker)")
        assert np.all(np.isfinite(after)) and after[:, 0].max() < front
        remove(recorder, "blocker")


@pytest.mark.ros
def test_with_replan_the_stopped_robot_goes_around_and_reaches_the_goal(system):
    processes, recorder = system
    with processes.explain():
        set_parameters(recorder, "/planner", replan=True)
        client = ActionClient(recorder.node, PlanAndExecute, "plan_and_execute")
        assert client.wait_for_server(timeout_sec=60.0)
        wait_holding(recorder, time.perf_counter())
        handle, blocker, tip, inserted, version = insert_ahead_while_executing(recorder, client, "second_blocker")
        result = result_of(recorder, handle)
        ended = time.perf_counter()
        assert result.error_code.val == ErrorCode.SUCCESS, result.message
        assert result.message.startswith("replanned 1 time(s) after: scene version") and "second_blocker" in \
            result.message
        assert result.statistics.scene_version == version          # the new plan was made in the new scene
        final = tip_position(recorder.last("end_effector_pose"))
        assert np.linalg.norm(final - np.asarray(ALONG_GOAL)) < 0.03
        after = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose", inserted)])
        # The tip sphere against the box (the distance of its centre to the box, not to the box's bounding box
        # grown by the radius, whose edges and corners the sphere does not reach): these nodes plan with clearance
        # 0, so a plan may graze the blocker and the execution's tracking error (< 1 mm here) press into it.
        low = np.asarray(blocker) - np.asarray(BLOCKER_SIZE) / 2
        high = np.asarray(blocker) + np.asarray(BLOCKER_SIZE) / 2
        gap = np.linalg.norm(np.maximum(0.0, np.maximum(low - after, after - high)), axis=1)
        radius = load_scenario("pipe").tip_radius
        print(f"\nreplanned around the blocker at x = {blocker[0]:.3f}: goal reached {ended - inserted:.2f} s after "
              f"the insertion, {np.linalg.norm(final - np.asarray(ALONG_GOAL)) * 1000:.1f} mm from it; the tip's "
              f"surface came within {(gap.min() - radius) * 1000:.2f} mm of the blocker")
        assert gap.min() > radius - 0.002              # the tip never entered the blocker (beyond the tracking error)
        remove(recorder, "second_blocker")
        set_parameters(recorder, "/planner", replan=False)


def stamp_of(pose: PoseStamped) -> float:
    """The message's simulated time [s] (the simulator's clock in lockstep)."""
    return pose.header.stamp.sec + 1e-9 * pose.header.stamp.nanosec


def set_parameters(recorder, node: str, **values) -> None:
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    request = SetParameters.Request(parameters=[
        ParameterMsg(name=k, value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v))
        for k, v in values.items()])
    response = recorder.call(SetParameters, f"{node}/set_parameters", request)
    assert all(r.successful for r in response.results), response.results
