"""Robot model: eq. (1) dynamics, eq. (2)/(6) kinematics, actuation, configuration as data."""
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from aerial_cap_planner.core.model.actuation import Actuation, star_rotors
from aerial_cap_planner.core.config import ConfigError
from aerial_cap_planner.core.model.robot import ModelError, RobotModel

GRAVITY = 9.81


def random_states(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = pin.randomConfiguration(robot.model, robot.model.lowerPositionLimit.clip(-5, 5),
                                    robot.model.upperPositionLimit.clip(-5, 5))
        yield q, rng.normal(size=robot.nv), rng.normal(size=robot.nv)


def test_mass_matrix_symmetric_positive_definite(robot):
    data = robot.create_data()
    for q, _, _ in random_states(robot, 50):
        M = robot.mass_matrix(data, q)
        assert np.allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-4


def test_total_mass_is_the_papers(robot):
    assert robot.total_mass() == pytest.approx(1.2 + 0.145 + 0.123)
    assert np.allclose(robot.model.inertias[1].inertia, np.diag([0.02, 0.02, 0.025]))


def test_allocation_full_rank_and_tilt_needed(robot):
    A = robot.allocation
    assert A.shape == (6, 6)
    assert np.linalg.matrix_rank(A) == 6
    assert np.linalg.cond(A) < 10.0
    flat = Actuation(star_rotors(6, 0.25, np.deg2rad(30), 0.0, 1), 0.0175, 0.0, 8.0).allocation_matrix()
    assert np.linalg.matrix_rank(flat) == 4


def test_hover_thrusts_inside_bounds_and_balance_gravity(robot):
    data = robot.create_data()
    q = robot.configuration([0.0, 0.0, 1.0])
    u = robot.hover_inputs(data, q)
    f = u[:robot.n_rotors]
    assert np.all(f > 0.0) and np.all(f < robot.actuation.f_max)
    # Body z is world z when level: the rotors' summed force equals the total weight.
    force = robot.allocation[:3] @ f
    assert force == pytest.approx([0.0, 0.0, robot.total_mass() * GRAVITY], abs=1e-9)
    assert np.allclose(robot.forward_dynamics(data, q, np.zeros(robot.nv), u), 0.0, atol=1e-10)


def test_inverse_and_forward_dynamics_consistent(robot):
    data = robot.create_data()
    for q, v, a in random_states(robot, 30, seed=1):
        u = robot.inverse_dynamics(data, q, v, a)
        assert np.allclose(robot.forward_dynamics(data, q, v, u), a, atol=1e-9)
        # Eq. (1) term by term: M v_dot = c + g + G u.
        rhs = robot.coriolis(data, q, v) + robot.gravity(data, q) + robot.input_matrix() @ u
        assert np.allclose(robot.mass_matrix(data, q) @ a, rhs, atol=1e-9)


def test_gravity_term_is_weight_in_body_frame(robot):
    data = robot.create_data()
    q = robot.configuration([0.0, 0.0, 1.0], [0.3, -0.2, 0.5])
    g = robot.gravity(data, q)
    R = robot.base_rotation(q)
    assert g[:3] == pytest.approx(R.T @ [0.0, 0.0, -robot.total_mass() * GRAVITY], abs=1e-9)


def test_tip_velocity_and_drift_match_finite_differences(robot):
    """Eq. (2) and (6): v_E = J v, and the classical acceleration with v_dot = 0 is d(J v)/dt."""
    data = robot.create_data()
    h = 1e-6
    for q, v, _ in random_states(robot, 10, seed=2):
        J = robot.tip_jacobian(data, q)
        p0 = robot.end_effector(data, q).position
        p1 = robot.end_effector(data, pin.integrate(robot.model, q, v * h)).position
        assert np.allclose((p1 - p0) / h, J[:3] @ v, atol=1e-5)
        drift = robot.tip_drift(data, q, v)
        q_next = pin.integrate(robot.model, q, v * h)
        J_next = robot.tip_jacobian(data, q_next)
        assert np.allclose((J_next[:3] @ v - J[:3] @ v) / h, drift[:3], atol=1e-4)


def test_model_error_scales_masses_and_moves_com(robot):
    wrong = robot.with_model_error(ModelError(1.1, 1.2, (0.01, 0.0, 0.0)))
    assert wrong.total_mass() == pytest.approx(1.1 * robot.total_mass())
    assert np.allclose(wrong.model.inertias[1].lever, [0.01, 0.0, 0.0])
    assert wrong.model.inertias[1].inertia[2, 2] == pytest.approx(0.025 * 1.1 * 1.2)
    assert robot.total_mass() == pytest.approx(1.468)  # the original is untouched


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
    <origin xyz="0.2 0 0"/>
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
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" velocity="3" effort="1"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.08 0 0"/><mass value="0.08"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="2e-4"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.16 0 0"/></joint>
  <link name="tip"/>
</robot>
"""


def test_a_three_link_arm_is_a_configuration_change(tmp_path: Path):
    shipped = Path(RobotModel.from_yaml().source).read_text()
    (tmp_path / "three.urdf").write_text(THREE_LINK_URDF)
    yaml_text = (shipped.replace("urdf: hexarotor_2link.urdf", "urdf: three.urdf")
                 .replace("end_effector_frame: end_effector", "end_effector_frame: tip")
                 .replace("nominal_posture: [0.7, 1.0]", "nominal_posture: [0.7, 0.5, 0.5]")
                 .replace("link: arm_link_1", "link: l1").replace("link: arm_link_2", "link: l3")
                 .replace("link: end_effector", "link: tip"))
    (tmp_path / "three.yaml").write_text(yaml_text)
    robot = RobotModel.from_yaml(tmp_path / "three.yaml")
    assert (robot.nq, robot.nv, robot.nu, robot.n_arm) == (10, 9, 9, 3)
    data = robot.create_data()
    q = robot.configuration([0.0, 0.0, 1.0])
    u = robot.hover_inputs(data, q)
    assert np.allclose(robot.forward_dynamics(data, q, np.zeros(9), u), 0.0, atol=1e-10)
    assert robot.arm_manipulability(data, q) > 0.0


def test_malformed_robot_file_names_the_key(tmp_path: Path):
    shipped = Path(RobotModel.from_yaml().source)
    text = shipped.read_text().replace("f_max: 8.0", "f_max: -1.0")
    (tmp_path / "bad.yaml").write_text(text)
    (tmp_path / "hexarotor_2link.urdf").write_text((shipped.parent / "hexarotor_2link.urdf").read_text())
    with pytest.raises(ConfigError, match=r"rotors\.f_max"):
        RobotModel.from_yaml(tmp_path / "bad.yaml")
