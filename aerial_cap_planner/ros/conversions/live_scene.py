"""The live planning scene as messages (aerial_cap_interfaces CollisionObject, Scene) and back.

A message becomes a core `SceneObject` (core/scene/live_scene.py) without judging it: an unknown primitive type, a
wrong number of dimensions or poses, NaN in a pose all cross as they are, so that the scene's validation refuses
them with the code and a message naming the object and the field. The only refusal here is what the core types
cannot hold (more poses than shapes).

shape_msgs/SolidPrimitive -> Primitive: BOX dimensions [x, y, z] -> box (x, y, z); SPHERE [radius] -> sphere
(radius,); CYLINDER [height, radius] -> cylinder (radius, length); CAPSULE (CollisionObject.CAPSULE = 100)
[height, radius] -> capsule (radius, length). shape_msgs/Mesh -> Mesh (vertices, triangles); shape_msgs/Plane ->
Plane (coef). A missing primitive / mesh pose is the identity. `voxel_size` > 0 (or any `voxels`) -> VoxelCloud
(centres, voxel_size): the object's OcTree (a point cloud's occupancy, core/scene/point_cloud.py).
"""
from __future__ import annotations

import numpy as np
from aerial_cap_interfaces.msg import CollisionObject, Scene
from geometry_msgs.msg import Point, Pose as PoseMsg, Quaternion
from sensor_msgs.msg import PointCloud2, PointField
from shape_msgs.msg import Mesh as MeshMsg, MeshTriangle, Plane as PlaneMsg, SolidPrimitive
from visualization_msgs.msg import Marker, MarkerArray

from aerial_cap_planner.core.scene.point_cloud import VoxelCloud
from aerial_cap_planner.core.scene.live_scene import (
    Mesh,
    Operation,
    Plane,
    Pose,
    Primitive,
    SceneError,
    SceneErrorCode,
    SceneObject,
    SceneSnapshot,
    snapshot_of,
)
from aerial_cap_planner.ros.conversions.frames import WORLD_FRAME, time_msg
from aerial_cap_planner.ros.conversions.scene import scene_markers

# SolidPrimitive type -> kind; the dimensions of cylinders and capsules are [height, radius] in the message
KINDS = {SolidPrimitive.BOX: "box", SolidPrimitive.SPHERE: "sphere", SolidPrimitive.CYLINDER: "cylinder",
         CollisionObject.CAPSULE: "capsule"}
TYPES = {kind: t for t, kind in KINDS.items()}
_HEIGHT_RADIUS = ("cylinder", "capsule")


def pose_from_msg(msg: PoseMsg) -> Pose:
    p, o = msg.position, msg.orientation
    return Pose((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))


