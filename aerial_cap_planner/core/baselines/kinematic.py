"""Kinematic task-constrained baseline: OMPL constrained geometric planning, then time parameterization, then
execution in the closed loop (the pipeline of the task-constrained planners the paper cites as [8]-[10]).

Configuration coordinates (the ambient space of the constraint): x = (p_R (3), yaw, q_A (n)) with a level
vehicle (roll = pitch = 0, the attitude the controller keeps). Bounds: the tip workspace grown by the arm's
reach for p_R, nominal yaw +- pi, the joint limits less `joint_margin`.

Constraint (`_make_constraint`, an `ob.Constraint` subclass on the core's kinematics, RobotModel.tip_jacobian
and the end-effector placement): the tip centre on the tip surface (inspection surface offset by the tip
radius), F_1 = sd(p_E), and with `pointing` the last link normal to the surface, F_2,3 = a . t_1, a . t_2
(a the last link's axis, t_1, t_2 the surface tangents at the tip). Analytic Jacobians (tested against finite
differences): dp_E/dx = [I, e_z x (p_E - p_R), J_arm], the last link's angular velocity [0, e_z, J_ang,arm],
and for the cylinder the tangent's own derivative d t_2/dp.

Planning: ConstrainedSpaceInformation + RRTConnect on a ProjectedStateSpace for the floor (codimension 1) and
an AtlasStateSpace for the pipe (codimension 3) (`space="auto"`; measured: the projected space found no
pipe path in 20-30 s, the atlas one in 2-5 s; the atlas found no floor path in 30 s, the projected one in
0.3-2.5 s). Validity: the same CollisionChecker (tip contact with the inspection surface allowed), a
clearance of `clearance_margin` from obstacles on common.clearance_pairs (the usual padding of a geometric
planner; 2 cm, which the pipe's passages past the valve still allow), the arm manipulability bound and the
tip inside the task workspace and region. Start = the scenario's start configuration, goal = the controller's
rest configuration at the goal (both projected on the level-vehicle manifold). The path is simplified by
OMPL's PathSimplifier (reduce vertices, shortcut, smooth, on the constrained space) and interpolated along
its geodesics. OMPL's RNG seeding from Python (RNG.setLocalSeed) does not make runs repeatable: seeds only
label runs.

Time parameterization (path-velocity decomposition, the standard for a geometric planner's output): the
path's samples are mapped to the coordinates the limits are given for, X = (s_1, s_2) (the tip's surface
coordinates; with the vehicle variant also its height and yaw). The robot stops at every waypoint of the
simplified path (the path has corners there; a rest-to-rest segment keeps the geometric path exactly, where
blending would cut the corners without a collision check). Each segment is a cubic spline X(lambda) through
its samples and is traversed with a trapezoidal profile of lambda whose speed V and acceleration A keep every
coordinate within the scenario's velocity and acceleration limits (|X_i'| V <= v_i and
|X_i'| A + |X_i''| V^2 <= a_i; vehicle height and yaw within `height_*`, `yaw_*` or the scenario's flexible-
task limits). The planned configuration is splined along the same parameter. Jerk is not bounded (a
trapezoid's acceleration steps), as in the kinematic pipelines.

Execution, three variants of one plan (VARIANTS), all in the same simulator with the same gains and plant:
* `kinematic`: the tip trajectory as a task reference of the scenario's layout (tip position, pointing)
  through the core's closed loop (loop.simulator.run); the vehicle and arm posture are the controller's null
  space, not the planned ones;
* `kinematic+vehicle`: the same, extended by the planned vehicle height and yaw (TaskSpace extras, the
  components of the control-aware planner's flexible task); the arm's remaining self-motion is still the
  controller's;
* `kinematic-joint`: the planned configuration trajectory itself, tracked by the dynamic controller Gamma_DY
  alone (tracking.DynamicTracker), the usual execution of a configuration-space plan.
`vehicle_deviation` measures how far the executed vehicle is from the planned one.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationConfig
from aerial_cap_planner.core.planning.task_space import TaskSpace
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.baselines.execution import (
    MethodResult,
    clearance_pairs,
    execution_metrics,
    goal_on_surface,
    rotation_yaw,
)


@dataclass(frozen=True)
class KinematicConfig:
    """Settings of the kinematic baseline (OMPL constrained RRTConnect on the configuration space)."""

    time_limit: float = 30.0         # s: RRTConnect budget
    simplify_time: float = 5.0       # s: PathSimplifier budget
    seed: int = 0
    space: str = "auto"              # "projected" | "atlas" | "auto" (atlas with pointing, else projected)
    delta: float = 0.05              # step of the constrained space's geodesic interpolation
    range: float = 0.0               # RRTConnect's range (0: OMPL's default, a fraction of the extent)
    tolerance: float = 1e-6          # constraint tolerance of the projection
    resolution: float = 0.005        # state validity checking resolution (fraction of the space extent)
    joint_margin: float = 0.1        # rad kept from the joint limits by the planned configurations
    clearance_margin: float = 0.02   # m kept from obstacles by the planned configurations (common.clearance_pairs)
    sample_spacing: float = 0.02     # spacing of the samples the time parameterization fits
    track_vehicle: bool = False      # used by _axis_limits; the variants set it (VARIANTS)
    height_velocity: float = 0.5     # m/s, m/s^2 (unless the scenario's flexible task gives them)
    height_acceleration: float = 1.0
    yaw_velocity: float = 1.0        # rad/s, rad/s^2 (idem)
    yaw_acceleration: float = 2.0
    hold: float = 1.0                # s held at the goal at the end of the reference
    goal_tolerance: float = 0.02     # m


class KinematicModel:
    """x = (p_R, yaw, q_A) -> q, the tip, the last link's axis and their Jacobians w.r.t. x."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.robot = scenario.robot
        self.data = self.robot.create_data()
        self.n_arm = self.robot.n_arm
        self.dim = 4 + self.n_arm
        self.surface = _SurfaceGeometry(scenario.tip_surface)

    def q(self, x: np.ndarray) -> np.ndarray:
        """Level vehicle: the quaternion (x, y, z, w) of a rotation by yaw about z."""
        q = np.empty(7 + self.n_arm)
        q[:3] = x[:3]
        q[3] = q[4] = 0.0
        q[5], q[6] = math.sin(0.5 * x[3]), math.cos(0.5 * x[3])
        q[7:] = x[4:]
        return q

    def x_of(self, q: np.ndarray) -> np.ndarray:
        return np.concatenate([q[:3], [rotation_yaw(self.robot.base_rotation(q))], q[7:]])

    def kinematics(self, x: np.ndarray):
        """(tip, last-link axis a, dp/dx (3 x dim), d omega/dx (3 x dim))."""
        q = self.q(x)
        robot = self.robot
        J = robot.tip_jacobian(self.data, q)       # also places the frames
        placement = pin.updateFramePlacement(robot.model, self.data, robot.ee_frame_id)
        p, a = placement.translation.copy(), placement.rotation[:, 0].copy()
        Jp = np.zeros((3, self.dim))
        Jw = np.zeros((3, self.dim))
        Jp[0, 0] = Jp[1, 1] = Jp[2, 2] = 1.0
        r = p - x[:3]
        Jp[0, 3], Jp[1, 3] = -r[1], r[0]           # e_z x r
        Jp[:, 4:] = J[:3, 6:]
        Jw[2, 3] = 1.0
        Jw[:, 4:] = J[3:, 6:]
        return p, a, Jp, Jw


