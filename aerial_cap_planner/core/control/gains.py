"""Controller gains (paper Sec. V), read from the robot's YAML `controller:` section."""
from __future__ import annotations

from dataclasses import dataclass

from aerial_cap_planner.core.config import Section


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the inverse-kinematics and dynamic controllers (paper Sec. V)."""

    damping: float = 1e-3          # lambda of the damped pseudo-inverse of the task Jacobian
    task_kp: float = 100.0         # eq. (7) K_P
    task_kd: float = 20.0          # eq. (7) K_D
    attitude_kp: float = 25.0
    attitude_kd: float = 10.0
    attitude_weight: float = 1.0
    posture_kp: float = 4.0
    posture_kd: float = 4.0
    posture_weight: float = 0.1
    joint_limit_gain: float = 2.0
    joint_limit_activation: float = 0.25
    velocity_damping: float = 5.0
    damping_weight: float = 0.01
    dynamic_kp: float = 300.0      # Gamma_DY: K_P^DY
    dynamic_kd: float = 30.0       # Gamma_DY: K_D^DY
    dynamic_ki: float = 1000.0     # integral of the joint-space error (0 = the paper's pure PD)
    rate: float = 1000.0           # control rate [Hz]: the planner's closed loop and controller_node alike

    @staticmethod
    def from_config(section: Section) -> "ControllerGains":
        defaults = ControllerGains()
        task = section.section("task", {})
        attitude = section.section("attitude", {})
        posture = section.section("posture", {})
        limits = section.section("joint_limits", {})
        dynamic = section.section("dynamic", {})
        gains = ControllerGains(
            damping=section.number("damping", defaults.damping, positive=True),
            task_kp=task.number("kp", defaults.task_kp, nonnegative=True),
            task_kd=task.number("kd", defaults.task_kd, nonnegative=True),
            attitude_kp=attitude.number("kp", defaults.attitude_kp, nonnegative=True),
            attitude_kd=attitude.number("kd", defaults.attitude_kd, nonnegative=True),
            attitude_weight=attitude.number("weight", defaults.attitude_weight, positive=True),
            posture_kp=posture.number("kp", defaults.posture_kp, nonnegative=True),
            posture_kd=posture.number("kd", defaults.posture_kd, nonnegative=True),
            posture_weight=posture.number("weight", defaults.posture_weight, positive=True),
            joint_limit_gain=limits.number("gain", defaults.joint_limit_gain, nonnegative=True),
            joint_limit_activation=limits.number("activation", defaults.joint_limit_activation, positive=True),
            velocity_damping=section.number("velocity_damping", defaults.velocity_damping, nonnegative=True),
            damping_weight=section.number("damping_weight", defaults.damping_weight, positive=True),
            dynamic_kp=dynamic.number("kp", defaults.dynamic_kp, nonnegative=True),
            dynamic_kd=dynamic.number("kd", defaults.dynamic_kd, nonnegative=True),
            dynamic_ki=dynamic.number("ki", defaults.dynamic_ki, nonnegative=True),
            rate=section.number("rate", defaults.rate, positive=True),
        )
        for sub in (task, attitude, posture, limits, dynamic, section):
            sub.close()
        return gains
