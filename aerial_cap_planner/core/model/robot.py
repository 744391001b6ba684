"""The aerial manipulator's model: dynamics (1), end-effector kinematics (2) and task Jacobians (6).

`RobotModel` is constant, like Pinocchio's `Model`; every function that computes takes a workspace
`pin.Data` from `RobotModel.create_data()`, so one model can serve several simulations at once.

Conventions (Pinocchio's): q = [p_R (world), quaternion (x, y, z, w) of R_R, q_A]; v = [v_R linear in the
body frame, omega_R in the body frame, v_A]. The free-flyer generalized force is the body wrench at the
vehicle CoM (force first), so the input matrix G = blockdiag(A, I_n) of eq. (1) is constant.
Eq. (1) is written M(q) v_dot = c(q, v) + g(q) + G u; Pinocchio's `nle` is -(c + g).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.simulation import compiled_loop
from aerial_cap_planner.core.model.actuation import Actuation, actuation_from_config
from aerial_cap_planner.core.config import ConfigError, Section, load_yaml, package_config_dir
from aerial_cap_planner.core.control.gains import ControllerGains
from aerial_cap_planner.core.parameters import check_fields, param, positive

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class ArmLimits:
    """Position, velocity and effort limits of the arm joints (the state and input bounds of paper Sec. II)."""
    lower: np.ndarray      # joint position limits [rad or m]
    upper: np.ndarray
    velocity: np.ndarray   # |v_A| bound
    effort: np.ndarray     # |tau_A| bound


@dataclass(frozen=True)
class MotionLimits:
    """Bounds of the validity test on the closed-loop motion (Sec. VI-A step 3)."""
    base_linear_velocity: float
    base_angular_velocity: float
    tracking_error: float
    manipulability: float
    joint_limit_margin: float


@dataclass(frozen=True)
class CollisionShapeSpec:
    """One collision primitive of the robot attached to a link (the shapes the collision checker uses)."""
    name: str
    link: str
    kind: str                 # box | sphere | capsule | cylinder
    dims: tuple[float, ...]   # box: (x, y, z); sphere: (r,); capsule/cylinder: (r, length along z)
    placement: pin.SE3        # in the link frame
    tool_tip: bool            # may touch the inspection surface


@dataclass(frozen=True)
class ContactProperties:
    """Friction and softness of the robot's contacts in a physics engine (robot YAML `contact`; the MuJoCo plant,
    docs/physics.md). The planner's model has no contact forces: the tip slides on the surface by the task."""
    friction: float = 0.0            # Coulomb coefficient of sliding friction (tip on the surface, and every shape)
    torsional_friction: float = 0.0  # [m]: torque about the contact normal per newton of normal force
    time_constant: float = 0.005     # s: MuJoCo solref time constant of the contact (>= 2 plant steps)
    damping_ratio: float = 1.0       # MuJoCo solref damping ratio

    @staticmethod
    def from_config(section: Section) -> "ContactProperties":
        props = ContactProperties(
            friction=section.number("friction", 0.0, nonnegative=True),
            torsional_friction=section.number("torsional_friction", 0.0, nonnegative=True),
            time_constant=section.number("time_constant", 0.005, positive=True),
            damping_ratio=section.number("damping_ratio", 1.0, positive=True))
        section.close()
        return props


@dataclass(frozen=True)
class ModelError:
    """Parameter error between two models of the same robot, for robustness studies.

    Every body's mass is scaled by `mass_scale` (its rotational inertia with it), the vehicle's rotational
    inertia additionally by `inertia_scale`, and the vehicle's CoM is moved by `com_offset` (body frame).
    """
    mass_scale: float = field(default=1.0, metadata=param(help="every body's mass x this", check=positive))
    inertia_scale: float = field(default=1.0, metadata=param(
        help="vehicle rotational inertia x this", check=positive))
    com_offset: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata=param(
        unit="m", help="vehicle CoM offset in the body frame"))

    def __post_init__(self):
        check_fields(self)

    def is_exact(self) -> bool:
        return self.mass_scale == 1.0 and self.inertia_scale == 1.0 and not any(self.com_offset)


