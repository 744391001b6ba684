"""The planner's search space X_y (paper Sec. IV): task coordinates, their limits and the flexible extension.

Coordinates: the inspection surface's two coordinates, then the flexible components the scenario allows
(vehicle height, vehicle yaw). A search state is x = [y, y_dot, y_ddot] over ALL coordinates; a level L uses
the surface coordinates plus the first L flexible components, and the components above L are not part of the
task at that level (the controller's null space drives them; their entries in x are measured, not planned).

With task.yaw free the vehicle yaw is the first flexible component and part of the search from the first
iteration: the lowest level searched (`min_level`) is 1. Its range and limits are the scenario's `base_yaw`
entry of task.flexible when it lists one, otherwise the whole circle with FREE_YAW_LIMITS.

A wall with the last link normal to it whose scenario lists no flexible components has the vehicle's pitch and
height (wall_posture.py), unless `automatic` is off (the planner's auto_posture ablation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.core.scene.scenario import FlexibleComponent, Scenario
from aerial_cap_planner.core.planning.task_space import TaskSpace
from aerial_cap_planner.core.planning.trajectory import AxisLimits
from aerial_cap_planner.core.planning.wall_posture import automatic_components


FREE_YAW_LIMITS = (0.5, 1.0, 4.0, 20.0)    # rad/s, rad/s^2, ^3, ^4: the yaw's bounds for task.yaw free by default


def flexible_components(scenario: Scenario, automatic: bool = True) -> tuple[FlexibleComponent, ...]:
    """The flexible components in enlargement order: the scenario's, with the yaw first for task.yaw free; a wall's
    pitch and height when it lists none (wall_posture.automatic_components, `automatic` on)."""
    if scenario.yaw != "free":
        return scenario.flexible or (automatic_components(scenario) if automatic else ())
    listed = [c for c in scenario.flexible if c.name == "base_yaw"]
    yaw = listed[0] if listed else FlexibleComponent("base_yaw", -np.pi, np.pi, *FREE_YAW_LIMITS)
    return (yaw,) + tuple(c for c in scenario.flexible if c.name != "base_yaw")


EULER_INDEX = {"base_roll": 0, "base_pitch": 1, "base_yaw": 2}


def euler_zyx(R: np.ndarray, w_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(roll, pitch, yaw) of a rotation (Z-Y-X Euler angles, as the controller's task rows) and their rates from the
    body angular velocity: [phi_dot, theta_dot, psi_dot] = E(phi, theta) omega."""
    roll = np.arctan2(R[2, 1], R[2, 2])
    pitch = -np.arcsin(np.clip(R[2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[1, 0], R[0, 0])
    sr, cr, tp, cp = np.sin(roll), np.cos(roll), np.tan(pitch), np.cos(pitch)
    wx, wy, wz = w_body
    rates = np.array([wx + (sr * wy + cr * wz) * tp, cr * wy - sr * wz, (sr * wy + cr * wz) / cp])
    return np.array([roll, pitch, yaw]), rates


@dataclass(frozen=True)
class SearchSpace:
    """X_y, the space the RRT searches (paper Sec. IV, VI): the surface coordinates, then the flexible
    components in enlargement order, with their sampling bounds and trajectory limits; level L uses the
    first L flexible components."""
    base: TaskSpace                    # surface coordinates only
    names: tuple[str, ...]             # flexible component names, in enlargement order
    lower: np.ndarray                  # sampling bounds of every coordinate (surface_dim + len(names))
    upper: np.ndarray
    limits: tuple[AxisLimits, ...]     # trajectory bounds of every coordinate
    wrap: tuple[bool, ...]
    workspace_min: np.ndarray          # world box of the tip
    workspace_max: np.ndarray
    min_level: int = 0                 # the lowest level searched (1 with task.yaw free: the yaw always planned)

    @staticmethod
    def of(scenario: Scenario, automatic: bool = True) -> "SearchSpace":
        lim = scenario.limits
        base = TaskSpace.of(scenario)
        limits = [AxisLimits(float(v), float(a), float(j), float(s))
                  for v, a, j, s in zip(lim.velocity, lim.acceleration, lim.jerk, lim.snap)]
        lower, upper = list(lim.region_min), list(lim.region_max)
        names = []
        for comp in flexible_components(scenario, automatic):
            names.append(comp.name)
            lower.append(comp.minimum)
            upper.append(comp.maximum)
            limits.append(AxisLimits(comp.velocity, comp.acceleration, comp.jerk, comp.snap))
        wrap = tuple(base.surface.wrap) + tuple(n == "base_yaw" for n in names)
        return SearchSpace(base, tuple(names), np.array(lower), np.array(upper), tuple(limits), wrap,
                           lim.workspace_min.copy(), lim.workspace_max.copy(), 1 if scenario.yaw == "free" else 0)

    @property
    def dim(self) -> int:
        """Number of coordinates of a full search state (the highest level)."""
        return self.base.surface_dim + len(self.names)

    @property
    def levels(self) -> int:
        return len(self.names) + 1

    def coordinates(self, level: int) -> np.ndarray:
        """Indices of the coordinates planned at a level."""
        return np.arange(self.base.surface_dim + level)

    def columns(self, level: int) -> np.ndarray:
        """Indices into a full state vector [y, y_dot, y_ddot] of the coordinates planned at a level."""
        d = self.coordinates(level)
        return np.concatenate([d, self.dim + d, 2 * self.dim + d])

    def task_space(self, level: int) -> TaskSpace:
        space = self.base
        for name in self.names[:level]:
            space = space.with_extra(name)
        return space

    def axis_limits(self, level: int) -> tuple[AxisLimits, ...]:
        return self.limits[:self.base.surface_dim + level]

    def axis_wrap(self, level: int) -> tuple[bool, ...]:
        return self.wrap[:self.base.surface_dim + level]

    def measure_extras(self, q_d: np.ndarray, v_d: np.ndarray, robot) -> tuple[np.ndarray, np.ndarray]:
        """Values and rates of every flexible component on the controller's reference state (q^d, v^d)."""
        R = robot.base_rotation(q_d)
        values, rates = [], []
        for name in self.names:
            if name == "base_height":
                values.append(q_d[2])
                rates.append((R @ v_d[:3])[2])
            else:
                angles, angle_rates = euler_zyx(R, v_d[3:6])
                k = EULER_INDEX[name]
                values.append(angles[k])
                rates.append(angle_rates[k])
        return np.array(values), np.array(rates)

    def surface_coordinates(self, tip: np.ndarray) -> np.ndarray:
        """Surface coordinates of a tip position, a wrapped angle taken within the task region's range (a cylinder's
        region may straddle the angle +-pi, e.g. its underside: [1.3, 4.98] rad)."""
        s = self.base.coordinates(np.asarray(tip, dtype=float))
        for i in range(self.base.surface_dim):
            if self.wrap[i]:
                s[..., i] = (s[..., i] - self.lower[i]) % (2 * np.pi) + self.lower[i]
        return s

    def inside(self, x: np.ndarray, level: int) -> np.ndarray:
        """Per sample (rows of y, coordinates of the level): within the sampling bounds (angles unwrapped)."""
        d = self.coordinates(level)
        lower, upper = self.lower[d], self.upper[d]
        ok = np.ones(x.shape[0], dtype=bool)
        for i in d:
            if self.wrap[i] and upper[i] - lower[i] >= 2 * np.pi:
                continue
            value = x[:, i]
            if self.wrap[i]:
                value = (value - lower[i]) % (2 * np.pi) + lower[i]
            ok &= (value >= lower[i] - 1e-9) & (value <= upper[i] + 1e-9)
        return ok
