"""Reactive baseline: null-space-based behavioural control (NSB) in closed loop (paper Sec. VII, tech. report
Fig. 1a).

No planning: at every update of its kinematic layer the controller computes a generalized velocity command
from a hierarchy of tasks, highest priority first (Antonelli, Arrichiello, Chiaverini, "The null-space-based
behavioral control for autonomous robotic systems", Intel. Serv. Robotics 2008; the set-based activation of
the safety tasks follows Moe, Antonelli et al., "Set-based tasks within the singularity-robust multiple
task-priority inverse kinematics framework", Frontiers in Robotics and AI 2016):

1. **Safety** (set-based: one-sided tasks, active only where needed):
   * obstacle avoidance from a virtual potential field. For every pair (robot shape, obstacle) closer than the
     influence distance d_inf the task variable is the pair's distance d (coal; nearest points p_r on the
     robot, p_o on the obstacle), its Jacobian n^T J_{p_r} (n = (p_r - p_o)/d, J_{p_r} the Jacobian of the
     robot's witness point) and its least admissible rate the field
         d_dot >= -v_app sqrt((d - d_s) / (d_inf - d_s))   for d_s < d < d_inf  (approach braked to rest at d_s),
         d_dot >=  k_o (d_s - d)                              for d <= d_s        (pushed back out),
     v_app the tip's fastest surface speed. The braking shape (constant deceleration v_app^2 / 2 (d_inf - d_s))
     replaced a plain linear field d_dot >= k_o (d_inf - d): that one stops a robot arriving at full speed
     within one filter time constant at d_inf and saturated the rotors (measured on u_trap: input saturation
     at 5.4 s, then divergence). Robot shapes: the vehicle body, both arm links and the tip sphere; the arm's
     shapes are not repelled by the inspection surface (the tip must touch it, link 2 ends 20 mm above it), the
     vehicle is (common.clearance_pairs);
   * joint limits and the arm singularity (the validity test's manipulability bound) as the same kind of
     one-sided rows, active within an activation margin.
   Activation (greedy active set): solve the lower tasks; activate the most violated safety row (its rate
   below its least admissible rate), solve again, until none is violated. Activating every candidate row at
   once over-constrained the vehicle near the U's walls (measured: the vehicle pitched at 1-2 rad/s and the
   commands chattered); a row whose lower-task motion already moves away is never activated.
2. **Contact**: the tip's velocity along the surface normal, -k_n sd(p_E) (1 row); with `pointing`, the last
   link driven along -n (2 rows).
3. **Level vehicle**: roll and pitch rates towards zero (2 rows). Below contact but above the goal: a tilted
   hexarotor saturates its rotors, and with the goal task above it the vehicle pitched to keep the tip moving
   when the body was blocked (measured, saturation at 5.5 s).
4. **Tip to the goal** along the surface: the tangential tip velocity (2 rows) is the surface velocity
   towards the goal in surface coordinates, proportional to the remaining displacement with gain k_g,
   saturated at the scenario's velocity limits and rate-limited by its acceleration limits, mapped to world
   velocity by the surface's chain rule. k_g = min_i a_max_i / v_max_i: the saturated approach then
   decelerates within the acceleration limits.
5. Nominal yaw (1 row). 6. Arm posture towards the nominal one (2 rows).

Composition: the recursive task-priority rule v += (J_k N)^# (sigma_dot_k - J_k v), N <- N - V V^T
("recursive", the default: lower tasks compensate the motion the higher ones impose), or Antonelli's original
NSB v = v_1 + N_1 v_2 + N_12 v_3 + ... with v_k = J_k^# sigma_dot_k ("nsb"; on u_trap it ends trapped at the
same place, contact error 2.3 mm instead of 2.0 mm). Pseudo-inverses are damped least squares on the
singular values above a cutoff, V the corresponding row-space directions (`_inverse`): with a plain damped
inverse the conflicting pointing and level rows on the pipe (rank 7 of 8) amplified small errors into
0.6 m/s commands and saturated the rotors at 0.06 s. The command is scaled to stay within `velocity_scale`
of the velocity bounds.

Execution: the command is held between updates of the kinematic layer (`period`, 100 Hz by default, a
usual rate for a reactive layer); the layer's own reference state (q^d, v^d) follows it through a first-order
filter (v_dot^d = (v_cmd - v^d) / tau), integrated at the plant's 1 ms; the dynamic controller is the core's
feedback linearization with the robot's dynamic gains (tracking.DynamicTracker), computed with the nominal
model; the plant may be off by a ModelError and carry a disturbance wrench. Validity is the core's: state
bounds and input saturation every step, tip tracking (the executed tip against the reference
configuration's tip, and the tip's distance from the surface), manipulability and collisions every 10 ms.

The run stops at the goal (tip within tolerance, held for `hold` s), when trapped (the closest distance to
the goal has not improved by `stall_distance` within `stall_time`), or after `duration`.

Known remedies for the local minima of potential fields (navigation functions, vortex/tangential fields,
wall following) are not part of NSB and are not added: they would be a planner in disguise.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.model.robot import LWA, ModelError, RobotModel
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.baselines.execution import (
    MethodResult,
    clearance_pairs,
    execution_metrics,
    goal_on_surface,
)
from aerial_cap_planner.core.baselines.tracking import DynamicTracker


@dataclass(frozen=True)
class NSBConfig:
    """Gains and distances of the null-space-based behavioural controller baseline."""

    influence_distance: float = 0.35     # m: d_inf, obstacle rows considered below it
    safety_distance: float = 0.1         # m: d_s, no approach closer; pushed away below it
    obstacle_gain: float = 4.0           # 1/s: d_dot >= k_o (d_s - d) below d_s
    goal_gain: float | None = None       # 1/s: None = min_i a_max_i / v_max_i of the scenario
    contact_gain: float = 10.0           # 1/s: normal correction of the tip
    pointing_gain: float = 10.0          # 1/s
    attitude_gain: float = 5.0           # 1/s
    posture_gain: float = 1.0            # 1/s
    joint_limit_margin: float = 0.15     # rad: joint-limit rows active this close to a limit
    joint_limit_gain: float = 4.0        # 1/s
    manipulability_margin: float = 1.5   # manipulability row active below margin x the validity bound
    manipulability_gain: float = 4.0     # 1/s
    damping: float = 1e-2                # damped least squares ...
    singular_cutoff: float = 0.05        # ... of the singular values above this (the rest count as zero)
    velocity_scale: float = 0.8          # the command is scaled to stay within this fraction of every bound
    filter_time: float = 0.1             # s: tau of the reference filter
    period: float = 0.01                 # s: update period of the kinematic layer (a multiple of dt)
    composition: str = "recursive"       # "recursive" | "nsb"
    set_based: bool = True
    dt: float = 1e-3
    check_every: int = 10
    duration: float = 60.0               # s
    goal_tolerance: float = 0.02         # m
    hold: float = 0.5                    # s within tolerance to stop at the goal
    stall_time: float = 5.0              # s
    stall_distance: float = 0.01         # m
    stop_at_violation: bool = False

    def __post_init__(self):
        if self.composition not in ("recursive", "nsb"):
            raise ValueError(f"composition must be recursive or nsb, got {self.composition!r}")
        if not 0.0 < self.safety_distance < self.influence_distance:
            raise ValueError("need 0 < safety_distance < influence_distance")
        if self.influence_distance <= 0 or self.period < self.dt or self.duration <= 0:
            raise ValueError("influence_distance, period and duration must be positive (period >= dt)")


def _inverse(J: np.ndarray, damping: float, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """(J^#, V): a truncated, damped pseudo-inverse and the orthonormal row-space directions it uses.

    Singular values below `cutoff` count as zero (neither inverted nor removed from the null space): near an
    algorithmic singularity, where a lower task conflicts with a higher one, a damped inverse alone still
    amplifies small errors by up to 1 / (2 damping), and the velocity commands jump."""
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    keep = S > cutoff
    V = Vt[keep].T
    gains = S[keep] / (S[keep] ** 2 + damping ** 2)
    return V @ (gains[:, None] * U[:, keep].T), V


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class NSBLayer:
    """The kinematic layer: a generalized velocity command at a reference configuration q^d."""

    def __init__(self, scenario: Scenario, goal_tip: np.ndarray, config: NSBConfig = NSBConfig(),
                 robot: RobotModel | None = None):
        self.scenario = scenario
        self.robot = robot or scenario.robot
        self.config = config
        robot = self.robot
        self.model = robot.model
        self.data = robot.create_data()
        self.surface = scenario.tip_surface
        self.pointing = scenario.pointing
        self.goal_tip = goal_on_surface(scenario, goal_tip)
        self.goal_s = self.surface.coordinates(self.goal_tip)
        lim = scenario.limits
        self.v_max = np.asarray(lim.velocity, dtype=float)
        self.a_max = np.asarray(lim.acceleration, dtype=float)
        self.goal_gain = config.goal_gain if config.goal_gain is not None else float(np.min(self.a_max / self.v_max))
        self.s_dot = np.zeros(2)
        # The tip's fastest surface speed: the obstacle field lets things approach at most this fast.
        self.approach_speed = float(np.max(self.v_max[:1] if scenario.surface.kind == "cylinder" else self.v_max))
        # Obstacle rows: the robot-obstacle pairs except the arm against the inspection surface.
        self.geometry_model, self.geometry_data, self.pairs = clearance_pairs(robot, scenario)
        self.nominal_yaw = scenario.base_yaw
        self.R_nominal = pin.rpy.rpyToMatrix(0.0, 0.0, self.nominal_yaw)
        self.v_bounds = np.concatenate([np.full(3, robot.limits.base_linear_velocity),
                                        np.full(3, robot.limits.base_angular_velocity), robot.arm.velocity])
        self.active_rows = 0
        self._w_data = robot.create_data()

    # ------------------------------------------------------------------ tasks
    def _safety_rows(self, q: np.ndarray) -> tuple[list[np.ndarray], list[float]]:
        """Candidate safety rows (inside their set boundary): Jacobian rows and desired minimum rates."""
        cfg, model, data = self.config, self.model, self.data
        rows, rates = [], []
        pin.updateGeometryPlacements(model, data, self.geometry_model, self.geometry_data)
        pin.computeDistances(self.geometry_model, self.geometry_data)
        d_inf = cfg.influence_distance
        for (shape, obstacle, joint), result in zip(self.pairs, self.geometry_data.distanceResults):
            d = result.min_distance
            if d >= d_inf:
                continue
            p_r = np.asarray(result.getNearestPoint1(), dtype=float)
            p_o = np.asarray(result.getNearestPoint2(), dtype=float)
            n = p_r - p_o
            norm = np.linalg.norm(n)
            n = n / norm if norm > 1e-9 and d > 1e-6 else -np.asarray(result.normal, dtype=float)
            Jj = pin.getJointJacobian(model, data, joint, LWA)
            r = p_r - data.oMi[joint].translation
            Jp = Jj[:3] - _skew(r) @ Jj[3:]
            rows.append(n @ Jp)
            rates.append(self._obstacle_rate(d))
        robot = self.robot
        qa = q[7:]
        for j in range(robot.n_arm):
            e = np.zeros(robot.nv)
            e[6 + j] = 1.0
            low = qa[j] - robot.arm.lower[j]
            high = robot.arm.upper[j] - qa[j]
            if low < cfg.joint_limit_margin:
                rows.append(e)
                rates.append(cfg.joint_limit_gain * (cfg.joint_limit_margin - low))
            if high < cfg.joint_limit_margin:
                rows.append(-e)
                rates.append(cfg.joint_limit_gain * (cfg.joint_limit_margin - high))
        w_min = robot.limits.manipulability * cfg.manipulability_margin
        w = robot.arm_manipulability(self._w_data, q)
        if w < w_min:
            grad = np.zeros(robot.nv)
            h = 1e-5
            for j in range(robot.n_arm):
                qp = q.copy()
                qp[7 + j] += h
                grad[6 + j] = (robot.arm_manipulability(self._w_data, qp) - w) / h
            norm = np.linalg.norm(grad)
            if norm > 1e-9:
                rows.append(grad / norm)
                rates.append(cfg.manipulability_gain * (w_min - w) / norm)
        return rows, rates

    def _obstacle_rate(self, d: float) -> float:
        """Least admissible rate of a distance d: the repulsive field (see the module docstring)."""
        cfg = self.config
        d_s, d_inf = cfg.safety_distance, cfg.influence_distance
        if d <= d_s:
            return cfg.obstacle_gain * (d_s - d)
        return -self.approach_speed * math.sqrt(min(1.0, (d - d_s) / (d_inf - d_s)))

    def _tip_tasks(self, q: np.ndarray):
        """(contact rows, tangential rows): the tip's normal velocity that keeps the contact (+ the pointing rows),
        and its tangential velocity towards the goal."""
        cfg, model, data = self.config, self.model, self.data
        fid = self.robot.ee_frame_id
        placement = data.oMf[fid]
        p = placement.translation.copy()
        J6 = pin.getFrameJacobian(model, data, fid, LWA)
        surface = self.surface
        s = surface.coordinates(p)
        ds = self.goal_s - s
        for i, wrap in enumerate(surface.wrap):
            if wrap:
                ds[i] = (ds[i] + np.pi) % (2 * np.pi) - np.pi
        target = self.goal_gain * ds
        over = np.abs(target) / self.v_max
        if over.max() > 1.0:
            target = target / over.max()
        step = self.a_max * cfg.period
        self.s_dot = self.s_dot + np.clip(target - self.s_dot, -step, step)
        n = surface.normal_at(s)
        # Tangent basis of the surface at the tip: the chain rule's columns dp/ds, orthonormalized.
        T = np.column_stack([surface.point(s, e, np.zeros(2))[1] for e in np.eye(2)])
        T = T - np.outer(n, n @ T)
        Q, _ = np.linalg.qr(T)
        _, p_dot, _ = surface.point(s, self.s_dot, np.zeros(2))
        contact_rows = [n @ J6[:3]]
        contact_rates = [np.array([-cfg.contact_gain * float(surface.signed_distance(p))])]
        if self.pointing:
            a = placement.rotation[:, 0]
            n_s, n_dot, _ = surface.normal_at(s, self.s_dot, np.zeros(2))
            a_d, a_d_dot = -n_s, -n_dot
            omega = cfg.pointing_gain * np.cross(a, a_d) + np.cross(a_d, a_d_dot)
            helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            b1 = np.cross(a, helper)
            b1 /= np.linalg.norm(b1)
            b2 = np.cross(a, b1)
            B = np.vstack([b1, b2])
            contact_rows.append(B @ J6[3:])
            contact_rates.append(B @ omega)
        contact = (np.vstack(contact_rows), np.concatenate(contact_rates))
        tangential = (Q.T @ J6[:3], Q.T @ p_dot)
        return contact, tangential

    def _attitude_tasks(self, q: np.ndarray):
        """(level rows, yaw row): roll and pitch to zero, yaw to the nominal one (world-frame rotation error)."""
        R = RobotModel.base_rotation(q)
        J = np.zeros((3, self.robot.nv))
        J[:, 3:6] = R
        rate = self.config.attitude_gain * pin.log3(self.R_nominal @ R.T)
        return (J[:2], rate[:2]), (J[2:], rate[2:])

    def _posture_task(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n_arm = self.robot.n_arm
        J = np.zeros((n_arm, self.robot.nv))
        J[:, 6:] = np.eye(n_arm)
        return J, self.config.posture_gain * (self.robot.nominal_posture - q[7:])

    def _compose(self, levels: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        nv = self.robot.nv
        v = np.zeros(nv)
        N = np.eye(nv)
        damping, cutoff = self.config.damping, self.config.singular_cutoff
        for J, rate in levels:
            if J.shape[0] == 0:
                continue
            JN = J @ N
            inverse, V = _inverse(JN, damping, cutoff)
            if self.config.composition == "recursive":
                v = v + inverse @ (rate - J @ v)
            else:
                v = v + N @ (_inverse(J, damping, cutoff)[0] @ rate)
            N = N - V @ V.T
        return v

    def command(self, q: np.ndarray) -> np.ndarray:
        """v_cmd at the reference configuration q (Pinocchio's v convention)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        contact, tangential = self._tip_tasks(q)
        level, yaw = self._attitude_tasks(q)
        lower = [contact, level, tangential, yaw, self._posture_task(q)]
        rows, rates = self._safety_rows(q)
        v = self._compose(lower)
        self.active_rows = 0
        if rows:
            J_s, r_s = np.vstack(rows), np.asarray(rates)
            if self.config.set_based:
                # Greedy active set: activate the most violated row, solve again, until none is violated.
                active = np.zeros(r_s.shape[0], dtype=bool)
                for _ in range(r_s.shape[0]):
                    slack = J_s @ v - r_s
                    slack[active] = np.inf
                    worst = int(np.argmin(slack))
                    if slack[worst] >= -1e-6:
                        break
                    active[worst] = True
                    v = self._compose([(J_s[active], r_s[active])] + lower)
                self.active_rows = int(active.sum())
            else:
                self.active_rows = int(r_s.shape[0])
                v = self._compose([(J_s, r_s)] + lower)
        excess = np.max(np.abs(v) / (self.config.velocity_scale * self.v_bounds))
        if excess > 1.0:
            v = v / excess
        return v


class _FilteredReference:
    """The kinematic layer's reference state (q^d, v^d): v^d follows the NSB command through a first-order
    filter, the command updated every `period`; semi-implicit Euler at dt like the plant."""

    def __init__(self, layer: NSBLayer, q0: np.ndarray, config: NSBConfig):
        self.layer, self.config = layer, config
        self.model = layer.model
        self.q_d = q0.copy()
        self.v_d = np.zeros(layer.robot.nv)
        self.v_dot_d = np.zeros(layer.robot.nv)
        self.v_cmd = np.zeros(layer.robot.nv)
        self.update = max(1, int(round(config.period / config.dt)))

    def __call__(self, k: int, t: float):
        dt = self.config.dt
        if k > 0:   # advance from the previous step
            self.v_d = self.v_d + self.v_dot_d * dt
            self.q_d = pin.integrate(self.model, self.q_d, self.v_d * dt)
        if k % self.update == 0:
            self.v_cmd = self.layer.command(self.q_d)
        self.v_dot_d = (self.v_cmd - self.v_d) / self.config.filter_time
        return self.q_d, self.v_d, self.v_dot_d


def run_nsb(scenario: Scenario, goal_tip=None, config: NSBConfig = NSBConfig(),
            plant_error: ModelError = ModelError(), disturbance=(0.0,) * 6, start_q: np.ndarray | None = None,
            method: str = "nsb") -> MethodResult:
    """The reactive loop from the scenario's start (at rest) until the goal, a trap or `duration`."""
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    began = time.perf_counter()
    goal_tip = scenario.goal if goal_tip is None else np.asarray(goal_tip, dtype=float)
    if start_q is None:
        start_q = ClosedLoop.build(scenario).start_state().q
    layer = NSBLayer(scenario, goal_tip, config, scenario.robot)
    tracker = DynamicTracker(scenario, plant_error, disturbance, config.dt, config.check_every)
    goal = layer.goal_tip
    progress = {"best": math.inf, "best_time": 0.0, "at_goal_since": None}

    def stop(t: float, tip: np.ndarray) -> str | None:
        distance = float(np.linalg.norm(tip - goal))
        if distance < progress["best"] - config.stall_distance:
            progress["best"], progress["best_time"] = distance, t
        if distance <= config.goal_tolerance:
            if progress["at_goal_since"] is None:
                progress["at_goal_since"] = t
            if t - progress["at_goal_since"] >= config.hold:
                return "goal"
        else:
            progress["at_goal_since"] = None
        if t - progress["best_time"] >= config.stall_time:
            return "trapped"
        return None

    motion, outcome = tracker.run(start_q, np.zeros(scenario.robot.nv), _FilteredReference(layer, start_q, config),
                                  int(round(config.duration / config.dt)), stop, config.stop_at_violation)
    if outcome == "end":
        outcome = "timeout"
    elapsed = time.perf_counter() - began
    metrics = execution_metrics(scenario, tracker.checker, motion, goal_tip, config.goal_tolerance, tracked=True)
    return MethodResult(method, scenario.name, True, 0.0, None if metrics["success"] else outcome,
                        float(motion.t[-1]) if outcome == "goal" else None, motion, metrics,
                        {"outcome": outcome, "compute_time_s": elapsed, "config": _config_dict(config),
                         "goal_gain": layer.goal_gain})


def _config_dict(config: NSBConfig) -> dict:
    from dataclasses import asdict
    return asdict(config)
