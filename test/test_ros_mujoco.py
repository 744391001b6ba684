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


def test_contact_preload_keeps_the_tip_pressed_on_mujoco(context, loop):
    """controller_node's contact_preload (5e-5 m, bench-physics' default) on MuJoCo in lockstep: on a move along the
    pipe's top the surface pushes the tip in >= 99 % of the wrench samples (with the paper's reference, depth 0,
    65-81 % are measured, test_physics_preload.py), the executed tip within 1 mm of the planned, unpressed one."""
    import numpy as np

    from aerial_cap_planner.core.physics.preload import surface_normal
    preload = (Parameter("contact_preload", value=5e-5),)    # declared by the controller only
    with nodes_in_process(context, "mujoco_preload_recorder", common=preload, simulator=MUJOCO) as (_, ctrl, recorder):
        assert ctrl.get_parameter("contact_preload").value == 5e-5
        recorder.record(WrenchStamped, "tip_contact_wrench")
        publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
        wait_for_subscribers(publisher)
        reference, origin, _ = execute(recorder, publisher, loop, (0.15, 0.0), 1.0)
        _, error = executed_error(recorder.get("end_effector_pose"), reference, origin)
        assert error.size > 50 and error.max() < 1e-3
        rows = [(seconds(m.header.stamp), m.wrench.force) for _, m in recorder.get("tip_contact_wrench")]
        rows = [(t, np.array([f.x, f.y, f.z])) for t, f in rows if origin <= t <= origin + reference.t[-1]]
        assert len(rows) > 100
        tips = reference.interpolate(np.array([t for t, _ in rows]) - origin)[0][:, :3]
        normal = np.einsum("ij,ij->i", np.array([f for _, f in rows]), surface_normal(loop.task_space.surface, tips))
        assert float((normal > 0.0).mean()) >= 0.99, normal


def test_the_mujoco_plant_follows_the_live_scene(context, loop):
    """A scene published on `scene` (what planner_node latches) with a crate 1 m from the robot: the simulator
    compiles it into MuJoCo's model (simulator_status plant_scene_version; the crate a geom of the plant), the robot
    holding as before (the contact with a changed scene is test_mujoco_plant's)."""
    import numpy as np

    from aerial_cap_interfaces.msg import Scene
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from aerial_cap_planner.core.scene.live_scene import LiveScene, Pose, Primitive, SceneObject
    from aerial_cap_planner.ros.conversions.live_scene import scene_msg
    with nodes_in_process(context, "mujoco_scene_recorder", simulator=MUJOCO) as (sim, _, recorder):
        status = wait_until(lambda: (simulator_statuses(recorder, time.perf_counter() - 1.5) or [None])[-1], 60.0,
                            what="a simulator_status")
        assert int(status["plant_scene_version"]) == 0
        assert "crate" not in sim._engine.plant.scene.geom_label
        centre = tuple(float(x) for x in np.array(sim._q[:3]) + [0.0, 1.0, 0.5])
        snapshot = LiveScene(loop.scenario).apply([SceneObject("crate", primitives=(Primitive("box", (0.2, 0.2, 0.2)),),
                                                               pose=Pose(centre))])
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        publisher = recorder.publisher(Scene, "scene", latched)
        publisher.publish(scene_msg(snapshot, loop.scenario.name))
        since = time.perf_counter()
        status = wait_until(lambda: next((s for s in simulator_statuses(recorder, since)
                                          if int(s["plant_scene_version"]) == snapshot.version), None), 60.0,
                            what="the plant in the new scene")
        assert status["scene_version"] == str(snapshot.version)
        assert "crate" in sim._engine.plant.scene.geom_label
        assert "crate" not in status["touching"]
