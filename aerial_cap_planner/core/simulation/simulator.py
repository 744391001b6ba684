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
`compiled_loop.simulate_steps` once per check period: controller, plant, state bounds, saturation, tracking and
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

from aerial_cap_planner.core.simulation import compiled_loop
from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.control.controllers import (
    MAX_TASK_DIM,
    SATURATION_TOLERANCE,
    ControllerState,
    TaskController,
)
from aerial_cap_planner.core.parameters import check_fields, one_of, param
from aerial_cap_planner.core.simulation.plant import INTEGRATORS, Plant
from aerial_cap_planner.core.model.rigid_body import same_kinematics
from aerial_cap_planner.core.model.robot import LWA, RobotModel
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.simulation.validity import (
    Violation,
    bounds_violation,
    contact_violation,
    saturation_violation,
)


@dataclass(frozen=True)
class SimulationConfig:
    """Step, check period, integrator and disturbance of a closed-loop simulation (paper Sec. VI-A steps 2-3)."""
    dt: float = 1e-3
    check_every: int = 10                 # steps between checks of collision/tracking/manipulability and records
    stop_at_violation: bool = True
    check_collisions: bool = True
    integrator: str = field(default="euler", metadata=param(
        help="plant integrator (euler: semi-implicit)", check=one_of(*INTEGRATORS)))
    disturbance: tuple[float, ...] = field(default=(0.0,) * 6, metadata=param(
        unit="N, N m", help="constant world-frame wrench [f; tau] on the vehicle CoM"))

    def __post_init__(self):
        check_fields(self)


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
    """Simulates Gamma (controller, its own model) on the plant (true model) along a task reference: the
    steering step of Sec. VI-A (steps 2 and 3), with the validity checks of `validity.py`.

    `plant_model` is the true `RobotModel` (possibly off the controller's by a model error); `plant` is the
    `Plant` that integrates it.
    """

    def __init__(self, plant_model: RobotModel, controller: TaskController,
                 checker: CollisionChecker | None = None, config: SimulationConfig = SimulationConfig()):
        if config.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {config.integrator!r}")
        if not controller.task.has("tip_position"):
            raise ValueError("the controller's task must contain tip_position")
        self.plant = Plant(plant_model, config.disturbance, config.integrator)
        self.controller = controller
        self.checker = checker if config.check_collisions else None
        self.config = config
        self.control_every = control_steps(controller.gains.rate, config.dt, config.check_every)
        self._check_data = plant_model.create_data()
        self._collision_time = 0.0
        self._loop = self._compiled_record()

    def _compiled_record(self) -> np.ndarray | None:
        """The record of the compiled loop (compiled_loop.loop_dtype) with the models' workspaces
        (rigid_body.py); None (the Pinocchio reference loop) for RK4 or a model the compiled kernels do not
        implement."""
        controller_arrays, plant_arrays = self.controller.rigid, self.plant.rigid
        if (self.config.integrator != "euler" or controller_arrays is None or plant_arrays is None
                or controller_arrays.njoints != plant_arrays.njoints
                or (controller_arrays.nq, controller_arrays.nv) != (plant_arrays.nq, plant_arrays.nv)):
            return None
        robot = self.plant.robot
        record = np.zeros(1, dtype=compiled_loop.loop_dtype(robot.nq, robot.nv, robot.nu, plant_arrays.njoints,
                                                            self.controller.params.shape[0], MAX_TASK_DIM))
        record["controller_work"][0] = controller_arrays.workspace()
        record["plant_work"][0] = plant_arrays.workspace()
        return record

    @property
    def control_period(self) -> float:
        """The controller's period [s]: a whole number of plant steps; motions start on its grid."""
        return self.control_every * self.config.dt

    # ------------------------------------------------------------------ checks
    def _check(self, q, tip_desired, t):
        """Collision, tip tracking and manipulability at q; returns (tip, violation or None)."""
        plant_model, data = self.plant.robot, self._check_data
        J6 = pin.computeFrameJacobian(plant_model.model, data, q, plant_model.ee_frame_id, LWA)
        H = pin.updateFramePlacement(plant_model.model, data, plant_model.ee_frame_id).homogeneous
        tip = H[:3, 3]
        limits = plant_model.limits
        error = math.dist(tip, tip_desired)
        if error > limits.tracking_error:
            return tip, H, _tracking_violation(plant_model, error, t)
        w = compiled_loop.arm_manipulability(J6, plant_model.arm_rank)
        if w < limits.manipulability:
            return tip, H, _manipulability_violation(plant_model, w, t)
        if self.checker is not None:
            began = time.perf_counter()
            contact = self.checker.check(q)
            self._collision_time += time.perf_counter() - began
            if contact is not None:
                return tip, H, contact_violation(contact, t)
        return tip, H, None

    # ------------------------------------------------------------------ main loop
    def run(self, start: ClosedLoopState, reference: TaskReference) -> SimulationResult:
        """Track `reference` (sampled every dt from start.t) from `start`; returns the motion up to the last
        sample's time, or up to the first violation when `stop_at_violation`."""
        if self._loop is not None:
            return self._run_compiled(start, reference)
        return self._run_reference(start, reference)

    def _run_compiled(self, start: ClosedLoopState, reference: TaskReference) -> SimulationResult:
        """`run` with compiled_loop.simulate_steps: one compiled call per check period, collisions in Python."""
        ctrl, plant_model = self.controller, self.plant.robot
        self._collision_time = 0.0
        Y, Yd, Ydd = (np.ascontiguousarray(a, dtype=float) for a in (reference.y, reference.yd, reference.ydd))
        m, codes = ctrl.task.dim, ctrl.codes
        # the compiled loop does not check its indices: the sizes must fit its record
        if Y.shape[1] != m:
            raise ValueError(f"the reference has {Y.shape[1]} components, the task {ctrl.task.names} {m}")
        if m > MAX_TASK_DIM or codes.shape[0] > compiled_loop.MAX_CODES or ctrl.task.rows > plant_model.nv:
            raise ValueError(f"task {ctrl.task.names} too large for the compiled loop")
        n_steps = Y.shape[0] - 1
        columns = compiled_loop.record_layout(plant_model.nq, plant_model.nv, plant_model.nu, m)
        rec = np.empty((n_steps // self.config.check_every + 2, columns["controller"].stop))
        self._load_record(start, n_steps)
        collided = self._run_chunks(Y, Yd, Ydd, rec)
        return self._compiled_result(start, rec, columns, collided)

    def _load_record(self, start: ClosedLoopState, n_steps: int) -> None:
        """The run's constants (models, gains, bounds, task) and the start state into the compiled record."""
        cfg, ctrl, plant_model = self.config, self.controller, self.plant.robot
        controller_arrays, plant_arrays = ctrl.rigid, self.plant.rigid
        limits = plant_model.limits
        codes = ctrl.codes
        values = {
            "controller_ints": controller_arrays.ints, "controller_reals": controller_arrays.reals,
            "plant_ints": plant_arrays.ints, "plant_reals": plant_arrays.reals,
            "G_inv": ctrl.robot.G_inv, "G": plant_model.G, "u_min": plant_model.u_min, "u_max": plant_model.u_max,
            "wrench": self.plant.wrench, "bounds": self.plant.bounds, "params": ctrl.params,
            "n_codes": codes.shape[0], "rows": ctrl.task.rows, "m": ctrl.task.dim,
            "tip": ctrl.task.slice("tip_position").start,
            "every": cfg.check_every, "n_steps": n_steps, "stop": cfg.stop_at_violation,
            "collisions": self.checker is not None, "rank": plant_model.arm_rank,
            "shared": same_kinematics(controller_arrays, plant_arrays),
            "control_every": self.control_every, "dt": cfg.dt, "t0": start.t, "tol": SATURATION_TOLERANCE,
            "tracking": limits.tracking_error,
            "manipulability": limits.manipulability,
            "k": 0, "n_rec": 0, "pending": 0, "checks": 0, "kind": compiled_loop.V_NONE, "code": 0, "index": -1,
            "step": 0, "value": 0.0, "time": 0.0, "verdict_u": 0.0,
            "q": start.q, "v": start.v, "q_d": start.controller.q_d, "v_d": start.controller.v_d,
            "xi": start.controller.xi, "a": 0.0, "u": 0.0, "u_applied": 0.0, "task_error": 0.0,
        }
        record = self._loop
        for name, value in values.items():
            record[name][0] = value
        record["codes"][0, :codes.shape[0]] = codes

    def _run_chunks(self, Y, Yd, Ydd, rec) -> tuple[str, str] | None:
        """One compiled call per check period, the coal collision check here; returns the colliding pair."""
        L, stop_at_violation = self._loop, self.config.stop_at_violation
        simulate, q_check = compiled_loop.simulate_steps, L["q_check"][0]
        check = self.checker.check if self.checker is not None else None
        clock, collision_time, collided = time.perf_counter, 0.0, None
        done, last_check = compiled_loop.EVENT_DONE, compiled_loop.EVENT_LAST_COLLISION_CHECK
        while True:
            event = simulate(L, Y, Yd, Ydd, rec)
            if event == done:
                break
            began = clock()
            collided = check(q_check)
            collision_time += clock() - began
            if collided is not None:
                L["kind"][0] = compiled_loop.V_COLLISION
                L["step"][0] = L["k"][0]
                L["time"][0] = rec[L["n_rec"][0] - 1, 0]
                if stop_at_violation:
                    break
            if event == last_check:
                break
        self._collision_time = collision_time
        return collided

    def _compiled_violation(self, collided: tuple[str, str] | None) -> Violation | None:
        """The compiled record's verdict as a Violation."""
        x, plant_model = self._loop[0], self.plant.robot
        kind, value, when, index = int(x["kind"]), float(x["value"]), float(x["time"]), int(x["index"])
        if kind == compiled_loop.V_SATURATION:
            return saturation_violation(plant_model, x["verdict_u"].copy(), index, when)
        if kind == compiled_loop.V_STATE_BOUND:
            return bounds_violation(plant_model, int(x["code"]), index, value, when)
        if kind == compiled_loop.V_TRACKING:
            return _tracking_violation(plant_model, value, when)
        if kind == compiled_loop.V_MANIPULABILITY:
            return _manipulability_violation(plant_model, value, when)
        if kind == compiled_loop.V_COLLISION:
            return contact_violation(collided, when)
        return None

    def _compiled_result(self, start: ClosedLoopState, rec: np.ndarray, columns: dict[str, slice],
                         collided: tuple[str, str] | None) -> SimulationResult:
        """The controller's final state back from the record, and the recorded series as a SimulationResult."""
        ctrl, dt = self.controller, self.config.dt
        x = self._loop[0]
        k, n_rec = int(x["k"]), int(x["n_rec"])
        violation = self._compiled_violation(collided)
        ctrl.state = ControllerState(np.concatenate([x["q_d"], x["v_d"], x["xi"]]), self.plant.robot.nq)
        ctrl.task_error[:] = x["task_error"][:ctrl.task.dim]
        final = ClosedLoopState(start.t + k * dt, x["q"].copy(), x["v"].copy(), ctrl.state.copy())
        return _result(ctrl, rec[:n_rec], columns, violation, final, k, dt, self._collision_time)

    def _run_reference(self, start: ClosedLoopState, reference: TaskReference) -> SimulationResult:
        """`run` step by step in Python with Pinocchio (and the plant's RK4 when configured)."""
        cfg, ctrl, plant, dt = self.config, self.controller, self.plant, self.config.dt
        plant_model = plant.robot
        ctrl.state = start.controller.copy()
        q, v = start.q.copy(), start.v.copy()
        self._collision_time = 0.0
        Y, packed = reference.y, reference.packed()
        tip_slice = ctrl.task.slice("tip_position")
        n_steps = Y.shape[0] - 1
        columns = compiled_loop.record_layout(plant_model.nq, plant_model.nv, plant_model.nu, ctrl.task.dim)
        rec = np.zeros((n_steps // cfg.check_every + 2, columns["controller"].stop))
        n_rec = 0
        violation: Violation | None = None
        a = np.zeros(plant_model.nv)
        u = u_applied = np.zeros(plant_model.nu)
        k = 0
        for k in range(n_steps + 1):
            t = start.t + k * dt
            last = k == n_steps
            record = last or k % cfg.check_every == 0
            if record:
                rec[n_rec, columns["controller"]] = ctrl.state.vector   # before the step: the state at time t
            if not last:
                u, u_applied, a, found = self._reference_step(q, v, packed[k], t, u,
                                                              k % self.control_every == 0)
                violation = violation or found
            if record:
                tip, H, found = self._check(q, Y[k, tip_slice], t)
                violation = violation or found
                _write_record(rec[n_rec], columns, t, q, v, a, u_applied, u, tip, Y[k, tip_slice],
                              Y[k] - compiled_loop.main_task_values(ctrl.codes, ctrl.task.dim, tip,
                                                                    H[:3, :3].copy(), q))
                n_rec += 1
            if last or (violation is not None and cfg.stop_at_violation):
                break
            q, v, found = self._reference_advance(q, v, a, u, t)
            violation = violation or found
        final = ClosedLoopState(start.t + k * dt, q, v, ctrl.state.copy())
        return _result(ctrl, rec[:n_rec], columns, violation, final, k, dt, self._collision_time)

    def _reference_step(self, q, v, reference_row, t, u_held, control: bool):
        """Controller (at its period, `control`; else the held input u_held: zero-order hold), allocation with
        its saturation verdict, plant dynamics: (u, u applied, v_dot, violation)."""
        ctrl, plant = self.controller, self.plant
        plant_model = plant.robot
        violation = None
        if control:
            tau = ctrl.generalized_force(q, v, reference_row, self.config.dt * self.control_every)
            u, worst, u_applied, tau_plant = compiled_loop.actuate(ctrl.robot.G_inv, tau, plant_model.G,
                                                                   plant_model.u_min, plant_model.u_max, q,
                                                                   plant.wrench, SATURATION_TOLERANCE)
            if worst >= 0:
                violation = saturation_violation(plant_model, u, worst, t)
        else:
            u = u_held
            u_applied, tau_plant = compiled_loop.plant_generalized_force(plant_model.G, u, plant_model.u_min,
                                                                         plant_model.u_max, q, plant.wrench)
        a = pin.aba(plant_model.model, plant.data, q, v, tau_plant)
        return u, u_applied, a, violation

    def _reference_advance(self, q, v, a, u, t):
        """The plant's integrator over one step, and the state bounds at t + dt: (q+, v+, violation)."""
        dt, plant = self.config.dt, self.plant
        if self.config.integrator == "euler":
            q, v, code, index, value = compiled_loop.advance_and_check(q, v, a, dt, plant.bounds)
        else:
            q, v = plant.rk4(q, v, a, u, dt)
            code, index, value = compiled_loop.check_state_bounds(q, v, plant.bounds)
        violation = bounds_violation(plant.robot, code, index, value, t + dt) if code != compiled_loop.OK else None
        return q, v, violation


def _write_record(row, columns, t, q, v, a, u_applied, u, tip, tip_desired, task_error) -> None:
    """One row of the recorded time series (the layout of compiled_loop.record_layout)."""
    for name, value in (("t", t), ("q", q), ("v", v), ("v_dot", a), ("u", u_applied), ("u_required", u),
                        ("tip", tip), ("tip_desired", tip_desired), ("task_error", task_error)):
        row[columns[name]] = value


def _result(ctrl: TaskController, rec: np.ndarray, columns: dict[str, slice], violation: Violation | None,
            final: ClosedLoopState, steps: int, dt: float, collision_time: float) -> SimulationResult:
    """The recorded rows as a SimulationResult (angular task errors wrapped)."""
    series = {name: np.ascontiguousarray(rec[:, cols]) for name, cols in columns.items()}
    series["t"] = series["t"][:, 0].copy()
    _wrap_angular(ctrl, series["task_error"])
    return SimulationResult(**series, violation=violation, final=final, steps=steps, dt=dt,
                            timing={"collision": collision_time})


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


def _tracking_violation(plant_model: RobotModel, error: float, t: float) -> Violation:
    limit = plant_model.limits.tracking_error
    return Violation("tracking_error", t, error, limit, f"tip error {error * 1000:.1f} mm > {limit * 1000:.1f} mm")


def _manipulability_violation(plant_model: RobotModel, w: float, t: float) -> Violation:
    limit = plant_model.limits.manipulability
    return Violation("manipulability", t, w, limit, f"arm manipulability {w:.4f} < {limit:.4f}")
