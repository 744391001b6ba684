"""The live planning scene: the scenario's obstacles changed at run time, versioned, changed atomically.

In the spirit of MoveIt's planning scene: a scene is a set of objects, each with an `id`, a pose in `world` and
shapes in the object's frame (primitives: box, sphere, cylinder, capsule; triangle meshes; planes, the solid
half-space {n . p + d <= 0} of shape_msgs/Plane coefficients (a, b, c, d)). `LiveScene.apply(objects)` applies a
list of `SceneObject` changes (operation ADD, REMOVE, APPEND, MOVE) all or none: every change is validated first
against the scene as the earlier changes of the same list leave it, and the first bad one raises `SceneError`
(its `code` one of `SceneErrorCode`, its message naming the object and the field) with the scene unchanged. A
successful apply increments the version by one, whatever the number of objects.

Operations (MoveIt's): ADD puts an object in the scene, replacing one with the same id; REMOVE takes it out;
APPEND adds the given shapes to an existing object (to a new one: ADD); MOVE sets the pose of an existing object
(its shapes move with it; shapes given with a MOVE are refused).

An object may also hold `voxels` (a point cloud's occupancy, core/scene/point_cloud.py): one VoxelCloud, in the
collision model one OcTree obstacle per 1 m cube of it (INVALID_CLOUD for bad centres or size, a second cloud).

Every shape becomes one `Obstacle` (core/scene/collision.py: what the collision checker and the planner read),
named `id` for a one-shape object and `id/k` otherwise, in the order the objects entered the scene, so a scene
seeded from a scenario YAML gives the checker the obstacles the YAML gives it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum

import coal
import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.scene.collision import CollisionChecker, Obstacle, TriangleMesh, robot_geometry
from aerial_cap_planner.core.scene.point_cloud import VoxelCloud
from aerial_cap_planner.core.scene.scenario import Scenario, inspection_surface

WORLD_FRAME = "world"
PRIMITIVE_KINDS = ("box", "sphere", "cylinder", "capsule")
# dimensions of each primitive, in the collision model's convention
PRIMITIVE_DIMENSIONS = {"box": ("x", "y", "z"), "sphere": ("radius",), "cylinder": ("radius", "length"),
                        "capsule": ("radius", "length")}


class Operation(IntEnum):
    """What a SceneObject does (moveit_msgs/CollisionObject's values)."""
    ADD = 0
    REMOVE = 1
    APPEND = 2
    MOVE = 3


class SceneErrorCode(IntEnum):
    """Why a scene change was refused (aerial_cap_interfaces/ErrorCode carries the same values)."""
    SUCCESS = 1
    INVALID_OBJECT = -20        # empty id, unknown operation, no shapes on ADD, shapes on REMOVE / MOVE
    UNKNOWN_OBJECT = -21        # REMOVE / MOVE of an id the scene does not hold
    INVALID_POSE = -22          # NaN / inf position or orientation, a zero quaternion
    INVALID_SHAPE = -23         # a primitive's dimensions (count, NaN, non-positive), a plane's coefficients
    INVALID_MESH = -24          # empty, indices out of range, NaN vertices, degenerate (no area)
    ROBOT_IN_COLLISION = -25    # the change would put the robot (at its current state) inside an object
    UNKNOWN_FRAME = -26         # a frame_id the scene does not know
    INVALID_INSPECTION = -27    # the inspection surface removed, or a second one, or not a plane / cylinder
    INVALID_CLOUD = -28         # a point cloud refused (size, fields, frame)


class SceneError(ValueError):
    """A refused scene change: `code` (SceneErrorCode), `object_id`, `field`; str() names both."""

    def __init__(self, code: SceneErrorCode, object_id: str, field_name: str, problem: str):
        where = f"object {object_id!r}" if object_id else "scene"
        super().__init__(f"{where}: {field_name}: {problem}" if field_name else f"{where}: {problem}")
        self.code, self.object_id, self.field = SceneErrorCode(code), object_id, field_name


@dataclass(frozen=True)
class Pose:
    """A pose: position (3,) [m] and orientation quaternion (x, y, z, w) (normalized when applied)."""
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @staticmethod
    def of_se3(placement: pin.SE3) -> "Pose":
        q = pin.Quaternion(placement.rotation).coeffs()          # x, y, z, w
        return Pose(tuple(float(x) for x in placement.translation), tuple(float(x) for x in q))

    def se3(self) -> pin.SE3:
        x, y, z, w = (float(c) for c in self.orientation)
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        return pin.SE3(pin.Quaternion(w / norm, x / norm, y / norm, z / norm).matrix(),
                       np.asarray(self.position, dtype=float))


IDENTITY = Pose()


@dataclass(frozen=True)
class Primitive:
    """A primitive shape in its object's frame: `kind` in PRIMITIVE_KINDS, `dimensions` as PRIMITIVE_DIMENSIONS
    (box sides; sphere radius; cylinder / capsule radius and length along the local z)."""
    kind: str
    dimensions: tuple[float, ...]
    pose: Pose = Pose()


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh in its object's frame: vertices (n, 3) [m], triangles (m, 3) vertex indices."""
    vertices: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)
    pose: Pose = Pose()


