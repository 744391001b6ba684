"""Task references as trajectory_msgs/MultiDOFJointTrajectory: parsing (controller side), the pointing
axis from orientation and angular motion."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aerial_cap_planner.core.control.tasks import Task, TaskReference

from aerial_cap_planner.ros.conversions.frames import BASE_JOINT, TIP_JOINT, WORLD_FRAME, seconds


class ReferenceRejected(ValueError):
    """A reference trajectory message that cannot be executed; str() is the reason."""


@dataclass(frozen=True)
class ParsedReference:
    """A reference trajectory message read back: the task reference, its task and header stamp."""

    reference: TaskReference      # t = time_from_start [s], layout of `task`
    task: Task
    stamp: float                  # header.stamp [s], 0 when unset
    has_base: bool                # the message carried a base_link entry


def axis_x(quat: np.ndarray) -> np.ndarray:
    """x axis R[:, 0] of unit quaternions (N x 4, x y z w)."""
    x, y, z, w = quat.T
    return np.stack([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)], axis=1)


def _yaw(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat.T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _pitch(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat.T
    return np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))


def _roll(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat.T
    return np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def zyx_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    return (float(sr * cp * cy - cr * sp * sy), float(cr * sp * cy + sr * cp * sy),
            float(cr * cp * sy - sr * sp * cy), float(cr * cp * cy + sr * sp * sy))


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


def reference_from_msg(msg: MultiDOFJointTrajectory, task: Task,
                       base_components: tuple[str, ...] = ()) -> ParsedReference:
    """A TaskReference in the controller's task layout, or ReferenceRejected with the reason.

    `task` is the controller's task without flexible components (tip_position [+ tip_pointing] [+ base_yaw when
    the yaw follows the surface, task.yaw follow: read from the base_link entry, which it then requires]);
    `base_components` the scenario's flexible components (base_height, base_yaw, base_pitch, base_roll), appended
    to the task when the message carries a base_link entry and ignored otherwise.
    """
    names = _checked_joint_names(msg)
    points = msg.points
    t = _sample_times(points)
    T, V, A = _finite_point_arrays(points, 0)
    y, yd, ydd = [T[:, :3]], [V[:, :3]], [A[:, :3]]
    if task.has("tip_pointing"):
        quat = _unit_quaternions(T[:, 3:7], 0)
        a, a_dot, a_ddot = pointing_from_angular(axis_x(quat), V[:, 3:6], A[:, 3:6])
        y.append(a)
        yd.append(a_dot)
        ydd.append(a_ddot)
    has_base = BASE_JOINT in names
    own = tuple(c.name for c in task.components if c.name.startswith("base_"))
    if own:
        if not has_base:
            raise ReferenceRejected(f"the task has {', '.join(own)} (the yaw follows the surface): the reference must "
                                    f"carry a {BASE_JOINT!r} entry")
        for values, rates, accelerations in _base_columns(points, names.index(BASE_JOINT), own):
            y.append(values)
            yd.append(rates)
            ydd.append(accelerations)
    if has_base and base_components:
        for values, rates, accelerations in _base_columns(points, names.index(BASE_JOINT), base_components):
            y.append(values)
            yd.append(rates)
            ydd.append(accelerations)
        task = Task(task.components + tuple(Task.of(*base_components).components))
    reference = TaskReference(t, np.hstack(y), np.hstack(yd), np.hstack(ydd))
    return ParsedReference(reference, task, seconds(msg.header.stamp), has_base)


def _checked_joint_names(msg: MultiDOFJointTrajectory) -> list[str]:
    """The joint names, after checking the frame, the names and every point's number of entries."""
    frame = msg.header.frame_id
    if frame != WORLD_FRAME:
        raise ReferenceRejected(f"header.frame_id is {frame!r}, expected {WORLD_FRAME!r}")
    names = list(msg.joint_names)
    if not names or names[0] != TIP_JOINT:
        raise ReferenceRejected(f"joint_names must start with {TIP_JOINT!r}, got {names}")
    unknown = [n for n in names[1:] if n != BASE_JOINT]
    if unknown or len(set(names)) != len(names):
        raise ReferenceRejected(f"joint_names may only be {TIP_JOINT!r} and optionally {BASE_JOINT!r}, got {names}")
    if len(msg.points) == 0:
        raise ReferenceRejected("no points")
    n_joints = len(names)
    for i, p in enumerate(msg.points):
        if len(p.transforms) != n_joints:
            raise ReferenceRejected(f"points[{i}] has {len(p.transforms)} transforms for {n_joints} joint names")
        for field in ("velocities", "accelerations"):
            count = len(getattr(p, field))
            if count not in (0, n_joints):
                raise ReferenceRejected(f"points[{i}].{field} has {count} entries for {n_joints} joint names")
    return names


def _sample_times(points) -> np.ndarray:
    """time_from_start of every point: non-negative and strictly increasing."""
    t = np.array([seconds(p.time_from_start) for p in points])
    if t[0] < 0:
        raise ReferenceRejected(f"points[0].time_from_start is negative ({t[0]:.6f} s)")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ReferenceRejected(f"time_from_start not strictly increasing at points[{i}] "
                                f"({t[i - 1]:.6f} s then {t[i]:.6f} s)")
    return t


def _finite_point_arrays(points, j: int):
    """_point_arrays of joint entry j, refused at the first NaN or inf."""
    arrays = _point_arrays(points, j)
    for values, what in zip(arrays, ("transforms", "velocities", "accelerations")):
        if not np.all(np.isfinite(values)):
            i = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
            raise ReferenceRejected(f"NaN or inf in points[{i}].{what}[{j}]")
    return arrays


def _base_columns(points, j: int, base_components: tuple[str, ...]) -> list[tuple[np.ndarray, ...]]:
    """(values, rates, accelerations) of each base component from the base_link entry j: z, and the Z-Y-X yaw, pitch
    and roll of its rotation with their rates from the twists' angular z, y, x (Euler angle rates)."""
    Tb, Vb, Ab = _finite_point_arrays(points, j)
    columns = []
    angles = {"base_yaw": (_yaw, 5), "base_pitch": (_pitch, 4), "base_roll": (_roll, 3)}
    for name in base_components:
        if name == "base_height":
            columns.append((Tb[:, 2:3], Vb[:, 2:3], Ab[:, 2:3]))
        elif name in angles:
            angle, k = angles[name]
            values = np.unwrap(angle(_unit_quaternions(Tb[:, 3:7], j)))[:, None]
            columns.append((values, Vb[:, k:k + 1], Ab[:, k:k + 1]))
        else:
            raise ReferenceRejected(f"unsupported flexible component {name!r}")
    return columns


def _unit_quaternions(quat: np.ndarray, j: int) -> np.ndarray:
    norm = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(norm < 1e-6)
    if bad.size:
        raise ReferenceRejected(f"points[{int(bad[0])}].transforms[{j}].rotation is not a rotation (zero quaternion)")
    return quat / norm[:, None]
