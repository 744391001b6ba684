"""ROS messages and the robot's links as Foxglove schemas (foxglove-sdk): what viz_node sends to Foxglove.

* visualization_msgs/MarkerArray (scene_markers, planning_tree) -> SceneEntity per marker: CUBE -> cubes, SPHERE ->
  spheres, CYLINDER -> cylinders (z axis, as both define them), LINE_STRIP / LINE_LIST -> lines (scale.x =
  thickness), POINTS -> one small cube per point, TRIANGLE_LIST -> triangles; id `ns/id`, frame of the header.
* The links' placements (core/model/links.py) -> FrameTransforms `world` -> link (flat: every link's parent is
  world, so no joint chain has to be rebuilt by the viewer).
* The robot's collision shapes and rotors -> SceneEntities in the link frames, `frame_locked` (they move with the
  transforms).
* Tip paths (N x 3) -> a LINE_STRIP entity in `world`.
Times: simulated seconds as foxglove Timestamps.
"""
from __future__ import annotations

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector3,
)
from visualization_msgs.msg import Marker

from aerial_cap_planner.ros.conversions.frames import BASE_FRAME, WORLD_FRAME, stamp_nanoseconds

ROBOT_COLOR = (0.2, 0.35, 0.8, 0.9)
ROTOR_COLOR = (0.1, 0.1, 0.1, 0.6)
TIP_COLOR = (0.9, 0.1, 0.1, 1.0)
PATH_COLORS = {"reference": (0.1, 0.7, 0.1, 1.0), "predicted": (0.1, 0.4, 1.0, 1.0), "executed": (0.9, 0.1, 0.1, 1.0)}


def timestamp(t: float) -> Timestamp:
    ns = int(round(max(t, 0.0) * 1e9))
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def timestamp_of(stamp) -> Timestamp:
    ns = stamp_nanoseconds(stamp)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def color(rgba) -> Color:
    r, g, b, a = (float(c) for c in rgba)
    return Color(r=r, g=g, b=b, a=a)