@dataclass(frozen=True)
class Plane:
    """The solid half-space a x + b y + c z + d <= 0 in its object's frame (shape_msgs/Plane's coefficients)."""
    coefficients: tuple[float, float, float, float]


@dataclass(frozen=True)
class SceneObject:
    """One change of the scene (moveit_msgs/CollisionObject-like)."""
    id: str
    operation: Operation = Operation.ADD
    pose: Pose = Pose()
    frame_id: str = WORLD_FRAME
    primitives: tuple[Primitive, ...] = ()
    meshes: tuple[Mesh, ...] = ()
    planes: tuple[Plane, ...] = ()
    inspection: bool = False
    voxels: VoxelCloud | None = None       # occupied voxels in the object's frame (a point cloud's OcTree)

    @property
    def shape_count(self) -> int:
        return len(self.primitives) + len(self.meshes) + len(self.planes) + (self.voxels is not None)


@dataclass(frozen=True)
class SceneEntry:
    """An object in the scene: its pose, its shapes and their obstacles (world)."""
    id: str
    pose: Pose
    primitives: tuple[Primitive, ...]
    meshes: tuple[Mesh, ...]
    planes: tuple[Plane, ...]
    inspection: bool
    obstacles: tuple[Obstacle, ...]
    voxels: VoxelCloud | None = None


@dataclass(frozen=True)
class SceneSnapshot:
    """The scene at one version (immutable: safe to hand to another thread or process)."""
    version: int
    entries: tuple[SceneEntry, ...]

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(o for e in self.entries for o in e.obstacles)

    def entry(self, object_id: str) -> SceneEntry:
        for e in self.entries:
            if e.id == object_id:
                return e
        raise KeyError(object_id)


def scenario_in_scene(scenario: Scenario, snapshot: SceneSnapshot) -> Scenario:
    """The scenario with the scene's obstacles (and its inspection surface: the one the scene marks)."""
    obstacles = snapshot.obstacles
    inspections = [o for o in obstacles if o.inspection]
    corner = scenario.corner is not None
    return replace(scenario, obstacles=obstacles, inspection=inspections[0],
                   corner=inspections[1] if corner else None)


def snapshot_of(objects, version: int) -> SceneSnapshot:
    """The scene made of `objects` (every one an ADD; a received `scene` message), validated as `apply` validates
    a change (SceneError names the first bad one), at `version`: a mirror of the scene another node owns."""
    entries: dict[str, SceneEntry] = {}
    for k, obj in enumerate(objects):
        entries[obj.id] = _applied(entries, replace(obj, operation=Operation.ADD), k, (obj.frame_id,))
    return SceneSnapshot(int(version), tuple(entries.values()))


def use_scene(loop, snapshot: SceneSnapshot) -> None:
    """Put the scene's obstacles in the closed loop `loop` (core ClosedLoop), in place: its scenario, its collision
    checker and its simulator's (the steering engine then checks every motion against this scene). The task
    space and the controller stay the ones the loop was built with (the inspection surface is the task's)."""
    scenario = scenario_in_scene(loop.scenario, snapshot)
    checker = CollisionChecker(loop.plant_model, scenario.obstacles, clearance=scenario.clearance)
    loop.scenario, loop.checker = scenario, checker
    if loop.simulator.checker is not None:
        loop.simulator.checker = checker