class _SurfaceGeometry:
    """The tip surface's constants, for the constraint's hot path (plane or cylinder)."""

    def __init__(self, surface):
        self.kind = surface.kind
        if self.kind == "plane":
            self.normal = np.asarray(surface.normal, dtype=float)
            self.offset = float(surface.offset)
            self.t1, self.t2 = (np.asarray(e, dtype=float) for e in surface.basis)
        else:
            axis = np.asarray(surface.axis, dtype=float)
            self.axis = axis / np.linalg.norm(axis)
            self.center = np.asarray(surface.center, dtype=float)
            self.radius = float(surface.radius)
            a = self.axis
            self.skew = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
            self.axial = np.eye(3) - np.outer(a, a)

    def frame(self, p: np.ndarray):
        """(signed distance, unit normal n, tangents t1, t2 at the projection of p, d t2 / dp or None)."""
        if self.kind == "plane":
            return float(self.normal @ p) - self.offset, self.normal, self.t1, self.t2, None
        rel = p - self.center
        radial = self.axial @ rel
        rho = math.sqrt(float(radial @ radial))
        n = radial / rho
        t2 = self.skew @ n                               # axis x n
        dn_dp = (self.axial - np.outer(n, n)) / rho
        return rho - self.radius, n, self.axis, t2, self.skew @ dn_dp


