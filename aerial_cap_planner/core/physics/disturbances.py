"""Disturbances and sensing of a real flight, all off by default and seeded: wind (constant plus gusts), odometry and
joint-state noise, and measurement latency. Model error (mass, inertia, CoM) is robot.py's ModelError.

Wind: the air velocity w(t) = wind_velocity + g(t), the gust g an Ornstein-Uhlenbeck process per axis (standard
deviation `gust_std`, correlation time `gust_time_constant`; exact discretization, so the statistics do not depend
on the step). The force on the vehicle is quadratic drag on the relative air velocity, F = c |w - v| (w - v), with
v the vehicle's world velocity and c = `drag` = rho C_d A / 2 (default: air 1.225 kg/m^3, C_d 1.2 and a frontal area
of 0.06 m^2, about the hexarotor's side silhouette: c = 0.044 N s^2/m^2, 0.18 N at 2 m/s). It acts at the
vehicle's CoM; rotor-induced drag and the wind's moment are not modelled.

Sensing: the state the controller receives is the true one `latency` s earlier (a whole number of plant steps) with
zero-mean Gaussian noise, white per published sample: position [m] and attitude [rad, a rotation vector applied in
the body frame], body linear [m/s] and angular [rad/s] velocity, arm joint positions [rad] and velocities [rad/s].
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.parameters import check_fields, non_negative, param


@dataclass(frozen=True)
class DisturbanceConfig:
    """Wind, sensing noise and latency of the simulated flight (module docstring); zeros = none."""
    wind_velocity: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata=param(
        unit="m/s, world", help="constant wind (air velocity)"))
    wind_gust_std: float = field(default=0.0, metadata=param(
        unit="m/s", help="gusts: standard deviation per axis of the air velocity about the constant wind",
        check=non_negative))
    wind_gust_time_constant: float = field(default=1.0, metadata=param(
        unit="s", help="gusts: correlation time (Ornstein-Uhlenbeck)", check=non_negative))
    wind_drag: float = field(default=0.044, metadata=param(
        unit="N s^2/m^2", help="quadratic drag of the vehicle, rho C_d A / 2", check=non_negative))
    odom_position_noise: float = field(default=0.0, metadata=param(
        unit="m", help="odometry position noise (standard deviation per axis)", check=non_negative))
    odom_attitude_noise: float = field(default=0.0, metadata=param(
        unit="rad", help="odometry attitude noise (standard deviation per axis)", check=non_negative))
    odom_velocity_noise: float = field(default=0.0, metadata=param(
        unit="m/s", help="odometry linear velocity noise", check=non_negative))
    odom_angular_velocity_noise: float = field(default=0.0, metadata=param(
        unit="rad/s", help="odometry angular velocity noise", check=non_negative))
    joint_position_noise: float = field(default=0.0, metadata=param(
        unit="rad", help="joint_states position noise", check=non_negative))
    joint_velocity_noise: float = field(default=0.0, metadata=param(
        unit="rad/s", help="joint_states velocity noise", check=non_negative))
    sensor_latency: float = field(default=0.0, metadata=param(
        unit="s, sim", help="the published state is the true one this long ago (whole plant steps)",
        check=non_negative))
    disturbance_seed: int = field(default=0, metadata=param(help="seed of the gusts and the sensing noise"))

    def __post_init__(self):
        check_fields(self)

    @property
    def wind(self) -> bool:
        return any(self.wind_velocity) or self.wind_gust_std > 0.0

    @property
    def sensing(self) -> bool:
        return self.sensor_latency > 0.0 or any((
            self.odom_position_noise, self.odom_attitude_noise, self.odom_velocity_noise,
            self.odom_angular_velocity_noise, self.joint_position_noise, self.joint_velocity_noise))


class Wind:
    """The wind force on the vehicle, stepped with the plant (module docstring)."""

    def __init__(self, config: DisturbanceConfig, dt: float, rng: np.random.Generator):
        self.mean = np.asarray(config.wind_velocity, dtype=float)
        self.std, self.tau, self.drag = config.wind_gust_std, config.wind_gust_time_constant, config.wind_drag
        self.rng = rng
        self.gust = self.std * rng.standard_normal(3) if self.std > 0 else np.zeros(3)
        # Exact OU discretization over dt: g+ = phi g + std sqrt(1 - phi^2) n (white gusts when tau = 0).
        self.phi = math.exp(-dt / self.tau) if self.tau > 0 else 0.0
        self.kick = self.std * math.sqrt(1.0 - self.phi ** 2)

    def air_velocity(self) -> np.ndarray:
        return self.mean + self.gust

    def force(self, vehicle_velocity_world: np.ndarray) -> np.ndarray:
        """The drag force [N] (world) at the current air velocity, then the gust advances one step."""
        relative = self.air_velocity() - vehicle_velocity_world
        force = self.drag * np.linalg.norm(relative) * relative
        if self.std > 0:
            self.gust = self.phi * self.gust + self.kick * self.rng.standard_normal(3)
        return force


class StateSensor:
    """The measured state: the true (q, v) `latency` steps ago plus noise (module docstring)."""

    def __init__(self, config: DisturbanceConfig, dt: float, rng: np.random.Generator, n_arm: int):
        self.config = config
        self.delay = int(round(config.sensor_latency / dt))
        self.rng = rng
        self.n_arm = n_arm
        self.history: deque = deque(maxlen=self.delay + 1)

    def reset(self) -> None:
        self.history.clear()

    def record(self, q: np.ndarray, v: np.ndarray) -> None:
        """Every plant step: the true state after it."""
        self.history.append((q.copy(), v.copy()))

    def measure(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measurement now (the oldest recorded state within the latency, or (q, v) before any), noisy."""
        if self.history:
            q, v = self.history[0]
        c, rng = self.config, self.rng
        q, v = q.copy(), v.copy()
        q[:3] += c.odom_position_noise * rng.standard_normal(3)
        if c.odom_attitude_noise > 0:
            rotation = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
            rotation = rotation @ pin.exp3(c.odom_attitude_noise * rng.standard_normal(3))
            q[3:7] = pin.Quaternion(rotation).coeffs()
        q[7:] += c.joint_position_noise * rng.standard_normal(self.n_arm)
        v[:3] += c.odom_velocity_noise * rng.standard_normal(3)
        v[3:6] += c.odom_angular_velocity_noise * rng.standard_normal(3)
        v[6:] += c.joint_velocity_noise * rng.standard_normal(self.n_arm)
        return q, v


def generators(config: DisturbanceConfig) -> tuple[np.random.Generator, np.random.Generator]:
    """Independent streams for the wind and the sensor from one seed (the same gusts whatever the noise)."""
    wind, sensor = np.random.SeedSequence(config.disturbance_seed).spawn(2)
    return np.random.default_rng(wind), np.random.default_rng(sensor)
