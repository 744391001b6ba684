"""The plant integrated by MuJoCo: the interface of the native `core.simulation.plant.Plant`, another engine.

`MujocoPlant.step(q, v, u, dt)` takes and returns the state in Pinocchio's convention (robot.py): q = [p (world),
quaternion (x, y, z, w), q_A], v = [linear velocity in the BODY frame, angular velocity in the body frame, v_A].
MuJoCo's free joint differs: qpos holds the quaternion (w, x, y, z) and qvel the linear velocity in the WORLD
frame (the angular one in the body frame). With R the vehicle's attitude, v_world = R v_body, and the body-frame
acceleration Pinocchio calls v_dot is  d/dt v_body = R^T a_world - omega x v_body.

Each step is MuJoCo's semi-implicit Euler (mjINT_EULER: v+ = v + a dt, then q+ from v+), the native plant's rule
too, at the model's timestep (1 ms); MuJoCo saturates the inputs to the actuators' ctrlrange (the input bounds).
With `contact=True` (the default) the robot touches the scene: the tip's contact with the inspection surface is
the task (its wrench is `tip_contact`); every other contact is a collision (`collisions`, named). An optional
world-frame wrench on the vehicle CoM (the native plant's `disturbance`, plus a time-varying `external_wrench`
such as wind) enters through xfrc_applied. Model error (ModelError) is applied to MuJoCo's body masses,
inertias and the vehicle CoM as robot.py applies it to Pinocchio's.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from aerial_cap_planner.core.model.robot import ContactProperties, ModelError, RobotModel
from aerial_cap_planner.core.physics.mujoco_model import CompiledScene, MujocoModelError, compile_scene
from aerial_cap_planner.core.scene.collision import Obstacle
from aerial_cap_planner.core.simulation import compiled_loop
from aerial_cap_planner.core.simulation.validity import Violation, bounds_violation, state_bounds


@dataclass(frozen=True)
class TipContact:
    """The inspection surfaces' action on the tip at the start of the last step (world frame)."""
    force: np.ndarray        # on the tip [N]
    torque: np.ndarray       # about the tip centre (the end-effector frame origin) [N m]
    normal_force: float      # >= 0: the surface pushes, never pulls
    tangential_force: float  # friction [N]
    penetration: float       # >= 0 [m]: MuJoCo's soft contact penetrates a little under load
    touching: bool


NO_CONTACT = TipContact(np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, False)


@dataclass(frozen=True)
class Collision:
    """A contact other than the tip on the inspection surface."""
    pair: tuple[str, str]    # robot shape, obstacle (or two robot shapes)
    depth: float             # penetration [m] (>= 0)
    normal_force: float      # [N]

    def __str__(self) -> str:
        return f"{self.pair[0]} touches {self.pair[1]} ({self.depth * 1000:.1f} mm, {self.normal_force:.2f} N)"


def quat_xyzw_to_wxyz(quat: np.ndarray) -> np.ndarray:
    return np.array([quat[3], quat[0], quat[1], quat[2]])