class LiveScene:
    """The versioned scene (version 0: the scenario's obstacles). Not thread-safe: its owner serializes applies;
    `snapshot` is immutable and may be read anywhere.

    `robot` (a RobotModel) enables the check that no change puts the robot inside an object at the state given
    to `apply` (q); `frames` are the frame ids objects may be given in (all are `world` itself)."""

    def __init__(self, scenario: Scenario, frames: tuple[str, ...] = (WORLD_FRAME, "")):
        self.scenario = scenario
        self.frames = tuple(frames)
        self._inspections_required = 2 if scenario.corner is not None else 1
        entries = []
        for obstacle in scenario.obstacles:
            entries.append(_entry_of_obstacle(obstacle))
        self._snapshot = SceneSnapshot(0, tuple(entries))
        self._robot = _RobotShapes(scenario.robot)

    @property
    def snapshot(self) -> SceneSnapshot:
        return self._snapshot

    @property
    def version(self) -> int:
        return self._snapshot.version

    def scenario_now(self) -> Scenario:
        """The scenario with the current scene's obstacles."""
        return scenario_in_scene(self.scenario, self._snapshot)

    def apply(self, objects, q: np.ndarray | None = None) -> SceneSnapshot:
        """Apply the changes all or none (SceneError names the first bad one); q: the robot's configuration now
        (None: no robot check). Returns the new snapshot (version + 1)."""
        objects = list(objects)
        entries = {e.id: e for e in self._snapshot.entries}      # insertion order = obstacle order
        changed: list[str] = []
        for k, obj in enumerate(objects):
            entry = _applied(entries, obj, k, self.frames)
            if entry is None:
                entries.pop(obj.id)
            else:
                entries[obj.id] = entry
                changed.append(obj.id)
        inspections = [o for e in entries.values() for o in e.obstacles if o.inspection]
        if len(inspections) != self._inspections_required:
            raise SceneError(SceneErrorCode.INVALID_INSPECTION, "", "inspection",
                             f"the scene must hold exactly {self._inspections_required} inspection surface(s) (the "
                             f"task's), this change leaves {len(inspections)}")
        for o in inspections:
            _check_inspection_shape(o)
        if q is not None:
            owner = {o.name: object_id for object_id in dict.fromkeys(changed) if object_id in entries
                     for o in entries[object_id].obstacles}
            pair = self._robot.touching(np.asarray(q, dtype=float),
                                        [o for object_id in dict.fromkeys(owner.values())
                                         for o in entries[object_id].obstacles])
            if pair is not None:
                raise SceneError(SceneErrorCode.ROBOT_IN_COLLISION, owner[pair[1]], pair[1],
                                 f"the robot's {pair[0]} would be inside this shape at its current state")
        self._snapshot = SceneSnapshot(self._snapshot.version + 1, tuple(entries.values()))
        return self._snapshot