@dataclass(frozen=True)
class EndEffectorState:
    """x_E of eq. (2): pose, 6D velocity and 6D classical acceleration, world frame at the tip."""
    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray       # [linear, angular]
    acceleration: np.ndarray   # [linear (p_ddot), angular]


class RobotModel:
    """Aerial manipulator: free-flyer vehicle with n_R rotors and an n-joint arm, built from URDF + YAML."""

    BASE_JOINT = 1  # the free-flyer root in Pinocchio's joint numbering

    def __init__(self, model: pin.Model, urdf: str, actuation: Actuation, end_effector_frame: str,
                 limits: MotionLimits, nominal_posture: np.ndarray,
                 collision_shapes: tuple[CollisionShapeSpec, ...], self_collision: tuple[tuple[str, str], ...],
                 gains: ControllerGains, source: Path | None = None, model_error: ModelError = ModelError(),
                 contact: ContactProperties = ContactProperties()):
        self.model = model
        self.contact = contact
        self.urdf = urdf
        self.actuation = actuation
        self.limits = limits
        self.collision_shapes = collision_shapes
        self.self_collision = self_collision
        self.gains = gains
        self.source = source
        self.model_error = model_error
        if not model.existFrame(end_effector_frame):
            raise ConfigError("end_effector_frame", f"no frame {end_effector_frame!r} in the URDF")
        self.end_effector_frame = end_effector_frame
        self.ee_frame_id = model.getFrameId(end_effector_frame)
        self.nq, self.nv = model.nq, model.nv
        self.n_arm = self.nv - 6
        self.n_rotors = actuation.count
        self.nu = self.n_rotors + self.n_arm
        self.arm_joint_names = tuple(model.names[2:])
        for name in self.arm_joint_names:
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ConfigError(f"urdf.{name}", "arm joints must be revolute or prismatic with limits")
        self.arm = ArmLimits(
            lower=model.lowerPositionLimit[7:].copy(),
            upper=model.upperPositionLimit[7:].copy(),
            velocity=model.velocityLimit[6:].copy(),
            effort=model.effortLimit[6:].copy(),
        )
        nominal_posture = np.asarray(nominal_posture, dtype=float)
        if nominal_posture.shape != (self.n_arm,):
            raise ConfigError("nominal_posture", f"expected {self.n_arm} joint values")
        self.nominal_posture = nominal_posture
        self.allocation = actuation.allocation_matrix()
        self.G = np.zeros((self.nv, self.nu))
        self.G[:6, :self.n_rotors] = self.allocation
        self.G[6:, self.n_rotors:] = np.eye(self.n_arm)
        # Minimum-norm inverse; the exact inverse for six rotors.
        self.G_inv = np.linalg.pinv(self.G)
        self.u_min = np.concatenate([np.full(self.n_rotors, actuation.f_min), -self.arm.effort])
        self.u_max = np.concatenate([np.full(self.n_rotors, actuation.f_max), self.arm.effort])
        # Generic rank of the arm's tip Jacobian (2 for a planar arm), for the manipulability measure.
        q_nominal = self.configuration([0.0, 0.0, 0.0])
        J_arm = pin.computeFrameJacobian(model, model.createData(), q_nominal, self.ee_frame_id, LWA)[:3, 6:]
        self.arm_rank = int(np.linalg.matrix_rank(J_arm, tol=1e-6))

    # ------------------------------------------------------------------ construction
    @staticmethod
    def from_yaml(path: str | os.PathLike | None = None) -> "RobotModel":
        """Load a robot description (YAML naming its URDF); default: the shipped hexarotor."""
        path = Path(path) if path is not None else package_config_dir() / "robot" / "hexarotor_2link.yaml"
        root = Section(load_yaml(path), "")
        urdf_path = (path.parent / root.string("urdf")).resolve()
        if not urdf_path.is_file():
            raise ConfigError("urdf", f"no such file {urdf_path}")
        urdf = urdf_path.read_text()
        try:
            model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as exc:
            raise ConfigError("urdf", f"Pinocchio could not parse {urdf_path}: {exc}") from exc
        limits_section = root.section("limits")
        limits = MotionLimits(
            base_linear_velocity=limits_section.number("base_linear_velocity", positive=True),
            base_angular_velocity=limits_section.number("base_angular_velocity", positive=True),
            tracking_error=limits_section.number("tracking_error", positive=True),
            manipulability=limits_section.number("manipulability", nonnegative=True),
            joint_limit_margin=limits_section.number("joint_limit_margin", 0.0, nonnegative=True),
        )
        limits_section.close()
        shapes = tuple(_collision_shape(s, model) for s in root.sections("collision"))
        names = {s.name for s in shapes}
        pairs = []
        for i, pair in enumerate(root.raw("self_collision", [])):
            if not (isinstance(pair, list) and len(pair) == 2 and all(p in names for p in pair)):
                raise ConfigError(f"self_collision[{i}]", f"expected two collision shape names, got {pair!r}")
            pairs.append((pair[0], pair[1]))
        robot = RobotModel(
            model=model,
            urdf=urdf,
            actuation=actuation_from_config(root.section("rotors")),
            end_effector_frame=root.string("end_effector_frame"),
            limits=limits,
            nominal_posture=root.vector("nominal_posture"),
            collision_shapes=shapes,
            self_collision=tuple(pairs),
            gains=ControllerGains.from_config(root.section("controller", {})),
            source=path,
            contact=ContactProperties.from_config(root.section("contact", {})),
        )
        root.close()
        return robot

    def with_model_error(self, error: ModelError) -> "RobotModel":
        """A copy whose inertial parameters are off by `error` (the plant or the controller's belief)."""
        model = self.model.copy()
        for joint_id in range(1, model.njoints):
            inertia = model.inertias[joint_id]
            mass = inertia.mass * error.mass_scale
            lever = inertia.lever.copy()
            rotational = inertia.inertia * error.mass_scale
            if joint_id == self.BASE_JOINT:
                rotational = rotational * error.inertia_scale
                lever = lever + np.asarray(error.com_offset, dtype=float)
            model.inertias[joint_id] = pin.Inertia(mass, lever, rotational)
        clone = object.__new__(RobotModel)
        clone.__dict__.update(self.__dict__)
        clone.model = model
        clone.model_error = error
        return clone

    def create_data(self) -> pin.Data:
        return self.model.createData()

    # ------------------------------------------------------------------ configurations
    def configuration(self, base_position, base_rpy=(0.0, 0.0, 0.0), joints=None) -> np.ndarray:
        """q from a vehicle pose (roll, pitch, yaw) and arm joints (default: nominal posture)."""
        quat = pin.Quaternion(pin.rpy.rpyToMatrix(*np.asarray(base_rpy, dtype=float)))
        joints = self.nominal_posture if joints is None else np.asarray(joints, dtype=float)
        return np.concatenate([np.asarray(base_position, dtype=float), quat.coeffs(), joints])

    @staticmethod
    def base_rotation(q: np.ndarray) -> np.ndarray:
        return pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()

    def total_mass(self) -> float:
        return float(sum(inertia.mass for inertia in self.model.inertias))

    # ------------------------------------------------------------------ eq. (1)
    def mass_matrix(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, data, q)
        return np.triu(M) + np.triu(M, 1).T

    def gravity(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """g(q) of eq. (1) (generalized gravity force, on the right-hand side)."""
        return -pin.computeGeneralizedGravity(self.model, data, q)

    def coriolis(self, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """c(q, v) of eq. (1): centrifugal and Coriolis generalized forces, on the right-hand side."""
        return -(pin.nonLinearEffects(self.model, data, q, v) + self.gravity(data, q))

    def input_matrix(self) -> np.ndarray:
        """G of eq. (1) (nv x (n_R + n)), constant in these coordinates."""
        return self.G

    def forward_dynamics(self, data: pin.Data, q, v, u, wrench_world=None) -> np.ndarray:
        """v_dot from eq. (1) with input u and an optional world-frame wrench [f; tau] on the vehicle CoM."""
        tau = self.G @ u
        if wrench_world is not None:
            tau = tau + self.disturbance_torque(q, wrench_world)
        return pin.aba(self.model, data, q, v, tau)

    def inverse_dynamics(self, data: pin.Data, q, v, v_dot) -> np.ndarray:
        """u = G^-1 (M v_dot - c - g): the inputs that produce v_dot (Sec. V-A)."""
        return self.G_inv @ pin.rnea(self.model, data, q, v, v_dot)

    def disturbance_torque(self, q: np.ndarray, wrench_world: np.ndarray) -> np.ndarray:
        """Generalized force of a world-frame wrench acting at the vehicle CoM."""
        R = self.base_rotation(q)
        tau = np.zeros(self.nv)
        tau[:3] = R.T @ wrench_world[:3]
        tau[3:6] = R.T @ wrench_world[3:6]
        return tau

    def hover_inputs(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """u that keeps configuration q at rest (v = 0, v_dot = 0)."""
        return self.inverse_dynamics(data, q, np.zeros(self.nv), np.zeros(self.nv))

    # ------------------------------------------------------------------ eq. (2), (6)
    def end_effector(self, data: pin.Data, q, v=None, v_dot=None) -> EndEffectorState:
        v = np.zeros(self.nv) if v is None else v
        v_dot = np.zeros(self.nv) if v_dot is None else v_dot
        pin.forwardKinematics(self.model, data, q, v, v_dot)
        placement = pin.updateFramePlacement(self.model, data, self.ee_frame_id)
        velocity = pin.getFrameVelocity(self.model, data, self.ee_frame_id, LWA).vector
        acceleration = pin.getFrameClassicalAcceleration(self.model, data, self.ee_frame_id, LWA).vector
        return EndEffectorState(placement.translation.copy(), placement.rotation.copy(),
                                velocity.copy(), acceleration.copy())

    def tip_jacobian(self, data: pin.Data, q) -> np.ndarray:
        """J_E (6 x nv), world-aligned at the tip: v_E = J_E v."""
        return pin.computeFrameJacobian(self.model, data, q, self.ee_frame_id, LWA)

    def tip_drift(self, data: pin.Data, q, v) -> np.ndarray:
        """J_E_dot v of eqs. (2), (6): the tip's classical acceleration with v_dot = 0."""
        pin.forwardKinematics(self.model, data, q, v, np.zeros(self.nv))
        return pin.getFrameClassicalAcceleration(self.model, data, self.ee_frame_id, LWA).vector.copy()

    def arm_manipulability(self, data: pin.Data, q) -> float:
        """Yoshikawa's measure of the arm columns of the tip's linear Jacobian (compiled_loop.arm_manipulability).

        The vehicle columns are excluded: a fully actuated base makes the full Jacobian full rank
        everywhere, while the arm's own singularities are what the controller must stay away from.
        """
        return float(compiled_loop.arm_manipulability(self.tip_jacobian(data, q), self.arm_rank))


def _collision_shape(section: Section, model: pin.Model) -> CollisionShapeSpec:
    name = section.string("name")
    link = section.string("link")
    if not model.existFrame(link):
        raise ConfigError(section.key("link"), f"no link {link!r} in the URDF")
    kind = section.string("type", choices=("box", "sphere", "capsule", "cylinder"))
    if kind == "box":
        dims = tuple(section.vector("size", 3))
    elif kind == "sphere":
        dims = (section.number("radius", positive=True),)
    else:
        dims = (section.number("radius", positive=True), section.number("length", positive=True))
    placement = pin.SE3(pin.rpy.rpyToMatrix(*section.vector("rpy", 3, [0.0, 0.0, 0.0])),
                        section.vector("xyz", 3, [0.0, 0.0, 0.0]))
    spec = CollisionShapeSpec(name, link, kind, dims, placement, section.boolean("tool_tip", False))
    section.close()
    return spec