def pose_msg(pose: Pose) -> PoseMsg:
    x, y, z = (float(c) for c in pose.position)
    qx, qy, qz, qw = (float(c) for c in pose.orientation)
    return PoseMsg(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def _poses(poses, count: int, oid: str, name: str) -> list[Pose]:
    if len(poses) > count:
        raise SceneError(SceneErrorCode.INVALID_OBJECT, oid, f"{name}_poses",
                         f"{len(poses)} poses for {count} {name} (one per shape, or none: the identity)")
    return [pose_from_msg(p) for p in poses] + [Pose()] * (count - len(poses))


def primitive_from_msg(msg: SolidPrimitive, pose: Pose) -> Primitive:
    kind = KINDS.get(msg.type, f"SolidPrimitive type {msg.type}")
    dims = tuple(float(d) for d in msg.dimensions)
    if kind in _HEIGHT_RADIUS and len(dims) == 2:
        dims = (dims[1], dims[0])
    return Primitive(kind, dims, pose)


def scene_object_from_msg(msg: CollisionObject) -> SceneObject:
    """A CollisionObject as the core's SceneObject (validated when applied)."""
    oid = msg.id
    primitives = tuple(primitive_from_msg(p, pose) for p, pose in
                       zip(msg.primitives, _poses(msg.primitive_poses, len(msg.primitives), oid, "primitive")))
    meshes = tuple(Mesh(np.array([[v.x, v.y, v.z] for v in m.vertices], dtype=float).reshape(-1, 3),
                        np.array([list(t.vertex_indices) for t in m.triangles], dtype=np.int64).reshape(-1, 3), pose)
                   for m, pose in zip(msg.meshes, _poses(msg.mesh_poses, len(msg.meshes), oid, "mesh")))
    planes = tuple(Plane(tuple(float(c) for c in p.coef)) for p in msg.planes)
    voxels = None
    if msg.voxel_size != 0.0 or len(msg.voxels):
        voxels = VoxelCloud(np.array([[p.x, p.y, p.z] for p in msg.voxels], dtype=float).reshape(-1, 3),
                            float(msg.voxel_size))
    operation = Operation(msg.operation) if msg.operation in Operation._value2member_map_ else msg.operation
    return SceneObject(oid, operation, pose_from_msg(msg.pose), msg.header.frame_id or WORLD_FRAME, primitives,
                       meshes, planes, bool(msg.inspection), voxels)


def scene_objects_from_msgs(msgs) -> list[SceneObject]:
    """Every message as a SceneObject; SceneError (the first unusable one) before anything is applied."""
    return [scene_object_from_msg(m) for m in msgs]


def collision_object_msg(entry, stamp: float = 0.0) -> CollisionObject:
    """A scene entry (core SceneEntry) as a CollisionObject with operation ADD, in world."""
    msg = CollisionObject()
    msg.header.frame_id = WORLD_FRAME
    msg.header.stamp = time_msg(stamp)
    msg.id = entry.id
    msg.operation = CollisionObject.ADD
    msg.pose = pose_msg(entry.pose)
    for p in entry.primitives:
        dims = list(p.dimensions)
        if p.kind in _HEIGHT_RADIUS:
            dims = [dims[1], dims[0]]
        msg.primitives.append(SolidPrimitive(type=TYPES[p.kind], dimensions=[float(d) for d in dims]))
        msg.primitive_poses.append(pose_msg(p.pose))
    for m in entry.meshes:
        mesh = MeshMsg()
        mesh.vertices = [Point(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in np.asarray(m.vertices)]
        mesh.triangles = [MeshTriangle(vertex_indices=[int(i) for i in t]) for t in np.asarray(m.triangles)]
        msg.meshes.append(mesh)
        msg.mesh_poses.append(pose_msg(m.pose))
    msg.planes = [PlaneMsg(coef=[float(c) for c in p.coefficients]) for p in entry.planes]
    msg.inspection = bool(entry.inspection)
    if entry.voxels is not None:
        msg.voxel_size = float(entry.voxels.resolution)
        msg.voxels = [Point(x=x, y=y, z=z) for x, y, z in np.asarray(entry.voxels.centres, dtype=float).tolist()]
    return msg


def scene_msg(snapshot: SceneSnapshot, scenario: str, stamp: float = 0.0) -> Scene:
    """The whole scene (every object an ADD), its version and the scenario it was seeded from."""
    msg = Scene(version=int(snapshot.version), scenario=scenario)
    msg.header.frame_id = WORLD_FRAME
    msg.header.stamp = time_msg(stamp)
    msg.objects = [collision_object_msg(e, stamp) for e in snapshot.entries]
    return msg


def snapshot_from_scene_msg(msg: Scene) -> SceneSnapshot:
    """A received Scene as a snapshot (SceneError when an object is unusable): the mirror of the owner's scene."""
    return snapshot_of(scene_objects_from_msgs(msg.objects), msg.version)


def live_scene_markers(snapshot: SceneSnapshot) -> MarkerArray:
    """The scene's obstacles as scene_markers draws them, after a DELETEALL (removed objects disappear)."""
    markers = scene_markers(snapshot)
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = WORLD_FRAME
    markers.markers.insert(0, clear)
    return markers


def point_cloud_msg(points: np.ndarray, frame: str = WORLD_FRAME, stamp: float = 0.0) -> PointCloud2:
    """An unorganized PointCloud2 of float32 x, y, z (point_step 12, little endian)."""
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3))
    msg = PointCloud2(height=1, width=len(points), is_bigendian=False, point_step=12, row_step=12 * len(points),
                      is_dense=bool(np.isfinite(points).all()))
    msg.header.frame_id = frame
    msg.header.stamp = time_msg(stamp)
    msg.fields = [PointField(name=a, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, a in enumerate("xyz")]
    msg.data = points.tobytes()
    return msg
