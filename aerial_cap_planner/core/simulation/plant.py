"""The plant: the true dynamics (1) with saturated inputs and an optional disturbance wrench.

Rotor thrusts are saturated to [f_min, f_max] and joint torques to their limits, as real actuators do;
a constant world-frame wrench [f; tau] may act on the vehicle CoM. Integrators: semi-implicit (symplectic)
Euler on the Lie group, v+ = v + v_dot dt, q+ = q (+) v+ dt (the default, at 1 ms), or classical RK4 with
the input held over the step (for accuracy studies; `aerial-cap bench-sim --accuracy` compares them).

`Plant.step` / `acceleration` (the ROS simulator node, the reference loop of simulation.py) use Pinocchio;
`Plant.rigid` is the same model for the compiled loop (rigid_body.py, kernels.simulate_steps).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.simulation import compiled_loop as K
from aerial_cap_planner.core.model.rigid_body import ModelArrays, UnsupportedModel
from aerial_cap_planner.core.model.robot import RobotModel
from aerial_cap_planner.core.simulation.validity import Violation, bounds_violation, state_bounds

INTEGRATORS = ("euler", "rk4")


def compiled_model(robot: RobotModel) -> ModelArrays | None:
    """The robot's model for the compiled kernels (rigid_body.py), or None when it has a joint they do not
    implement."""
    try:
        return ModelArrays.from_pinocchio(robot.model, robot.ee_frame_id)
    except UnsupportedModel:
        return None


class Plant:
    """The true dynamics (1) with saturated inputs and a disturbance wrench, stepped by an integrator."""

    def __init__(self, robot: RobotModel, disturbance=(0.0,) * 6, integrator: str = "euler"):
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        self.robot = robot
        self.wrench = np.asarray(disturbance, dtype=float)
        if self.wrench.shape != (6,):
            raise ValueError("the disturbance wrench has 6 components [fx, fy, fz, tx, ty, tz]")
        self.integrator = integrator
        self.bounds = state_bounds(robot)
        self.data = robot.create_data()
        # the true model for the compiled closed loop (kernels.simulate_steps); None for a joint type
        # rigid_body.py does not implement
        self.rigid = compiled_model(robot)

    def acceleration(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """v_dot of eq. (1) for the input u, which the plant saturates; returns (v_dot, u applied)."""
        robot = self.robot
        u_applied, tau = K.plant_generalized_force(robot.G, u, robot.u_min, robot.u_max, q, self.wrench)
        return pin.aba(robot.model, self.data, q, v, tau), u_applied

    def step(self, q: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float):
        """One step with u held: (q+, v+, v_dot at the start, u applied)."""
        a, u_applied = self.acceleration(q, v, u)
        if self.integrator == "euler":
            q_next, v_next = K.semi_implicit_euler(q, v, a, dt)
        else:
            q_next, v_next = self.rk4(q, v, a, u, dt)
        return q_next, v_next, a, u_applied

    def rk4(self, q, v, a1, u, dt):
        """Classical RK4 with u held; a1 = v_dot at (q, v). Stage velocities are added in the tangent space at
        q, which keeps the method's order for small dt."""
        model = self.robot.model
        v2 = v + 0.5 * dt * a1
        a2 = self.acceleration(pin.integrate(model, q, 0.5 * dt * v), v2, u)[0]
        v3 = v + 0.5 * dt * a2
        a3 = self.acceleration(pin.integrate(model, q, 0.5 * dt * v2), v3, u)[0]
        v4 = v + dt * a3
        a4 = self.acceleration(pin.integrate(model, q, dt * v3), v4, u)[0]
        q_next = pin.integrate(model, q, dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4))
        return q_next, v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)

    def bounds_violation(self, q: np.ndarray, v: np.ndarray, t: float) -> Violation | None:
        """Joint limits, joint and vehicle velocity bounds at (q, v)."""
        code, index, value = K.check_state_bounds(q, v, self.bounds)
        return None if code == K.OK else bounds_violation(self.robot, code, index, value, t)
