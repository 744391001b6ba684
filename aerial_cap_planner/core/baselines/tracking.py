"""The core's dynamic controller on a joint-space reference, for baselines whose kinematic layer is not the
core's task controller (NSB's behaviours, a configuration trajectory of the kinematic planner).

Gamma_DY is the feedback linearization of the core (paper Sec. V-A), with the nominal model and the robot's
dynamic gains: u = G^-1 (M v_dot* - c - g) computed as G^-1 rnea(q, v, v_dot*) (RobotModel.inverse_dynamics),
v_dot* = v_dot^d + K_D (v^d - v) + K_P (q^d (-) q) + K_I xi, xi_dot = q^d (-) q. The plant (`Plant`) saturates
u and may be off by a ModelError and carry a disturbance wrench; semi-implicit Euler at dt, like the core.

Validity, as the core's simulator: state bounds and input saturation (the required u outside its bounds)
every step; every `check_every` steps the tip tracking error |p_E(q) - p_E(q^d)| against the robot's
tracking bound, the tip's distance from the surface it must stay on against the same bound (reported as
`tracking_error`), the arm manipulability bound and collisions. Records every `check_every` steps as a
SimulationResult (tip_desired = p_E(q^d)).
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.control.controllers import ControllerState
from aerial_cap_planner.core.simulation.plant import Plant
from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationResult
from aerial_cap_planner.core.simulation.validity import Violation, saturation_violation
from aerial_cap_planner.core.baselines.execution import violation_at

Reference = Callable[[int, float], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""reference(k, t) -> (q^d, v^d, v_dot^d) at step k (time t); called once per step, in order."""


class DynamicTracker:
    """The core's dynamic controller (paper Sec. V-A) tracking a joint-space reference on the plant, with the
    validity checks of the core's simulator."""

    def __init__(self, scenario: Scenario, plant_error: ModelError = ModelError(), disturbance=(0.0,) * 6,
                 dt: float = 1e-3, check_every: int = 10):
        self.scenario = scenario
        self.nominal = scenario.robot
        self.plant_robot = self.nominal if plant_error.is_exact() else self.nominal.with_model_error(plant_error)
        self.plant = Plant(self.plant_robot, disturbance)
        self.checker = CollisionChecker(self.plant_robot, scenario.obstacles)
        self.dt, self.check_every = dt, check_every

    def run(self, q0: np.ndarray, v0: np.ndarray, reference: Reference, n_steps: int,
            stop: Callable[[float, np.ndarray], str | None] | None = None,
            stop_at_violation: bool = False) -> tuple[SimulationResult, str]:
        """Track the reference for n_steps (or until stop(t, tip) returns an outcome at a record)."""
        nominal, plant_robot = self.nominal, self.plant_robot
        model = nominal.model
        dy_data, ref_data, check_data = nominal.create_data(), nominal.create_data(), plant_robot.create_data()
        gains = nominal.gains
        kp, kd, ki = gains.dynamic_kp, gains.dynamic_kd, gains.dynamic_ki
        u_min, u_max = plant_robot.u_min, plant_robot.u_max
        limits = plant_robot.limits
        surface = self.scenario.tip_surface
        fid = nominal.ee_frame_id
        dt, every = self.dt, self.check_every
        q, v = q0.copy(), v0.copy()
        xi = np.zeros(nominal.nv)
        records = {k: [] for k in ("t", "q", "v", "v_dot", "u", "u_required", "tip", "tip_desired", "controller")}
        violation: Violation | None = None
        outcome = "end"
        k = 0
        q_d = q.copy()
        v_d = np.zeros(nominal.nv)
        for k in range(n_steps + 1):
            t = k * dt
            last = k == n_steps
            q_d, v_d, v_dot_d = reference(k, t)
            e_q = pin.difference(model, q, q_d)
            v_dot_star = v_dot_d + kd * (v_d - v) + kp * e_q + ki * xi
            u = nominal.inverse_dynamics(dy_data, q, v, v_dot_star)
            if violation is None:
                low, high = u < u_min - 1e-9, u > u_max + 1e-9
                if np.any(low | high):
                    excess = np.where(low, u_min - u, 0.0) + np.where(high, u - u_max, 0.0)
                    violation = saturation_violation(plant_robot, u, int(np.argmax(excess)), t)
            q_next, v_next, a, u_applied = self.plant.step(q, v, u, dt)
            if last or k % every == 0:
                pin.framesForwardKinematics(plant_robot.model, check_data, q)
                tip = check_data.oMf[fid].translation.copy()
                pin.framesForwardKinematics(model, ref_data, q_d)
                tip_ref = ref_data.oMf[fid].translation.copy()
                if violation is None:
                    violation = self._check(q, tip, tip_ref, t, check_data, surface, limits)
                for name, value in (("t", t), ("q", q), ("v", v), ("v_dot", a), ("u", u_applied),
                                    ("u_required", u), ("tip", tip), ("tip_desired", tip_ref),
                                    ("controller", np.concatenate([q_d, v_d, xi]))):
                    records[name].append(np.array(value, dtype=float, copy=True))
                found = stop(t, tip) if stop is not None else None
                if found is not None:
                    outcome = found
                    break
                if violation is not None and stop_at_violation:
                    outcome = "violation"
                    break
            if last:
                break
            bound = self.plant.bounds_violation(q_next, v_next, t + dt)
            if bound is not None and violation is None:
                violation = bound
            xi = xi + e_q * dt
            q, v = q_next, v_next
        arrays = {name: np.array(values) for name, values in records.items()}
        final = ClosedLoopState(float(arrays["t"][-1]), q.copy(), v.copy(),
                                ControllerState(np.concatenate([q_d, v_d, xi]), nominal.nq))
        motion = SimulationResult(t=arrays["t"], q=arrays["q"], v=arrays["v"], v_dot=arrays["v_dot"],
                                  u=arrays["u"], u_required=arrays["u_required"], tip=arrays["tip"],
                                  tip_desired=arrays["tip_desired"], task_error=arrays["tip_desired"] - arrays["tip"],
                                  controller=arrays["controller"], violation=violation, final=final, steps=k, dt=dt)
        return motion, outcome

    def _check(self, q, tip, tip_ref, t, data, surface, limits) -> Violation | None:
        error = float(np.linalg.norm(tip - tip_ref))
        if error > limits.tracking_error:
            return violation_at("tracking_error", t, f"tip error {error * 1000:.1f} mm > "
                                f"{limits.tracking_error * 1000:.1f} mm", error, limits.tracking_error)
        contact = abs(float(surface.signed_distance(tip)))
        if contact > limits.tracking_error:
            return violation_at("tracking_error", t, f"tip {contact * 1000:.1f} mm off the surface > "
                                f"{limits.tracking_error * 1000:.1f} mm", contact, limits.tracking_error)
        w = self.plant_robot.arm_manipulability(data, q)
        if w < limits.manipulability:
            return violation_at("manipulability", t, f"arm manipulability {w:.4f} < {limits.manipulability:.4f}",
                                w, limits.manipulability)
        pair = self.checker.first_collision(q)
        if pair is not None:
            return violation_at("collision", t, f"{pair[0]} touches {pair[1]}")
        return None
