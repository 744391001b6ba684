"""Plans as messages: paths, the planned reference trajectory, the search tree as markers."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from geometry_msgs.msg import Point, PoseStamped, Transform, Twist, Vector3
from nav_msgs.msg import Path
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from aerial_cap_planner.core.control.tasks import Task, TaskReference

from aerial_cap_planner.ros.conversions.frames import BASE_JOINT, TIP_JOINT, WORLD_FRAME, seconds, time_msg
from aerial_cap_planner.ros.conversions.reference import angular_from_pointing, zyx_quaternion


# Planner node: request poses in, the plan out as a Path (desired tip), a reference trajectory in the
# controller's format, the predicted motion as Paths and the search tree as markers.

def pose_position(msg: PoseStamped, what: str) -> np.ndarray:
    """Position of a PoseStamped; ValueError naming the field when any number of the pose is NaN or inf
    (the orientation is not used but must be finite too)."""
    p, o = msg.pose.position, msg.pose.orientation
    for name, value in (("position.x", p.x), ("position.y", p.y), ("position.z", p.z), ("orientation.x", o.x),
                        ("orientation.y", o.y), ("orientation.z", o.z), ("orientation.w", o.w)):
        if not math.isfinite(value):
            raise ValueError(f"{what}.pose.{name} is {value} (NaN or inf)")
    return np.array([p.x, p.y, p.z], dtype=float)


def _set_time(stamp, t: float) -> None:
    ns = int(round(t * 1e9))
    stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


def _set_xyz(target, x) -> None:
    target.x, target.y, target.z = x[0], x[1], x[2]


def _set_xyzw(target, x) -> None:
    target.x, target.y, target.z, target.w = x[0], x[1], x[2], x[3]


def path_msg(t: np.ndarray, positions: np.ndarray, quaternions: np.ndarray | None, header_stamp: float,
             frame: str = WORLD_FRAME) -> Path:
    """nav_msgs/Path: pose k stamped t[k] [s] (t >= 0), orientation quaternions[k] (x y z w; identity if None).

    Built by assigning fields of default-constructed messages (about 2x faster than keyword constructors:
    the plan service's response time depends on it)."""
    msg = Path()
    _set_time(msg.header.stamp, header_stamp)
    msg.header.frame_id = frame
    xyz = np.asarray(positions, dtype=float).tolist()
    quat = (np.asarray(quaternions, dtype=float).tolist() if quaternions is not None
            else [[0.0, 0.0, 0.0, 1.0]] * len(xyz))
    poses = []
    for k, stamp in enumerate(np.asarray(t, dtype=float).tolist()):
        pose = PoseStamped()
        _set_time(pose.header.stamp, stamp)
        pose.header.frame_id = frame
        _set_xyz(pose.pose.position, xyz[k])
        _set_xyzw(pose.pose.orientation, quat[k])
        poses.append(pose)
    msg.poses = poses
    return msg


def reference_to_msg(reference: TaskReference, task: Task, stamp: float = 0.0, stride: int = 1,
                     position: np.ndarray | None = None) -> MultiDOFJointTrajectory:
    """A MultiDOFJointTrajectory in world for a TaskReference of `task` (every `stride`-th sample and the
    last one). time_from_start = reference.t - reference.t[0]; header.stamp = stamp (0: start on receipt).
    Without a tip_pointing component the orientation is the identity; base components, when in the task,
    go to a base_link entry (z, yaw), whose x, y are taken from `position` (default 0).

    Built by assigning fields of default-constructed messages, about 2.5x faster than keyword construction
    (the planner publishes long plans inside its service call); test/ros_helpers.plain_reference_msg is the
    straightforward version the tests compare it with."""
    idx = np.arange(0, reference.t.shape[0], max(1, int(stride)))
    if idx[-1] != reference.t.shape[0] - 1:
        idx = np.append(idx, reference.t.shape[0] - 1)
    t = (reference.t[idx] - reference.t[0]).tolist()
    y, yd, ydd = reference.y[idx], reference.yd[idx], reference.ydd[idx]
    tip = _tip_columns(task, y, yd, ydd)
    base = _base_columns(task, y, yd, ydd)
    xy = np.zeros(2) if position is None else np.asarray(position, dtype=float)[:2]
    msg = MultiDOFJointTrajectory()
    _set_time(msg.header.stamp, stamp)
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = [TIP_JOINT] + ([BASE_JOINT] if base else [])
    points = []
    for k in range(idx.shape[0]):
        point = MultiDOFJointTrajectoryPoint()
        _set_time(point.time_from_start, t[k])
        transforms, velocities, accelerations = _tip_entry(tip, k)
        if base:
            _append_base_entry(base, k, xy, transforms, velocities, accelerations)
        point.transforms, point.velocities, point.accelerations = transforms, velocities, accelerations
        points.append(point)
    msg.points = points
    return msg


def _tip_columns(task: Task, y, yd, ydd) -> tuple[list, ...]:
    """Per sample as lists: tip position, velocity, acceleration, and the orientation, angular velocity and
    acceleration of the pointing axis (identity and zero without tip_pointing)."""
    n = y.shape[0]
    tip = task.slice("tip_position")
    if task.has("tip_pointing"):
        s = task.slice("tip_pointing")
        quat, omega, alpha = angular_from_pointing(y[:, s], yd[:, s], ydd[:, s])
    else:
        quat, omega, alpha = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))
    return (y[:, tip].tolist(), yd[:, tip].tolist(), ydd[:, tip].tolist(), quat.tolist(), omega.tolist(),
            alpha.tolist())


