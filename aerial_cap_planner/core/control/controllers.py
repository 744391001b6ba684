"""The controller u = Gamma(q, v, x_y^d) = Gamma_DY(q, v, Gamma_IK(q, v, x_y^d)) of eqs. (4)-(5), Sec. V.

Gamma_IK (Sec. V-B) is a second-order closed-loop inverse kinematics on its own reference state
(q^d, v^d): v_dot^d = J^#(y_ddot^r - J_dot v^d) plus prioritized null-space objectives, integrated to
v^d, q^d. Gamma_DY (Sec. V-A) is feedback linearization u = G^-1 (M v_dot* - c - g), with
v_dot* = v_dot^d + K_D (v^d - v) + K_P (q^d - q) (+ K_I of the integrated error, 0 in the paper).

Input bounds: G^-1(...) may ask for a rotor thrust below 0 (propellers only push) or above f_max, or a
joint torque beyond its limit. The controller never clips: `step` returns the required u and the index of
the most violated bound (`saturated`), the plant applies clip(u), and the closed-loop validity test
reports `input_saturation` at the first such instant, because from then on the motion is no longer the
one the feedback linearization promised.

The controller's model may differ from the plant's (`RobotModel.with_model_error`).
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.simulation import compiled_loop
from aerial_cap_planner.core.control.gains import ControllerGains
from aerial_cap_planner.core.simulation.plant import compiled_model
from aerial_cap_planner.core.model.robot import LWA, RobotModel
from aerial_cap_planner.core.control.tasks import COMPONENTS, Task

SATURATION_TOLERANCE = 1e-9
MAX_TASK_DIM = sum(component.dim for component in COMPONENTS.values())   # every component at most once


class ControllerState:
    """Internal state of Gamma, packed in one vector [q^d (nq), v^d (nv), xi (nv)]: the IK reference
    configuration and velocity, and the integral of the joint-space error of Gamma_DY."""

    __slots__ = ("vector", "nq")

    def __init__(self, vector: np.ndarray, nq: int):
        self.vector = vector
        self.nq = nq

    @staticmethod
    def at(q: np.ndarray, v: np.ndarray) -> "ControllerState":
        """Reference at the measured state, no stored integral."""
        return ControllerState(np.concatenate([q, v, np.zeros_like(v)]), q.shape[0])

    @property
    def q_d(self) -> np.ndarray:
        return self.vector[:self.nq]

    @property
    def v_d(self) -> np.ndarray:
        return self.vector[self.nq:2 * self.nq - 1]

    @property
    def xi(self) -> np.ndarray:
        return self.vector[2 * self.nq - 1:]

    def copy(self) -> "ControllerState":
        return ControllerState(self.vector.copy(), self.nq)


def control_parameters(gains: ControllerGains, yaw_nominal: float, robot: RobotModel,
                       nominal_posture: np.ndarray) -> np.ndarray:
    """The `params` vector of compiled_loop.control_step: gains, nominal posture, joint limits."""
    g = np.zeros(compiled_loop.N_GAINS)
    g[compiled_loop.G_DAMPING] = gains.damping
    g[compiled_loop.G_TASK_KP] = gains.task_kp
    g[compiled_loop.G_TASK_KD] = gains.task_kd
    g[compiled_loop.G_ATT_KP] = gains.attitude_kp
    g[compiled_loop.G_ATT_KD] = gains.attitude_kd
    g[compiled_loop.G_ATT_WEIGHT] = gains.attitude_weight
    g[compiled_loop.G_POST_KP] = gains.posture_kp
    g[compiled_loop.G_POST_KD] = gains.posture_kd
    g[compiled_loop.G_POST_WEIGHT] = gains.posture_weight
    g[compiled_loop.G_JL_GAIN] = gains.joint_limit_gain
    g[compiled_loop.G_JL_ACT] = gains.joint_limit_activation
    g[compiled_loop.G_VEL_DAMP] = gains.velocity_damping
    g[compiled_loop.G_DAMP_WEIGHT] = gains.damping_weight
    g[compiled_loop.G_YAW_NOMINAL] = yaw_nominal
    g[compiled_loop.G_YAW_COS], g[compiled_loop.G_YAW_SIN] = math.cos(yaw_nominal), math.sin(yaw_nominal)
    g[compiled_loop.G_DY_KP] = gains.dynamic_kp
    g[compiled_loop.G_DY_KD] = gains.dynamic_kd
    g[compiled_loop.G_DY_KI] = gains.dynamic_ki
    return np.concatenate([g, nominal_posture, robot.arm.lower, robot.arm.upper])


class TaskController:
    """Gamma_DY o Gamma_IK for a given task; `robot` is the controller's (possibly wrong) model.

    The reference is passed as one packed row [y^d, y_dot^d, y_ddot^d] (TaskReference.packed()).
    """

    def __init__(self, robot: RobotModel, task: Task, gains: ControllerGains | None = None,
                 yaw_nominal: float = 0.0, nominal_posture: np.ndarray | None = None):
        self.robot = robot
        self.gains = gains or robot.gains
        self.yaw_nominal = yaw_nominal
        self.nominal_posture = robot.nominal_posture if nominal_posture is None else np.asarray(nominal_posture)
        self._ik_data = robot.create_data()
        self._dy_data = robot.create_data()
        # the controller's model for the compiled closed loop (compiled_loop.simulate_steps); None for a joint type
        # rigid_body.py does not implement (then the simulator runs its Pinocchio reference loop)
        self.rigid = compiled_model(robot)
        self._zero = np.zeros(robot.nv)
        self._state = ControllerState.at(robot.configuration([0.0, 0.0, 0.0]), np.zeros(robot.nv))
        self._q_d = self._state.q_d
        self._v_d = self._state.v_d
        self.task_error = np.zeros(0)
        self.set_task(task)

    # ------------------------------------------------------------------ configuration
    def set_task(self, task: Task) -> None:
        """Swap the top-priority task (flexible task, Sec. IV); the reference layout changes with it."""
        self.task = task
        self._codes = task.codes
        self._params = control_parameters(self.gains, self.yaw_nominal, self.robot, self.nominal_posture)
        self.task_error = np.zeros(task.dim)

    @property
    def codes(self) -> np.ndarray:
        """The task's component codes, the layout compiled_loop.main_task_rows evaluates."""
        return self._codes

    @property
    def params(self) -> np.ndarray:
        """The `params` vector of compiled_loop.control_step (see control_parameters)."""
        return self._params

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> ControllerState:
        return self._state

    @state.setter
    def state(self, state: ControllerState) -> None:
        self._state.vector[:] = state.vector

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start the IK reference at the measured state (no initial error, no stored integral)."""
        self.state = ControllerState.at(q, v)

    # ------------------------------------------------------------------ control
    def reference_kinematics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At (q^d, v^d): the tip Jacobian J_E (6 x nv), drift J_E_dot v^d (eq. 6) and pose (4 x 4)."""
        model, data, fid = self.robot.model, self._ik_data, self.robot.ee_frame_id
        J6 = pin.computeFrameJacobian(model, data, self._q_d, fid, LWA)
        pin.forwardKinematics(model, data, self._q_d, self._v_d, self._zero)
        drift6 = pin.getFrameClassicalAcceleration(model, data, fid, LWA).vector
        return J6, drift6, pin.updateFramePlacement(model, data, fid).homogeneous

    def generalized_force(self, q: np.ndarray, v: np.ndarray, reference: np.ndarray, dt: float) -> np.ndarray:
        """tau = M v_dot* - c - g = G u for the packed reference x_y^d(t) at state (q, v) (Sec. V).

        The IK reference advances to t + dt; `task_error` holds y^d - f_y(q^d).
        """
        J6, drift6, H = self.reference_kinematics()
        e_q = pin.difference(self.robot.model, q, self._q_d)
        v_dot_star = compiled_loop.control_step(self._codes, self.task.rows, J6, drift6, H, self._state.vector,
                                                e_q, v, reference, self._params, dt, self.task_error)
        return pin.rnea(self.robot.model, self._dy_data, q, v, v_dot_star)

    def compiled_record(self, dt: float = 1e-3) -> np.ndarray:
        """A record of the compiled loop (compiled_loop.loop_dtype) holding this controller: its model, a workspace,
        its parameters and task, and its state (q^d, v^d, xi), for compiled_loop.settle_steps."""
        robot, task = self.robot, self.task
        codes = task.codes
        if task.dim > MAX_TASK_DIM or codes.shape[0] > compiled_loop.MAX_CODES or task.rows > robot.nv:
            raise ValueError(f"task {task.names} too large for the compiled loop")
        L = np.zeros(1, dtype=compiled_loop.loop_dtype(robot.nq, robot.nv, robot.nu, self.rigid.njoints,
                                                       self._params.shape[0], MAX_TASK_DIM))
        nq, nv = robot.nq, robot.nv
        for name, value in (("controller_ints", self.rigid.ints), ("controller_reals", self.rigid.reals),
                            ("controller_work", self.rigid.workspace()),
                            ("params", self._params), ("n_codes", codes.shape[0]), ("rows", task.rows),
                            ("m", task.dim), ("dt", dt), ("q_d", self._state.vector[:nq]),
                            ("v_d", self._state.vector[nq:nq + nv]), ("xi", self._state.vector[nq + nv:])):
            L[name][0] = value
        L["codes"][0, :codes.shape[0]] = codes
        return L

    def step(self, q: np.ndarray, v: np.ndarray, reference: np.ndarray, dt: float) -> tuple[np.ndarray, int]:
        """One control period: u(t) = G^-1 tau and the index of its most violated bound (-1: feasible)."""
        robot = self.robot
        tau = self.generalized_force(q, v, reference, dt)
        return compiled_loop.allocate(robot.G_inv, tau, robot.u_min, robot.u_max, SATURATION_TOLERANCE)

    def measure_task(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """f_y(q) of the current task with the controller's kinematics."""
        pin.forwardKinematics(self.robot.model, data, q)
        H = pin.updateFramePlacement(self.robot.model, data, self.robot.ee_frame_id).homogeneous
        return compiled_loop.main_task_values(self._codes, self.task.dim, H[:3, 3].copy(), H[:3, :3].copy(), q)


def settle(controller: TaskController, y: np.ndarray, q_guess: np.ndarray, dt: float = 1e-3,
           max_time: float = 20.0, speed_tolerance: float = 1e-8, error_tolerance: float = 1e-5) -> np.ndarray:
    """The configuration at which the closed loop rests for the constant task value y.

    Runs Gamma_IK alone (the reference dynamics of eq. (7) with its null-space objectives, i.e. the closed
    loop with a perfect inner loop) from q_guess until (q^d, v^d) is at rest (checked every 50 steps); starting
    a simulation there means no transient of the secondary objectives. The remaining task error is the damped
    inverse's O(lambda^2) leak of the secondary objectives (about 1e-7 m here). Compiled (compiled_loop.settle_steps
    in the closed loop's record, the tip kinematics from rigid_body.py). Raises RuntimeError when it does not
    settle within max_time.
    """
    controller.reset(q_guess, np.zeros(controller.robot.nv))
    reference = np.concatenate([y, np.zeros_like(y), np.zeros_like(y)])
    state = controller.state
    n_max = int(round(max_time / dt))
    if controller.rigid is not None:
        L = controller.compiled_record(dt)
        steps = compiled_loop.settle_steps(L, reference, n_max, 50, speed_tolerance, error_tolerance)
        nq, nv = controller.robot.nq, controller.robot.nv
        state.vector[:nq], state.vector[nq:nq + nv], state.vector[nq + nv:] = L["q_d"][0], L["v_d"][0], L["xi"][0]
        controller.task_error[:] = L["task_error"][0, :controller.task.dim]
    else:
        steps, zero = -1, np.zeros(controller.robot.nv)
        for k in range(n_max):
            compiled_loop.control_step(controller.codes, controller.task.rows, *controller.reference_kinematics(),
                                       state.vector, zero, state.v_d.copy(), reference, controller.params, dt,
                                       controller.task_error)
            if k % 50 == 0 and (np.abs(state.v_d).max() < speed_tolerance
                                and np.abs(controller.task_error).max() < error_tolerance):
                steps = k + 1
                break
    if steps < 0:
        raise RuntimeError(f"the inverse kinematics did not settle within {max_time} s "
                           f"(task error {np.abs(controller.task_error).max():.2e})")
    return state.q_d.copy()