def constraint_function(model: KinematicModel, x: np.ndarray) -> np.ndarray:
    p, a, _, _ = model.kinematics(x)
    sd, _, t1, t2, _ = model.surface.frame(p)
    if model.scenario.pointing:
        return np.array([sd, float(a @ t1), float(a @ t2)])
    return np.array([sd])


def constraint_jacobian(model: KinematicModel, x: np.ndarray) -> np.ndarray:
    p, a, Jp, Jw = model.kinematics(x)
    _, n, t1, t2, dt2 = model.surface.frame(p)
    if not model.scenario.pointing:
        return (n @ Jp)[None, :]
    # d a / dx, column j = omega_j x a
    a_dot = np.vstack([Jw[1] * a[2] - Jw[2] * a[1], Jw[2] * a[0] - Jw[0] * a[2], Jw[0] * a[1] - Jw[1] * a[0]])
    row2 = t2 @ a_dot
    if dt2 is not None:
        row2 = row2 + a @ dt2 @ Jp
    return np.vstack([n @ Jp, t1 @ a_dot, row2])


def _make_constraint(model: KinematicModel, tolerance: float):
    from ompl import base as ob

    class TipSurfaceConstraint(ob.Constraint):
        """The tip on the inspection surface (and the last link normal to it) as an OMPL constraint."""

        def __init__(self):
            super().__init__(model.dim, 3 if model.scenario.pointing else 1, tolerance)

        def function(self, x, out):
            out[:] = constraint_function(model, np.asarray(x))

        def jacobian(self, x, out):
            out[:, :] = constraint_jacobian(model, np.asarray(x))

    return TipSurfaceConstraint()