BASE_COMPONENTS = ("base_height", "base_yaw", "base_pitch", "base_roll")


def _base_columns(task: Task, y, yd, ydd) -> dict | None:
    """The base components (height, yaw, pitch, roll) with their rates as lists, zeros for those not in the task;
    None when the task has none."""
    if not any(task.has(name) for name in BASE_COMPONENTS):
        return None
    zeros = np.zeros(y.shape[0])
    columns = {}
    for name in BASE_COMPONENTS:
        if task.has(name):
            c = task.slice(name).start
            columns[name] = tuple(a.tolist() for a in (y[:, c], yd[:, c], ydd[:, c]))
        else:
            columns[name] = tuple(a.tolist() for a in (zeros, zeros, zeros))
    return columns


def _tip_entry(tip: tuple[list, ...], k: int) -> tuple[list, list, list]:
    p, pd, pdd, quat, omega, alpha = tip
    transform, velocity, acceleration = Transform(), Twist(), Twist()
    _set_xyz(transform.translation, p[k])
    _set_xyzw(transform.rotation, quat[k])
    _set_xyz(velocity.linear, pd[k])
    _set_xyz(velocity.angular, omega[k])
    _set_xyz(acceleration.linear, pdd[k])
    _set_xyz(acceleration.angular, alpha[k])
    return [transform], [velocity], [acceleration]


def _append_base_entry(base: dict, k: int, xy: np.ndarray, transforms: list, velocities: list,
                       accelerations: list) -> None:
    """The base_link entry of sample k: (x, y) fixed, z and the Z-Y-X rotation Rz(yaw) Ry(pitch) Rx(roll), the twist's
    linear.z and angular (x, y, z) carrying the rates of the height and of roll, pitch and yaw (Euler angle rates,
    not an angular velocity), the same for the accelerations."""
    (z, zd, zdd), (psi, psid, psidd) = base["base_height"], base["base_yaw"]
    (theta, thetad, thetadd), (phi, phid, phidd) = base["base_pitch"], base["base_roll"]
    bt, bv, ba = Transform(), Twist(), Twist()
    bt.translation.x, bt.translation.y, bt.translation.z = float(xy[0]), float(xy[1]), z[k]
    if theta[k] == 0.0 and phi[k] == 0.0:
        bt.rotation.z, bt.rotation.w = math.sin(0.5 * psi[k]), math.cos(0.5 * psi[k])
    else:
        _set_xyzw(bt.rotation, zyx_quaternion(phi[k], theta[k], psi[k]))
    bv.linear.z, bv.angular.x, bv.angular.y, bv.angular.z = zd[k], phid[k], thetad[k], psid[k]
    ba.linear.z, ba.angular.x, ba.angular.y, ba.angular.z = zdd[k], phidd[k], thetadd[k], psidd[k]
    transforms.append(bt)
    velocities.append(bv)
    accelerations.append(ba)


