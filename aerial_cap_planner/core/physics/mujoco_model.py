"""The MuJoCo model of a scenario, compiled by MuJoCo from the robot's own URDF (no second model of the robot).

What MuJoCo takes from where:
- bodies, joints, joint limits and inertias: the URDF (`RobotModel.urdf`), parsed by MuJoCo's URDF importer with
  `fusestatic="false"` (the tip link stays a body: its frame is the end-effector frame), `discardvisual="true"`
  and `inertiafromgeom="false"` (the URDF's inertial elements, never the collision shapes, give the masses).
  A free joint is added to the root body: Pinocchio's free-flyer (robot.py).
- rotors: one site per rotor at p_i with its z axis along the tilted thrust axis d_i (robot YAML `rotors`,
  actuation.py) and a motor on it with gear (0, 0, 1, 0, 0, -s_i c_tau): thrust along d_i plus the drag torque,
  i.e. the columns of the allocation matrix A of paper Sec. II. ctrlrange [f_min, f_max] saturates as the
  native plant does.
- arm joints: a motor per joint, gear 1, ctrlrange +-effort limit (URDF).
- collision shapes: the robot YAML's `collision` list (those of the planner's checker, collision.py), without
  mass; the scenario's obstacles as world geoms (meshes too: MuJoCo collides with a mesh's convex hull).
  Robot shapes collide with obstacles (contype/conaffinity), robot-robot only for the YAML's `self_collision`
  pairs (explicit pairs). Robot shapes have priority 1, so every robot-obstacle contact uses the robot YAML's
  `contact` friction and softness (ContactProperties).
- an inside corner's rounding (the inspection surface, when it is a CornerSurface whose two planes are in the
  scene): the fillet the planner assumes between the walls (fillet.py), boxes that are the tip's surface too.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import mujoco
import numpy as np

from aerial_cap_planner.core.model.robot import CollisionShapeSpec, ContactProperties, RobotModel
from aerial_cap_planner.core.physics.fillet import fillet_boxes, matches_planes
from aerial_cap_planner.core.scene.collision import Obstacle

ROBOT_PREFIX = "robot:"
SCENE_PREFIX = "scene:"
FILLET = "fillet"               # the geoms' label (and name prefix) of an inside corner's rounding
ROBOT_CONTYPE, SCENE_CONAFFINITY = 1, 1
COMPILER = '<mujoco><compiler fusestatic="false" discardvisual="true" inertiafromgeom="false" angle="radian"/></mujoco>'


class MujocoModelError(ValueError):
    """The robot or the scenario cannot be expressed in MuJoCo (named)."""


@dataclass(frozen=True)
class CompiledScene:
    """The compiled MjModel and the indices the plant needs."""
    model: mujoco.MjModel
    base_body: int
    tip_body: int
    tip_geom: int
    inspection_geom: int            # the first inspection surface's geom (-1: none)
    inspection_geoms: frozenset     # every inspection surface's (an inside corner: two walls and the fillet)
    robot_geom: np.ndarray          # bool per geom: a robot shape
    geom_label: tuple[str, ...]     # per geom: the robot shape's or the obstacle's name
    qpos_arm: np.ndarray            # qpos indices of the arm joints, in the robot's order
    dof_arm: np.ndarray             # qvel indices of the arm joints
    base_qpos: int
    base_dof: int


def _with_compiler(urdf: str) -> str:
    """The URDF with MuJoCo's <compiler> element as the first child of <robot> (MuJoCo's URDF extension)."""
    match = re.search(r"<robot\b[^>]*>", urdf)
    if match is None:
        raise MujocoModelError("the robot description has no <robot> element")
    if "<mujoco" in urdf:
        raise MujocoModelError("the URDF already has a <mujoco> element; the plant sets the compiler itself")
    return urdf[:match.end()] + COMPILER + urdf[match.end():]


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return quat


def _z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix whose z column is the unit vector `axis`."""
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _geom_size(kind: str, dims) -> tuple[int, list[float]]:
    """MuJoCo type and size (half sizes, half lengths) of a box / sphere / capsule / cylinder."""
    if kind == "box":
        return mujoco.mjtGeom.mjGEOM_BOX, [0.5 * d for d in dims]
    if kind == "sphere":
        return mujoco.mjtGeom.mjGEOM_SPHERE, [dims[0], 0.0, 0.0]
    if kind == "capsule":
        return mujoco.mjtGeom.mjGEOM_CAPSULE, [dims[0], 0.5 * dims[1], 0.0]
    if kind == "cylinder":
        return mujoco.mjtGeom.mjGEOM_CYLINDER, [dims[0], 0.5 * dims[1], 0.0]
    raise MujocoModelError(f"no MuJoCo geom for a {kind!r}")


