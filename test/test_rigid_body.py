"""The compiled rigid-body kernels (core/rigid_body.py) against Pinocchio, on hundreds of random states.

Three models: the shipped hexarotor, a three-link variant loaded from configuration, and a tree with
arbitrary joint axes (RevoluteUnaligned, PrismaticUnaligned, aligned ones) built in code. Every quantity the
compiled closed loop uses is compared to 1e-10 relative: joint placements, RNEA, ABA, the end-effector
pose, its LOCAL_WORLD_ALIGNED Jacobian and classical acceleration, the configuration difference and
integration.
"""
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from aerial_cap_planner.core.simulation import compiled_loop as K
from aerial_cap_planner.core.model import rigid_body as rb
from aerial_cap_planner.core.model.robot import ModelError, RobotModel

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
TOLERANCE = 1e-10
TRIALS = 300

THREE_LINK_URDF = """<?xml version="1.0"?>
<robot name="three_link">
  <link name="base_link">
    <inertial><mass value="1.2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.025"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="l1"/>
    <origin xyz="0.05 0 -0.08"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.9" velocity="3" effort="3"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.1 0 0"/><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="3e-4" iyz="0" izz="3e-4"/>
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0.2 0 0" rpy="0.1 0 0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" velocity="3" effort="2"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.1 0 0"/><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="3e-4" iyz="0" izz="3e-4"/>
    </inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0.2 0 0"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-2.4" upper="2.4" velocity="3" effort="1"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.08 0.01 0"/>
      <mass value="0.08"/>
      <inertia ixx="1e-5" ixy="1e-6" ixz="0" iyy="2e-4" iyz="0" izz="2e-4"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="l3"/><child link="tip"/><origin xyz="0.16 0 0" rpy="0 0.3 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""


def three_link_robot(tmp_path: Path) -> RobotModel:
    """The shipped YAML pointed at a three-link URDF (as test_model's configuration-change test does), with a
    tilted joint placement and an unaligned third axis."""
    shipped = Path(RobotModel.from_yaml().source).read_text()
    (tmp_path / "three.urdf").write_text(THREE_LINK_URDF)
    yaml_text = (shipped.replace("urdf: hexarotor_2link.urdf", "urdf: three.urdf")
                 .replace("end_effector_frame: end_effector", "end_effector_frame: tip")
                 .replace("nominal_posture: [0.7, 1.0]", "nominal_posture: [0.7, 0.5, 0.5]")
                 .replace("link: arm_link_1", "link: l1").replace("link: arm_link_2", "link: l3")
                 .replace("link: end_effector", "link: tip"))
    (tmp_path / "three.yaml").write_text(yaml_text)
    return RobotModel.from_yaml(tmp_path / "three.yaml")


def arbitrary_tree() -> tuple[pin.Model, int]:
    """Free flyer with a branching tree: unaligned revolute and prismatic axes, aligned RZ and PX joints,
    random placements and inertias; the end effector on a middle link (the branch off its path must not
    enter its Jacobian)."""
    rng = np.random.default_rng(7)
    model = pin.Model()

    def unit(v):
        v = np.asarray(v, dtype=float)
        return v / np.linalg.norm(v)

    def add(parent, joint, name):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-0.3, 0.3, 3))
        j = model.addJoint(parent, joint, placement, name)
        A = rng.normal(size=(3, 3))
        inertia = pin.Inertia(rng.uniform(0.1, 2.0), rng.uniform(-0.2, 0.2, 3), A @ A.T + 0.05 * np.eye(3))
        model.appendBodyToJoint(j, inertia, pin.SE3.Identity())
        return j

    base = add(0, pin.JointModelFreeFlyer(), "base")
    r1 = add(base, pin.JointModelRevoluteUnaligned(unit(rng.normal(size=3))), "r1")
    p2 = add(r1, pin.JointModelPrismaticUnaligned(unit(rng.normal(size=3))), "p2")
    add(base, pin.JointModelRZ(), "rz_branch")
    r3 = add(p2, pin.JointModelRY(), "ry")
    add(r3, pin.JointModelPX(), "px")
    placement = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.1), np.array([0.1, 0.05, -0.2]))
    frame = model.addFrame(pin.Frame("ee", p2, 0, placement, pin.FrameType.OP_FRAME))
    return model, frame


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    shipped = RobotModel.from_yaml()
    three = three_link_robot(tmp_path_factory.mktemp("three_link"))
    heavy = shipped.with_model_error(ModelError(1.3, 1.2, (0.01, -0.02, 0.005)))
    tree, frame = arbitrary_tree()
    return {
        "hexarotor_2link": (shipped.model, shipped.ee_frame_id),
        "three_link": (three.model, three.ee_frame_id),
        "model_error": (heavy.model, heavy.ee_frame_id),
        "arbitrary_tree": (tree, frame),
    }


def random_configuration(model, rng):
    quaternion = rng.normal(size=4)
    quaternion /= np.linalg.norm(quaternion)
    return np.concatenate([rng.uniform(-3.0, 3.0, 3), quaternion, rng.uniform(-np.pi, np.pi, model.nq - 7)])


def random_states(model, seed):
    """(q, v, a, tau): velocities up to tens of rad/s and m/s, half of them large."""
    rng = np.random.default_rng(seed)
    for trial in range(TRIALS):
        scale = 30.0 if trial % 2 else 1.0
        yield (random_configuration(model, rng), scale * rng.normal(size=model.nv), 20.0 * rng.normal(size=model.nv),
               20.0 * rng.normal(size=model.nv))


def assert_close(actual, expected, what):
    scale = max(1.0, float(np.abs(expected).max()))
    error = float(np.abs(np.asarray(actual) - np.asarray(expected)).max())
    assert error <= TOLERANCE * scale, f"{what}: error {error:.3e} (scale {scale:.3e})"


@pytest.mark.parametrize("name", ["hexarotor_2link", "three_link", "model_error", "arbitrary_tree"])
def test_dynamics_match_pinocchio(models, name):
    model, frame = models[name]
    body = rb.RigidBody.of(model, frame)
    data = model.createData()
    for q, v, a, tau in random_states(model, seed=1):
        assert_close(body.rnea(q, v, a), pin.rnea(model, data, q, v, a), f"{name} rnea")
        assert_close(body.aba(q, v, tau), pin.aba(model, data, q, v, tau), f"{name} aba")


@pytest.mark.parametrize("name", ["hexarotor_2link", "three_link", "model_error", "arbitrary_tree"])
def test_kinematics_match_pinocchio(models, name):
    model, frame = models[name]
    body = rb.RigidBody.of(model, frame)
    data = model.createData()
    for q, v, _, _ in random_states(model, seed=2):
        R, p = body.placements(q)
        H, J, drift = body.frame(q, v)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        for i in range(1, model.njoints):
            assert_close(R[i], data.oMi[i].rotation, f"{name} oMi[{i}].rotation")
            assert_close(p[i], data.oMi[i].translation, f"{name} oMi[{i}].translation")
        assert_close(drift, pin.getFrameClassicalAcceleration(model, data, frame, LWA).vector, f"{name} drift")
        assert_close(H, pin.updateFramePlacement(model, data, frame).homogeneous, f"{name} frame placement")
        assert_close(J, pin.computeFrameJacobian(model, data, q, frame, LWA), f"{name} frame Jacobian")


@pytest.mark.parametrize("name", ["hexarotor_2link", "arbitrary_tree"])
def test_classical_acceleration_with_joint_accelerations(models, name):
    """frame_kinematics(q, v, a) is Pinocchio's forwardKinematics(q, v, a): with a != 0 the classical
    acceleration is J a + J_dot v."""
    model, frame = models[name]
    body = rb.RigidBody.of(model, frame)
    data = model.createData()
    for q, v, a, _ in random_states(model, seed=3):
        _, J, acc = body.frame(q, v, a)
        pin.forwardKinematics(model, data, q, v, a)
        assert_close(acc, pin.getFrameClassicalAcceleration(model, data, frame, LWA).vector, f"{name} acceleration")
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        drift = pin.getFrameClassicalAcceleration(model, data, frame, LWA).vector
        assert_close(acc, J @ a + drift, f"{name} J a + J_dot v")


@pytest.mark.parametrize("name", ["hexarotor_2link", "three_link", "arbitrary_tree"])
def test_difference_and_integrate_match_pinocchio(models, name):
    model, _ = models[name]
    rng = np.random.default_rng(4)
    for _ in range(TRIALS):
        q0, q1 = random_configuration(model, rng), random_configuration(model, rng)
        assert_close(rb.difference(q0, q1), pin.difference(model, q0, q1), f"{name} difference")
        small = q0.copy()   # nearby configurations: the small-angle branches (the controller's e_q)
        small[3:7] = pin.Quaternion(pin.Quaternion(q0[3:7]).toRotationMatrix()
                                    @ pin.exp3(rng.normal(size=3) * 1e-7)).coeffs()
        small[:3] += 1e-7 * rng.normal(size=3)
        assert_close(rb.difference(q0, small), pin.difference(model, q0, small), f"{name} small difference")
        dv = rng.normal(size=model.nv) * (1e-5 if rng.uniform() < 0.3 else 1.0)
        assert_close(K.integrate_configuration(q0, dv), pin.integrate(model, q0, dv), f"{name} integrate")


def test_difference_near_a_half_turn():
    model = RobotModel.from_yaml().model
    q0 = pin.neutral(model)
    for angle in (np.pi - 1e-3, np.pi - 1e-9, np.pi):
        q1 = q0.copy()
        q1[3:7] = pin.Quaternion(pin.AngleAxis(angle, np.array([0.0, 0.6, 0.8])).toRotationMatrix()).coeffs()
        q1[:3] = (0.3, -0.2, 0.5)
        assert_close(rb.difference(q0, q1), pin.difference(model, q0, q1), f"difference at {angle}")


def test_model_arrays_describe_the_model(models):
    model, frame = models["arbitrary_tree"]
    arrays = rb.ModelArrays.from_pinocchio(model, frame)
    assert arrays.njoints == model.njoints and (arrays.nq, arrays.nv) == (model.nq, model.nv)
    assert list(arrays.parent[1:]) == list(model.parents[1:])
    assert list(arrays.kind[1:]) == [rb.FREE_FLYER, rb.REVOLUTE, rb.PRISMATIC, rb.REVOLUTE, rb.REVOLUTE,
                                     rb.PRISMATIC]
    assert arrays.ee_joint == model.frames[frame].parentJoint
    for i in range(1, model.njoints):
        assert arrays.mass[i] == pytest.approx(model.inertias[i].mass)
        assert np.allclose(rb.spatial_inertia(arrays.mass[i], arrays.com[i], arrays.inertia_com[i]),
                           model.inertias[i].matrix(), atol=1e-14)
    assert np.allclose(arrays.gravity, model.gravity.vector)


def test_same_kinematics_tells_inertia_errors_from_geometry():
    robot = RobotModel.from_yaml()
    arrays = rb.ModelArrays.from_pinocchio(robot.model, robot.ee_frame_id)
    heavy = robot.with_model_error(ModelError(mass_scale=1.1, com_offset=(0.01, 0.0, 0.0)))
    assert rb.same_kinematics(arrays, rb.ModelArrays.from_pinocchio(heavy.model, heavy.ee_frame_id))
    moved = robot.model.copy()
    moved.jointPlacements[2] = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.06]))
    assert not rb.same_kinematics(arrays, rb.ModelArrays.from_pinocchio(moved, robot.ee_frame_id))


@pytest.mark.parametrize("joint, message", [
    (pin.JointModelSpherical(), "only revolute and prismatic"),
    (pin.JointModelRUBY(), "only revolute and prismatic"),
    (pin.JointModelPlanar(), "only revolute and prismatic"),
])
def test_unsupported_joints_are_rejected_by_name(joint, message):
    model = pin.Model()
    base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    odd = model.addJoint(base, joint, pin.SE3.Identity(), "odd")
    frame = model.addFrame(pin.Frame("ee", odd, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(rb.UnsupportedModel, match=message) as caught:
        rb.ModelArrays.from_pinocchio(model, frame)
    assert "'odd'" in str(caught.value)


def test_a_fixed_base_is_rejected():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "shoulder")
    frame = model.addFrame(pin.Frame("ee", joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(rb.UnsupportedModel, match="free flyer"):
        rb.ModelArrays.from_pinocchio(model, frame)
