"""Braking a canceled reference to rest along its own path (the controller's stop, Sec. V's controller unchanged).

A reference y^d(t) (TaskReference) canceled at its time t_c is not replaced by a constant hold of the measured tip:
that steps the reference velocity from the plan's speed to zero, the task PD of eq. (7) then asks for K_D times
that speed as deceleration (20 x 0.5 m/s = 10 m/s^2 on pipe), more than the rotors give; the plant clips u, the
motion is no longer the feedback-linearized one and the vehicle swings (pipe, braking from 0.5 m/s beside the
valve: 0.34 s of saturated inputs, 2.1 rad/s of body rate, the body 19-25 mm from the valve 0.55 s after the stop).
Instead the same reference is slowed down in time, y(t) = y^d(tau(t)), with tau_dot = 1 - 3 s^2 + 2 s^3 falling
from 1 to 0 over the braking time T_b (s = t / T_b; tau_ddot zero at both ends): the reference stays C2 at the cancel
(position, velocity and acceleration are the plan's there, so no bump), the tip stays on the planned path, whose
closed-loop motion the planner checked against the scene, and it rests at y^d(t_c + T_b / 2).

T_b is set by the tip's peak deceleration: for a tip speed v along the path at t_c, the peak |tau_ddot| v = 1.5 v / T_b
equals `deceleration`; the tip then rests 0.75 v^2 / deceleration of path farther (0.06 m from 0.5 m/s).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.core.control.tasks import TaskReference

BRAKING_DECELERATION = 3.0
"""Peak tip deceleration of a braked reference [m/s^2]: short braking (the new obstacle is ahead on the path) against
saturated inputs. Pipe's robot braking from 0.5 m/s along its plan (T_b 0.25 s, 0.06 m of path), simulated from the
cancels of 8 replan-demo runs: 84-209 mm from every obstacle, inputs saturated 0-0.24 s (the hold row: 0.17-1.5 s);
at 2 m/s^2 (0.09 m of path) no saturation, but test_ros_monitor's replanned robot, stopped nearer its blocker,
passed within 6 mm of it."""
PEAK_RATE = 1.5
"""max |d/ds (1 - 3 s^2 + 2 s^3)| on [0, 1], at s = 1/2: the profile's peak deceleration factor."""


@dataclass(frozen=True)
class BrakingReference:
    """y(t) = reference(tau(t)) for t >= 0 the time since the cancel: tau(0) = start, tau_dot from 1 to 0 in
    `duration` (T_b), then y rests at reference(start + duration / 2)."""
    reference: TaskReference
    start: float            # t_c, reference time of the cancel [s]
    duration: float         # T_b [s], > 0

    @staticmethod
    def of(reference: TaskReference, start: float, tip: slice, min_duration: float,
           deceleration: float = BRAKING_DECELERATION) -> "BrakingReference":
        """Brake `reference` from its time `start`; `tip` the tip_position rows of its task; T_b is at least
        `min_duration` (a control period: a reference at rest there is held at once)."""
        _, yd, _ = reference.interpolate(start)
        speed = float(np.linalg.norm(yd[tip]))
        return BrakingReference(reference, float(start), max(PEAK_RATE * speed / deceleration, min_duration))

    @property
    def rest_time(self) -> float:
        """The reference time where it comes to rest: start + T_b / 2."""
        return self.start + 0.5 * self.duration

    def interpolate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y, y_dot, y_ddot) at time t since the cancel: y^d(tau), y^d' tau_dot, y^d'' tau_dot^2 + y^d' tau_ddot."""
        s = min(max(t / self.duration, 0.0), 1.0)
        rate = 1.0 - s * s * (3.0 - 2.0 * s)
        slowing = -6.0 * s * (1.0 - s) / self.duration
        tau = self.start + self.duration * s * (1.0 - s * s * (1.0 - 0.5 * s))
        y, yd, ydd = self.reference.interpolate(tau)
        return y, yd * rate, ydd * rate * rate + yd * slowing
