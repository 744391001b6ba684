"""Every conversion between the core's quantities (numpy, Pinocchio conventions) and ROS 2 messages.

The nodes hold no mathematics; what little there is in turning a message into a core quantity lives here:
reading a unit axis and its derivatives off an orientation and its angular velocity/acceleration, and the
reverse. Frames: `world` (fixed), `base_link` (the vehicle, Pinocchio's free-flyer frame), `end_effector`
(the tip-sphere centre).

State (simulator -> controller)
    q = [p (world), quaternion (x, y, z, w), q_arm], v = [v linear (body), omega (body), v_arm]:
    nav_msgs/Odometry carries p, the quaternion and the body twist (twist in child_frame_id = base_link,
    exactly Pinocchio's v[:6]); sensor_msgs/JointState the arm joints by name.

Actuator commands (controller -> simulator), std_msgs/Float64MultiArray
    data = [f_1 .. f_nR (rotor thrusts, N), tau_1 .. tau_n (arm joint torques, N m)]: the core's u.
    layout: ONE dimension (a flat vector, as MultiArrayLayout means it): dim[0].size = dim[0].stride = nu,
    dim[0].label = the input names joined by commas, "rotor_1,...,rotor_6,arm_joint_1,arm_joint_2";
    data_offset = 0. A receiver checks the length; an empty layout is accepted, a label naming other inputs
    is rejected.

Reference (anyone -> controller), trajectory_msgs/MultiDOFJointTrajectory in `world`
    joint_names[0] = "end_effector": per point, transforms[0] = tip position (translation) and orientation,
    velocities[0] = (p_dot, omega), accelerations[0] = (p_ddot, alpha), all in world. For a pointing task the
    orientation's x axis is the desired direction a of the last link; the controller's task then takes
    a, a_dot = omega x a, a_ddot = alpha x a + omega x (omega x a); rotations about a itself do not matter.
    Optional "base_link" joint: translation.z = vehicle height, yaw of the rotation = vehicle yaw,
    velocities.linear.z / angular.z = their rates, accelerations likewise (used only for the scenario's
    flexible components). Empty velocities / accelerations mean zero.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Transform, Twist, Vector3, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from ..core.tasks import Task, TaskReference

WORLD_FRAME = "world"
BASE_FRAME = "base_link"
END_EFFECTOR_FRAME = "end_effector"
TIP_JOINT = "end_effector"       # joint_names entry of the tip in a reference trajectory
BASE_JOINT = "base_link"         # optional entry carrying base height / yaw

OBSTACLE_COLOR = (0.55, 0.55, 0.6, 0.85)
INSPECTION_COLOR = (1.0, 0.45, 0.0, 0.95)


# ---------------------------------------------------------------------------------------------- time
def time_msg(t: float) -> Time:
    """builtin_interfaces/Time of t seconds (t >= 0)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_msg(t: float) -> Duration:
    ns = int(round(t * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(stamp) -> float:
    """Seconds of a builtin_interfaces Time or Duration."""
    return stamp.sec + 1e-9 * stamp.nanosec


def clock_msg(t: float) -> Clock:
    return Clock(clock=time_msg(t))


# ---------------------------------------------------------------------------------------------- state
def _quaternion(xyzw) -> Quaternion:
    return Quaternion(x=float(xyzw[0]), y=float(xyzw[1]), z=float(xyzw[2]), w=float(xyzw[3]))


def rotation_quaternion(R: np.ndarray) -> Quaternion:
    """Quaternion message of a rotation matrix."""
    return _quaternion(pin.Quaternion(np.asarray(R, dtype=float)).coeffs())


def odometry_msg(q: np.ndarray, v: np.ndarray, t: float) -> Odometry:
    """Vehicle pose in world, twist in base_link (Pinocchio's free-flyer q[:7], v[:6])."""
    msg = Odometry()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BASE_FRAME
    msg.pose.pose.position = Point(x=float(q[0]), y=float(q[1]), z=float(q[2]))
    msg.pose.pose.orientation = _quaternion(q[3:7])
    msg.twist.twist.linear = Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))
    msg.twist.twist.angular = Vector3(x=float(v[3]), y=float(v[4]), z=float(v[5]))
    return msg