def _pose(position, xyzw) -> Pose:
    return Pose(position=Vector3(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                orientation=Quaternion(x=float(xyzw[0]), y=float(xyzw[1]), z=float(xyzw[2]), w=float(xyzw[3])))


def _marker_pose(m) -> Pose:
    p, o = m.pose.position, m.pose.orientation
    return _pose((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))


def _size(m) -> Vector3:
    return Vector3(x=float(m.scale.x), y=float(m.scale.y), z=float(m.scale.z))


def _points(m) -> list:
    return [Point3(x=float(p.x), y=float(p.y), z=float(p.z)) for p in m.points]


def marker_entity(m, ts: Timestamp | None = None) -> SceneEntity | None:
    """One Marker (action ADD) as a SceneEntity; None for the types the viewer is not sent (text, arrows, meshes)."""
    c = color((m.color.r, m.color.g, m.color.b, m.color.a))
    pose = _marker_pose(m)
    kwargs = {}
    if m.type == Marker.CUBE:
        kwargs["cubes"] = [CubePrimitive(pose=pose, size=_size(m), color=c)]
    elif m.type == Marker.SPHERE:
        kwargs["spheres"] = [SpherePrimitive(pose=pose, size=_size(m), color=c)]
    elif m.type == Marker.CYLINDER:
        kwargs["cylinders"] = [CylinderPrimitive(pose=pose, size=_size(m), bottom_scale=1.0, top_scale=1.0, color=c)]
    elif m.type in (Marker.LINE_STRIP, Marker.LINE_LIST):
        line_type = LinePrimitiveLineType.LineStrip if m.type == Marker.LINE_STRIP else LinePrimitiveLineType.LineList
        kwargs["lines"] = [LinePrimitive(type=line_type, pose=pose, thickness=float(m.scale.x), points=_points(m),
                                         color=c)]
    elif m.type == Marker.POINTS:
        size = Vector3(x=float(m.scale.x), y=float(m.scale.y or m.scale.x), z=float(m.scale.x))
        kwargs["cubes"] = [CubePrimitive(pose=_pose((p.x, p.y, p.z), (0.0, 0.0, 0.0, 1.0)), size=size, color=c)
                           for p in m.points]
    elif m.type == Marker.TRIANGLE_LIST:
        kwargs["triangles"] = [TriangleListPrimitive(pose=pose, points=_points(m), color=c)]
    else:
        return None
    return SceneEntity(timestamp=ts if ts is not None else timestamp_of(m.header.stamp),
                       frame_id=m.header.frame_id or WORLD_FRAME, id=f"{m.ns}/{m.id}", **kwargs)


def markers_update(msg, ts: Timestamp | None = None) -> SceneUpdate:
    """A MarkerArray as one SceneUpdate: a DELETEALL marker deletes every entity of the channel first."""
    deletions = []
    if any(m.action == Marker.DELETEALL for m in msg.markers):
        deletions.append(SceneEntityDeletion(timestamp=ts or Timestamp(sec=0, nsec=0),
                                             type=SceneEntityDeletionType.All))
    entities = [e for m in msg.markers if m.action == Marker.ADD and (e := marker_entity(m, ts)) is not None]
    return SceneUpdate(deletions=deletions, entities=entities)


def frame_transforms(placements, t: float) -> FrameTransforms:
    """world -> link of every LinkPlacement (core/model/links.py), stamped t [s]."""
    from aerial_cap_planner.ros.conversions.state import rotation_quaternion
    ts = timestamp(t)
    out = []
    for link in placements:
        q = rotation_quaternion(link.rotation)
        out.append(FrameTransform(timestamp=ts, parent_frame_id=WORLD_FRAME, child_frame_id=link.name,
                                  translation=Vector3(x=float(link.translation[0]), y=float(link.translation[1]),
                                                      z=float(link.translation[2])),
                                  rotation=Quaternion(x=q.x, y=q.y, z=q.z, w=q.w)))
    return FrameTransforms(transforms=out)


def _rotation_from_z(axis) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the smallest rotation taking the z axis to `axis`."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    w = 1.0 + a[2]
    if w < 1e-9:
        return (1.0, 0.0, 0.0, 0.0)
    v = np.array([-a[1], a[0], 0.0, w])
    v /= np.linalg.norm(v)
    return tuple(float(x) for x in v)


def robot_entities(robot, ts: Timestamp) -> list[SceneEntity]:
    """The robot's collision shapes (box, sphere, cylinder, capsule = cylinder + two spheres) and its rotors (thin
    discs across their thrust axes), each link's shapes one entity in that link's frame, frame_locked."""
    from aerial_cap_planner.ros.conversions.state import rotation_quaternion
    by_link: dict[str, dict] = {}
    for shape in robot.collision_shapes:
        prims = by_link.setdefault(shape.link, {"cubes": [], "spheres": [], "cylinders": []})
        q = rotation_quaternion(shape.placement.rotation)
        xyzw = (q.x, q.y, q.z, q.w)
        centre = shape.placement.translation
        c = color(TIP_COLOR if shape.tool_tip else ROBOT_COLOR)
        if shape.kind == "box":
            prims["cubes"].append(CubePrimitive(pose=_pose(centre, xyzw), size=Vector3(
                x=float(shape.dims[0]), y=float(shape.dims[1]), z=float(shape.dims[2])), color=c))
        elif shape.kind == "sphere":
            d = 2.0 * float(shape.dims[0])
            prims["spheres"].append(SpherePrimitive(pose=_pose(centre, xyzw), size=Vector3(x=d, y=d, z=d), color=c))
        elif shape.kind in ("cylinder", "capsule"):
            r, length = float(shape.dims[0]), float(shape.dims[1])
            prims["cylinders"].append(CylinderPrimitive(pose=_pose(centre, xyzw), size=Vector3(
                x=2 * r, y=2 * r, z=length), bottom_scale=1.0, top_scale=1.0, color=c))
            if shape.kind == "capsule":
                axis = shape.placement.rotation[:, 2]
                for end in (-0.5 * length, 0.5 * length):
                    prims["spheres"].append(SpherePrimitive(pose=_pose(centre + end * axis, xyzw), size=Vector3(
                        x=2 * r, y=2 * r, z=2 * r), color=c))
    if robot.model.existFrame(BASE_FRAME):            # the rotors are in the vehicle's body frame
        prims = by_link.setdefault(BASE_FRAME, {"cubes": [], "spheres": [], "cylinders": []})
        for rotor in robot.actuation.rotors:
            prims["cylinders"].append(CylinderPrimitive(
                pose=_pose(rotor.position, _rotation_from_z(rotor.axis)), size=Vector3(x=0.2, y=0.2, z=0.005),
                bottom_scale=1.0, top_scale=1.0, color=color(ROTOR_COLOR)))
    return [SceneEntity(timestamp=ts, frame_id=link, id=f"robot/{link}", frame_locked=True, **prims)
            for link, prims in by_link.items()]


def path_entity(name: str, points: np.ndarray, ts: Timestamp, thickness: float = 0.01) -> SceneEntity:
    """A tip path (N x 3, world) as a LINE_STRIP entity `name` (colours PATH_COLORS)."""
    pts = [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in np.asarray(points, dtype=float)]
    return SceneEntity(timestamp=ts, frame_id=WORLD_FRAME, id=name, lines=[LinePrimitive(
        type=LinePrimitiveLineType.LineStrip, thickness=thickness, points=pts,
        color=color(PATH_COLORS.get(name, (1.0, 1.0, 1.0, 1.0))))])
