"""simulator_node with `engine: mujoco` in lockstep with controller_node (both in this process): a surface move is
executed on MuJoCo's plant, the tip's contact wrench is published, and a reference through pipe's valve is reported
as a collision naming the shapes."""
from __future__ import annotations

import time

import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from aerial_cap_planner.ros import conversions as C  # noqa: E402
from ros_helpers import (executed_error, seconds, status_of, surface_move, wait_for_subscribers,  # noqa: E402
                         wait_until)
from test_ros_nodes import LOCKSTEP, current_tip, execute, nodes_in_process  # noqa: E402

pytestmark = pytest.mark.ros

MUJOCO = (*LOCKSTEP, Parameter("engine", value="mujoco"), Parameter("real_time_factor", value=0.0))


def simulator_statuses(recorder, since: float) -> list[dict]:
    return [status_of(m) for _, m in recorder.get("simulator_status", since)]


def test_surface_move_and_a_collision_on_mujoco(context, loop):
    with nodes_in_process(context, "mujoco_recorder", simulator=MUJOCO) as (_, _, recorder):
        recorder.record(WrenchStamped, "tip_contact_wrench")
        publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
        wait_for_subscribers(publisher)
        # Along the pipe's top, away from the valve: tracked as on the native plant, no collision.
        since = time.perf_counter()
        reference, origin, final = execute(recorder, publisher, loop, (0.15, 0.0), 1.0)
        _, error = executed_error(recorder.get("end_effector_pose"), reference, origin)
        assert error.size > 50 and error.max() < 0.01
        wrenches = recorder.get("tip_contact_wrench", since)
        assert len(wrenches) > 100 and all(m.header.frame_id == "world" for _, m in wrenches)
        # The pipe pushes the tip outwards (up on its top), never pulls.
        assert min(m.wrench.force.z for _, m in wrenches) >= 0.0
        status = wait_until(lambda: (simulator_statuses(recorder, time.perf_counter() - 1.5) or [None])[-1], 30.0,
                            what="a simulator_status")
        assert status["engine"] == "mujoco" and int(status["collisions"]) == 0, status
        assert int(status["lockstep_timeouts"]) == 0
        # Along the top through the valve (1 m ahead of the start): the tip runs into it. Only the report is
        # awaited: the controller may finish or give the reference up, either is fine here.
        tip = current_tip(recorder)
        assert tip[0] < -0.5
        collide = surface_move(loop, tip, (abs(tip[0]) + 0.1, 0.0), 0.2, 2.0, 0.3)
        publisher.publish(C.reference_to_msg(collide, loop.task_space.controller_task(),
                                             stamp=seconds(recorder.last("/clock").clock) + 0.5))

        def collided():
            for s in simulator_statuses(recorder, since):
                if int(s["collisions"]) > 0:
                    return s
            return None
        status = wait_until(collided, 60.0, what="a collision in simulator_status")
        shape, _, rest = status["last_collision"].partition(" touches ")
        assert shape in ("tip", "link2", "link1", "body") and rest.startswith("valve"), status
        assert float(status["collision_time"]) > 0.0