def path_arrays(msg: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps [s], positions N x 3, quaternions N x 4 x y z w) of a Path."""
    t = np.array([seconds(p.header.stamp) for p in msg.poses], dtype=float)
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses], dtype=float)
    quat = np.array([[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w]
                     for p in msg.poses], dtype=float)
    return t, xyz.reshape(-1, 3), quat.reshape(-1, 4)


def trajectory_tip_positions(msg) -> np.ndarray:
    """N x 3 tip positions (transforms[0].translation) of a reference MultiDOFJointTrajectory."""
    xyz = [[p.transforms[0].translation.x, p.transforms[0].translation.y, p.transforms[0].translation.z]
           for p in msg.points]
    return np.array(xyz, dtype=float).reshape(-1, 3)


def planned_path(trajectory, pointing: bool, offset: float, period: float) -> Path:
    """The desired tip of a core PlannedTrajectory as a Path: every `period` s (and the last sample and both
    samples around every change of the search level), pose stamps trajectory.t + offset, header stamp
    trajectory.t[0] + offset. Orientation: x axis along the desired direction of the last link for pointing
    tasks (as in reference_to_msg), identity otherwise."""
    coarse = trajectory.every(period)
    quat = None
    if pointing:
        quat = angular_from_pointing(coarse.y[:, 3:6], coarse.yd[:, 3:6], coarse.ydd[:, 3:6])[0]
    return path_msg(coarse.t + offset, coarse.tip, quat, float(coarse.t[0]) + offset)


def predicted_paths(motion, robot, offset: float) -> tuple[Path, Path]:
    """The predicted closed-loop motion (core SimulationResult, every 10 ms) as two Paths stamped
    motion.t + offset: the tip frame (end_effector, as end_effector_pose) and the vehicle (base_link, as odom)."""
    data = robot.create_data()
    tip_quat = np.array([pin.Quaternion(robot.end_effector(data, q).rotation).coeffs() for q in motion.q])
    t = motion.t + offset
    header = float(motion.t[0]) + offset
    return (path_msg(t, motion.tip, tip_quat, header),
            path_msg(t, motion.q[:, :3], motion.q[:, 3:7], header))


def planned_reference(trajectory, motion, space, robot) -> tuple[TaskReference, Task]:
    """The controller reference (TaskReference at the trajectory's samples, t absolute) and its task for a
    core PlannedTrajectory.

    A plan that never left search level 0 (always the case without flexible components) is the base task
    (tip position [+ pointing]). A plan that used flexible components at some time carries ALL the scenario's
    flexible components over its whole duration (the controller takes them all when the message has a
    base_link entry): where a component was not planned (NaN in the trajectory: the controller's null space
    moved it), its value and rate are those of the predicted controller reference state (q^d, v^d of the
    core motion, every 10 ms, linearly interpolated), its acceleration their numerical derivative."""
    base_dim = space.base.base_dim
    t = trajectory.t
    if not space.names or int(np.max(trajectory.level)) == 0:
        cols = slice(0, base_dim)
        return (TaskReference(t, trajectory.y[:, cols].copy(), trajectory.yd[:, cols].copy(),
                              trajectory.ydd[:, cols].copy()), space.base.controller_task())
    task = space.task_space(len(space.names)).controller_task()
    width = base_dim + len(space.names)
    y, yd, ydd = (a[:, :width].copy() for a in (trajectory.y, trajectory.yd, trajectory.ydd))
    nq = motion.q.shape[1]
    measured = [space.measure_extras(c[:nq], c[nq:2 * nq - 1], robot) for c in motion.controller]
    values = np.array([m[0] for m in measured])
    rates = np.array([m[1] for m in measured])
    for j, name in enumerate(space.names):
        col = base_dim + j
        missing = ~np.isfinite(y[:, col])
        if not missing.any():
            continue
        v = np.unwrap(values[:, j]) if name != "base_height" else values[:, j]
        fill = np.interp(t, motion.t, v)
        fill_rate = np.interp(t, motion.t, rates[:, j])
        fill_acc = np.gradient(fill_rate, t) if t.shape[0] > 1 else np.zeros_like(t)
        y[missing, col], yd[missing, col], ydd[missing, col] = fill[missing], fill_rate[missing], fill_acc[missing]
        if name != "base_height":
            y[:, col] = np.unwrap(y[:, col])
    return TaskReference(t, y, yd, ydd), task


def _marker(ns: str, marker_id: int, kind: int, scale: tuple, color: tuple, stamp: float) -> Marker:
    m = Marker()
    m.header.frame_id = WORLD_FRAME
    m.header.stamp = time_msg(stamp)
    m.ns = ns
    m.id = marker_id
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale = Vector3(x=float(scale[0]), y=float(scale[1]), z=float(scale[2]))
    m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in color)
    return m


def _points(array: np.ndarray) -> list:
    points = []
    for xyz in np.asarray(array, dtype=float).tolist():
        point = Point()
        _set_xyz(point, xyz)
        points.append(point)
    return points


TREE_EDGE_COLOR = (0.1, 0.7, 0.2, 0.6)
TREE_VERTEX_COLOR = (1.0, 0.85, 0.0, 0.9)
SOLUTION_COLOR = (0.9, 0.1, 0.1, 1.0)


def tree_markers(vertices: np.ndarray, parents: np.ndarray, edges: list, solution: np.ndarray | None,
                 goal: np.ndarray | None, stamp: float = 0.0) -> MarkerArray:
    """The search tree in world: a DELETEALL first (clears the previous tree), then namespace `tree_edges`
    (LINE_LIST: consecutive points of each edge's desired tip polyline, ending at its vertex), `tree_vertices`
    (POINTS: the tip of every vertex), `solution` (LINE_STRIP: the desired tip of the plan, when there is one)
    and `goal` (SPHERE)."""
    markers = MarkerArray()
    clear = Marker()
    clear.header.frame_id = WORLD_FRAME
    clear.action = Marker.DELETEALL
    markers.markers.append(clear)
    segments = []
    for i, edge in enumerate(edges):
        edge = np.asarray(edge, dtype=float).reshape(-1, 3)
        if parents[i] < 0 or edge.shape[0] == 0:
            continue
        # Each edge ends at its vertex exactly once (its last sample may already be the vertex).
        line = edge if np.array_equal(edge[-1], vertices[i]) else np.vstack([edge, vertices[i]])
        if line.shape[0] > 1:
            segments.append(np.repeat(line, 2, axis=0)[1:-1])
    m = _marker("tree_edges", 0, Marker.LINE_LIST, (0.004, 0.0, 0.0), TREE_EDGE_COLOR, stamp)
    m.points = _points(np.vstack(segments)) if segments else []
    markers.markers.append(m)
    m = _marker("tree_vertices", 0, Marker.POINTS, (0.012, 0.012, 0.0), TREE_VERTEX_COLOR, stamp)
    m.points = _points(np.asarray(vertices, dtype=float).reshape(-1, 3))
    markers.markers.append(m)
    if solution is not None and len(solution) > 1:
        m = _marker("solution", 0, Marker.LINE_STRIP, (0.01, 0.0, 0.0), SOLUTION_COLOR, stamp)
        m.points = _points(solution)
        markers.markers.append(m)
    if goal is not None:
        m = _marker("goal", 0, Marker.SPHERE, (0.04, 0.04, 0.04), SOLUTION_COLOR, stamp)
        m.pose.position = Point(x=float(goal[0]), y=float(goal[1]), z=float(goal[2]))
        markers.markers.append(m)
    return markers


def tree_from_markers(msg: MarkerArray) -> dict:
    """The inverse, for clients: vertices (N x 3), edges (list of polylines, consecutive LINE_LIST segments
    chained up to the vertex each edge ends at: a child's edge starts at its parent's vertex, so a chain is never
    continued through a vertex), solution (M x 3 or None), goal (3 or None)."""
    out = {"vertices": np.zeros((0, 3)), "edges": [], "solution": None, "goal": None}
    by_ns = {m.ns: m for m in msg.markers if m.action != Marker.DELETEALL}

    def points(m):
        return np.array([[p.x, p.y, p.z] for p in m.points], dtype=float).reshape(-1, 3)

    if "tree_vertices" in by_ns:
        out["vertices"] = points(by_ns["tree_vertices"])
    if "solution" in by_ns:
        out["solution"] = points(by_ns["solution"])
    if "goal" in by_ns:
        g = by_ns["goal"].pose.position
        out["goal"] = np.array([g.x, g.y, g.z])
    if "tree_edges" in by_ns:
        vertices = {tuple(v) for v in out["vertices"]}
        pts = points(by_ns["tree_edges"])
        lines, current = [], None
        for a, b in zip(pts[0::2], pts[1::2]):
            if current is not None and np.array_equal(current[-1], a) and tuple(a) not in vertices:
                current.append(b)
            else:
                if current is not None:
                    lines.append(np.array(current))
                current = [a, b]
        if current is not None:
            lines.append(np.array(current))
        out["edges"] = lines
    return out
