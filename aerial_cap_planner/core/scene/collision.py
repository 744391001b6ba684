"""Collision checking of the robot against the scene with coal through Pinocchio's GeometryModel.

Robot shapes (vehicle body, link capsules, tip sphere) come from the robot YAML; obstacles (boxes,
cylinders, half-spaces) from the scenario. Every robot-obstacle pair is checked, except the tool tip against
the inspection surface: that contact is the task (its distance is the task error, checked separately),
every other contact is a collision. `enable_contact` is set on every request: with coal's default a pose
20 mm in penetration was reported free (toolchain notes).
"""
from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.model.robot import CollisionShapeSpec, RobotModel


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle in the world frame. Boxes have `size`; cylinders `radius` and `length` along their
    local z; planes are the solid half-space {p | normal . p <= offset}."""
    name: str
    kind: str                       # box | cylinder | plane
    placement: pin.SE3              # world pose of the shape centre (identity for planes)
    size: tuple[float, ...] = ()    # box: (x, y, z); cylinder: (radius, length)
    normal: np.ndarray | None = None
    offset: float = 0.0
    inspection: bool = False

    def geometry(self) -> coal.CollisionGeometry:
        if self.kind == "box":
            return coal.Box(*self.size)
        if self.kind == "cylinder":
            return coal.Cylinder(*self.size)
        return coal.Halfspace(np.asarray(self.normal, dtype=float), float(self.offset))


def robot_geometry(spec: CollisionShapeSpec) -> coal.CollisionGeometry:
    if spec.kind == "box":
        return coal.Box(*spec.dims)
    if spec.kind == "sphere":
        return coal.Sphere(spec.dims[0])
    if spec.kind == "capsule":
        return coal.Capsule(*spec.dims)
    return coal.Cylinder(*spec.dims)


class CollisionChecker:
    """Constant geometry (like pin.GeometryModel) plus its own workspace; one checker per thread."""

    def __init__(self, robot: RobotModel, obstacles: tuple[Obstacle, ...]):
        self.robot = robot
        self.obstacles = obstacles
        model = robot.model
        gm = pin.GeometryModel()
        robot_ids: dict[str, int] = {}
        for spec in robot.collision_shapes:
            frame = model.frames[model.getFrameId(spec.link)]
            placement = frame.placement * spec.placement
            obj = pin.GeometryObject(spec.name, frame.parentJoint, model.getFrameId(spec.link), placement,
                                     robot_geometry(spec))
            robot_ids[spec.name] = gm.addGeometryObject(obj)
        obstacle_ids: dict[str, int] = {}
        for obstacle in obstacles:
            obj = pin.GeometryObject(obstacle.name, 0, 0, obstacle.placement, obstacle.geometry())
            obstacle_ids[obstacle.name] = gm.addGeometryObject(obj)
        self.pair_names: list[tuple[str, str]] = []
        for spec in robot.collision_shapes:
            for obstacle in obstacles:
                if spec.tool_tip and obstacle.inspection:
                    continue
                gm.addCollisionPair(pin.CollisionPair(robot_ids[spec.name], obstacle_ids[obstacle.name]))
                self.pair_names.append((spec.name, obstacle.name))
        for a, b in robot.self_collision:
            gm.addCollisionPair(pin.CollisionPair(robot_ids[a], robot_ids[b]))
            self.pair_names.append((a, b))
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        for request in self.geometry_data.collisionRequests:
            request.enable_contact = True
        self._data = robot.create_data()

    def first_collision(self, q: np.ndarray) -> tuple[str, str] | None:
        """The first colliding pair at configuration q, or None when q is collision-free."""
        gd = self.geometry_data
        if not pin.computeCollisions(self.robot.model, self._data, self.geometry_model, gd, q, True):
            return None
        for k, result in enumerate(gd.collisionResults):
            if result.isCollision():
                return self.pair_names[k]
        return None

    def clearance(self, q: np.ndarray) -> tuple[float, tuple[str, str]]:
        """Minimum distance over all checked pairs (negative in penetration) and the pair that attains it."""
        pin.updateGeometryPlacements(self.robot.model, self._data, self.geometry_model, self.geometry_data, q)
        pin.computeDistances(self.geometry_model, self.geometry_data)
        distances = np.array([r.min_distance for r in self.geometry_data.distanceResults])
        k = int(np.argmin(distances))
        return float(distances[k]), self.pair_names[k]