def compile_scene(robot: RobotModel, obstacles: tuple[Obstacle, ...], dt: float = 1e-3,
                  contact: ContactProperties | None = None, surface=None) -> CompiledScene:
    """MuJoCo's model of `robot` among `obstacles` (module docstring), stepping `dt` with semi-implicit Euler;
    `contact`: friction and softness (default: the robot YAML's); `surface`: the inspection surface the tip is
    planned on (an inside corner's rounding becomes a fillet)."""
    contact = robot.contact if contact is None else contact
    try:
        spec = mujoco.MjSpec.from_string(_with_compiler(robot.urdf))
    except ValueError as exc:
        raise MujocoModelError(f"MuJoCo could not parse the robot's URDF: {exc}") from exc
    base = spec.worldbody.first_body()
    if base is None:
        raise MujocoModelError("the URDF has no root link")
    # The URDF's own collision elements are not the planner's shapes: the robot YAML's are (collision.py).
    for geom in list(spec.geoms):
        spec.delete(geom)
    base.add_freejoint(name="root")
    _add_rotors(spec, base, robot)
    for name in robot.arm_joint_names:
        spec.add_actuator(name=f"motor:{name}", trntype=mujoco.mjtTrn.mjTRN_JOINT, target=name,
                          gear=[1.0, 0, 0, 0, 0, 0], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          ctrlrange=[-robot.arm.effort[robot.arm_joint_names.index(name)],
                                     robot.arm.effort[robot.arm_joint_names.index(name)]])
    for shape in robot.collision_shapes:
        _add_robot_shape(spec, contact, shape)
    for a, b in robot.self_collision:
        spec.add_pair(name=f"self:{a}-{b}", geomname1=ROBOT_PREFIX + a, geomname2=ROBOT_PREFIX + b, condim=1)
    inspection = [o for o in obstacles if o.inspection]
    for obstacle in obstacles:
        _add_obstacle(spec, obstacle)
    fillet = []
    if surface is not None and surface.kind == "corner" and matches_planes(surface, [o for o in inspection
                                                                                     if o.kind == "plane"]):
        fillet = _add_fillet(spec, surface)
    spec.option.timestep = dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise MujocoModelError(f"MuJoCo could not compile the scene: {exc}") from exc
    return _index(model, robot, tuple(o.name for o in inspection) + tuple(fillet))


def _add_rotors(spec: mujoco.MjSpec, base, robot: RobotModel) -> None:
    actuation = robot.actuation
    for i, rotor in enumerate(actuation.rotors):
        site = base.add_site(name=f"rotor_{i}", pos=np.asarray(rotor.position, dtype=float),
                             quat=_quat_wxyz(_z_to(rotor.axis)), size=[0.01, 0.01, 0.01])
        # Thrust along the site's z (= d_i) and the drag torque -s_i c_tau d_i: column i of A (actuation.py).
        spec.add_actuator(name=f"thrust:{i}", trntype=mujoco.mjtTrn.mjTRN_SITE, target=site.name,
                          gear=[0.0, 0.0, 1.0, 0.0, 0.0, -rotor.spin * actuation.drag_coefficient],
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, ctrlrange=[actuation.f_min, actuation.f_max])


def _contact_attributes(contact: ContactProperties) -> dict:
    condim = 1 if contact.friction == 0.0 else (4 if contact.torsional_friction > 0.0 else 3)
    return dict(priority=1, condim=condim, friction=[contact.friction, contact.torsional_friction, 0.0],
                solref=[contact.time_constant, contact.damping_ratio])


