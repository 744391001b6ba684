"""How far a new reference starts from the value being tracked, as the controller measures task errors.

The controller wraps the error of its angular components (base yaw, pitch, roll: TaskComponent.angular) to
(-pi, pi] (paper Sec. V's Gamma_IK acts on y^d - f_y(q^d)), so two task values whose yaws differ by 2 pi are the
same reference for it. A follow yaw is taken on a branch of its own (Scenario.yaw_branch: -4.84 rad at
storage_tank's start), while a reference read from a message carries the yaw in (-pi, pi] (1.44 rad): compared
without the wrap they were 2 pi apart, and a plan that starts exactly where the robot is held counted as a jump.
"""
from __future__ import annotations

import numpy as np

from aerial_cap_planner.core.control.tasks import Task


def task_gap(task: Task, a: np.ndarray, b: np.ndarray) -> float:
    """The largest component-wise |a - b| of two task values y (task.dim), angular components wrapped."""
    gap = np.asarray(a, dtype=float)[:task.dim] - np.asarray(b, dtype=float)[:task.dim]
    start = 0
    for component in task.components:
        if component.angular:
            part = gap[start:start + component.dim]
            gap[start:start + component.dim] = (part + np.pi) % (2.0 * np.pi) - np.pi
        start += component.dim
    return float(np.max(np.abs(gap))) if gap.size else 0.0