# ------------------------------------------------------------------------------------------------ validation
def _applied(entries: dict, obj: SceneObject, k: int, frames: tuple[str, ...]) -> SceneEntry | None:
    """The entry object `obj` leaves under its id (None: removed), or SceneError."""
    oid = obj.id
    if not isinstance(oid, str) or not oid.strip():
        raise SceneError(SceneErrorCode.INVALID_OBJECT, f"objects[{k}]", "id", "must be a non-empty string")
    try:
        operation = Operation(obj.operation)
    except ValueError:
        raise SceneError(SceneErrorCode.INVALID_OBJECT, oid, "operation",
                         f"{obj.operation!r} is not one of ADD (0), REMOVE (1), APPEND (2), MOVE (3)") from None
    if obj.frame_id not in frames:
        raise SceneError(SceneErrorCode.UNKNOWN_FRAME, oid, "header.frame_id",
                         f"{obj.frame_id!r} is not a known frame ({', '.join(repr(f) for f in frames if f)})")
    existing = entries.get(oid)
    if operation in (Operation.REMOVE, Operation.MOVE):
        if existing is None:
            raise SceneError(SceneErrorCode.UNKNOWN_OBJECT, oid, "id",
                             f"{operation.name} of an object the scene does not hold")
        if obj.shape_count:
            raise SceneError(SceneErrorCode.INVALID_OBJECT, oid, "primitives/meshes/planes",
                             f"{operation.name} takes no shapes ({obj.shape_count} given)")
        if operation == Operation.REMOVE:
            return None
        pose = _checked_pose(obj.pose, oid, "pose")
        return _entry(oid, pose, existing.primitives, existing.meshes, existing.planes, existing.inspection,
                      existing.voxels)
    if obj.shape_count == 0:
        raise SceneError(SceneErrorCode.INVALID_OBJECT, oid, "primitives/meshes/planes",
                         f"{operation.name} needs at least one shape")
    primitives = tuple(_checked_primitive(p, oid, f"primitives[{i}]") for i, p in enumerate(obj.primitives))
    meshes = tuple(_checked_mesh(m, oid, f"meshes[{i}]") for i, m in enumerate(obj.meshes))
    planes = tuple(_checked_plane(p, oid, f"planes[{i}]") for i, p in enumerate(obj.planes))
    voxels = None if obj.voxels is None else _checked_voxels(obj.voxels, oid)
    if operation == Operation.APPEND and existing is not None:
        if voxels is not None and existing.voxels is not None:
            raise SceneError(SceneErrorCode.INVALID_CLOUD, oid, "voxels",
                             "the object holds voxels already: one cloud per object (ADD replaces it)")
        return _entry(oid, existing.pose, existing.primitives + primitives, existing.meshes + meshes,
                      existing.planes + planes, existing.inspection or bool(obj.inspection),
                      existing.voxels if voxels is None else voxels)
    pose = _checked_pose(obj.pose, oid, "pose")
    return _entry(oid, pose, primitives, meshes, planes, bool(obj.inspection), voxels)


def _finite(values, n: int | None, oid: str, name: str, code: SceneErrorCode) -> tuple[float, ...]:
    try:
        array = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise SceneError(code, oid, name, f"expected numbers, got {values!r}") from None
    if n is not None and len(array) != n:
        raise SceneError(code, oid, name, f"expected {n} values, got {len(array)}")
    for i, v in enumerate(array):
        if not math.isfinite(v):
            raise SceneError(code, oid, f"{name}[{i}]", f"must be finite, got {v}")
    return array


def _checked_pose(pose: Pose, oid: str, name: str) -> Pose:
    if pose == IDENTITY:             # the usual shape pose: nothing to check (a NaN never compares equal)
        return IDENTITY
    position = _finite(pose.position, 3, oid, f"{name}.position", SceneErrorCode.INVALID_POSE)
    orientation = _finite(pose.orientation, 4, oid, f"{name}.orientation", SceneErrorCode.INVALID_POSE)
    norm = math.sqrt(sum(c * c for c in orientation))
    if norm < 1e-9:
        raise SceneError(SceneErrorCode.INVALID_POSE, oid, f"{name}.orientation",
                         "a zero quaternion is no rotation (the identity is (0, 0, 0, 1))")
    return Pose(position, tuple(c / norm for c in orientation))


def _checked_primitive(p: Primitive, oid: str, name: str) -> Primitive:
    if p.kind not in PRIMITIVE_KINDS:
        raise SceneError(SceneErrorCode.INVALID_SHAPE, oid, f"{name}.type",
                         f"{p.kind!r} is not one of {', '.join(PRIMITIVE_KINDS)}")
    labels = PRIMITIVE_DIMENSIONS[p.kind]
    dims = _finite(p.dimensions, len(labels), oid, f"{name}.dimensions", SceneErrorCode.INVALID_SHAPE)
    for i, (label, value) in enumerate(zip(labels, dims)):
        if value <= 0:
            raise SceneError(SceneErrorCode.INVALID_SHAPE, oid, f"{name}.dimensions[{i}]",
                             f"the {p.kind}'s {label} must be > 0, got {value:g}")
    return Primitive(p.kind, dims, _checked_pose(p.pose, oid, f"{name}.pose"))