class KinematicPlanner:
    """Plans a configuration path with OMPL on the constraint manifold; one query per `plan` call."""

    def __init__(self, scenario: Scenario, config: KinematicConfig = KinematicConfig()):
        self.scenario = scenario
        self.config = config
        self.model = KinematicModel(scenario)
        self.loop = ClosedLoop.build(scenario)
        self.checker = self.loop.checker
        robot = scenario.robot
        lim = scenario.limits
        reach = float(np.linalg.norm(robot.end_effector(robot.create_data(), robot.configuration([0, 0, 0])).position)
                      ) + 0.3
        margin = config.joint_margin
        yaw = scenario.base_yaw
        self.lower = np.concatenate([lim.workspace_min - reach, [yaw - math.pi], robot.arm.lower + margin])
        self.upper = np.concatenate([lim.workspace_max + reach, [yaw + math.pi], robot.arm.upper - margin])
        self._w_data = robot.create_data()
        self.search_space = SearchSpace.of(scenario)
        if config.clearance_margin > 0:
            self._gm, self._gd, _ = clearance_pairs(robot, scenario)
            for request in self._gd.distanceRequests:
                request.enable_signed_distance = True
        self.validity_calls = 0

    def valid(self, x: np.ndarray) -> bool:
        self.validity_calls += 1
        m, scenario = self.model, self.scenario
        if np.any(x < self.lower) or np.any(x > self.upper):
            return False
        q = m.q(x)
        robot = scenario.robot
        if robot.arm_manipulability(self._w_data, q) < robot.limits.manipulability:
            return False
        tip = pin.updateFramePlacement(robot.model, self._w_data, robot.ee_frame_id).translation
        lim = scenario.limits
        if np.any(tip < lim.workspace_min) or np.any(tip > lim.workspace_max):
            return False
        s = scenario.tip_surface.coordinates(tip)
        if not self.search_space.inside(s[None, :], 0)[0]:
            return False
        if self.checker.first_collision(q) is not None:
            return False
        if self.config.clearance_margin > 0:
            pin.updateGeometryPlacements(robot.model, self._w_data, self._gm, self._gd, q)
            pin.computeDistances(self._gm, self._gd)
            if min(r.min_distance for r in self._gd.distanceResults) < self.config.clearance_margin:
                return False
        return True

    def plan(self, start_q: np.ndarray, goal_q: np.ndarray) -> dict:
        """{'solved', 'exact', 'path' (dense x samples), 'waypoints' (indices), 'planning_time_s', ...}."""
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
        cfg = self.config
        try:
            ou.RNG.setLocalSeed(int(cfg.seed))
        except Exception:   # noqa: BLE001 - older bindings: global seed only
            pass
        began = time.perf_counter()
        ambient = ob.RealVectorStateSpace(self.model.dim)
        bounds = ob.RealVectorBounds(self.model.dim)
        for i in range(self.model.dim):
            bounds.setLow(i, float(self.lower[i]))
            bounds.setHigh(i, float(self.upper[i]))
        ambient.setBounds(bounds)
        constraint = _make_constraint(self.model, cfg.tolerance)
        space = cfg.space if cfg.space != "auto" else ("atlas" if self.scenario.pointing else "projected")
        self.space_kind = space
        if space == "atlas":
            css = ob.AtlasStateSpace(ambient, constraint)
        else:
            css = ob.ProjectedStateSpace(ambient, constraint)
        css.setDelta(cfg.delta)
        csi = ob.ConstrainedSpaceInformation(css)
        setup = og.SimpleSetup(csi)
        setup.setStateValidityChecker(lambda state: self.valid(np.array([state[i] for i in range(self.model.dim)])))
        csi.setStateValidityCheckingResolution(cfg.resolution)
        xs, xg = [], []
        for q, out in ((start_q, xs), (goal_q, xg)):
            x = self.model.x_of(q)
            if not constraint.project(x):
                return {"solved": False, "reason": "could not project a start/goal onto the constraint",
                        "planning_time_s": time.perf_counter() - began}
            out.append(x)
        xs, xg = xs[0], xg[0]
        for name, x in (("start", xs), ("goal", xg)):
            if not self.valid(x):
                return {"solved": False, "reason": f"the {name} configuration is invalid",
                        "planning_time_s": time.perf_counter() - began}
        start, goal = csi.allocState(), csi.allocState()
        start.copy(xs.tolist())
        goal.copy(xg.tolist())
        setup.setStartAndGoalStates(start, goal)
        planner = og.RRTConnect(csi)
        if cfg.range > 0:
            planner.setRange(cfg.range)
        setup.setPlanner(planner)
        if space == "atlas":
            css.anchorChart(start)
            css.anchorChart(goal)
        status = setup.solve(cfg.time_limit)
        search_time = time.perf_counter() - began
        exact = bool(setup.haveExactSolutionPath())
        result = {"solved": exact, "status": str(status), "search_time_s": search_time, "space": space,
                  "validity_calls": self.validity_calls, "start_x": xs, "goal_x": xg}
        if not exact:
            result.update(reason=f"RRTConnect found no exact solution within {cfg.time_limit:g} s",
                          planning_time_s=time.perf_counter() - began)
            return result
        path = setup.getSolutionPath()
        result["raw_waypoints"] = path.getStateCount()
        simplifier = og.PathSimplifier(csi)
        simplifier.simplify(path, cfg.simplify_time)
        waypoints = [np.array([path.getState(k)[i] for i in range(self.model.dim)])
                     for k in range(path.getStateCount())]
        # Dense geodesic samples of each segment (the constrained space's own interpolation).
        dense, marks = [waypoints[0]], [0]
        for k in range(len(waypoints) - 1):
            segment = og.PathGeometric(csi)
            a, b = csi.allocState(), csi.allocState()
            a.copy(waypoints[k].tolist())
            b.copy(waypoints[k + 1].tolist())
            segment.append(a)
            segment.append(b)
            extent = float(np.linalg.norm(waypoints[k + 1] - waypoints[k]))
            segment.interpolate(max(2, int(math.ceil(extent / (cfg.delta / 2))) + 1))
            points = [np.array([segment.getState(j)[i] for i in range(self.model.dim)])
                      for j in range(segment.getStateCount())]
            dense.extend(points[1:])
            marks.append(len(dense) - 1)
        result.update(path=np.array(dense), waypoints=marks, simplified_waypoints=len(waypoints),
                      planning_time_s=time.perf_counter() - began,
                      all_valid=bool(all(self.valid(x) for x in dense)))
        return result


