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
        a, a_dot, a_ddot = pointing_from_angular(axis_x(quat), V[:, 3:6], A[:, 3:6])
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