def joint_state_msg(names, position, velocity, effort, t: float) -> JointState:
    msg = JointState()
    msg.header.stamp = time_msg(t)
    msg.name = list(names)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    msg.effort = [float(x) for x in effort]
    return msg


def pose_stamped_msg(position: np.ndarray, rotation: np.ndarray, t: float, frame: str = WORLD_FRAME) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = frame
    msg.pose.position = Point(x=float(position[0]), y=float(position[1]), z=float(position[2]))
    msg.pose.orientation = rotation_quaternion(rotation)
    return msg


def state_from_msgs(odom: Odometry, joints: JointState, joint_names) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio (q, v) from the latest Odometry and JointState; ValueError when they do not fit the robot."""
    p = odom.pose.pose.position
    o = odom.pose.pose.orientation
    lin = odom.twist.twist.linear
    ang = odom.twist.twist.angular
    index = {name: i for i, name in enumerate(joints.name)}
    missing = [name for name in joint_names if name not in index]
    if missing:
        raise ValueError(f"joint_states lacks {', '.join(missing)}")
    if len(joints.position) != len(joints.name) or len(joints.velocity) != len(joints.name):
        raise ValueError("joint_states: position and velocity must have one entry per name")
    qa = [joints.position[index[n]] for n in joint_names]
    va = [joints.velocity[index[n]] for n in joint_names]
    q = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w, *qa])
    v = np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z, *va])
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise ValueError("state contains NaN or inf")
    norm = float(np.linalg.norm(q[3:7]))
    if not 0.5 < norm < 1.5:
        raise ValueError(f"odom orientation is not a unit quaternion (norm {norm:.3f})")
    q[3:7] /= norm
    return q, v


# ---------------------------------------------------------------------------------------------- actuators
def input_names(robot) -> tuple[str, ...]:
    """Names of the core's input vector u: rotor_1..rotor_nR, then the arm joints."""
    return tuple(f"rotor_{i + 1}" for i in range(robot.n_rotors)) + tuple(robot.arm_joint_names)


def actuator_label(names) -> str:
    return ",".join(names)


def actuator_command_msg(u: np.ndarray, names) -> Float64MultiArray:
    n = len(names)
    layout = MultiArrayLayout(dim=[MultiArrayDimension(label=actuator_label(names), size=n, stride=n)], data_offset=0)
    return Float64MultiArray(layout=layout, data=[float(x) for x in u])


def actuator_command_from_msg(msg: Float64MultiArray, names) -> np.ndarray:
    """u from an actuator command; ValueError naming the problem (length, label, NaN/inf)."""
    n = len(names)
    if len(msg.data) != n:
        raise ValueError(f"expected {n} values ({actuator_label(names)}), got {len(msg.data)}")
    if msg.layout.dim:
        label = msg.layout.dim[0].label
        if label and label != actuator_label(names):
            raise ValueError(f"layout.dim[0].label {label!r} does not name this robot's inputs "
                             f"{actuator_label(names)!r}")
        if msg.layout.data_offset != 0:
            raise ValueError(f"layout.data_offset must be 0, got {msg.layout.data_offset}")
    u = np.array(msg.data, dtype=float)
    if not np.all(np.isfinite(u)):
        bad = [names[i] for i in np.flatnonzero(~np.isfinite(u))]
        raise ValueError(f"NaN or inf in {', '.join(bad)}")
    return u


# ---------------------------------------------------------------------------------------------- scene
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
    """Obstacles as markers in world: boxes CUBE, cylinders CYLINDER, planes a thin large CUBE whose top face
    is the plane. The inspection surface is namespace `inspection_surface` and orange, the rest `obstacles`."""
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
            else:
                m.type = Marker.CYLINDER
                r, length = obstacle.size
                m.scale = Vector3(x=2.0 * r, y=2.0 * r, z=float(length))
        color = INSPECTION_COLOR if obstacle.inspection else OBSTACLE_COLOR
        m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in color)
        markers.markers.append(m)
    return markers