# ---------------------------------------------------------------------------------------- parameterization
def _axis_limits(scenario: Scenario, config: KinematicConfig) -> tuple[np.ndarray, np.ndarray]:
    v = list(scenario.limits.velocity)
    a = list(scenario.limits.acceleration)
    flexible = {c.name: c for c in scenario.flexible}
    for name, dv, da in (("base_height", config.height_velocity, config.height_acceleration),
                         ("base_yaw", config.yaw_velocity, config.yaw_acceleration)):
        if config.track_vehicle:
            c = flexible.get(name)
            v.append(c.velocity if c else dv)
            a.append(c.acceleration if c else da)
    return np.array(v, dtype=float), np.array(a, dtype=float)


def tracked_coordinates(scenario: Scenario, model: KinematicModel, path: np.ndarray, track_vehicle: bool) -> np.ndarray:
    """X = (s_1, s_2[, z_R, yaw]) of every path sample, angles unwrapped."""
    rows = []
    for x in path:
        p = model.kinematics(x)[0]
        s = scenario.tip_surface.coordinates(p)
        rows.append(np.concatenate([s, [x[2], x[3]]]) if track_vehicle else s)
    X = np.array(rows)
    for i, wrap in enumerate(tuple(scenario.tip_surface.wrap) + ((False, True) if track_vehicle else ())):
        if wrap:
            X[:, i] = np.unwrap(X[:, i])
    return X


def _trapezoid(length: float, V: float, A: float, t: np.ndarray):
    """lambda, lambda_dot, lambda_ddot of a rest-to-rest trapezoidal (or triangular) profile over `length`."""
    if length <= 0:
        z = np.zeros_like(t)
        return z, z, z
    t_acc = V / A
    if A * t_acc ** 2 > length:          # triangular
        t_acc = math.sqrt(length / A)
        V = A * t_acc
    t_flat = (length - A * t_acc ** 2) / V
    T = 2 * t_acc + t_flat
    lam = np.empty_like(t)
    lam_d = np.empty_like(t)
    lam_dd = np.empty_like(t)
    for k, tk in enumerate(np.clip(t, 0.0, T)):
        if tk < t_acc:
            lam[k], lam_d[k], lam_dd[k] = 0.5 * A * tk ** 2, A * tk, A
        elif tk < t_acc + t_flat:
            lam[k], lam_d[k], lam_dd[k] = 0.5 * A * t_acc ** 2 + V * (tk - t_acc), V, 0.0
        else:
            r = T - tk
            lam[k], lam_d[k], lam_dd[k] = length - 0.5 * A * r ** 2, A * r, -A
    return lam, lam_d, lam_dd


def trapezoid_duration(length: float, V: float, A: float) -> float:
    if length <= 0:
        return 0.0
    t_acc = V / A
    if A * t_acc ** 2 > length:
        return 2 * math.sqrt(length / A)
    return 2 * t_acc + (length - A * t_acc ** 2) / V


