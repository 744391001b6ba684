"""The robot's state and inputs as messages: odometry, joint states, tip pose, tip contact wrench, actuator commands."""
from __future__ import annotations


import numpy as np
import pinocchio as pin
from geometry_msgs.msg import Point, PoseStamped, Quaternion, Vector3, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout


from aerial_cap_planner.ros.conversions.frames import BASE_FRAME, WORLD_FRAME, stamp_nanoseconds, time_msg


def quaternion_msg(xyzw) -> Quaternion:
    return Quaternion(x=float(xyzw[0]), y=float(xyzw[1]), z=float(xyzw[2]), w=float(xyzw[3]))


def rotation_quaternion(R: np.ndarray) -> Quaternion:
    """Quaternion message of a rotation matrix."""
    return quaternion_msg(pin.Quaternion(np.asarray(R, dtype=float)).coeffs())


def odometry_msg(q: np.ndarray, v: np.ndarray, t: float) -> Odometry:
    """Vehicle pose in world, twist in base_link (Pinocchio's free-flyer q[:7], v[:6])."""
    msg = Odometry()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BASE_FRAME
    msg.pose.pose.position = Point(x=float(q[0]), y=float(q[1]), z=float(q[2]))
    msg.pose.pose.orientation = quaternion_msg(q[3:7])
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


def wrench_stamped_msg(force, torque, t: float, frame: str = WORLD_FRAME) -> WrenchStamped:
    """A wrench [N, N m] with its frame (the torque's reference point is the frame's origin unless documented)."""
    msg = WrenchStamped()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = frame
    msg.wrench.force = Vector3(x=float(force[0]), y=float(force[1]), z=float(force[2]))
    msg.wrench.torque = Vector3(x=float(torque[0]), y=float(torque[1]), z=float(torque[2]))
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


def actuator_command_stamped_msg(u: np.ndarray, names, stamp) -> JointState:
    """The command u stamped with the stamp of the state it was computed on (lockstep matching): a
    sensor_msgs/JointState with name = the input names, effort = u (position, velocity empty)."""
    return JointState(header=Header(stamp=stamp), name=list(names), effort=[float(x) for x in u])


def actuator_command_from_stamped_msg(msg: JointState, names) -> tuple[np.ndarray, int]:
    """(u, stamp in integer nanoseconds) from a stamped actuator command; ValueError naming the problem."""
    if list(msg.name) != list(names):
        raise ValueError(f"name must be {actuator_label(names)!r}, got {actuator_label(msg.name)!r}")
    u = np.array(msg.effort, dtype=float)
    if u.shape[0] != len(names):
        raise ValueError(f"expected {len(names)} efforts ({actuator_label(names)}), got {u.shape[0]}")
    if not np.all(np.isfinite(u)):
        raise ValueError(f"NaN or inf in {', '.join(names[i] for i in np.flatnonzero(~np.isfinite(u)))}")
    return u, stamp_nanoseconds(msg.header.stamp)