# ---------------------------------------------------------------------------------------------- reference
class ReferenceRejected(ValueError):
    """A reference trajectory message that cannot be executed; str() is the reason."""


@dataclass(frozen=True)
class ParsedReference:
    reference: TaskReference      # t = time_from_start [s], layout of `task`
    task: Task
    stamp: float                  # header.stamp [s], 0 when unset
    has_base: bool                # the message carried a base_link entry


def _axis_x(quat: np.ndarray) -> np.ndarray:
    """x axis R[:, 0] of unit quaternions (N x 4, x y z w)."""
    x, y, z, w = quat.T
    return np.stack([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)], axis=1)


def _yaw(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat.T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pointing_from_angular(a: np.ndarray, omega: np.ndarray, alpha: np.ndarray):
    """(a, a_dot, a_ddot) of a unit axis rotating with angular velocity omega and acceleration alpha."""
    a_dot = np.cross(omega, a)
    return a, a_dot, np.cross(alpha, a) + np.cross(omega, a_dot)


def angular_from_pointing(a: np.ndarray, a_dot: np.ndarray, a_ddot: np.ndarray):
    """The inverse for a unit axis: orientation (x y z w, smallest rotation taking world x to a), and the
    angular velocity and acceleration normal to a (omega = a x a_dot, alpha = a x a_ddot)."""
    w = 1.0 + a[:, 0]
    quat = np.stack([np.zeros_like(w), -a[:, 2], a[:, 1], w], axis=1)
    flipped = w < 1e-9
    quat[flipped] = (0.0, 0.0, 1.0, 0.0)
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return quat, np.cross(a, a_dot), np.cross(a, a_ddot)


def _point_arrays(points, j: int):
    """Transforms (N x 7: xyz, quaternion xyzw), velocities and accelerations (N x 6) of joint j."""
    T = np.array([[tr.translation.x, tr.translation.y, tr.translation.z,
                   tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w]
                  for tr in (p.transforms[j] for p in points)], dtype=float)

    def twists(field):
        rows = []
        for p in points:
            seq = getattr(p, field)
            if not seq:
                rows.append((0.0,) * 6)
            else:
                tw = seq[j]
                rows.append((tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z))
        return np.array(rows, dtype=float)

    return T, twists("velocities"), twists("accelerations")


def reference_from_msg(msg: MultiDOFJointTrajectory, task: Task, base_components: tuple[str, ...] = ()) -> ParsedReference:
    """A TaskReference in the controller's task layout, or ReferenceRejected with the reason.

    `task` is the controller's task without flexible components (tip_position [+ tip_pointing]);
    `base_components` the scenario's flexible components (base_height, base_yaw), appended to the task when
    the message carries a base_link entry and ignored otherwise.
    """
    frame = msg.header.frame_id
    if frame != WORLD_FRAME:
        raise ReferenceRejected(f"header.frame_id is {frame!r}, expected {WORLD_FRAME!r}")
    names = list(msg.joint_names)
    if not names or names[0] != TIP_JOINT:
        raise ReferenceRejected(f"joint_names must start with {TIP_JOINT!r}, got {names}")
    unknown = [n for n in names[1:] if n != BASE_JOINT]
    if unknown or len(set(names)) != len(names):
        raise ReferenceRejected(f"joint_names may only be {TIP_JOINT!r} and optionally {BASE_JOINT!r}, got {names}")
    points = msg.points
    if len(points) == 0:
        raise ReferenceRejected("no points")
    n_joints = len(names)
    for i, p in enumerate(points):
        if len(p.transforms) != n_joints:
            raise ReferenceRejected(f"points[{i}] has {len(p.transforms)} transforms for {n_joints} joint names")
        for field in ("velocities", "accelerations"):
            count = len(getattr(p, field))
            if count not in (0, n_joints):
                raise ReferenceRejected(f"points[{i}].{field} has {count} entries for {n_joints} joint names")
    t = np.array([seconds(p.time_from_start) for p in points])
    if t[0] < 0:
        raise ReferenceRejected(f"points[0].time_from_start is negative ({t[0]:.6f} s)")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ReferenceRejected(f"time_from_start not strictly increasing at points[{i}] "
                                f"({t[i - 1]:.6f} s then {t[i]:.6f} s)")
    T, V, A = _point_arrays(points, 0)
    for arrays, what in ((T, "transforms"), (V, "velocities"), (A, "accelerations")):
        if not np.all(np.isfinite(arrays)):
            i = int(np.flatnonzero(~np.all(np.isfinite(arrays), axis=1))[0])
            raise ReferenceRejected(f"NaN or inf in points[{i}].{what}[0]")
    y, yd, ydd = [T[:, :3]], [V[:, :3]], [A[:, :3]]
    if task.has("tip_pointing"):
        quat = _unit_quaternions(T[:, 3:7], 0)
        a, a_dot, a_ddot = pointing_from_angular(_axis_x(quat), V[:, 3:6], A[:, 3:6])
        y.append(a)
        yd.append(a_dot)
        ydd.append(a_ddot)
    has_base = BASE_JOINT in names
    if has_base and base_components:
        j = names.index(BASE_JOINT)
        Tb, Vb, Ab = _point_arrays(points, j)
        for arrays, what in ((Tb, "transforms"), (Vb, "velocities"), (Ab, "accelerations")):
            if not np.all(np.isfinite(arrays)):
                i = int(np.flatnonzero(~np.all(np.isfinite(arrays), axis=1))[0])
                raise ReferenceRejected(f"NaN or inf in points[{i}].{what}[{j}]")
        for name in base_components:
            if name == "base_height":
                y.append(Tb[:, 2:3])
                yd.append(Vb[:, 2:3])
                ydd.append(Ab[:, 2:3])
            elif name == "base_yaw":
                y.append(np.unwrap(_yaw(_unit_quaternions(Tb[:, 3:7], j)))[:, None])
                yd.append(Vb[:, 5:6])
                ydd.append(Ab[:, 5:6])
            else:
                raise ReferenceRejected(f"unsupported flexible component {name!r}")
        task = Task(task.components + tuple(Task.of(*base_components).components))
    reference = TaskReference(t, np.hstack(y), np.hstack(yd), np.hstack(ydd))
    return ParsedReference(reference, task, seconds(msg.header.stamp), has_base)


def _unit_quaternions(quat: np.ndarray, j: int) -> np.ndarray:
    norm = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(norm < 1e-6)
    if bad.size:
        raise ReferenceRejected(f"points[{int(bad[0])}].transforms[{j}].rotation is not a rotation (zero quaternion)")
    return quat / norm[:, None]


def _vector3(x) -> Vector3:
    return Vector3(x=float(x[0]), y=float(x[1]), z=float(x[2]))


# ---------------------------------------------------------------------------------------------- status
def vector3_stamped_msg(x: np.ndarray, t: float, frame: str = WORLD_FRAME) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = frame
    msg.vector = _vector3(x)
    return msg


LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


def diagnostic_status(name: str, message: str, values: dict, level: str = "ok", hardware_id: str = "") -> DiagnosticStatus:
    """DiagnosticStatus with `values` as KeyValue pairs (floats with 6 significant digits)."""
    def text(value):
        if isinstance(value, float):
            return f"{value:.6g}"
        return str(value)
    return DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=text(v)) for k, v in values.items()])


