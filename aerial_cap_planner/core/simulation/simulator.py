"""Closed-loop simulation: the steering engine of the planner (Sec. VI-A, steps 2 and 3).

The controller (its own model) runs at its rate (robot YAML `controller.rate`, a whole number of plant
steps) with a zero-order hold on u over the plant's fixed steps (1 ms by default); the plant (plant.py)
integrates the true dynamics with saturated inputs. With an exact model, the default integrator and the
controller at the plant's step the plant reproduces the IK reference q^d to rounding error, because both are
integrated by the same semi-implicit Euler rule.

Validity (step 3, validity.py): state bounds and input saturation are checked every step; tip tracking error,
arm manipulability and collisions every `check_every` steps (10 ms by default), which is also the period of
the recorded time series. The first violated constraint is reported with its time.

Two implementations of the same loop. With the semi-implicit Euler integrator, `run` calls the compiled
`kernels.simulate_steps` once per check period: controller, plant, state bounds, saturation, tracking and
manipulability checks and the records all run there (rigid_body.py replaces Pinocchio), and Python only
does the coal collision check and the bookkeeping. `_run_reference` is the step-by-step Python loop on
Pinocchio; RK4 (for accuracy studies) uses it, and test/test_fast_rollout.py checks that both agree.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.simulation import compiled_loop as K
from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.control.controllers import (
    MAX_TASK_DIM,
    SATURATION_TOLERANCE,
    ControllerState,
    TaskController,
)
from aerial_cap_planner.core.simulation.plant import INTEGRATORS, Plant
from aerial_cap_planner.core.model.rigid_body import same_kinematics
from aerial_cap_planner.core.model.robot import LWA, RobotModel
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.simulation.validity import Violation, bounds_violation, saturation_violation


@dataclass(frozen=True)
class SimulationConfig:
    """Time step, checks and integrator of a closed-loop simulation."""

    dt: float = 1e-3
    check_every: int = 10                 # steps between checks of collision/tracking/manipulability and records
    stop_at_violation: bool = True
    check_collisions: bool = True
    integrator: str = "euler"             # "euler" | "rk4"
    disturbance: tuple[float, ...] = (0.0,) * 6   # world-frame wrench [f; tau] on the vehicle CoM


@dataclass
class ClosedLoopState:
    """A robot state x = (q, v) with the controller's internal state: what a planner vertex stores."""
    t: float
    q: np.ndarray
    v: np.ndarray
    controller: ControllerState

    def copy(self) -> "ClosedLoopState":
        return ClosedLoopState(self.t, self.q.copy(), self.v.copy(), self.controller.copy())

    @staticmethod
    def at_rest(q: np.ndarray, t: float = 0.0) -> "ClosedLoopState":
        v = np.zeros(q.shape[0] - 1)
        return ClosedLoopState(t, q.copy(), v, ControllerState.at(q, v))


@dataclass
class SimulationResult:
    """Time series sampled every `check_every` steps (and at the end) plus the validity verdict."""
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    v_dot: np.ndarray
    u: np.ndarray              # inputs applied by the plant (after saturation)
    u_required: np.ndarray     # inputs the controller asked for
    tip: np.ndarray            # executed tip position p_E(q)
    tip_desired: np.ndarray    # p_E^d from the reference
    task_error: np.ndarray     # y^d - f_y(q) of the whole task (executed, with the plant's kinematics)
    controller: np.ndarray     # the controller's state vector (ControllerState.vector) at each record
    violation: Violation | None
    final: ClosedLoopState
    steps: int
    dt: float = 1e-3
    timing: dict = field(default_factory=dict)   # "collision": seconds spent in collision checks

    @property
    def valid(self) -> bool:
        return self.violation is None

    def state_at(self, k: int) -> ClosedLoopState:
        """The closed-loop state of record k (a place a planner can continue from)."""
        return ClosedLoopState(float(self.t[k]), self.q[k].copy(), self.v[k].copy(),
                               ControllerState(self.controller[k].copy(), self.q.shape[1]))

    def truncated(self, k: int) -> "SimulationResult":
        """The motion up to and including record k, valid by construction if k precedes the violation."""
        fields = {name: getattr(self, name)[:k + 1] for name in
                  ("t", "q", "v", "v_dot", "u", "u_required", "tip", "tip_desired", "task_error", "controller")}
        return SimulationResult(**fields, violation=None, final=self.state_at(k),
                                steps=int(round((self.t[k] - self.t[0]) / self.dt)), dt=self.dt,
                                timing=dict(self.timing))

    @property
    def tip_error(self) -> np.ndarray:
        return np.linalg.norm(self.tip - self.tip_desired, axis=1)

    @property
    def max_tip_error(self) -> float:
        return float(self.tip_error.max()) if self.tip.shape[0] else 0.0


