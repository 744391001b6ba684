"""Validity of a closed-loop motion (Sec. VI-A step 3): the violations and their messages.

A motion is valid when, at every instant, the robot is collision-free (tip contact with the inspection
surface excepted), within joint limits and velocity bounds, the inputs the controller requires are within
their bounds, the tip tracks its reference within the tracking bound and the arm stays away from its
singularities (manipulability bound). The first violated constraint is reported with its time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.core.simulation import compiled_loop as K
from aerial_cap_planner.core.model.robot import RobotModel

VIOLATION_KINDS = ("collision", "joint_limit", "velocity_limit", "input_saturation", "tracking_error",
                   "manipulability")


@dataclass(frozen=True)
class Violation:
    """The first violated validity condition of a motion: kind, time, value and bound."""

    kind: str       # one of VIOLATION_KINDS
    time: float     # [s]
    value: float
    limit: float
    detail: str

    def __str__(self) -> str:
        return f"{self.kind} at t={self.time:.3f} s: {self.detail}"

    def as_dict(self) -> dict:
        return {"kind": self.kind, "time": self.time, "value": self.value, "limit": self.limit,
                "detail": self.detail}


def state_bounds(robot: RobotModel) -> np.ndarray:
    """The `bounds` vector of kernels.check_state_bounds for this robot."""
    arm, limits = robot.arm, robot.limits
    return np.concatenate([[limits.joint_limit_margin, limits.base_linear_velocity, limits.base_angular_velocity],
                           arm.lower, arm.upper, arm.velocity])


def bounds_violation(robot: RobotModel, code: int, index: int, value: float, t: float) -> Violation:
    """The Violation for a code returned by kernels.check_state_bounds."""
    arm, limits = robot.arm, robot.limits
    if code == K.JOINT_LIMIT:
        name = robot.arm_joint_names[index]
        low = arm.lower[index] + limits.joint_limit_margin
        high = arm.upper[index] - limits.joint_limit_margin
        return Violation("joint_limit", t, value, float(low if value < low else high),
                         f"{name} at {value:.3f} rad outside [{low:.3f}, {high:.3f}]")
    if code == K.JOINT_VELOCITY:
        name = robot.arm_joint_names[index]
        return Violation("velocity_limit", t, value, float(arm.velocity[index]),
                         f"{name} velocity {value:.2f} beyond {arm.velocity[index]:.2f}")
    if code == K.BASE_LINEAR_VELOCITY:
        return Violation("velocity_limit", t, value, limits.base_linear_velocity,
                         f"vehicle speed {value:.2f} m/s > {limits.base_linear_velocity:.2f}")
    return Violation("velocity_limit", t, value, limits.base_angular_velocity,
                     f"vehicle rate {value:.2f} rad/s > {limits.base_angular_velocity:.2f}")


def saturation_violation(robot: RobotModel, u: np.ndarray, index: int, t: float) -> Violation:
    """The required input u[index] is outside its bound."""
    if index < robot.n_rotors:
        what = (f"rotor {index + 1} thrust {u[index]:.2f} N outside "
                f"[{robot.u_min[index]:.1f}, {robot.u_max[index]:.1f}]")
    else:
        what = (f"{robot.arm_joint_names[index - robot.n_rotors]} torque {u[index]:.2f} N m beyond "
                f"{robot.u_max[index]:.2f}")
    limit = robot.u_min[index] if u[index] < robot.u_min[index] else robot.u_max[index]
    return Violation("input_saturation", t, float(u[index]), float(limit), what)
