"""The scene as messages: the robot description and the obstacle markers."""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray


from aerial_cap_planner.ros.conversions.frames import WORLD_FRAME
from aerial_cap_planner.ros.conversions.state import rotation_quaternion

OBSTACLE_COLOR = (0.55, 0.55, 0.6, 0.85)
INSPECTION_COLOR = (1.0, 0.45, 0.0, 0.95)


def robot_description_msg(urdf: str) -> String:
    return String(data=urdf)


def _from_z_to(n: np.ndarray) -> Quaternion:
    """The smallest rotation taking the z axis to the unit vector n (marker orientation of a plane)."""
    w = 1.0 + n[2]
    if w < 1e-9:
        return Quaternion(x=1.0, y=0.0, z=0.0, w=0.0)
    x, y = -n[1], n[0]
    s = math.sqrt(x * x + y * y + w * w)
    return Quaternion(x=x / s, y=y / s, z=0.0, w=w / s)


def scene_markers(scenario, plane_size: float = 12.0, plane_thickness: float = 0.01) -> MarkerArray:
    """Obstacles as markers in world: boxes CUBE, cylinders CYLINDER, spheres SPHERE, capsules and meshes a
    TRIANGLE_LIST (in the obstacle's pose), planes a thin large CUBE whose top face is the plane. The
    inspection surface is namespace `inspection_surface` and orange, the rest `obstacles`."""
    markers = MarkerArray()
    for i, obstacle in enumerate(scenario.obstacles):
        m = Marker()
        m.header.frame_id = WORLD_FRAME
        m.ns = "inspection_surface" if obstacle.inspection else "obstacles"
        m.id = i
        m.action = Marker.ADD
        m.text = obstacle.name
        if obstacle.kind == "plane":
            n = np.asarray(obstacle.normal, dtype=float)
            centre = n * (obstacle.offset - 0.5 * plane_thickness)
            m.type = Marker.CUBE
            m.pose = Pose(position=Point(x=float(centre[0]), y=float(centre[1]), z=float(centre[2])),
                          orientation=_from_z_to(n))
            m.scale = Vector3(x=plane_size, y=plane_size, z=plane_thickness)
        else:
            t = obstacle.placement.translation
            m.pose = Pose(position=Point(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                          orientation=rotation_quaternion(obstacle.placement.rotation))
            if obstacle.kind == "box":
                m.type = Marker.CUBE
                m.scale = Vector3(x=float(obstacle.size[0]), y=float(obstacle.size[1]), z=float(obstacle.size[2]))
            elif obstacle.kind == "cylinder":
                m.type = Marker.CYLINDER
                r, length = obstacle.size
                m.scale = Vector3(x=2.0 * r, y=2.0 * r, z=float(length))
            elif obstacle.kind == "sphere":
                m.type = Marker.SPHERE
                d = 2.0 * float(obstacle.size[0])
                m.scale = Vector3(x=d, y=d, z=d)
            elif obstacle.kind == "octree":        # a point cloud's voxels, in the obstacle's frame
                m.type = Marker.CUBE_LIST
                side = float(obstacle.voxels.resolution)
                m.scale = Vector3(x=side, y=side, z=side)
                m.points = [Point(x=x, y=y, z=z) for x, y, z in np.asarray(obstacle.voxels.centres).tolist()]
            else:                                  # capsule, mesh: their triangles in the obstacle's frame
                m.type = Marker.TRIANGLE_LIST
                m.scale = Vector3(x=1.0, y=1.0, z=1.0)
                vertices, triangles = obstacle.surface_triangles()
                m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in vertices[triangles.ravel()]]
        color = INSPECTION_COLOR if obstacle.inspection else OBSTACLE_COLOR
        m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in color)
        markers.markers.append(m)
    return markers
