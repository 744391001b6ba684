"""The executed motion against the planner's prediction, from recorded streams: what `aerial-cap demo` plots live and
`aerial-cap replay` redraws from a bag. The same functions on the same messages give the same arrays.

Streams (numpy arrays, one row per message, simulated time = the message's header.stamp):
    tip       (receipt wall time, stamp, x, y, z)   end_effector_pose
    odom      (stamp, x, y, z, qx, qy, qz, qw)      odom
    joints    (stamp, q_arm ...)                     joint_states positions
    commands  (stamp, u ...)                         actuator_commands_stamped (stamp: the state it was computed on)
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


class NoExecutionData(ValueError):
    """No executed tip pose inside the predicted motion's time span."""


def compare_tip(tip: np.ndarray, predicted_msg, shift: float) -> dict:
    """Executed tip (rows of `tip`) versus the predicted tip frame (a predicted_path Path, its stamps moved by
    `shift`: the execution's origin minus the plan's) at the executed stamps within the predicted time span; the
    prediction interpolated linearly between its samples."""
    from aerial_cap_planner.ros.conversions import path_arrays
    t_pred, p_pred, _ = path_arrays(predicted_msg)
    t_pred = t_pred + shift
    t_exec, p_exec = tip[:, 1], tip[:, 2:5]
    inside = (t_exec >= t_pred[0]) & (t_exec <= t_pred[-1])
    t_exec, p_exec = t_exec[inside], p_exec[inside]
    if t_exec.size == 0:
        raise NoExecutionData("no end_effector_pose recorded during the execution")
    predicted = np.stack([np.interp(t_exec, t_pred, p_pred[:, i]) for i in range(3)], axis=1)
    error = np.linalg.norm(p_exec - predicted, axis=1)
    span = t_pred[-1] - t_pred[0]
    return {"t": t_exec, "executed": p_exec, "predicted": predicted, "error": error,
            "max_m": float(error.max()), "rms_m": float(np.sqrt(np.mean(error ** 2))), "final_m": float(error[-1]),
            "mean_m": float(error.mean()), "samples": int(error.size), "span_s": float(span),
            "coverage": float((t_exec[-1] - t_exec[0]) / span) if span > 0 else 1.0}


@dataclass(frozen=True)
class TrackingSeries:
    """The arrays the tracking figure is drawn from (plots.tracking_figure): time from the execution's origin,
    executed and predicted tip, q (vehicle pose and arm joints, interpolated at the tip stamps) and u (the command
    in force at each tip stamp: the last one stamped at or before it, zero-order hold)."""

    t: np.ndarray
    executed: np.ndarray
    predicted: np.ndarray
    q: np.ndarray
    u: np.ndarray

    FIELDS = ("t", "executed", "predicted", "q", "u")

    def save(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **{k: getattr(self, k) for k in self.FIELDS})
        return path

    @staticmethod
    def load(path: Path) -> "TrackingSeries":
        with np.load(path) as data:
            return TrackingSeries(**{k: data[k] for k in TrackingSeries.FIELDS})

    def figure(self, path: Path, robot, title: str) -> Path:
        from aerial_cap_planner.plots import tracking_figure
        return tracking_figure(path, self.t, self.executed, self.predicted, self.q, self.u,
                               (robot.actuation.f_min, robot.actuation.f_max), robot.arm_joint_names, title)


def tracking_series(comparison: dict, origin: float, odom: np.ndarray, joints: np.ndarray, commands: np.ndarray,
                    robot) -> TrackingSeries:
    """The figure's arrays from a `compare_tip` result and the streams (module docstring)."""
    t = comparison["t"]
    n_arm = len(robot.arm_joint_names)
    q = np.zeros((t.shape[0], 7 + n_arm))
    if odom.shape[0] > 1:
        for i in range(7):
            q[:, i] = np.interp(t, odom[:, 0], odom[:, 1 + i])
    if joints.ndim == 2 and joints.shape[0] > 1 and joints.shape[1] >= 1 + n_arm:
        for j in range(n_arm):
            q[:, 7 + j] = np.interp(t, joints[:, 0], joints[:, 1 + j])
    u = np.zeros((t.shape[0], robot.nu))
    if commands.ndim == 2 and commands.shape[0] > 1 and commands.shape[1] == 1 + robot.nu:
        order = np.argsort(commands[:, 0], kind="stable")
        stamps = commands[order, 0]
        k = np.clip(np.searchsorted(stamps, t, side="right") - 1, 0, commands.shape[0] - 1)
        u = commands[order[k], 1:]
    return TrackingSeries(t - origin, comparison["executed"], comparison["predicted"], q, u)