def parameterize(X: np.ndarray, marks: list[int], v_max: np.ndarray, a_max: np.ndarray, dt: float,
                 spacing: float, carry: np.ndarray | None = None):
    """t, X(t), X_dot(t), X_ddot(t) every dt: rest-to-rest trapezoids along cubic splines, segment by segment;
    and `carry` (per-sample values, e.g. the planned configurations) splined the same way and taken at the
    same path parameter, as [c, c_dot, c_ddot] columns (None if not given)."""
    from scipy.interpolate import CubicSpline
    times, xs, xds, xdds, carried = [], [], [], [], []
    t0 = 0.0
    for k in range(len(marks) - 1):
        seg = X[marks[k]:marks[k + 1] + 1]
        # path parameter: time at the velocity limits (max-norm of the scaled increments)
        steps = np.max(np.abs(np.diff(seg, axis=0)) / v_max, axis=1)
        keep = np.concatenate([[True], steps > 1e-12])
        seg, lam = seg[keep], np.concatenate([[0.0], np.cumsum(steps[steps > 1e-12])])
        carry_seg = carry[marks[k]:marks[k + 1] + 1][keep] if carry is not None else None
        if carry_seg is not None:
            carry_samples = np.column_stack([np.interp(np.linspace(0.0, lam[-1], max(2, int(math.ceil(
                lam[-1] / (spacing / float(v_max.max())))) + 1)), lam, carry_seg[:, i])
                for i in range(carry_seg.shape[1])])
        if lam[-1] <= 1e-9:
            continue
        # resample at about `spacing` (in the same scaled units) to keep the spline smooth
        n = max(2, int(math.ceil(lam[-1] / (spacing / float(v_max.max())))) + 1)
        grid = np.linspace(0.0, lam[-1], n)
        samples = np.column_stack([np.interp(grid, lam, seg[:, i]) for i in range(seg.shape[1])])
        spline = CubicSpline(grid, samples, axis=0, bc_type="natural") if n > 2 else None
        fine = np.linspace(0.0, lam[-1], max(200, 4 * n))
        if spline is None:
            d1 = np.tile((samples[-1] - samples[0]) / lam[-1], (fine.shape[0], 1))
            d2 = np.zeros_like(d1)
        else:
            d1, d2 = spline(fine, 1), spline(fine, 2)
        d1max = np.abs(d1).max(axis=0)
        d2max = np.abs(d2).max(axis=0)
        V = min(1.0 / max(float(np.max(d1max / v_max)), 1e-9),
                math.sqrt(float(np.min(0.5 * a_max / np.maximum(d2max, 1e-9)))))
        A = float(np.min(0.5 * a_max / np.maximum(d1max, 1e-9)))
        T = trapezoid_duration(lam[-1], V, A)
        n_t = max(1, int(math.ceil(T / dt)))
        t_local = np.arange(n_t + 1) * dt
        lam_t, lam_d, lam_dd = _trapezoid(lam[-1], V, A, t_local)
        if spline is None:
            x = samples[0] + np.outer(lam_t, d1[0])
            xd = np.outer(lam_d, d1[0])
            xdd = np.outer(lam_dd, d1[0])
        else:
            x = spline(lam_t)
            xd = spline(lam_t, 1) * lam_d[:, None]
            xdd = spline(lam_t, 1) * lam_dd[:, None] + spline(lam_t, 2) * (lam_d ** 2)[:, None]
        rows = slice(0 if not times else 1, None)
        if carry_seg is not None:
            if spline is None:
                slope = (carry_samples[-1] - carry_samples[0]) / lam[-1]
                c = carry_samples[0] + np.outer(lam_t, slope)
                cd, cdd = np.outer(lam_d, slope), np.outer(lam_dd, slope)
            else:
                cs = CubicSpline(grid, carry_samples, axis=0, bc_type="natural")
                c = cs(lam_t)
                cd = cs(lam_t, 1) * lam_d[:, None]
                cdd = cs(lam_t, 1) * lam_dd[:, None] + cs(lam_t, 2) * (lam_d ** 2)[:, None]
            carried.append(np.hstack([c, cd, cdd])[rows])
        times.append(t0 + t_local[rows])
        xs.append(x[rows])
        xds.append(xd[rows])
        xdds.append(xdd[rows])
        t0 += n_t * dt
    if not times:
        return (np.zeros(1), X[:1].copy(), np.zeros_like(X[:1]), np.zeros_like(X[:1]),
                None if carry is None else np.hstack([carry[:1], np.zeros_like(carry[:1]), np.zeros_like(carry[:1])]))
    return (np.concatenate(times), np.vstack(xs), np.vstack(xds), np.vstack(xdds),
            np.vstack(carried) if carry is not None else None)


def kinematic_reference(scenario: Scenario, task_space: TaskSpace, X, Xd, Xdd, t, hold: float, dt: float,
                        t_start: float = 0.0) -> TaskReference:
    """The task reference of the parameterized path, followed by `hold` s at its end."""
    n_hold = int(round(hold / dt))
    t_all = np.concatenate([t, t[-1] + dt * np.arange(1, n_hold + 1)]) + t_start
    x = np.vstack([X, np.tile(X[-1], (n_hold, 1))])
    xd = np.vstack([Xd, np.zeros((n_hold, X.shape[1]))])
    xdd = np.vstack([Xdd, np.zeros((n_hold, X.shape[1]))])
    return task_space.reference(t_all, x, xd, xdd)


VARIANTS = {"kinematic": False, "kinematic+vehicle": True, "kinematic-joint": False}
"""Execution variants of one kinematic plan (method name -> whether the vehicle height and yaw are tracked and
bound the parameterization): the scenario's task only (tip position, pointing) through the core's task
controller; that task extended by the planned vehicle height and yaw; or the planned configuration
trajectory itself tracked by the dynamic controller Gamma_DY alone (the usual execution of a configuration-
space plan, tracking.DynamicTracker), parameterized like the first."""


