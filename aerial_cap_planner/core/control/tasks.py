"""Composable controller tasks y = f_y(q) (paper Sec. III, eq. (3)) and their references.

A `Task` is an ordered tuple of components; the inverse-kinematics controller stacks their rows into the
top-priority task of eq. (7). Components can be added at run time (`with_component`), which is how the
planner's flexible task (Sec. IV) hands extra DoFs (vehicle height, yaw, pitch, roll) from the controller's null
space to the planner's search space.

Each component has an integer `code` understood by the compiled controller kernel
(`simulation/compiled_loop.main_task_rows`, whose constants are read from this table), which evaluates f_y,
its Jacobian J and the drift J_dot v.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TaskComponent:
    """One component of the task y = f_y(q) (paper eq. (3)): its name, the code the compiled kernels branch
    on, its size in y^d and its rows in the task Jacobian."""
    name: str
    code: int
    dim: int                # entries in the reference y^d
    rows: int               # rows it contributes to the task Jacobian
    angular: bool = False   # error wrapped to (-pi, pi]


TIP_POSITION = TaskComponent("tip_position", 0, 3, 3)
"""p_E in the world frame."""
TIP_POINTING = TaskComponent("tip_pointing", 1, 3, 2)
"""Unit direction a of the last link (end-effector x axis) in the world; its reference is -n(s) so that the
last link is normal to the inspection surface. Two rows: rotations about a itself do not change it."""
BASE_HEIGHT = TaskComponent("base_height", 2, 1, 1)
"""z of the vehicle CoM."""
BASE_YAW = TaskComponent("base_yaw", 3, 1, 1, angular=True)
"""Yaw (Z-Y-X Euler) of the vehicle."""
BASE_PITCH = TaskComponent("base_pitch", 4, 1, 1, angular=True)
"""Pitch (Z-Y-X Euler, nose down positive) of the vehicle: a fully actuated vehicle hovers tilted within its rotors'
thrust limits, which every simulated motion checks (input_saturation)."""
BASE_ROLL = TaskComponent("base_roll", 5, 1, 1, angular=True)
"""Roll (Z-Y-X Euler) of the vehicle."""

COMPONENTS = {c.name: c for c in (TIP_POSITION, TIP_POINTING, BASE_HEIGHT, BASE_YAW, BASE_PITCH, BASE_ROLL)}


@dataclass(frozen=True)
class Task:
    """The top-priority task of Gamma_IK (paper eq. (7)): an ordered tuple of components whose references are
    stacked in that order in y^d."""
    components: tuple[TaskComponent, ...]

    @staticmethod
    def of(*names: str) -> "Task":
        unknown = [n for n in names if n not in COMPONENTS]
        if unknown:
            raise ValueError(f"unknown task component {unknown[0]!r}; known: {', '.join(COMPONENTS)}")
        return Task(tuple(COMPONENTS[n] for n in names))

    @property
    def dim(self) -> int:
        return sum(c.dim for c in self.components)

    @property
    def rows(self) -> int:
        return sum(c.rows for c in self.components)

    @property
    def codes(self) -> np.ndarray:
        return np.array([c.code for c in self.components], dtype=np.int64)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.components)

    def has(self, name: str) -> bool:
        return name in self.names

    def slice(self, name: str) -> slice:
        start = 0
        for c in self.components:
            if c.name == name:
                return slice(start, start + c.dim)
            start += c.dim
        raise KeyError(name)

    def with_component(self, component: TaskComponent | str) -> "Task":
        component = COMPONENTS[component] if isinstance(component, str) else component
        if self.has(component.name):
            return self
        return Task(self.components + (component,))


def _hermite_basis(s):
    """The quintic Hermite basis on s in [0, 1], weights of (y_0, h y_dot_0, h^2 y_ddot_0, y_1, h y_dot_1,
    h^2 y_ddot_1), and its first and second derivatives with respect to s (floats or arrays)."""
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    b = (1 - 10 * s3 + 15 * s4 - 6 * s5, s - 6 * s3 + 8 * s4 - 3 * s5, 0.5 * (s2 - 3 * s3 + 3 * s4 - s5),
         10 * s3 - 15 * s4 + 6 * s5, -4 * s3 + 7 * s4 - 3 * s5, 0.5 * (s3 - 2 * s4 + s5))
    db = (-30 * s2 + 60 * s3 - 30 * s4, 1 - 18 * s2 + 32 * s3 - 15 * s4, 0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4),
          30 * s2 - 60 * s3 + 30 * s4, -12 * s2 + 28 * s3 - 15 * s4, 0.5 * (3 * s2 - 8 * s3 + 5 * s4))
    ddb = (-60 * s + 180 * s2 - 120 * s3, -36 * s + 96 * s2 - 60 * s3, 0.5 * (2 - 18 * s + 36 * s2 - 20 * s3),
           60 * s - 180 * s2 + 120 * s3, -24 * s + 84 * s2 - 60 * s3, 0.5 * (6 * s - 24 * s2 + 20 * s3))
    return b, db, ddb


@dataclass(frozen=True)
class TaskReference:
    """x_y^d sampled at the controller period: y^d, y_dot^d, y_ddot^d, each of shape (N, task.dim)."""
    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray

    def __post_init__(self):
        n = self.t.shape[0]
        for name in ("y", "yd", "ydd"):
            array = getattr(self, name)
            if array.ndim != 2 or array.shape[0] != n:
                raise ValueError(f"TaskReference.{name} must have shape (N={n}, m), got {array.shape}")
        if not (np.all(np.isfinite(self.y)) and np.all(np.isfinite(self.yd)) and np.all(np.isfinite(self.ydd))):
            raise ValueError("TaskReference contains NaN or inf")

    def packed(self) -> np.ndarray:
        """Rows [y^d, y_dot^d, y_ddot^d] (N x 3m), the layout TaskController.step takes."""
        return np.hstack([self.y, self.yd, self.ydd])

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def interpolate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y^d, y_dot^d, y_ddot^d) at time(s) t by quintic Hermite interpolation between the samples.

        On [t_i, t_i+1] the unique quintic matching y, y_dot, y_ddot at both ends: C2 across samples and exact
        for any quintic polynomial (a minimum-jerk segment is reproduced to rounding error). Outside
        [t_0, t_N] the reference rests at its end values: before t_0 at y_0, after t_N at y_N, with zero
        velocity and acceleration (a reference that ends moving is held where it ends); at t_0 and t_N
        themselves it is the samples. The sample times must be strictly increasing. A scalar t gives arrays
        of shape (m,), an array of shape (K,) gives (K, m).
        """
        ts = np.asarray(t, dtype=float)
        if ts.ndim == 0:
            return self._interpolate_scalar(float(ts))
        T = self.t
        m = self.y.shape[1]
        y = np.empty((ts.shape[0], m))
        yd = np.zeros((ts.shape[0], m))
        ydd = np.zeros((ts.shape[0], m))
        before = ts < T[0]
        after = ts > T[-1]
        y[before] = self.y[0]
        y[after] = self.y[-1]
        inside = ~(before | after)
        if T.shape[0] == 1:
            y[inside], yd[inside], ydd[inside] = self.y[0], self.yd[0], self.ydd[0]
        elif np.any(inside):
            tin = ts[inside]
            i = np.clip(np.searchsorted(T, tin, side="right") - 1, 0, T.shape[0] - 2)
            h = (T[i + 1] - T[i])[:, None]
            b, db, ddb = _hermite_basis(((tin - T[i]) / h[:, 0])[:, None])
            terms = (self.y[i], h * self.yd[i], h * h * self.ydd[i],
                     self.y[i + 1], h * self.yd[i + 1], h * h * self.ydd[i + 1])
            y[inside] = sum(bk * c for bk, c in zip(b, terms))
            yd[inside] = sum(bk * c for bk, c in zip(db, terms)) / h
            ydd[inside] = sum(bk * c for bk, c in zip(ddb, terms)) / (h * h)
        return y, yd, ydd

    def _interpolate_scalar(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """interpolate() at one instant with scalar arithmetic (every control period: ~15 us instead of ~100)."""
        T = self.t
        n = T.shape[0]
        if n == 1 or t < T[0] or t > T[-1]:
            zero = np.zeros(self.y.shape[1])
            if n == 1 and t == T[0]:
                return self.y[0].copy(), self.yd[0].copy(), self.ydd[0].copy()
            return (self.y[0] if t <= T[0] else self.y[-1]).copy(), zero, zero.copy()
        i = min(max(int(np.searchsorted(T, t, side="right")) - 1, 0), n - 2)
        h = float(T[i + 1] - T[i])
        weights = np.array(_hermite_basis((t - float(T[i])) / h)) / np.array([[1.0], [h], [h * h]])
        samples = np.vstack([self.y[i], h * self.yd[i], h * h * self.ydd[i],
                             self.y[i + 1], h * self.yd[i + 1], h * h * self.ydd[i + 1]])
        y, yd, ydd = weights @ samples
        return y, yd, ydd

    @staticmethod
    def hold(t: np.ndarray, y: np.ndarray) -> "TaskReference":
        """Hold the task value y for the instants t."""
        Y = np.tile(y, (t.shape[0], 1))
        return TaskReference(t, Y, np.zeros_like(Y), np.zeros_like(Y))

    @staticmethod
    def concatenate(parts: list["TaskReference"]) -> "TaskReference":
        return TaskReference(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("t", "y", "yd", "ydd")))