class ClosedLoopSimulator:
    """Simulates Gamma (controller, its own model) on the plant (true model) along a task reference."""

    def __init__(self, plant: RobotModel, controller: TaskController, checker: CollisionChecker | None = None,
                 config: SimulationConfig = SimulationConfig()):
        if config.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {config.integrator!r}")
        if not controller.task.has("tip_position"):
            raise ValueError("the controller's task must contain tip_position")
        self.plant = Plant(plant, config.disturbance, config.integrator)
        self.controller = controller
        self.checker = checker if config.check_collisions else None
        self.config = config
        self.control_every = control_steps(controller.gains.rate, config.dt, config.check_every)
        self._check_data = plant.create_data()
        self._collision_time = 0.0
        # The record of the compiled loop (kernels.loop_dtype) with the models' workspaces (rigid_body.py); None
        # (the Pinocchio reference loop) for RK4 or a model the compiled kernels do not implement.
        self._loop = None
        robot, ca, pa = self.plant.robot, controller.rigid, self.plant.rigid
        if (config.integrator == "euler" and ca is not None and pa is not None and ca.njoints == pa.njoints
                and (ca.nq, ca.nv) == (pa.nq, pa.nv)):
            self._loop = np.zeros(1, dtype=K.loop_dtype(robot.nq, robot.nv, robot.nu, pa.njoints,
                                                        controller._params.shape[0], MAX_TASK_DIM))
            self._loop["cw"][0] = ca.workspace()
            self._loop["pw"][0] = pa.workspace()

    @property
    def control_period(self) -> float:
        """The controller's period [s]: a whole number of plant steps; motions start on its grid."""
        return self.control_every * self.config.dt

    # ------------------------------------------------------------------ checks
    def _check(self, q, tip_desired, t):
        """Collision, tip tracking and manipulability at q; returns (tip, violation or None)."""
        plant, data = self.plant.robot, self._check_data
        J6 = pin.computeFrameJacobian(plant.model, data, q, plant.ee_frame_id, LWA)
        H = pin.updateFramePlacement(plant.model, data, plant.ee_frame_id).homogeneous
        tip = H[:3, 3]
        limits = plant.limits
        error = math.dist(tip, tip_desired)
        if error > limits.tracking_error:
            return tip, H, _tracking_violation(plant, error, t)
        w = K.arm_manipulability(J6, plant.arm_rank)
        if w < limits.manipulability:
            return tip, H, _manipulability_violation(plant, w, t)
        if self.checker is not None:
            began = time.perf_counter()
            pair = self.checker.first_collision(q)
            self._collision_time += time.perf_counter() - began
            if pair is not None:
                return tip, H, Violation("collision", t, 0.0, 0.0, f"{pair[0]} touches {pair[1]}")
        return tip, H, None

    # ------------------------------------------------------------------ main loop
    def run(self, start: ClosedLoopState, reference: TaskReference) -> SimulationResult:
        """Track `reference` (sampled every dt from start.t) from `start`; returns the motion up to the last
        sample's time, or up to the first violation when `stop_at_violation`."""
        if self._loop is not None:
            return self._run_compiled(start, reference)
        return self._run_reference(start, reference)

    def _run_compiled(self, start: ClosedLoopState, reference: TaskReference) -> SimulationResult:
        """`run` with kernels.simulate_steps: one compiled call per check period, collisions in Python."""
        cfg = self.config
        dt = cfg.dt
        ctrl = self.controller
        plant = self.plant.robot
        self._collision_time = 0.0
        Y, Yd, Ydd = (np.ascontiguousarray(a, dtype=float) for a in (reference.y, reference.yd, reference.ydd))
        n_steps = Y.shape[0] - 1
        nq, nv, nu = plant.nq, plant.nv, plant.nu
        m, rows = ctrl.task.dim, ctrl.task.rows
        codes = ctrl.task.codes
        # the compiled loop does not check its indices: the sizes must fit its record
        if Y.shape[1] != m:
            raise ValueError(f"the reference has {Y.shape[1]} components, the task {ctrl.task.names} {m}")
        if m > MAX_TASK_DIM or codes.shape[0] > K.MAX_CODES or rows > nv:
            raise ValueError(f"task {ctrl.task.names} too large for the compiled loop")
        columns = K.record_layout(nq, nv, nu, m)
        rec = np.empty((n_steps // cfg.check_every + 2, columns["controller"].stop))
        L = self._loop
        ca, pa = ctrl.rigid, self.plant.rigid
        limits = plant.limits
        values = {
            "ci": ca.ints, "cr": ca.reals, "pi": pa.ints, "pr": pa.reals,
            "G_inv": ctrl.robot.G_inv, "G": plant.G, "u_min": plant.u_min, "u_max": plant.u_max,
            "wrench": self.plant.wrench, "bounds": self.plant.bounds, "params": ctrl._params,
            "n_codes": codes.shape[0], "rows": rows, "m": m, "tip": ctrl.task.slice("tip_position").start,
            "every": cfg.check_every, "n_steps": n_steps, "stop": cfg.stop_at_violation,
            "collisions": self.checker is not None, "rank": plant.arm_rank, "shared": same_kinematics(ca, pa),
            "control_every": self.control_every, "dt": dt, "t0": start.t, "tol": SATURATION_TOLERANCE,
            "tracking": limits.tracking_error,
            "manipulability": limits.manipulability,
            "k": 0, "n_rec": 0, "pending": 0, "checks": 0, "kind": K.V_NONE, "code": 0, "index": -1, "step": 0,
            "value": 0.0, "time": 0.0, "verdict_u": 0.0,
            "q": start.q, "v": start.v, "q_d": start.controller.q_d, "v_d": start.controller.v_d,
            "xi": start.controller.xi, "a": 0.0, "u": 0.0, "u_applied": 0.0, "task_error": 0.0,
        }
        for name, value in values.items():
            L[name][0] = value
        L["codes"][0, :codes.shape[0]] = codes
        # The loop of the chunks: one compiled call per check period, the coal collision check here.
        simulate, q_check = K.simulate_steps, L["q_check"][0]
        first_collision = self.checker.first_collision if self.checker is not None else None
        clock, collision_time, collided = time.perf_counter, 0.0, None
        done, last_check = K.EVENT_DONE, K.EVENT_LAST_COLLISION_CHECK
        while True:
            event = simulate(L, Y, Yd, Ydd, rec)
            if event == done:
                break
            began = clock()
            collided = first_collision(q_check)
            collision_time += clock() - began
            if collided is not None:
                L["kind"][0] = K.V_COLLISION
                L["step"][0] = L["k"][0]
                L["time"][0] = rec[L["n_rec"][0] - 1, 0]
                if cfg.stop_at_violation:
                    break
            if event == last_check:
                break
        self._collision_time = collision_time
        x = L[0]
        k, n_rec, kind = int(x["k"]), int(x["n_rec"]), int(x["kind"])
        value, when, index = float(x["value"]), float(x["time"]), int(x["index"])
        violation: Violation | None = None
        if kind == K.V_SATURATION:
            violation = saturation_violation(plant, x["verdict_u"].copy(), index, when)
        elif kind == K.V_STATE_BOUND:
            violation = bounds_violation(plant, int(x["code"]), index, value, when)
        elif kind == K.V_TRACKING:
            violation = _tracking_violation(plant, value, when)
        elif kind == K.V_MANIPULABILITY:
            violation = _manipulability_violation(plant, value, when)
        elif kind == K.V_COLLISION:
            violation = Violation("collision", when, 0.0, 0.0, f"{collided[0]} touches {collided[1]}")
        ctrl.state = ControllerState(np.concatenate([x["q_d"], x["v_d"], x["xi"]]), nq)
        ctrl.task_error[:] = x["task_error"][:m]
        series = {name: np.ascontiguousarray(rec[:n_rec, cols]) for name, cols in columns.items()}
        series["t"] = series["t"][:, 0].copy()
        _wrap_angular(ctrl, series["task_error"])
        final = ClosedLoopState(start.t + k * dt, x["q"].copy(), x["v"].copy(), ctrl.state.copy())
        return SimulationResult(**series, violation=violation, final=final, steps=k, dt=dt,
                                timing={"collision": self._collision_time})

    def _run_reference(self, start: ClosedLoopState, reference: TaskReference) -> SimulationResult:
        """`run` step by step in Python with Pinocchio (and the plant's RK4 when configured)."""
        cfg = self.config
        dt = cfg.dt
        ctrl = self.controller
        plant = self.plant.robot
        ctrl.state = start.controller.copy()
        q, v = start.q.copy(), start.v.copy()
        self._collision_time = 0.0
        Y = reference.y
        packed = reference.packed()
        tip_slice = ctrl.task.slice("tip_position")
        n_steps = Y.shape[0] - 1
        every = cfg.check_every
        n_records = n_steps // every + 2
        rec_t = np.zeros(n_records)
        rec_q = np.zeros((n_records, plant.nq))
        rec_v = np.zeros((n_records, plant.nv))
        rec_a = np.zeros((n_records, plant.nv))
        rec_u = np.zeros((n_records, plant.nu))
        rec_ur = np.zeros((n_records, plant.nu))
        rec_tip = np.zeros((n_records, 3))
        rec_tipd = np.zeros((n_records, 3))
        rec_err = np.zeros((n_records, ctrl.task.dim))
        rec_ctrl = np.zeros((n_records, ctrl.state.vector.shape[0]))
        n_rec = 0
        violation: Violation | None = None
        bounds = self.plant.bounds
        codes, m = ctrl._codes, ctrl._m
        model, data, wrench = plant.model, self.plant.data, self.plant.wrench
        G_inv, G, u_min, u_max = ctrl.robot.G_inv, plant.G, plant.u_min, plant.u_max
        tol = SATURATION_TOLERANCE
        euler = cfg.integrator == "euler"
        t0 = start.t
        a = np.zeros(plant.nv)
        u = u_applied = np.zeros(plant.nu)
        control_every = self.control_every
        k = 0
        for k in range(n_steps + 1):
            t = t0 + k * dt
            last = k == n_steps
            record = last or k % every == 0
            if record:
                rec_ctrl[n_rec] = ctrl.state.vector   # before the step: the state at time t
            if not last:
                if k % control_every == 0:            # the controller's period; u held in between
                    tau = ctrl.generalized_force(q, v, packed[k], dt * control_every)
                    u, worst, u_applied, tau_plant = K.actuate(G_inv, tau, G, u_min, u_max, q, wrench, tol)
                    if worst >= 0 and violation is None:
                        violation = saturation_violation(plant, u, worst, t)
                else:
                    u_applied, tau_plant = K.plant_generalized_force(G, u, u_min, u_max, q, wrench)
                a = pin.aba(model, data, q, v, tau_plant)
            if record:
                tip, H, found = self._check(q, Y[k, tip_slice], t)
                if found is not None and violation is None:
                    violation = found
                rec_t[n_rec] = t
                rec_q[n_rec] = q
                rec_v[n_rec] = v
                rec_a[n_rec] = a
                rec_u[n_rec] = u_applied
                rec_ur[n_rec] = u
                rec_tip[n_rec] = tip
                rec_tipd[n_rec] = Y[k, tip_slice]
                rec_err[n_rec] = Y[k] - K.main_task_values(codes, m, tip, H[:3, :3].copy(), q)
                n_rec += 1
            if last or (violation is not None and cfg.stop_at_violation):
                break
            if euler:
                q, v, code, index, value = K.advance_and_check(q, v, a, dt, bounds)
            else:
                q, v = self.plant.rk4(q, v, a, u, dt)
                code, index, value = K.check_state_bounds(q, v, bounds)
            if code != K.OK and violation is None:
                violation = bounds_violation(plant, code, index, value, t + dt)
        err = rec_err[:n_rec]
        _wrap_angular(ctrl, err)
        final = ClosedLoopState(t0 + k * dt, q, v, ctrl.state.copy())
        return SimulationResult(
            t=rec_t[:n_rec], q=rec_q[:n_rec], v=rec_v[:n_rec], v_dot=rec_a[:n_rec], u=rec_u[:n_rec],
            u_required=rec_ur[:n_rec], tip=rec_tip[:n_rec], tip_desired=rec_tipd[:n_rec], task_error=err,
            controller=rec_ctrl[:n_rec],
            violation=violation, final=final, steps=k, dt=dt, timing={"collision": self._collision_time},
        )


def control_steps(rate: float, dt: float, check_every: int) -> int:
    """Plant steps per control period of a controller at `rate` [Hz] (robot YAML `controller.rate`): a whole
    number that divides `check_every`, so that every record, and so every planner vertex, is on the
    controller's grid (a motion continued from it computes u at its first step, as the executing node does)."""
    n = int(round(1.0 / (rate * dt)))
    if n < 1 or abs(n * rate * dt - 1.0) > 1e-9 or check_every % n:
        raise ValueError(f"controller rate {rate:g} Hz: its period must be a whole number of plant steps "
                         f"({dt * 1000:g} ms) dividing the check period ({check_every} steps)")
    return n


def _wrap_angular(ctrl: TaskController, err: np.ndarray) -> None:
    """Wrap the angular task error columns to (-pi, pi] in place."""
    for component in ctrl.task.components:
        if component.angular:
            col = ctrl.task.slice(component.name)
            err[:, col] = (err[:, col] + np.pi) % (2 * np.pi) - np.pi


def _tracking_violation(plant: RobotModel, error: float, t: float) -> Violation:
    limit = plant.limits.tracking_error
    return Violation("tracking_error", t, error, limit, f"tip error {error * 1000:.1f} mm > {limit * 1000:.1f} mm")


def _manipulability_violation(plant: RobotModel, w: float, t: float) -> Violation:
    limit = plant.limits.manipulability
    return Violation("manipulability", t, w, limit, f"arm manipulability {w:.4f} < {limit:.4f}")