@dataclass
class KinematicReference:
    """A kinematic plan time-parameterized into a task reference the controller can track."""

    task_space: TaskSpace
    reference: TaskReference
    trajectory_time_s: float           # until the end of the motion (the hold at the goal follows)
    parameterization_time_s: float
    max_speed: list
    max_acceleration: list
    limits_velocity: list
    limits_acceleration: list
    planned_t: np.ndarray | None = None          # the planned configurations x at the reference's instants
    planned_x: np.ndarray | None = None
    planned_xd: np.ndarray | None = None
    planned_xdd: np.ndarray | None = None


@dataclass
class KinematicPlan:
    """What the kinematic pipeline hands to execution: the start state and one reference per variant."""
    scenario: str
    planned: bool
    planning_time_s: float               # search + simplification (+ the variant's parameterization, added)
    info: dict
    start: ClosedLoopState | None = None
    path: np.ndarray | None = None       # dense configuration samples x along the simplified path
    waypoints: list | None = None        # indices of the simplified path's waypoints in `path`
    references: dict = None              # variant name -> KinematicReference


def plan_kinematic(scenario: Scenario, goal_tip=None, config: KinematicConfig = KinematicConfig(),
                   variants: tuple[str, ...] = tuple(VARIANTS)) -> KinematicPlan:
    """Plan and time-parameterize (no execution). The planning time counts the search, the simplification and
    the parameterization, not the set-up (closed loop, start and goal configurations), as for the other
    methods."""
    goal_tip = scenario.goal if goal_tip is None else np.asarray(goal_tip, dtype=float)
    planner = KinematicPlanner(scenario, config)
    loop = planner.loop
    start = loop.start_state()
    try:
        goal_state = loop.rest_state(goal_on_surface(scenario, goal_tip))
    except StartStateError as exc:
        return KinematicPlan(scenario.name, False, 0.0, {"reason": str(exc)})
    result = planner.plan(start.q, goal_state.q)
    info = {k: v for k, v in result.items() if k not in ("path", "start_x", "goal_x")}
    info["config"] = asdict(config)
    if not result["solved"]:
        return KinematicPlan(scenario.name, False, result["planning_time_s"], info)
    dt = loop.simulator.config.dt
    references = {}
    for name in variants:
        began = time.perf_counter()
        track = VARIANTS[name]
        X = tracked_coordinates(scenario, planner.model, result["path"], track)
        v_max, a_max = _axis_limits(scenario, replace(config, track_vehicle=track))
        t, x, xd, xdd, planned = parameterize(X, result["waypoints"], v_max, a_max, dt, config.sample_spacing,
                                              carry=result["path"])
        task_space = loop.task_space
        if track:
            task_space = task_space.with_extra("base_height").with_extra("base_yaw")
        reference = kinematic_reference(scenario, task_space, x, xd, xdd, t, config.hold, dt, start.t)
        d = planner.model.dim
        planned, planned_d, planned_dd = planned[:, :d], planned[:, d:2 * d], planned[:, 2 * d:]
        references[name] = KinematicReference(task_space, reference, float(t[-1] - t[0]),
                                              time.perf_counter() - began, np.abs(xd).max(axis=0).tolist(),
                                              np.abs(xdd).max(axis=0).tolist(), v_max.tolist(), a_max.tolist(),
                                              t + start.t, planned, planned_d, planned_dd)
    return KinematicPlan(scenario.name, True, result["planning_time_s"], info, start, result["path"],
                         result["waypoints"], references)


def execute_reference(scenario: Scenario, start: ClosedLoopState, task_space: TaskSpace, reference: TaskReference,
                      plant_error: ModelError = ModelError(), disturbance=(0.0,) * 6):
    """Run a task reference through the closed loop without stopping at violations; (loop, motion)."""
    loop = ClosedLoop.build(scenario, plant_error=plant_error,
                            config=SimulationConfig(stop_at_violation=False, disturbance=tuple(disturbance)))
    loop.set_task_space(task_space)
    return loop, loop.simulator.run(start, reference)


