"""Full-state kinodynamic baseline: OMPL's control planners (oc.RRT, oc.KPIECE1, oc.EST) in the robot's state
space with the actuator inputs as controls (LaValle & Kuffner 2001, the paper's [11]).

State space (compound, 12 + 2 n dimensions): vehicle position R^3 (the tip workspace grown by the arm's reach),
vehicle attitude SO(3), arm joints R^n (joint limits), generalized velocity R^(6+n) (Pinocchio's v: body-frame
linear within +-2 m/s, body-frame angular within +-3 rad/s, joints within their limits). Subspace weights
1, 0.5, 0.5, 0.2 in OMPL's compound distance (Python cannot override it, docs/toolchain.md).

Controls: the 6 rotor thrusts within [f_min, f_max] and the n joint torques within their limits, sampled
uniformly by OMPL (a Python control sampler is not possible). Propagation (a Python state propagator, the
only kind the bindings allow): the core's plant (`Plant.step`, semi-implicit Euler at the plant's 1 ms, the
same dynamics, input saturation and disturbance as every other method), the control held over a propagation
step of `propagation_step` s; OMPL applies a control for `min_steps` .. `max_steps` steps.

Validity (every propagation step, OMPL's checking): collision (the same CollisionChecker, tip contact with the
inspection surface allowed), state bounds (Plant.bounds_violation: joint limits, joint and vehicle velocity
bounds) and the tip centre not more than `penetration` below the tip surface (the tip may not pass through
what it inspects). The contact constraint along the motion is NOT imposed (it has measure zero for a sampled
control sequence; no method of this family can keep it), nor the manipulability bound: both relaxations
favour the baseline. Goal: the tip within `goal_tolerance` of the goal (no rest required, also a relaxation).

KPIECE1 and EST need a projection: the vehicle position (x, y, z), cells of `cell_size` m
(RealVectorOrthogonalProjectionEvaluator on the position subspace, registered on the compound space through
SubspaceProjectionEvaluator). The budget is wall-clock time (OMPL's solve(t); a Python termination condition
can deadlock, docs/toolchain.md). A found plan is an open-loop control sequence; `replay` executes it on any
plant (nominal: it reproduces the planned motion exactly; with model error: open loop, no feedback).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.control.controllers import ControllerState
from aerial_cap_planner.core.simulation.plant import Plant
from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationResult
from aerial_cap_planner.core.baselines.execution import MethodResult, execution_metrics, goal_on_surface

PLANNERS = ("RRT", "KPIECE1", "EST")


@dataclass(frozen=True)
class KinodynamicConfig:
    """An OMPL control planner (RRT, KPIECE1, EST) in the full state space (q, v) with rotor thrusts and
    joint torques as controls (the full-state planning paper Sec. I argues against): its budget, propagation
    step and goal region."""
    planner: str = "RRT"
    time_limit: float = 60.0          # s of wall clock
    seed: int = 0
    propagation_step: float = 0.02    # s
    min_steps: int = 1
    max_steps: int = 10
    goal_tolerance: float = 0.02      # m
    goal_bias: float = 0.05           # RRT, KPIECE1
    penetration: float = 0.01         # m the tip centre may go below the tip surface
    cell_size: float = 0.1            # m, projection cells of KPIECE1 / EST
    dt: float = 1e-3

    def __post_init__(self):
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}, got {self.planner!r}")


class _Problem:
    """OMPL objects of one query (they do not pickle: build them in the process that plans)."""

    def __init__(self, scenario: Scenario, goal_tip: np.ndarray, config: KinodynamicConfig):
        from ompl import control as oc
        self.scenario, self.config = scenario, config
        robot = self.robot = scenario.robot
        self.n_arm = robot.n_arm
        self.plant = Plant(robot)
        self.checker = CollisionChecker(robot, scenario.obstacles)
        self.data = robot.create_data()
        self.goal = goal_on_surface(scenario, goal_tip)
        self.steps = max(1, int(round(config.propagation_step / config.dt)))
        self.space = self._state_space()
        self.controls = self._control_space(self.space)
        self.setup = oc.SimpleSetup(self.controls)
        si = self.si = self.setup.getSpaceInformation()
        si.setPropagationStepSize(config.propagation_step)
        si.setMinMaxControlDuration(config.min_steps, config.max_steps)
        self.setup.setStatePropagator(self._propagate)
        self.setup.setStateValidityChecker(self._valid)
        self.propagations = 0
        self.validity_calls = 0
        self.goal_region = self._goal_region(si)

    def _state_space(self):
        """(vehicle position, SO(3) attitude, arm joints, velocities v) with the workspace (enlarged by the
        robot's reach), joint limits and velocity bounds; projection: the vehicle position on a grid."""
        from ompl import base as ob
        robot, config, lim = self.robot, self.config, self.scenario.limits
        reach = float(np.linalg.norm(robot.end_effector(robot.create_data(), robot.configuration([0, 0, 0])).position)
                      ) + 0.3
        space = ob.CompoundStateSpace()
        position = ob.RealVectorStateSpace(3)
        _bounds(position, lim.workspace_min - reach, lim.workspace_max + reach)
        joints = ob.RealVectorStateSpace(self.n_arm)
        _bounds(joints, robot.arm.lower, robot.arm.upper)
        velocity = ob.RealVectorStateSpace(6 + self.n_arm)
        v_bound = np.concatenate([np.full(3, robot.limits.base_linear_velocity),
                                  np.full(3, robot.limits.base_angular_velocity), robot.arm.velocity])
        _bounds(velocity, -v_bound, v_bound)
        space.addSubspace(position, 1.0)
        space.addSubspace(ob.SO3StateSpace(), 0.5)
        space.addSubspace(joints, 0.5)
        space.addSubspace(velocity, 0.2)
        position.registerDefaultProjection(
            ob.RealVectorOrthogonalProjectionEvaluator(position, [config.cell_size] * 3, [0, 1, 2]))
        space.registerDefaultProjection(ob.SubspaceProjectionEvaluator(space, 0))
        return space

    def _control_space(self, space):
        """The inputs u (rotor thrusts, joint torques) within their bounds."""
        from ompl import base as ob
        from ompl import control as oc
        robot = self.robot
        controls = oc.RealVectorControlSpace(space, robot.nu)
        cb = ob.RealVectorBounds(robot.nu)
        for i in range(robot.nu):
            cb.setLow(i, float(robot.u_min[i]))
            cb.setHigh(i, float(robot.u_max[i]))
        controls.setBounds(cb)
        return controls

    def _goal_region(self, si):
        """States whose tip is within the goal tolerance of the goal (on the tip surface)."""
        from ompl import base as ob
        problem, robot, tolerance = self, self.robot, float(self.config.goal_tolerance)

        class TipGoal(ob.GoalRegion):
            def __init__(self, si_):
                super().__init__(si_)
                self.setThreshold(tolerance)

            def distanceGoal(self, state):
                q, _ = problem.read(state)
                pin.framesForwardKinematics(robot.model, problem.data, q)
                return float(np.linalg.norm(problem.data.oMf[robot.ee_frame_id].translation - problem.goal))

        return TipGoal(si)

    # ------------------------------------------------------------------ state <-> (q, v)
    def read(self, state) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_arm
        p, r, j, w = state[0], state[1], state[2], state[3]
        q = np.empty(7 + n)
        q[0], q[1], q[2] = p[0], p[1], p[2]
        q[3], q[4], q[5], q[6] = r.x, r.y, r.z, r.w
        for i in range(n):
            q[7 + i] = j[i]
        v = np.array([w[i] for i in range(6 + n)])
        return q, v

    def write(self, state, q: np.ndarray, v: np.ndarray) -> None:
        p, r, j, w = state[0], state[1], state[2], state[3]
        p[0], p[1], p[2] = float(q[0]), float(q[1]), float(q[2])
        norm = math.sqrt(float(q[3:7] @ q[3:7]))
        r.x, r.y, r.z, r.w = (float(c / norm) for c in q[3:7])
        for i in range(self.n_arm):
            j[i] = float(q[7 + i])
        for i in range(6 + self.n_arm):
            w[i] = float(v[i])

    # ------------------------------------------------------------------ callbacks
    def _propagate(self, start, control, duration, result) -> None:
        self.propagations += 1
        q, v = self.read(start)
        u = np.array([control[i] for i in range(self.robot.nu)])
        n = max(1, int(round(duration / self.config.dt)))
        for _ in range(n):
            q, v, _, _ = self.plant.step(q, v, u, self.config.dt)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            q, v = self.read(start)
            v = np.full_like(v, 1e3)      # out of bounds: rejected by the validity checker
        self.write(result, q, v)

    def _valid(self, state) -> bool:
        self.validity_calls += 1
        q, v = self.read(state)
        if not np.all(np.abs(v) < 1e2):
            return False
        if self.plant.bounds_violation(q, v, 0.0) is not None:
            return False
        pin.framesForwardKinematics(self.robot.model, self.data, q)
        tip = self.data.oMf[self.robot.ee_frame_id].translation
        if float(self.scenario.tip_surface.signed_distance(tip)) < -self.config.penetration:
            return False
        if not self.si.satisfiesBounds(state):
            return False
        return self.checker.first_collision(q) is None

    def planner(self):
        from ompl import control as oc
        cfg = self.config
        planner = getattr(oc, cfg.planner)(self.si)
        if hasattr(planner, "setGoalBias"):
            planner.setGoalBias(cfg.goal_bias)
        return planner


def _bounds(space, low, high) -> None:
    from ompl import base as ob
    b = ob.RealVectorBounds(len(low))
    for i, (lo, hi) in enumerate(zip(low, high)):
        b.setLow(i, float(lo))
        b.setHigh(i, float(hi))
    space.setBounds(b)


@dataclass
class KinodynamicPlan:
    """What a kinodynamic query found: an open-loop control sequence (controls held for their durations)
    from the start configuration at rest, or nothing within the budget."""
    planned: bool
    planning_time_s: float
    info: dict
    start_q: np.ndarray | None = None
    controls: np.ndarray | None = None       # (K, nu) open-loop inputs
    durations: np.ndarray | None = None      # (K,) s each


def plan_kinodynamic(scenario: Scenario, goal_tip=None, config: KinodynamicConfig = KinodynamicConfig()
                     ) -> KinodynamicPlan:
    from ompl import util as ou
    goal_tip = scenario.goal if goal_tip is None else np.asarray(goal_tip, dtype=float)
    try:
        ou.RNG.setLocalSeed(int(config.seed))
    except Exception:   # noqa: BLE001
        pass
    problem = _Problem(scenario, goal_tip, config)
    start_q = ClosedLoop.build(scenario).start_state().q
    start = problem.si.allocState()
    problem.write(start, start_q, np.zeros(scenario.robot.nv))
    problem.setup.setStartState(start)
    problem.setup.setGoal(problem.goal_region)
    problem.setup.setPlanner(problem.planner())
    began = time.perf_counter()
    status = problem.setup.solve(config.time_limit)
    elapsed = time.perf_counter() - began
    exact = bool(problem.setup.haveExactSolutionPath())
    pdef = problem.setup.getProblemDefinition()
    info = {"planner": config.planner, "status": str(status), "propagations": problem.propagations,
            "validity_calls": problem.validity_calls, "config": asdict(config)}
    try:   # OMPL's difference of an approximate solution: distanceGoal of its closest state
        info["closest_goal_distance_m"] = float(pdef.getSolutionDifference()) if not exact else 0.0
    except Exception:   # noqa: BLE001
        info["closest_goal_distance_m"] = None
    if not exact:
        return KinodynamicPlan(False, elapsed, info, start_q)
    path = problem.setup.getSolutionPath()
    nu = scenario.robot.nu
    n_controls = path.getControlCount()
    controls = np.array([[path.getControl(k)[i] for i in range(nu)] for k in range(n_controls)])
    durations = np.array([path.getControlDuration(k) for k in range(n_controls)])
    info["controls"] = n_controls
    return KinodynamicPlan(True, elapsed, info, start_q, controls, durations)


def replay(scenario: Scenario, plan: KinodynamicPlan, plant_error: ModelError = ModelError(),
           disturbance=(0.0,) * 6, dt: float = 1e-3, check_every: int = 10, hold: float = 0.0,
           desired_tip: tuple[np.ndarray, np.ndarray] | None = None) -> SimulationResult:
    """Open-loop execution of the control sequence on a plant (records every check_every steps). The
    desired tip is the planned one (desired_tip = (t, tip) of the nominal replay), the executed one if None.
    `hold` s of the last control are appended (an open-loop plan has no rest state; 0 by default)."""
    nominal = scenario.robot
    robot = nominal if plant_error.is_exact() else nominal.with_model_error(plant_error)
    plant = Plant(robot, disturbance)
    checker = CollisionChecker(robot, scenario.obstacles)
    data = robot.create_data()
    u_seq = _input_sequence(plan, dt, hold)
    q, v = plan.start_q.copy(), np.zeros(nominal.nv)
    rec = {k: [] for k in ("t", "q", "v", "v_dot", "u", "tip")}
    violation = None
    n = u_seq.shape[0]
    for k in range(n + 1):
        t = k * dt
        u = u_seq[min(k, n - 1)]
        if k < n:
            q_next, v_next, a, u_applied = plant.step(q, v, u, dt)
        else:
            a, u_applied = plant.acceleration(q, v, u)
        if k % check_every == 0 or k == n:
            pin.framesForwardKinematics(robot.model, data, q)
            tip = data.oMf[robot.ee_frame_id].translation.copy()
            for name, value in (("t", t), ("q", q), ("v", v), ("v_dot", a), ("u", u_applied), ("tip", tip)):
                rec[name].append(np.array(value, dtype=float, copy=True))
            violation = violation or _contact_violation(scenario, checker, q, tip, t)
        if k == n:
            break
        if violation is None:    # the planned input out of bounds outranks a state bound at the same step
            violation = _input_violation(robot, u, t) or plant.bounds_violation(q_next, v_next, t + dt)
        q, v = q_next, v_next
    return _open_loop_result(rec, q, v, violation, n, dt, desired_tip)


def _input_sequence(plan: KinodynamicPlan, dt: float, hold: float) -> np.ndarray:
    """The plan's controls repeated for their durations at dt, then `hold` s of the last one."""
    u_seq = np.repeat(plan.controls, np.round(plan.durations / dt).astype(int), axis=0)
    if hold > 0:
        u_seq = np.vstack([u_seq, np.tile(u_seq[-1], (int(round(hold / dt)), 1))])
    return u_seq


def _contact_violation(scenario: Scenario, checker: CollisionChecker, q: np.ndarray, tip: np.ndarray, t: float):
    """A collision, or the tip through the inspection surface (more than 1 cm), at a record."""
    from aerial_cap_planner.core.baselines.execution import violation_at
    pair = checker.first_collision(q)
    if pair is not None:
        return violation_at("collision", t, f"{pair[0]} touches {pair[1]}")
    if float(scenario.tip_surface.signed_distance(tip)) < -0.01:
        return violation_at("collision", t, "the tip passes through the inspection surface")
    return None


def _input_violation(robot, u: np.ndarray, t: float):
    """input_saturation when the planned control is outside the bounds (OMPL samples within them)."""
    from aerial_cap_planner.core.simulation.validity import saturation_violation
    if np.any(u < robot.u_min - 1e-9) or np.any(u > robot.u_max + 1e-9):
        return saturation_violation(robot, u, int(np.argmax(np.abs(u))), t)
    return None


def _open_loop_result(rec: dict, q, v, violation, steps: int, dt: float,
                      desired_tip: tuple[np.ndarray, np.ndarray] | None) -> SimulationResult:
    arrays = {k: np.array(val) for k, val in rec.items()}
    if desired_tip is None:
        tip_desired = arrays["tip"].copy()
    else:
        tip_desired = np.column_stack([np.interp(arrays["t"], desired_tip[0], desired_tip[1][:, i]) for i in range(3)])
    final = ClosedLoopState(float(arrays["t"][-1]), q.copy(), v.copy(), ControllerState.at(q, v))
    return SimulationResult(t=arrays["t"], q=arrays["q"], v=arrays["v"], v_dot=arrays["v_dot"], u=arrays["u"],
                            u_required=arrays["u"], tip=arrays["tip"], tip_desired=tip_desired,
                            task_error=tip_desired - arrays["tip"],
                            controller=np.zeros((arrays["t"].shape[0], 0)), violation=violation, final=final,
                            steps=steps, dt=dt)


def run_kinodynamic(scenario: Scenario, goal_tip=None, config: KinodynamicConfig = KinodynamicConfig(),
                    plan: KinodynamicPlan | None = None, plant_error: ModelError = ModelError(),
                    disturbance=(0.0,) * 6) -> MethodResult:
    goal_tip = scenario.goal if goal_tip is None else np.asarray(goal_tip, dtype=float)
    plan = plan or plan_kinodynamic(scenario, goal_tip, config)
    method = f"kinodynamic-{config.planner}"
    if not plan.planned:
        closest = plan.info.get("closest_goal_distance_m")
        reason = f"no exact solution within {config.time_limit:g} s" + (
            f" (closest tip approach {closest:.2f} m)" if closest is not None else "")
        return MethodResult(method, scenario.name, False, plan.planning_time_s, reason, info=plan.info)
    nominal = replay(scenario, plan)
    motion = nominal if plant_error.is_exact() and not any(disturbance) else replay(
        scenario, plan, plant_error, disturbance, desired_tip=(nominal.t, nominal.tip))
    checker = CollisionChecker(scenario.robot, scenario.obstacles)
    metrics = execution_metrics(scenario, checker, motion, goal_tip, config.goal_tolerance, tracked=True)
    return MethodResult(method, scenario.name, True, plan.planning_time_s,
                        None if metrics["success"] else (metrics["violation"] or "goal not reached"),
                        float(plan.durations.sum()), motion, metrics, plan.info)
