"""The robot as drawn surfaces at a configuration q, from the project's own model (Pinocchio forward kinematics).

Parts: the vehicle (its collision shapes on the free-flyer link), the rotors (a disc at every rotor of the
actuation model, normal to its thrust axis), the arm (the collision shapes of the arm's links, the tool tip
apart) and a skeleton polyline (vehicle centre to every rotor, then the joint chain to the end-effector frame).
Every part has constant triangles; only the vertices move with q, which is what an animation frame updates.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.model.robot import CollisionShapeSpec, RobotModel
from aerial_cap_planner.viz import shapes

PARTS = ("vehicle", "rotors", "arm", "tip")


def _spec_surface(spec: CollisionShapeSpec, segments: int) -> shapes.Surface:
    if spec.kind == "box":
        return shapes.box(spec.dims)
    if spec.kind == "sphere":
        return shapes.sphere(spec.dims[0], segments)
    if spec.kind == "capsule":
        return shapes.capsule(spec.dims[0], spec.dims[1], segments)
    return shapes.cylinder(spec.dims[0], spec.dims[1], 2 * segments)


@dataclass(frozen=True)
class _Piece:
    """One surface rigidly attached to a Pinocchio frame."""
    frame_id: int
    placement: pin.SE3         # in that frame
    vertices: np.ndarray       # in the piece's own frame
    triangles: np.ndarray


@dataclass(frozen=True)
class RobotPose:
    """The robot's drawn parts at one configuration: world vertices per part and the skeleton polyline
    (rows of NaN separate its pieces)."""
    vertices: dict[str, np.ndarray]
    skeleton: np.ndarray
    tip: np.ndarray


class RobotGeometry:
    """Surfaces of a RobotModel's parts and their world poses at any q."""

    def __init__(self, robot: RobotModel, segments: int = 12):
        self.robot = robot
        self.model = robot.model
        self.data = robot.create_data()
        base_frame = self._vehicle_frame()
        pieces: dict[str, list[_Piece]] = {part: [] for part in PARTS}
        for spec in robot.collision_shapes:
            frame_id = self.model.getFrameId(spec.link)
            part = "tip" if spec.tool_tip else (
                "vehicle" if self.model.frames[frame_id].parentJoint == robot.BASE_JOINT else "arm")
            v, t = _spec_surface(spec, segments)
            pieces[part].append(_Piece(frame_id, spec.placement, v, t))
        rotors = robot.actuation.rotors
        disc_v, disc_t = shapes.disc(self.rotor_radius(), segments)
        for rotor in rotors:
            # A disc's normal (its local z) along the thrust axis.
            pieces["rotors"].append(_Piece(base_frame, pin.SE3(_rotation_to(rotor.axis), np.asarray(rotor.position)),
                                           disc_v, disc_t))
        self.pieces = {k: v for k, v in pieces.items() if v}
        self.triangles = {k: shapes.merge((p.vertices, p.triangles) for p in v)[1] for k, v in self.pieces.items()}
        self.base_frame = base_frame
        self.rotor_positions = np.array([r.position for r in rotors])
        # The joint chain: every arm joint's origin, then the end-effector frame.
        self.arm_joints = list(range(robot.BASE_JOINT + 1, self.model.njoints))

    def _vehicle_frame(self) -> int:
        for frame_id, frame in enumerate(self.model.frames):
            if frame.parentJoint == self.robot.BASE_JOINT and frame.type == pin.FrameType.BODY:
                return frame_id
        raise ValueError("the robot model has no body frame on its free-flyer joint")

    def rotor_radius(self) -> float:
        """Drawn rotor radius: 45 % of the distance between neighbouring rotors (discs that do not overlap),
        and within the vehicle's collision envelope when the vehicle has a cylinder shape."""
        positions = np.array([r.position for r in self.robot.actuation.rotors])
        gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
        radius = 0.45 * gaps[gaps > 0].min()
        arm = np.linalg.norm(positions[:, :2], axis=1).max()
        for spec in self.robot.collision_shapes:
            frame = self.model.frames[self.model.getFrameId(spec.link)]
            if spec.kind == "cylinder" and frame.parentJoint == self.robot.BASE_JOINT and spec.dims[0] > arm:
                radius = min(radius, spec.dims[0] - arm)
        return float(radius)

    def pose(self, q: np.ndarray) -> RobotPose:
        q = np.array(q, dtype=float)
        # A quaternion interpolated between odometry samples is not quite unit; Pinocchio expects a unit one.
        q[3:7] /= np.linalg.norm(q[3:7])
        pin.framesForwardKinematics(self.model, self.data, q)
        vertices = {}
        for part, pieces in self.pieces.items():
            moved = []
            for piece in pieces:
                world = self.data.oMf[piece.frame_id] * piece.placement
                moved.append(piece.vertices @ world.rotation.T + world.translation)
            vertices[part] = np.vstack(moved)
        base = self.data.oMf[self.base_frame]
        centre = base.translation
        rotor_world = self.rotor_positions @ base.rotation.T + centre
        gap = np.full(3, np.nan)
        skeleton = []
        for rotor in rotor_world:
            skeleton += [centre, rotor, gap]
        chain = [centre] + [self.data.oMi[j].translation for j in self.arm_joints]
        tip = self.data.oMf[self.robot.ee_frame_id].translation.copy()
        skeleton += chain + [tip]
        return RobotPose(vertices, np.array(skeleton), tip)


def _rotation_to(axis) -> np.ndarray:
    """A rotation whose third column is the unit vector `axis`."""
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])