def joint_reference(x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, n_arm: int):
    """(q^d, v^d, v_dot^d) of a level-vehicle configuration trajectory x = (p_R, yaw, q_A) and its derivatives,
    in Pinocchio's convention (vehicle velocity in the body frame; v_dot its time derivative)."""
    yaw = x[3]
    c, s = math.cos(yaw), math.sin(yaw)
    Rt = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    q = np.empty(7 + n_arm)
    q[:3] = x[:3]
    q[3] = q[4] = 0.0
    q[5], q[6] = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    q[7:] = x[4:]
    v = np.zeros(6 + n_arm)
    a = np.zeros(6 + n_arm)
    lin = Rt @ xd[:3]
    omega = np.array([0.0, 0.0, xd[3]])
    v[:3], v[5], v[6:] = lin, xd[3], xd[4:]
    a[:3] = Rt @ xdd[:3] - np.cross(omega, lin)
    a[5], a[6:] = xdd[3], xdd[4:]
    return q, v, a


def execute_joint_trajectory(scenario: Scenario, start: ClosedLoopState, ref: KinematicReference, hold: float,
                             plant_error: ModelError = ModelError(), disturbance=(0.0,) * 6):
    """Track the planned configuration trajectory with Gamma_DY alone; (checker, motion)."""
    from aerial_cap_planner.core.baselines.tracking import DynamicTracker
    tracker = DynamicTracker(scenario, plant_error, disturbance)
    n_arm = scenario.robot.n_arm
    n_move = ref.planned_x.shape[0]
    n_hold = int(round(hold / tracker.dt))
    q_end = joint_reference(ref.planned_x[-1], np.zeros_like(ref.planned_x[-1]), np.zeros_like(ref.planned_x[-1]),
                            n_arm)

    def reference(k: int, t: float):
        if k < n_move:
            return joint_reference(ref.planned_x[k], ref.planned_xd[k], ref.planned_xdd[k], n_arm)
        return q_end

    motion, _ = tracker.run(start.q, start.v, reference, n_move - 1 + n_hold)
    return tracker.checker, motion


def vehicle_deviation(motion, ref: KinematicReference) -> float | None:
    """Largest distance between the executed and the planned vehicle position at the same instant."""
    if ref.planned_x is None:
        return None
    planned = np.column_stack([np.interp(motion.t, ref.planned_t, ref.planned_x[:, i]) for i in range(3)])
    return float(np.linalg.norm(motion.q[:, :3] - planned, axis=1).max())


def run_kinematic(scenario: Scenario, goal_tip=None, config: KinematicConfig = KinematicConfig(),
                  plant_error: ModelError = ModelError(), disturbance=(0.0,) * 6,
                  plan: KinematicPlan | None = None, variant: str = "kinematic") -> MethodResult:
    """Plan (unless given), parameterize and execute one variant; the execution measured by execution_metrics."""
    goal_tip = scenario.goal if goal_tip is None else np.asarray(goal_tip, dtype=float)
    plan = plan or plan_kinematic(scenario, goal_tip, config, (variant,))
    if not plan.planned:
        return MethodResult(variant, scenario.name, False, plan.planning_time_s,
                            plan.info.get("reason", "no plan"), info=dict(plan.info))
    ref = plan.references[variant]
    if variant == "kinematic-joint":
        checker, motion = execute_joint_trajectory(scenario, plan.start, ref, config.hold, plant_error, disturbance)
    else:
        loop, motion = execute_reference(scenario, plan.start, ref.task_space, ref.reference, plant_error,
                                         disturbance)
        checker = loop.checker
    metrics = execution_metrics(scenario, checker, motion, goal_tip, config.goal_tolerance, tracked=True)
    info = dict(plan.info)
    info.update(max_vehicle_deviation_m=vehicle_deviation(motion, ref),
                reference_max_speed=ref.max_speed, reference_max_acceleration=ref.max_acceleration,
                limits_velocity=ref.limits_velocity, limits_acceleration=ref.limits_acceleration,
                tracked=(["configuration (Gamma_DY)"] if variant == "kinematic-joint"
                         else list(ref.task_space.controller_task().names)))
    return MethodResult(variant, scenario.name, True, plan.planning_time_s + ref.parameterization_time_s,
                        None if metrics["success"] else (metrics["violation"] or "goal not reached"),
                        ref.trajectory_time_s, motion, metrics, info)
