"""aerial_cap_planner.ros.conversions: messages <-> core quantities (message classes only, no node, no DDS)."""
import numpy as np
import pytest

pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402): without rclpy this module is skipped,
# not an import error.
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop  # noqa: E402
from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.core.planning.task_space import hover_then_move  # noqa: E402
from aerial_cap_planner.core.control.tasks import Task  # noqa: E402
from aerial_cap_planner.ros import conversions as C  # noqa: E402


@pytest.fixture(scope="module")
def pipe():
    loop = ClosedLoop.build(load_scenario("pipe"))
    x0 = loop.search_point(loop.scenario.start_tip)
    reference = hover_then_move(loop.task_space, x0, x0 + np.array([0.3, 0.4]), 0.1, 1.0, dt=0.01, settle=0.1)
    return loop, reference


def test_reference_round_trip_with_pointing(pipe):
    loop, reference = pipe
    task = loop.task_space.controller_task()
    msg = C.reference_to_msg(reference, task, stamp=12.5)
    assert msg.header.frame_id == "world" and msg.joint_names == ["end_effector"]
    assert len(msg.points) == reference.t.shape[0]
    parsed = C.reference_from_msg(msg, task)
    assert parsed.task == task and parsed.stamp == pytest.approx(12.5) and not parsed.has_base
    np.testing.assert_allclose(parsed.reference.t, reference.t - reference.t[0], atol=1e-9)
    np.testing.assert_allclose(parsed.reference.y, reference.y, atol=1e-12)
    np.testing.assert_allclose(parsed.reference.yd, reference.yd, atol=1e-12)
    np.testing.assert_allclose(parsed.reference.ydd, reference.ydd, atol=1e-12)
    # The orientation's x axis is the pointing direction.
    rot = msg.points[40].transforms[0].rotation
    axis = C.axis_x(np.array([[rot.x, rot.y, rot.z, rot.w]]))[0]
    np.testing.assert_allclose(axis, reference.y[40, 3:6], atol=1e-12)