def _checked_mesh(m: Mesh, oid: str, name: str) -> Mesh:
    vertices = np.asarray(m.vertices, dtype=float)
    triangles = np.asarray(m.triangles)
    if vertices.size == 0 or triangles.size == 0:
        raise SceneError(SceneErrorCode.INVALID_MESH, oid, name,
                         f"empty mesh ({len(vertices)} vertices, {len(triangles)} triangles)")
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise SceneError(SceneErrorCode.INVALID_MESH, oid, f"{name}.vertices", f"expected (n, 3), got {vertices.shape}")
    if triangles.ndim != 2 or triangles.shape[1] != 3 or not np.issubdtype(triangles.dtype, np.integer):
        raise SceneError(SceneErrorCode.INVALID_MESH, oid, f"{name}.triangles",
                         f"expected integer indices (m, 3), got {triangles.dtype} {triangles.shape}")
    bad = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
    if bad.size:
        raise SceneError(SceneErrorCode.INVALID_MESH, oid, f"{name}.vertices[{bad[0]}]", "must be finite")
    out = np.flatnonzero(((triangles < 0) | (triangles >= len(vertices))).any(axis=1))
    if out.size:
        raise SceneError(SceneErrorCode.INVALID_MESH, oid, f"{name}.triangles[{out[0]}]",
                         f"vertex index out of range 0..{len(vertices) - 1}: {triangles[out[0]].tolist()}")
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    if float(area.sum()) <= 1e-12:
        raise SceneError(SceneErrorCode.INVALID_MESH, oid, name,
                         f"degenerate mesh: its {len(triangles)} triangles have no area (collinear or coincident "
                         "vertices)")
    return Mesh(vertices.copy(), triangles.astype(np.int64), _checked_pose(m.pose, oid, f"{name}.pose"))


def _checked_plane(p: Plane, oid: str, name: str) -> Plane:
    coefficients = _finite(p.coefficients, 4, oid, f"{name}.coef", SceneErrorCode.INVALID_SHAPE)
    if math.sqrt(sum(c * c for c in coefficients[:3])) < 1e-9:
        raise SceneError(SceneErrorCode.INVALID_SHAPE, oid, f"{name}.coef",
                         "the normal (a, b, c) must be a non-zero vector")
    return Plane(coefficients)


def _checked_voxels(v: VoxelCloud, oid: str) -> VoxelCloud:
    resolution = _finite([v.resolution], 1, oid, "voxel_size", SceneErrorCode.INVALID_CLOUD)[0]
    if resolution <= 0:
        raise SceneError(SceneErrorCode.INVALID_CLOUD, oid, "voxel_size", f"must be > 0, got {resolution:g}")
    centres = np.asarray(v.centres, dtype=float)
    if centres.ndim != 2 or centres.shape[1] != 3 or not len(centres):
        raise SceneError(SceneErrorCode.INVALID_CLOUD, oid, "voxels", f"expected (n >= 1, 3) centres, got "
                         f"{centres.shape}")
    bad = np.flatnonzero(~np.isfinite(centres).all(axis=1))
    if bad.size:
        raise SceneError(SceneErrorCode.INVALID_CLOUD, oid, f"voxels[{bad[0]}]", "must be finite")
    return v


def _check_inspection_shape(obstacle: Obstacle) -> None:
    try:
        inspection_surface(obstacle)
    except ValueError as exc:
        raise SceneError(SceneErrorCode.INVALID_INSPECTION, obstacle.name.split("/")[0], "inspection",
                         str(exc)) from None


# ------------------------------------------------------------------------------------------------ obstacles
def _placed(world: pin.SE3, pose: Pose) -> pin.SE3:
    return world if pose == IDENTITY else world * pose.se3()