def status_values(msg: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.values}


# ---------------------------------------------------------------------------------------------- plans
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
    tip = task.slice("tip_position")
    n = idx.shape[0]
    if task.has("tip_pointing"):
        s = task.slice("tip_pointing")
        quat, omega, alpha = angular_from_pointing(y[:, s], yd[:, s], ydd[:, s])
    else:
        quat, omega, alpha = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))
    base = [name for name in ("base_height", "base_yaw") if task.has(name)]
    msg = MultiDOFJointTrajectory()
    _set_time(msg.header.stamp, stamp)
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = [TIP_JOINT] + ([BASE_JOINT] if base else [])
    p, pd, pdd = y[:, tip].tolist(), yd[:, tip].tolist(), ydd[:, tip].tolist()
    quat, omega, alpha = quat.tolist(), omega.tolist(), alpha.tolist()
    if base:
        xy = np.zeros(2) if position is None else np.asarray(position, dtype=float)[:2]
        zeros = np.zeros(n)
        columns = {}
        for name in ("base_height", "base_yaw"):
            if task.has(name):
                c = task.slice(name).start
                columns[name] = (y[:, c], yd[:, c], ydd[:, c])
            else:
                columns[name] = (zeros, zeros, zeros)
        z, zd, zdd = (a.tolist() for a in columns["base_height"])
        psi, psid, psidd = (a.tolist() for a in columns["base_yaw"])
    points = []
    for k in range(n):
        point = MultiDOFJointTrajectoryPoint()
        _set_time(point.time_from_start, t[k])
        transform, velocity, acceleration = Transform(), Twist(), Twist()
        _set_xyz(transform.translation, p[k])
        _set_xyzw(transform.rotation, quat[k])
        _set_xyz(velocity.linear, pd[k])
        _set_xyz(velocity.angular, omega[k])
        _set_xyz(acceleration.linear, pdd[k])
        _set_xyz(acceleration.angular, alpha[k])
        transforms, velocities, accelerations = [transform], [velocity], [acceleration]
        if base:
            bt, bv, ba = Transform(), Twist(), Twist()
            bt.translation.x, bt.translation.y, bt.translation.z = float(xy[0]), float(xy[1]), z[k]
            bt.rotation.z, bt.rotation.w = math.sin(0.5 * psi[k]), math.cos(0.5 * psi[k])
            bv.linear.z, bv.angular.z = zd[k], psid[k]
            ba.linear.z, ba.angular.z = zdd[k], psidd[k]
            transforms.append(bt)
            velocities.append(bv)
            accelerations.append(ba)
        point.transforms, point.velocities, point.accelerations = transforms, velocities, accelerations
        points.append(point)
    msg.points = points
    return msg