def _add_robot_shape(spec: mujoco.MjSpec, contact: ContactProperties, shape: CollisionShapeSpec) -> None:
    body = spec.body(shape.link)
    if body is None:
        raise MujocoModelError(f"collision shape {shape.name!r}: link {shape.link!r} is not a MuJoCo body")
    kind, size = _geom_size(shape.kind, shape.dims)
    body.add_geom(name=ROBOT_PREFIX + shape.name, type=kind, size=size, pos=shape.placement.translation.copy(),
                  quat=_quat_wxyz(shape.placement.rotation), mass=0.0, density=0.0, contype=ROBOT_CONTYPE,
                  conaffinity=0, rgba=[1.0, 0.55, 0.1, 1.0], **_contact_attributes(contact))


def _add_obstacle(spec: mujoco.MjSpec, obstacle: Obstacle) -> None:
    name = SCENE_PREFIX + obstacle.name
    common = dict(name=name, contype=0, conaffinity=SCENE_CONAFFINITY, rgba=[0.6, 0.6, 0.65, 1.0])
    world = spec.worldbody
    if obstacle.kind == "plane":
        normal = np.asarray(obstacle.normal, dtype=float)
        # {n . p <= offset} with a unit normal: MuJoCo's plane is solid below its z axis.
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0], pos=normal * obstacle.offset,
                       quat=_quat_wxyz(_z_to(normal)), **common)
        return
    pose = dict(pos=obstacle.placement.translation.copy(), quat=_quat_wxyz(obstacle.placement.rotation))
    if obstacle.kind == "mesh":
        spec.add_mesh(name=f"mesh:{obstacle.name}", uservert=obstacle.mesh.vertices.astype(float).ravel().tolist(),
                      userface=obstacle.mesh.triangles.astype(int).ravel().tolist())
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"mesh:{obstacle.name}", **pose, **common)
        return
    kind, size = _geom_size(obstacle.kind, obstacle.size)
    world.add_geom(type=kind, size=size, **pose, **common)


def _add_fillet(spec: mujoco.MjSpec, surface) -> list[str]:
    """The corner's rounding as world boxes (fillet.py); their names."""
    names = []
    for i, box in enumerate(fillet_boxes(surface)):
        names.append(f"{FILLET}:{i}")
        spec.worldbody.add_geom(name=SCENE_PREFIX + names[-1], type=mujoco.mjtGeom.mjGEOM_BOX, size=box.half_size,
                                pos=box.centre, quat=_quat_wxyz(box.rotation), contype=0,
                                conaffinity=SCENE_CONAFFINITY, rgba=[0.6, 0.6, 0.65, 1.0])
    return names


def _index(model: mujoco.MjModel, robot: RobotModel, inspection: tuple[str, ...]) -> CompiledScene:
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(model.ngeom)]
    robot_geom = np.array([n.startswith(ROBOT_PREFIX) for n in names])
    labels = tuple(FILLET if n.startswith(f"{SCENE_PREFIX}{FILLET}:") else n.split(":", 1)[1] if ":" in n else n
                   for n in names)
    tips = [s.name for s in robot.collision_shapes if s.tool_tip]
    tip_geom = names.index(ROBOT_PREFIX + tips[0]) if tips else -1
    inspection_geoms = tuple(names.index(SCENE_PREFIX + name) for name in inspection)
    tip_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.end_effector_frame)
    if tip_body < 0:
        raise MujocoModelError(f"the end-effector frame {robot.end_effector_frame!r} is not a link of the URDF")
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")
    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.arm_joint_names]
    if min(joints, default=0) < 0:
        raise MujocoModelError(f"arm joints {robot.arm_joint_names} not all in MuJoCo's model")
    return CompiledScene(
        model=model, base_body=int(model.jnt_bodyid[root]), tip_body=tip_body, tip_geom=tip_geom,
        inspection_geom=inspection_geoms[0] if inspection_geoms else -1, inspection_geoms=frozenset(inspection_geoms),
        robot_geom=robot_geom, geom_label=labels,
        qpos_arm=np.array([model.jnt_qposadr[j] for j in joints], dtype=int),
        dof_arm=np.array([model.jnt_dofadr[j] for j in joints], dtype=int),
        base_qpos=int(model.jnt_qposadr[root]), base_dof=int(model.jnt_dofadr[root]))
