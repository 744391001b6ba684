"""Execution monitoring (ros/execution_monitor.py): simulator, controller and planner as processes; while
plan_and_execute executes a plan along the pipe, an obstacle is inserted ahead of the robot through apply_scene:
the execution stops (the controller holds), the action ends with MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE and
a message naming the obstacle, and the tip rests before the obstacle."""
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
        for executable in ("simulator_node", "controller_node", "planner_node"):
            processes.start(executable, {"clearance": 0.0}, name=executable.split("_")[0])
        recorder = Recorder(context, "monitor_recorder")
        recorder.record(PoseStamped, "end_effector_pose")
        recorder.record(DiagnosticStatus, "controller_status", STATUS)
        recorder.record(DiagnosticStatus, "planner_status", STATUS)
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


@pytest.mark.ros
def test_an_inserted_obstacle_stops_the_executing_robot(system):
    processes, recorder = system
    executor = recorder.spinner.executor
    with processes.explain():
        client = ActionClient(recorder.node, PlanAndExecute, "plan_and_execute")
        assert client.wait_for_server(timeout_sec=60.0)
        goal = PlanAndExecute.Goal(seed=0)
        goal.goal.header.frame_id = "world"
        goal.goal.pose.position = Point(x=ALONG_GOAL[0], y=ALONG_GOAL[1], z=ALONG_GOAL[2])
        feedback = []
        sent = call_on_executor(executor, client.send_goal_async, goal,
                                feedback_callback=lambda m: feedback.append(m.feedback))
        handle = wait_until(lambda: sent.done() and sent.result(), 60.0, what="the goal response")
        assert handle.accepted
        start = tip_position(recorder.last("end_effector_pose"))
        wait_until(lambda: feedback and feedback[-1].phase == "executing"
                   and tip_position(recorder.last("end_effector_pose"))[0] > start[0] + 0.03, 300.0,
                   what="the robot moving along the plan")
        tip = tip_position(recorder.last("end_effector_pose"))
        blocker = [float(tip[0]) + 0.25, 0.0, 1.66]
        inserted = time.perf_counter()
        response = recorder.call(ApplyScene, "apply_scene", ApplyScene.Request(objects=[box_msg("blocker", blocker,
                                                                                                BLOCKER_SIZE)]))
        assert response.error_code.val == ErrorCode.SUCCESS, response.message
        result_future = call_on_executor(executor, handle.get_result_async)
        outcome = wait_until(lambda: result_future.done() and result_future.result(), 120.0, what="the result")
        ended = time.perf_counter()
        result = outcome.result
        assert result.error_code.val == ErrorCode.MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE, result.message
        assert "blocker" in result.message and "ahead on the motion being executed" in result.message
        assert result.executed_duration < float(result.trajectory.points[-1].time_from_start.sec) + 1.0
        # the robot brakes and rests before the blocker (the controller holds the tip where it was stopped)
        since = time.perf_counter()
        wait_until(lambda: any(status_of(m)["message"] == "idle" for _, m in recorder.get("controller_status", since)),
                   60.0, what="the controller holding")
        settle_until = time.perf_counter() + 2.0
        wait_until(lambda: time.perf_counter() > settle_until, 10.0, what="two more seconds of the hold")
        after = np.array([tip_position(m) for _, m in recorder.get("end_effector_pose", inserted)])
        front = blocker[0] - BLOCKER_SIZE[0] / 2 - load_scenario("pipe").tip_radius
        print(f"\nblocker at x = {blocker[0]:.3f} inserted with the tip at x = {tip[0]:.3f}; result after "
              f"{ended - inserted:.2f} s ({result.message}); the tip went no further than x = {after[:, 0].max():.3f}"
              f" ({front - after[:, 0].max():.3f} m before the blocker)")
        assert np.all(np.isfinite(after)) and after[:, 0].max() < front
        remove = CollisionObject(id="blocker", operation=CollisionObject.REMOVE)
        assert recorder.call(ApplyScene, "apply_scene", ApplyScene.Request(objects=[remove])).error_code.val == 1