def quat_wxyz_to_xyzw(quat: np.ndarray) -> np.ndarray:
    return np.array([quat[1], quat[2], quat[3], quat[0]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of 3-vectors (np.cross costs ~20 us, a third of a step)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _tip_on_surface(scene: CompiledScene, g1: int, g2: int) -> bool:
    """The contact of geoms g1, g2 is the tip's on an inspection surface (any of them: a corner has two walls)."""
    return (g1 == scene.tip_geom and g2 in scene.inspection_geoms) or (g2 == scene.tip_geom
                                                                       and g1 in scene.inspection_geoms)


def _rotation(quat_wxyz: np.ndarray) -> np.ndarray:
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, quat_wxyz)
    return matrix.reshape(3, 3)


def _apply_model_error(model: mujoco.MjModel, scene: CompiledScene, error: ModelError) -> None:
    """robot.py's ModelError on MuJoCo's bodies: every mass and inertia x mass_scale, the vehicle's inertia x
    inertia_scale too, its CoM moved by com_offset (body frame)."""
    if error.is_exact():
        return
    for body in range(1, model.nbody):
        model.body_mass[body] *= error.mass_scale
        model.body_inertia[body] *= error.mass_scale
    model.body_inertia[scene.base_body] *= error.inertia_scale
    model.body_ipos[scene.base_body] += np.asarray(error.com_offset, dtype=float)


class MujocoPlant:
    """The true dynamics (1) of paper Sec. II executed by MuJoCo (module docstring); same calls as `Plant`.

    `robot` is the nominal robot (its URDF is compiled); `model_error` makes MuJoCo's robot differ from it;
    `contact_properties` replaces the robot YAML's `contact` (friction, softness); `surface` is the inspection
    surface the tip is planned on (scenario.surface: an inside corner's rounding is made a fillet, fillet.py).
    """

    def __init__(self, robot: RobotModel, obstacles: tuple[Obstacle, ...] = (), disturbance=(0.0,) * 6,
                 dt: float = 1e-3, contact: bool = True, joint_limits: bool = True,
                 model_error: ModelError = ModelError(), contact_properties: ContactProperties | None = None,
                 surface=None):
        self.robot = robot
        self.surface = surface
        self.wrench = np.asarray(disturbance, dtype=float)
        if self.wrench.shape != (6,):
            raise ValueError("the disturbance wrench has 6 components [fx, fy, fz, tx, ty, tz]")
        if dt <= 0:
            raise ValueError(f"the plant step must be > 0, got {dt}")
        self.integrator = "mujoco-euler"
        self.contact_properties = robot.contact if contact_properties is None else contact_properties
        self.dt = dt
        self.bounds = state_bounds(robot)
        self.external_wrench = np.zeros(6)     # world [f; tau] on the vehicle CoM, set per step (wind)
        self._options = (model_error, contact, joint_limits)
        self._force6 = np.zeros(6)
        self._R9, self._R9_next = np.zeros(9), np.zeros(9)
        self._R, self._R_next = self._R9.reshape(3, 3), self._R9_next.reshape(3, 3)
        self.use_obstacles(obstacles)

    def use_obstacles(self, obstacles: tuple[Obstacle, ...]) -> None:
        """The scene's obstacles in a new MuJoCo model (a live scene changed): `adopt(compiled(obstacles))`."""
        self.adopt(self.compiled(obstacles))

    def compiled(self, obstacles: tuple[Obstacle, ...]) -> tuple:
        """A MuJoCo model of the robot (its options: model error, contact, joint limits) among `obstacles`, and its
        data: built without touching this plant (another thread may step it meanwhile; `adopt` then swaps it in).
        Point-cloud OcTrees have no MuJoCo geom and are left out (the third element names them)."""
        model_error, contact, joint_limits = self._options
        kept = tuple(o for o in obstacles if o.kind != "octree")
        scene = compile_scene(self.robot, kept, self.dt, self.contact_properties, self.surface)
        model = scene.model
        _apply_model_error(model, scene, model_error)
        if not contact:
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        if not joint_limits:
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
        if scene.base_qpos != 0 or scene.base_dof != 0 or list(scene.qpos_arm) != list(range(7, model.nq)) \
                or list(scene.dof_arm) != list(range(6, model.nv)):
            raise MujocoModelError("MuJoCo ordered the joints unlike Pinocchio (free joint first, then the arm's)")
        return scene, mujoco.MjData(model), tuple(o.name for o in obstacles if o.kind == "octree")

    def adopt(self, compiled: tuple) -> None:
        """Step with a model made by `compiled` from now on (the state is the caller's, given at every step)."""
        scene, data, skipped = compiled
        self.scene, self.model, self.data, self.skipped = scene, scene.model, data, skipped
        # Views into MjData (each attribute access costs a binding call).
        self._qpos, self._qvel, self._qacc, self._ctrl = data.qpos, data.qvel, data.qacc, data.ctrl
        self._xfrc_base = data.xfrc_applied[scene.base_body]

    # ------------------------------------------------------------------ state conversion
    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Pinocchio's (q, v) into MuJoCo's qpos, qvel (module docstring)."""
        qpos, qvel = self._qpos, self._qvel
        qpos[:] = q
        qpos[3] = q[6]                 # (x, y, z, w) -> (w, x, y, z)
        qpos[4:7] = q[3:6]
        mujoco.mju_quat2Mat(self._R9, qpos[3:7])
        qvel[:] = v
        qvel[:3] = self._R @ v[:3]     # body -> world linear velocity

    def get_state(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's qpos, qvel as Pinocchio's (q, v)."""
        q, v = self._qpos.copy(), self._qvel.copy()
        quat = q[3:7]
        mujoco.mju_normalize4(quat)
        mujoco.mju_quat2Mat(self._R9_next, quat)
        w = quat[0]
        q[3:6] = q[4:7].copy()         # (w, x, y, z) -> (x, y, z, w)
        q[6] = w
        v[:3] = self._R_next.T @ v[:3]  # world -> body linear velocity
        return q, v

    def _acceleration_pinocchio(self, v: np.ndarray) -> np.ndarray:
        """MuJoCo's qacc (at the state set last, whose attitude is _R) as Pinocchio's v_dot."""
        a = self._qacc.copy()
        a[:3] = self._R.T @ a[:3] - _cross(v[3:6], v[:3])
        return a

    def _load(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        self.set_state(q, v)
        u_applied = np.minimum(np.maximum(u, self.robot.u_min), self.robot.u_max)
        self._ctrl[:] = u_applied
        self._xfrc_base[:] = self.wrench + self.external_wrench
        return u_applied

    # ------------------------------------------------------------------ the Plant interface
    def acceleration(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """v_dot (Pinocchio's convention) for the input u, which the actuators saturate; (v_dot, u applied)."""
        u_applied = self._load(q, v, u)
        mujoco.mj_forward(self.model, self.data)
        return self._acceleration_pinocchio(v), u_applied

    def step(self, q: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float):
        """One MuJoCo step with u held: (q+, v+, v_dot at the start, u applied); dt must be the model's step."""
        if abs(dt - self.dt) > 1e-12:
            raise ValueError(f"the MuJoCo plant steps {self.dt} s (its model's timestep), asked for {dt}")
        u_applied = self._load(q, v, u)
        mujoco.mj_step(self.model, self.data)
        # After mj_step, qacc (and the contacts) are those of the step's start state.
        a = self._acceleration_pinocchio(v)
        q_next, v_next = self.get_state()
        return q_next, v_next, a, u_applied

    def bounds_violation(self, q: np.ndarray, v: np.ndarray, t: float) -> Violation | None:
        """Joint limits, joint and vehicle velocity bounds at (q, v) (the native plant's check)."""
        code, index, value = compiled_loop.check_state_bounds(q, v, self.bounds)
        return None if code == compiled_loop.OK else bounds_violation(self.robot, code, index, value, t)

    # ------------------------------------------------------------------ contacts of the last step
    def _contact_world(self, i: int) -> tuple[np.ndarray, np.ndarray, mujoco.MjContact]:
        """Force and torque of contact i on its geom2 (world frame, torque at the contact point)."""
        contact = self.data.contact[i]
        mujoco.mj_contactForce(self.model, self.data, i, self._force6)
        frame = contact.frame.reshape(3, 3)       # rows: normal (geom1 -> geom2), two tangents
        return frame.T @ self._force6[:3], frame.T @ self._force6[3:], contact

    def tip_contact(self) -> TipContact:
        """The inspection surfaces' wrench on the tip (summed over their contact points), or NO_CONTACT."""
        s, d = self.scene, self.data
        tip_centre = d.xpos[s.tip_body]
        force, torque = np.zeros(3), np.zeros(3)
        normal = tangential = depth = 0.0
        touching = False
        for i in range(d.ncon):
            c = d.contact[i]
            if not _tip_on_surface(s, int(c.geom1), int(c.geom2)):
                continue
            f, tau = self._contact_world(i)[:2]
            sign = 1.0 if c.geom2 == s.tip_geom else -1.0      # the force on geom2 is +f
            force += sign * f
            torque += sign * tau + _cross(c.pos - tip_centre, sign * f)
            normal += float(self._force6[0])
            tangential += float(np.linalg.norm(self._force6[1:3]))
            depth = max(depth, -float(c.dist))
            touching = True
        if not touching:
            return NO_CONTACT
        return TipContact(force, torque, normal, tangential, depth, True)

    def collisions(self) -> list[Collision]:
        """Every contact of the last step but the tip on the inspection surface, named (robot shape first)."""
        s, d = self.scene, self.data
        found = []
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if _tip_on_surface(s, g1, g2):
                continue
            if not s.robot_geom[g1] and s.robot_geom[g2]:
                g1, g2 = g2, g1
            mujoco.mj_contactForce(self.model, self.data, i, self._force6)
            found.append(Collision((s.geom_label[g1], s.geom_label[g2]), max(0.0, -float(c.dist)),
                                   float(self._force6[0])))
        return found

    def tip_position(self) -> np.ndarray:
        """World position of the end-effector frame in MuJoCo's kinematics (of the last step's start state)."""
        return self.data.xpos[self.scene.tip_body].copy()
