"""The live planning scene in the nodes (ros/scene_server.py, ros/conversions/live_scene.py): the message
conversions without DDS, then planner, simulator and controller nodes constructed in this process: ADD / MOVE /
APPEND / REMOVE through get_scene, an atomic refusal, the same version in the three nodes, and a plan after an ADD
that blocks the old path (pipe: a small crate on top of the pipe between the start and a goal 0.3 m along it).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402).
from aerial_cap_interfaces.msg import CollisionObject, ErrorCode, Scene  # noqa: E402
from aerial_cap_interfaces.srv import ApplyScene, GetScene, PlanTaskTrajectory  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from shape_msgs.msg import Mesh, MeshTriangle, Plane, SolidPrimitive  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from aerial_cap_planner.core.scene.live_scene import LiveScene, SceneError, SceneErrorCode  # noqa: E402
from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.ros.conversions.live_scene import (  # noqa: E402
    scene_msg,
    scene_object_from_msg,
    scene_objects_from_msgs,
    snapshot_from_scene_msg,
)
from ros_helpers import ExecutorThread, Recorder, status_of, stop_in_process, wait_until  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STARTUP = 120.0
NEAR_GOAL = [-0.7, 0.0, 1.615]                     # pipe: 0.3 m along the top from the start (-1.0, 0, 1.615)
CRATE = ([-0.85, 0.0, 1.66], [0.06, 0.12, 0.12])   # on top of the pipe, across the straight path to NEAR_GOAL


def box_msg(oid: str, position, size, operation=CollisionObject.ADD, frame: str = "world") -> CollisionObject:
    msg = CollisionObject(id=oid, operation=operation)
    msg.header.frame_id = frame
    msg.pose.position = Point(x=float(position[0]), y=float(position[1]), z=float(position[2]))
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[float(s) for s in size])]
    return msg


# ====================================================================================================== no DDS
def test_collision_object_conversions():
    msg = CollisionObject(id="rack")
    msg.pose.position.x = 1.0
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.CYLINDER, dimensions=[0.5, 0.1]),
                      SolidPrimitive(type=CollisionObject.CAPSULE, dimensions=[0.4, 0.05]),
                      SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[0.2])]
    msg.primitive_poses = [Pose(position=Point(z=0.3))]
    msg.meshes = [Mesh(vertices=[Point(), Point(x=1.0), Point(y=1.0)],
                       triangles=[MeshTriangle(vertex_indices=[0, 1, 2])])]
    msg.planes = [Plane(coef=[0.0, 0.0, 1.0, -0.5])]
    obj = scene_object_from_msg(msg)
    assert [p.kind for p in obj.primitives] == ["cylinder", "capsule", "sphere"]
    assert obj.primitives[0].dimensions == (0.1, 0.5) and obj.primitives[1].dimensions == (0.05, 0.4)
    assert obj.primitives[0].pose.position == (0.0, 0.0, 0.3) and obj.primitives[1].pose.position == (0.0, 0.0, 0.0)
    assert obj.meshes[0].triangles.tolist() == [[0, 1, 2]] and obj.planes[0].coefficients == (0.0, 0.0, 1.0, -0.5)
    scenario = load_scenario("pipe")
    scene = LiveScene(scenario)
    snapshot = scene.apply([obj])
    back = snapshot_from_scene_msg(scene_msg(snapshot, "pipe", 1.5))
    assert back.version == snapshot.version == 1
    assert [e.id for e in back.entries] == [e.id for e in snapshot.entries]
    assert [o.name for o in back.obstacles] == [o.name for o in snapshot.obstacles]
    for a, b in zip(back.obstacles, snapshot.obstacles):
        assert a.kind == b.kind and a.placement.isApprox(b.placement, 1e-12) and a.size == pytest.approx(b.size)
        if a.kind == "plane":
            np.testing.assert_allclose(a.normal, b.normal, atol=1e-12)
            assert a.offset == pytest.approx(b.offset)
    # a primitive type the scene does not know is named by the scene's validation, with its field
    bad = CollisionObject(id="cone", primitives=[SolidPrimitive(type=SolidPrimitive.CONE, dimensions=[1.0, 1.0])])
    with pytest.raises(SceneError) as error:
        scene.apply(scene_objects_from_msgs([bad]))
    assert error.value.code == SceneErrorCode.INVALID_SHAPE and "primitives[0].type" in str(error.value)
    extra = box_msg("crate", [5, 5, 1], [0.1, 0.1, 0.1])
    extra.primitive_poses = [Pose(), Pose()]
    with pytest.raises(SceneError, match="primitive_poses"):
        scene_objects_from_msgs([extra])
    assert scene.version == 1
    # a point cloud's OcTree travels as voxel_size + voxels
    voxels = [Point(x=3.025, y=1.025, z=0.025), Point(x=3.075, y=1.025, z=0.025)]
    cloud = CollisionObject(id="point_cloud", voxel_size=0.05, voxels=voxels)
    snapshot = scene.apply(scene_objects_from_msgs([cloud]))
    back = snapshot_from_scene_msg(scene_msg(snapshot, "pipe")).entry("point_cloud")
    assert back.obstacles[0].kind == "octree" and back.voxels.resolution == 0.05
    np.testing.assert_allclose(back.voxels.centres, [[3.025, 1.025, 0.025], [3.075, 1.025, 0.025]])
    with pytest.raises(SceneError) as error:
        scene.apply(scene_objects_from_msgs([CollisionObject(id="empty_cloud", voxel_size=0.05)]))
    assert error.value.code == SceneErrorCode.INVALID_CLOUD and "voxels" in str(error.value)


# ====================================================================================================== in-process
@pytest.fixture(scope="module")
def system(context):
    from aerial_cap_planner.ros.controller_node import ControllerNode
    from aerial_cap_planner.ros.planner_node import PlannerNode
    from aerial_cap_planner.ros.simulator_node import SimulatorNode
    common = [Parameter("clearance", value=0.0)]
    simulator = SimulatorNode(context=context, parameter_overrides=common)
    controller = ControllerNode(context=context, parameter_overrides=common + [Parameter("use_sim_time", value=True)])
    planner = PlannerNode(context=context, parameter_overrides=common + [Parameter("use_sim_time", value=True),
                                                                         Parameter("time_limit", value=120.0)])
    spinners = [ExecutorThread(context, [node]) for node in (simulator, controller, planner)]
    recorder = Recorder(context, "scene_recorder")
    recorder.record(DiagnosticStatus, "planner_status", STATUS)
    recorder.record(DiagnosticStatus, "simulator_status")
    recorder.record(DiagnosticStatus, "controller_status", STATUS)
    recorder.record(Scene, "scene", LATCHED)
    recorder.record(MarkerArray, "scene_markers", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                                             durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        wait_until(lambda: any(status_of(m).get("current_state") == "received" for _, m in
                               recorder.get("planner_status")), STARTUP, what="the planner has the current state")
        yield simulator, controller, planner, recorder
    finally:
        stop_in_process(recorder, spinners, (planner, controller, simulator))


def apply(recorder, *objects) -> ApplyScene.Response:
    return recorder.call(ApplyScene, "apply_scene", ApplyScene.Request(objects=list(objects)))


def get_scene(recorder) -> Scene:
    return recorder.call(GetScene, "get_scene", GetScene.Request()).scene


def objects_of(scene: Scene) -> dict:
    return {o.id: o for o in scene.objects}


def versions_reported(recorder, version: int) -> bool:
    """Every node reports `version`: the latched scene, the simulator's and the controller's status."""
    scene = recorder.last("scene")
    sim = recorder.last("simulator_status")
    ctrl = recorder.last("controller_status")
    return (scene is not None and scene.version == version and sim is not None and ctrl is not None
            and int(status_of(sim)["scene_version"]) == version and int(status_of(ctrl)["scene_version"]) == version)


def plan(recorder, goal) -> PlanTaskTrajectory.Response:
    request = PlanTaskTrajectory.Request(seed=0)
    request.goal = PoseStamped()
    request.goal.header.frame_id = "world"
    request.goal.pose.position = Point(x=goal[0], y=goal[1], z=goal[2])
    return recorder.call(PlanTaskTrajectory, "plan_task_trajectory", request, timeout=300.0)


def through_box(path, position, size, margin: float) -> bool:
    tip = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
    return bool(np.all(np.abs(tip - np.asarray(position)) < np.asarray(size) / 2 + margin, axis=1).any())


@pytest.mark.ros
class TestLiveScene:
    """The scene served by the planner node, mirrored by the simulator and the controller."""

    def test_seeded_from_the_scenario(self, system):
        _, _, _, recorder = system
        scene = get_scene(recorder)
        scenario = load_scenario("pipe")
        assert scene.scenario == "pipe" and scene.version == 0
        assert [o.id for o in scene.objects] == [o.name for o in scenario.obstacles]
        assert objects_of(scene)["pipe"].inspection
        wait_until(lambda: versions_reported(recorder, 0), 60.0, what="version 0 everywhere")

    def test_add_move_append_remove_round_trip(self, system):
        _, _, _, recorder = system
        v0 = get_scene(recorder).version
        response = apply(recorder, box_msg("crate", [3.0, 1.0, 0.5], [0.2, 0.2, 0.2]))
        assert response.error_code.val == ErrorCode.SUCCESS and response.version == v0 + 1, response.message
        crate = objects_of(get_scene(recorder))["crate"]
        assert crate.pose.position.x == 3.0 and list(crate.primitives[0].dimensions) == [0.2, 0.2, 0.2]
        move = CollisionObject(id="crate", operation=CollisionObject.MOVE)
        move.pose.position = Point(x=3.0, y=1.5, z=0.5)
        move.pose.orientation = Quaternion(z=math.sin(0.25), w=math.cos(0.25))
        assert apply(recorder, move).error_code.val == ErrorCode.SUCCESS
        crate = objects_of(get_scene(recorder))["crate"]
        assert crate.pose.position.y == 1.5 and crate.pose.orientation.z == pytest.approx(math.sin(0.25))
        append = CollisionObject(id="crate", operation=CollisionObject.APPEND)
        append.primitives = [SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[0.1])]
        append.primitive_poses = [Pose(position=Point(z=0.3))]
        assert apply(recorder, append).error_code.val == ErrorCode.SUCCESS
        scene = get_scene(recorder)
        crate = objects_of(scene)["crate"]
        assert [p.type for p in crate.primitives] == [SolidPrimitive.BOX, SolidPrimitive.SPHERE]
        assert crate.primitive_poses[1].position.z == pytest.approx(0.3)
        markers = wait_until(lambda: (m := recorder.last("scene_markers")) is not None
                             and any(k.text == "crate/1" for k in m.markers) and m, 30.0, what="crate drawn")
        assert markers.markers[0].action == Marker.DELETEALL
        response = apply(recorder, CollisionObject(id="crate", operation=CollisionObject.REMOVE))
        assert response.error_code.val == ErrorCode.SUCCESS and response.version == v0 + 4
        scene = get_scene(recorder)
        assert "crate" not in objects_of(scene) and scene.version == v0 + 4
        wait_until(lambda: versions_reported(recorder, v0 + 4), 60.0, what="the new version in every node")

    def test_a_bad_list_is_refused_whole(self, system):
        _, _, _, recorder = system
        before = get_scene(recorder)
        nan = box_msg("nan_box", [0.0, 1.0, float("nan")], [0.1, 0.1, 0.1])
        response = apply(recorder, box_msg("good", [3.0, -1.0, 0.5], [0.1, 0.1, 0.1]), nan)
        assert response.error_code.val == ErrorCode.INVALID_POSE, response.message
        assert "'nan_box'" in response.message and "pose.position[2]" in response.message
        assert response.version == before.version
        flat = box_msg("flat", [3.0, 1.0, 0.5], [0.1, 0.0, 0.1])
        response = apply(recorder, flat)
        assert response.error_code.val == ErrorCode.INVALID_SHAPE and "primitives[0].dimensions[1]" in response.message
        unknown = CollisionObject(id="ghost", operation=CollisionObject.REMOVE)
        assert apply(recorder, unknown).error_code.val == ErrorCode.UNKNOWN_OBJECT
        frame = box_msg("elsewhere", [3.0, 1.0, 0.5], [0.1, 0.1, 0.1], frame="map")
        assert apply(recorder, frame).error_code.val == ErrorCode.UNKNOWN_FRAME
        around = box_msg("around_robot", [-1.0, 0.0, 2.0], [1.5, 1.5, 1.0])       # the vehicle is inside it
        response = apply(recorder, around)
        assert response.error_code.val == ErrorCode.ROBOT_IN_COLLISION and "around_robot" in response.message
        after = get_scene(recorder)
        assert after.version == before.version and [o.id for o in after.objects] == [o.id for o in before.objects]
        # fire and forget: a refused change is logged, the scene stays; a good one applies
        publisher = recorder.publisher(CollisionObject, "collision_object")
        wait_until(lambda: publisher.get_subscription_count() >= 1, 30.0, what="the planner's subscription")
        publisher.publish(nan)
        publisher.publish(box_msg("topic_box", [3.0, -1.0, 0.5], [0.1, 0.1, 0.1]))
        wait_until(lambda: "topic_box" in objects_of(get_scene(recorder)), 30.0, what="the topic's change")
        scene = get_scene(recorder)
        assert scene.version == before.version + 1 and "nan_box" not in objects_of(scene)
        remove = CollisionObject(id="topic_box", operation=CollisionObject.REMOVE)
        assert apply(recorder, remove).error_code.val == ErrorCode.SUCCESS

    def test_plan_after_an_add_avoids_the_new_obstacle(self, system):
        _, _, _, recorder = system
        before = plan(recorder, NEAR_GOAL)
        assert before.error_code.val == ErrorCode.SUCCESS, before.message
        assert before.statistics.scene_version == get_scene(recorder).version
        position, size = CRATE
        assert through_box(before.predicted_tip_path, position, size, 0.0), "the crate must block the old path"
        response = apply(recorder, box_msg("crate", position, size))
        assert response.error_code.val == ErrorCode.SUCCESS, response.message
        after = plan(recorder, NEAR_GOAL)
        assert after.error_code.val == ErrorCode.SUCCESS, after.message
        assert after.statistics.scene_version == response.version
        assert after.statistics.min_clearance >= 0.0
        tip_radius = load_scenario("pipe").tip_radius
        assert not through_box(after.predicted_tip_path, position, size, tip_radius)
        wait_until(lambda: versions_reported(recorder, response.version), 60.0, what="the crate's version")
        assert apply(recorder, CollisionObject(id="crate", operation=CollisionObject.REMOVE)).error_code.val == 1
