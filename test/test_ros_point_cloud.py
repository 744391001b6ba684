"""The planner node's point-cloud input (ros/point_cloud_input.py): planner and simulator nodes in this process, a
PointCloud2 of a crate on the pipe plus points on the robot, in `world` and in `base_link`; the occupancy is the
scene object `point_cloud` without the robot's points, bad clouds are refused with the scene unchanged, and a plan
made after the cloud avoids the crate."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

rclpy = pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402).
from aerial_cap_interfaces.msg import ErrorCode, Scene  # noqa: E402
from aerial_cap_interfaces.srv import GetScene, PlanTaskTrajectory  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402

from aerial_cap_planner.core.scene.point_cloud import SelfFilter, voxelize  # noqa: E402
from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.ros import conversions as C  # noqa: E402
from aerial_cap_planner.ros.conversions.live_scene import point_cloud_msg  # noqa: E402
from ros_helpers import ExecutorThread, Recorder, status_of, stop_in_process, wait_until  # noqa: E402

STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RESOLUTION = 0.02
MAX_POINTS = 20000
CRATE_LOW, CRATE_HIGH = np.array([-0.88, -0.06, 1.60]), np.array([-0.82, 0.06, 1.72])
NEAR_GOAL = [-0.7, 0.0, 1.615]


def crate_points(spacing: float = 0.005) -> np.ndarray:
    axes = [np.arange(lo + spacing / 2, hi, spacing) for lo, hi in zip(CRATE_LOW, CRATE_HIGH)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@pytest.fixture(scope="module")
def system(context):
    from aerial_cap_planner.ros.planner_node import PlannerNode
    from aerial_cap_planner.ros.simulator_node import SimulatorNode
    simulator = SimulatorNode(context=context, parameter_overrides=[Parameter("clearance", value=0.0)])
    planner = PlannerNode(context=context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("clearance", value=0.0), Parameter("time_limit", value=120.0),
        Parameter("point_cloud_topic", value="cloud"), Parameter("point_cloud_max_points", value=MAX_POINTS),
        Parameter("point_cloud_period", value=0.0), Parameter("point_cloud_resolution", value=RESOLUTION)])
    spinners = [ExecutorThread(context, [node]) for node in (simulator, planner)]
    recorder = Recorder(context, "cloud_recorder")
    recorder.record(DiagnosticStatus, "planner_status", STATUS)
    recorder.record(Odometry, "odom")
    recorder.record(Scene, "scene", LATCHED)
    try:
        wait_until(lambda: any(status_of(m).get("current_state") == "received" for _, m in
                               recorder.get("planner_status")), 120.0, what="the planner has the current state")
        publisher = recorder.publisher(PointCloud2, "cloud")
        wait_until(lambda: publisher.get_subscription_count() >= 1, 30.0, what="the planner's cloud subscription")
        yield planner, recorder, publisher
    finally:
        stop_in_process(recorder, spinners, (planner, simulator))


def latest_state(recorder):
    odom = recorder.last("odom")
    return C.seconds(odom.header.stamp), odom


def scene_now(recorder) -> Scene:
    return recorder.call(GetScene, "get_scene", GetScene.Request()).scene


def cloud_object(scene: Scene):
    return next((o for o in scene.objects if o.id == "point_cloud"), None)


def send_and_wait(planner, publisher, msg, what: str):
    """Publish a cloud and wait until the planner has processed it (applied or refused)."""
    done = planner._clouds.counters["applied"] + planner._clouds.counters["refused"]
    publisher.publish(msg)
    wait_until(lambda: planner._clouds.counters["applied"] + planner._clouds.counters["refused"] > done, 60.0,
               what=what)


@pytest.mark.ros
class TestPointCloud:
    """Clouds published to one in-process planner node: applied as the scene's voxels, or refused."""

    def test_world_cloud_without_the_robots_points(self, system):
        planner, recorder, publisher = system
        scenario = load_scenario("pipe")
        t, odom = latest_state(recorder)
        q = planner._clouds.state_at(t)
        robot_filter = SelfFilter(scenario.robot)
        rng = np.random.default_rng(0)
        around = q[:3] + rng.uniform(-0.6, 0.6, size=(20000, 3))
        on_robot = around[robot_filter.inside(q, around, 0.0)]
        assert len(on_robot) > 100
        crate = crate_points()
        before = scene_now(recorder).version
        send_and_wait(planner, publisher, point_cloud_msg(np.concatenate([crate, on_robot]), "world", t),
                      "the world cloud")
        scene = wait_until(lambda: (s := scene_now(recorder)).version > before and s, 30.0, what="the cloud's scene")
        obj = cloud_object(scene)
        assert obj is not None and obj.voxel_size == pytest.approx(RESOLUTION), planner._clouds.last_reason
        centres = np.array([[p.x, p.y, p.z] for p in obj.voxels])
        expected = voxelize(crate.astype(np.float32).astype(float), RESOLUTION)
        assert len(centres) == len(expected)
        np.testing.assert_allclose(np.sort(centres, axis=0), np.sort(expected, axis=0), atol=1e-9)
        assert not robot_filter.inside(q, centres, 0.0).any()
        assert planner._clouds.report.self_filtered >= len(on_robot)
        # the simulator and anyone else get it on `scene` (the OcTree as voxels)
        wait_until(lambda: (m := recorder.last("scene")) is not None and m.version == scene.version, 30.0,
                   what="the latched scene")

    def test_body_frame_cloud_placed_with_the_state_at_its_stamp(self, system):
        planner, recorder, publisher = system
        t, odom = latest_state(recorder)
        p, o = odom.pose.pose.position, odom.pose.pose.orientation
        rotation = pin.Quaternion(o.w, o.x, o.y, o.z).normalized().matrix()
        crate = crate_points()
        body = (crate - np.array([p.x, p.y, p.z])) @ rotation          # R^T (p - t)
        before = scene_now(recorder).version
        send_and_wait(planner, publisher, point_cloud_msg(body, "base_link", t), "the body-frame cloud")
        scene = wait_until(lambda: (s := scene_now(recorder)).version > before and s, 30.0, what="the cloud's scene")
        centres = np.array([[v.x, v.y, v.z] for v in cloud_object(scene).voxels])
        expected = voxelize(crate, RESOLUTION)
        same = {tuple(np.round(c / RESOLUTION - 0.5).astype(int)) for c in centres}
        wanted = {tuple(np.round(c / RESOLUTION - 0.5).astype(int)) for c in expected}
        # float32 and the state recorded at the stamp: the cells on the crate's faces may differ
        assert len(same & wanted) >= 0.9 * len(wanted) and len(same - wanted) <= 0.1 * len(wanted)

    def test_bad_clouds_are_refused_and_the_scene_unchanged(self, system):
        planner, recorder, publisher = system
        t, _ = latest_state(recorder)
        before = scene_now(recorder)
        refused = planner._clouds.counters["refused"]
        send_and_wait(planner, publisher, point_cloud_msg(crate_points(), "map", t), "the map-frame cloud")
        assert "frame 'map' unknown" in planner._clouds.last_reason
        huge = np.zeros((10 * MAX_POINTS + 1, 3))
        send_and_wait(planner, publisher, point_cloud_msg(huge, "world", t), "the huge cloud")
        assert "refused" in planner._clouds.last_reason and str(10 * MAX_POINTS + 1) in planner._clouds.last_reason
        flat = point_cloud_msg(crate_points(), "world", t)
        flat.fields = [PointField(name=a, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                       for i, a in enumerate("xy")]
        send_and_wait(planner, publisher, flat, "the cloud without z")
        assert "no z field" in planner._clouds.last_reason
        send_and_wait(planner, publisher, point_cloud_msg(crate_points(), "world", t - 100.0), "the old cloud")
        assert "no state within" in planner._clouds.last_reason
        assert planner._clouds.counters["refused"] == refused + 4
        assert scene_now(recorder).version == before.version

    def test_a_best_effort_publisher_is_reported_as_not_matching(self, system):
        """The cloud subscription is reliable (point_cloud_reliability): a best-effort publisher never delivers to
        it, and the planner says so (logged, counted) instead of waiting silently."""
        from rclpy.qos import QoSProfile as Profile
        planner, recorder, _ = system
        best_effort = recorder.publisher(PointCloud2, "cloud", Profile(depth=1,
                                                                       reliability=ReliabilityPolicy.BEST_EFFORT))
        wait_until(lambda: planner._clouds.counters["incompatible_publishers"] >= 1, 30.0,
                   what="the incompatible QoS event")
        assert best_effort.get_subscription_count() == 0
        recorder.node.destroy_publisher(best_effort)

    def test_a_plan_after_the_cloud_avoids_the_crate(self, system):
        planner, recorder, publisher = system
        t, _ = latest_state(recorder)
        send_and_wait(planner, publisher, point_cloud_msg(crate_points(), "world", t), "the crate cloud")
        version = scene_now(recorder).version
        assert cloud_object(scene_now(recorder)) is not None
        request = PlanTaskTrajectory.Request(seed=0)
        request.goal = PoseStamped()
        request.goal.header.frame_id = "world"
        request.goal.pose.position = Point(x=NEAR_GOAL[0], y=NEAR_GOAL[1], z=NEAR_GOAL[2])
        response = recorder.call(PlanTaskTrajectory, "plan_task_trajectory", request, timeout=300.0)
        assert response.error_code.val == ErrorCode.SUCCESS, response.message
        assert response.statistics.scene_version == version and response.statistics.min_clearance >= 0.0
        tip = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                        for p in response.predicted_tip_path.poses])
        radius = load_scenario("pipe").tip_radius
        inside = np.all((tip > CRATE_LOW - radius) & (tip < CRATE_HIGH + radius), axis=1)
        assert not inside.any()