def _entry(oid: str, pose: Pose, primitives, meshes, planes, inspection: bool, voxels=None) -> SceneEntry:
    world = pose.se3()
    tiles = voxels.tiles() if voxels is not None else ()     # one OcTree obstacle per 1 m cube (broad phase)
    count = len(primitives) + len(meshes) + len(planes) + len(tiles)
    names = iter([oid] if count == 1 else [f"{oid}/{k}" for k in range(count)])
    obstacles = []
    for p in primitives:
        obstacles.append(Obstacle(next(names), p.kind, _placed(world, p.pose), size=tuple(p.dimensions),
                                  inspection=inspection))
    for m in meshes:
        mesh = TriangleMesh(source=None, scale=(1.0, 1.0, 1.0), vertices=m.vertices, triangles=m.triangles)
        obstacles.append(Obstacle(next(names), "mesh", _placed(world, m.pose), mesh=mesh, inspection=inspection))
    for p in planes:
        n_local = np.asarray(p.coefficients[:3], dtype=float)
        scale = float(np.linalg.norm(n_local))
        n = world.rotation @ (n_local / scale)
        # local: n_l . x <= -d / |n|; x = R^T (p - t): n . p <= -d / |n| + n . t
        offset = -p.coefficients[3] / scale + float(n @ world.translation)
        obstacles.append(Obstacle(next(names), "plane", pin.SE3.Identity(), normal=n, offset=offset,
                                  inspection=inspection))
    for tile in tiles:
        obstacles.append(Obstacle(next(names), "octree", world, voxels=tile, inspection=inspection))
    return SceneEntry(oid, pose, tuple(primitives), tuple(meshes), tuple(planes), inspection, tuple(obstacles),
                      voxels)


def _entry_of_obstacle(o: Obstacle) -> SceneEntry:
    """A scenario's obstacle as a one-shape object at the obstacle's pose (its axes, a plane's in-plane basis, kept:
    the scene rebuilds the Obstacle only when the object is moved or replaced)."""
    pose = Pose.of_se3(o.placement)
    primitives, meshes, planes = (), (), ()
    if o.kind in PRIMITIVE_KINDS:
        primitives = (Primitive(o.kind, tuple(o.size)),)
    elif o.kind == "mesh":
        meshes = (Mesh(o.mesh.vertices, o.mesh.triangles),)
    else:
        pose = Pose()
        planes = (Plane((*np.asarray(o.normal, dtype=float).tolist(), -float(o.offset))),)
    return SceneEntry(o.name, pose, primitives, meshes, planes, o.inspection, (o,))


class _RobotShapes:
    """The robot's collision shapes placed at a configuration, checked against a few obstacles with coal (the
    tool tip against an inspection surface excepted: that contact is the task)."""

    def __init__(self, robot):
        self.robot = robot
        self.data = robot.create_data()
        model = robot.model
        self.geometry = pin.GeometryModel()
        for spec in robot.collision_shapes:
            frame_id = model.getFrameId(spec.link)
            frame = model.frames[frame_id]
            self.geometry.addGeometryObject(pin.GeometryObject(spec.name, frame.parentJoint, frame_id,
                                                               frame.placement * spec.placement, robot_geometry(spec)))
        self.geometry_data = pin.GeometryData(self.geometry)
        self.specs = robot.collision_shapes
        self.shapes = [robot_geometry(spec) for spec in self.specs]

    def touching(self, q: np.ndarray, obstacles) -> tuple[str, str] | None:
        """The first (robot shape, obstacle) pair in contact at q, or None."""
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geometry, self.geometry_data, q)
        request = coal.CollisionRequest()
        request.enable_contact = True         # coal's default missed a 20 mm penetration (docs/toolchain.md)
        placed = []
        lower, upper = np.full(3, np.inf), np.full(3, -np.inf)
        for spec, geometry, placement in zip(self.specs, self.shapes, self.geometry_data.oMg):
            pose = coal.Transform3s(placement.rotation, placement.translation)
            box = coal.CollisionObject(geometry, pose)
            box.computeAABB()
            lower, upper = np.minimum(lower, box.getAABB().min_), np.maximum(upper, box.getAABB().max_)
            placed.append((spec, geometry, pose))
        for obstacle in obstacles:
            geometry = obstacle.geometry()
            pose = coal.Transform3s(obstacle.placement.rotation, obstacle.placement.translation)
            box = coal.CollisionObject(geometry, pose)
            box.computeAABB()
            if np.any(np.asarray(box.getAABB().min_) > upper) or np.any(np.asarray(box.getAABB().max_) < lower):
                continue                      # far from the robot (a plane's box is infinite: always checked)
            for spec, robot_geometry_, robot_pose in placed:
                if spec.tool_tip and obstacle.inspection:
                    continue
                result = coal.CollisionResult()
                if coal.collide(robot_geometry_, robot_pose, geometry, pose, request, result):
                    return spec.name, obstacle.name
        return None