def path_arrays(msg: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps [s], positions N x 3, quaternions N x 4 x y z w) of a Path."""
    t = np.array([seconds(p.header.stamp) for p in msg.poses], dtype=float)
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses], dtype=float)
    quat = np.array([[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w]
                     for p in msg.poses], dtype=float)
    return t, xyz.reshape(-1, 3), quat.reshape(-1, 4)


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
    base_dim = 3 + (3 if space.base.pointing else 0)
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
        v = np.unwrap(values[:, j]) if name == "base_yaw" else values[:, j]
        fill = np.interp(t, motion.t, v)
        fill_rate = np.interp(t, motion.t, rates[:, j])
        fill_acc = np.gradient(fill_rate, t) if t.shape[0] > 1 else np.zeros_like(t)
        y[missing, col], yd[missing, col], ydd[missing, col] = fill[missing], fill_rate[missing], fill_acc[missing]
        if name == "base_yaw":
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
        line = np.vstack([edge, vertices[i]])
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
    chained), solution (M x 3 or None), goal (3 or None)."""
    out = {"vertices": np.zeros((0, 3)), "edges": [], "solution": None, "goal": None}
    for m in msg.markers:
        pts = np.array([[p.x, p.y, p.z] for p in m.points], dtype=float).reshape(-1, 3)
        if m.ns == "tree_vertices":
            out["vertices"] = pts
        elif m.ns == "solution":
            out["solution"] = pts
        elif m.ns == "goal":
            out["goal"] = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
        elif m.ns == "tree_edges":
            lines, current = [], None
            for a, b in zip(pts[0::2], pts[1::2]):
                if current is not None and np.array_equal(current[-1], a):
                    current.append(b)
                else:
                    if current is not None:
                        lines.append(np.array(current))
                    current = [a, b]
            if current is not None:
                lines.append(np.array(current))
            out["edges"] = lines
    return out