def test_pointing_derivatives_from_angular_velocity_match_finite_differences():
    rng = np.random.default_rng(3)
    omega, alpha = rng.normal(size=3), rng.normal(size=3)
    a0 = rng.normal(size=3)
    a0 /= np.linalg.norm(a0)

    def axis(t):
        import pinocchio as pin
        w = omega * t + 0.5 * alpha * t * t     # rotation vector, exact to second order in t for small t
        return pin.exp3(w) @ a0

    h = 1e-4
    a, a_dot, a_ddot = C.pointing_from_angular(a0[None], omega[None], alpha[None])
    np.testing.assert_allclose(a_dot[0], (axis(h) - axis(-h)) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(a_ddot[0], (axis(h) - 2 * a0 + axis(-h)) / h ** 2, atol=1e-4)


def _reference_msg(pipe, stride=10):
    loop, reference = pipe
    return C.reference_to_msg(reference, loop.task_space.controller_task(), stride=stride)


@pytest.mark.parametrize("damage, reason", [
    (lambda m: setattr(m.header, "frame_id", "map"), "frame_id is 'map'"),
    (lambda m: setattr(m.header, "frame_id", ""), "frame_id is ''"),
    (lambda m: setattr(m, "joint_names", ["tip"]), "joint_names must start with 'end_effector'"),
    (lambda m: setattr(m, "joint_names", ["end_effector", "elbow"]), "may only be"),
    (lambda m: setattr(m, "points", []), "no points"),
    (lambda m: setattr(m.points[3], "time_from_start", m.points[2].time_from_start),
     "not strictly increasing at points[3]"),
    (lambda m: setattr(m.points[5].transforms[0].translation, "y", float("nan")), "NaN or inf in points[5].transforms"),
    (lambda m: setattr(m.points[2].velocities[0].linear, "x", float("inf")), "NaN or inf in points[2].velocities"),
    (lambda m: setattr(m.points[4].accelerations[0].angular, "z", float("nan")), "points[4].accelerations"),
    (lambda m: m.points[1].transforms.append(m.points[1].transforms[0]), "points[1] has 2 transforms"),
    (lambda m: setattr(m.points[6].transforms[0].rotation, "w", 0.0) or
     [setattr(m.points[6].transforms[0].rotation, k, 0.0) for k in "xyz"], "zero quaternion"),
])
def test_malformed_references_are_rejected_with_a_reason(pipe, damage, reason):
    loop, _ = pipe
    msg = _reference_msg(pipe)
    damage(msg)
    with pytest.raises(C.ReferenceRejected) as excinfo:
        C.reference_from_msg(msg, loop.task_space.controller_task())
    assert reason in str(excinfo.value)


def test_missing_velocities_and_accelerations_mean_zero(pipe):
    loop, _ = pipe
    msg = _reference_msg(pipe)
    for point in msg.points:
        point.velocities = []
        point.accelerations = []
    parsed = C.reference_from_msg(msg, loop.task_space.controller_task())
    assert not parsed.reference.yd.any() and not parsed.reference.ydd.any()


def test_base_link_entries_feed_the_flexible_components():
    loop = ClosedLoop.build(load_scenario("low_passage"))
    flexible = tuple(c.name for c in loop.scenario.flexible)
    assert flexible == ("base_height",)
    task_space = loop.task_space.with_extra("base_height")
    q = loop.start_state().q
    x0 = np.append(loop.search_point(loop.scenario.start_tip, q), q[2])     # surface coordinates, height
    reference = hover_then_move(task_space, x0, x0 + np.array([0.2, 0.0, -0.1]), 0.1, 1.0, dt=0.01)
    msg = C.reference_to_msg(reference, task_space.controller_task(), position=q[:2])
    assert msg.joint_names == ["end_effector", "base_link"]
    parsed = C.reference_from_msg(msg, loop.task_space.controller_task(), flexible)
    assert parsed.has_base and parsed.task == task_space.controller_task() == Task.of("tip_position", "base_height")
    np.testing.assert_allclose(parsed.reference.y, reference.y, atol=1e-12)
    np.testing.assert_allclose(parsed.reference.yd, reference.yd, atol=1e-12)
    # A scenario without flexible components ignores the base_link entry.
    ignored = C.reference_from_msg(msg, loop.task_space.controller_task(), ())
    assert ignored.task == Task.of("tip_position") and ignored.reference.y.shape[1] == 3


def test_actuator_commands(pipe):
    loop, _ = pipe
    names = C.input_names(loop.plant)
    assert names == ("rotor_1", "rotor_2", "rotor_3", "rotor_4", "rotor_5", "rotor_6", "arm_joint_1", "arm_joint_2")
    u = np.linspace(0.5, 4.0, 8)
    msg = C.actuator_command_msg(u, names)
    assert len(msg.layout.dim) == 1 and msg.layout.dim[0].size == 8 and msg.layout.dim[0].stride == 8
    assert msg.layout.dim[0].label == "rotor_1,rotor_2,rotor_3,rotor_4,rotor_5,rotor_6,arm_joint_1,arm_joint_2"
    np.testing.assert_array_equal(C.actuator_command_from_msg(msg, names), u)
    bare = type(msg)(data=list(u))                       # no layout at all: accepted
    np.testing.assert_array_equal(C.actuator_command_from_msg(bare, names), u)
    with pytest.raises(ValueError, match="expected 8 values"):
        C.actuator_command_from_msg(type(msg)(data=list(u[:7])), names)
    with pytest.raises(ValueError, match="NaN or inf in rotor_3"):
        C.actuator_command_from_msg(C.actuator_command_msg(np.where(np.arange(8) == 2, np.nan, u), names), names)
    foreign = C.actuator_command_msg(u, names)
    foreign.layout.dim[0].label = "a,b,c,d,e,f,g,h"
    with pytest.raises(ValueError, match="does not name"):
        C.actuator_command_from_msg(foreign, names)


def test_state_round_trip_and_joint_order(pipe):
    loop, _ = pipe
    robot = loop.plant
    state = loop.start_state()
    v = np.arange(1.0, robot.nv + 1)
    odom = C.odometry_msg(state.q, v, 3.25)
    assert odom.header.frame_id == "world" and odom.child_frame_id == "base_link"
    joints = C.joint_state_msg(reversed(robot.arm_joint_names), state.q[7:][::-1], v[6:][::-1], [0.0, 0.0], 3.25)
    q, v_back = C.state_from_msgs(odom, joints, robot.arm_joint_names)
    np.testing.assert_allclose(q, state.q, atol=1e-15)
    np.testing.assert_array_equal(v_back, v)
    assert C.seconds(odom.header.stamp) == pytest.approx(3.25)
    joints.name = ["arm_joint_1", "wrist"]
    with pytest.raises(ValueError, match="lacks arm_joint_2"):
        C.state_from_msgs(odom, joints, robot.arm_joint_names)


def test_scene_markers(pipe):
    loop, _ = pipe
    scenario = loop.scenario
    markers = C.scene_markers(scenario).markers
    assert len(markers) == len(scenario.obstacles)
    by_name = {m.text: m for m in markers}
    pipe_marker = by_name["pipe"]
    assert pipe_marker.type == pipe_marker.CYLINDER and pipe_marker.ns == "inspection_surface"
    assert pipe_marker.scale.x == pytest.approx(0.4) and pipe_marker.scale.z == pytest.approx(6.0)
    assert (pipe_marker.color.r, pipe_marker.color.g) != (by_name["valve"].color.r, by_name["valve"].color.g)
    floor = by_name["floor"]
    assert floor.type == floor.CUBE and floor.scale.z < 0.05 and floor.scale.x >= 10
    assert floor.pose.position.z + 0.5 * floor.scale.z == pytest.approx(0.0)       # top face on the plane
    valve = next(o for o in scenario.obstacles if o.name == "valve")
    assert by_name["valve"].type == floor.CUBE
    assert (by_name["valve"].scale.x, by_name["valve"].scale.z) == pytest.approx((valve.size[0], valve.size[2]))
    assert all(m.header.frame_id == "world" for m in markers)


def test_time_messages():
    for t in (0.0, 1e-3, 1.999999999, 12345.678):
        assert C.seconds(C.time_msg(t)) == pytest.approx(t, abs=1e-9)
        assert C.seconds(C.duration_msg(t)) == pytest.approx(t, abs=1e-9)
