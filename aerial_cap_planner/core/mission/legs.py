"""The legs of a mission: one continuous predicted closed-loop motion from target to target.

Every piece is a closed-loop simulation (paper Sec. V-VI: the controller tracking a task reference on the plant,
validated for collisions with the safety margin, bounds, saturation and tracking at every step), started from
the previous piece's final closed-loop state, so the mission is one motion:

- slide: the control-aware planner (Algorithm 1) on the target's surface from the current state to the target
  (its plan shortened by the control-aware shortcut when `shortcut_attempts` > 0), then `settle`: a minimum-jerk
  move in surface coordinates onto the target itself (the planner stops within its goal tolerance) and a hold
  until the tip rests within SETTLE_TOLERANCE of it;
- dwell: the surface coordinates of the target held for the target's dwell; the tip error to the target is
  measured over the whole dwell (DWELL_TOLERANCE is the figure the mission reports against);
- lift: retract along the departing surface's normal by RETRACT_DISTANCE (or the shorter RETRACT_DISTANCES when
  that is blocked; simulated on that surface's loop: only it may touch the tip), free flight of the tip's 3-D
  position to as far off the next target, then approach along the next surface's normal to contact (on the
  arriving surface's loop: only the surface arrived at may touch the tip). The flight runs on the free-flight loop
  (flight.py, segment surface FREE_FLIGHT: no inspection surface, every obstacle kept at the margin by the whole
  robot, so nothing touches). It is first a straight minimum-jerk line (the pointing turned from one normal to the
  other over it); when that simulation is invalid, with `flight` rrt (the default) the control-aware RRT searches
  the free-flight task space (flight.FlightSearch: the tip's world position within the workspace, every edge a
  simulated closed-loop motion validated with the margin), its plan shortened like a slide's and ended by a line
  onto the approach point; with `flight` routes (the ablation) fixed detours over the obstacles are tried instead
  (up to the top of the workspace, across, down; the climb and the descent straight above the ends or
  ESCAPE_OFFSETS aside; then the same crossing at the lower end's height, under the obstacles; last across at the
  start's height, then vertically), every piece a rest-to-rest line simulated and validated the same way. A flight
  neither finds fails the target with the violations named.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.mission.flight import (
    FLIGHT_MODES,
    FLIGHT_SPEED,
    FREE_FLIGHT,
    TURN_RATE,
    FlightSearch,
    flight_scenario,
    mj_time as _mj_time,
    placeholder_space,
)
from aerial_cap_planner.core.plan.result import PlannedTrajectory, concatenate_motions
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
from aerial_cap_planner.core.planning.task_space import minimum_jerk
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationResult

RETRACT_DISTANCE = 0.2        # m: the tip leaves a surface this far along its normal before flying ...
RETRACT_DISTANCES = (RETRACT_DISTANCE, 0.1)   # ... or, when that is blocked, this far (and arrives likewise)
# m: horizontal offsets of the vertical climb (from the retract point) and descent (to the approach point) of a
# detour over the top, tried in this order when the straight flight is invalid
ESCAPE_OFFSETS = ((0.0, 0.0), (0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5), (0.9, 0.0), (-0.9, 0.0),
                  (0.0, 0.9), (0.0, -0.9))
SETTLE_TOLERANCE = 2e-4       # m: the dwell starts once the tip rests this close to its target
SETTLE_LIMIT = 3.0            # s: ... waited for at most this long
DWELL_TOLERANCE = 1e-3        # m: the tip must stay this close to its target during the whole dwell
# ... and the robot this still: its vehicle within ROBOT_DWELL_TOLERANCE of where the dwell began, its joints within
# JOINT_DWELL_TOLERANCE (measured on the shipped mission: 0.42 mm and 1.2 mrad at most)
ROBOT_DWELL_TOLERANCE = 1e-3  # m
JOINT_DWELL_TOLERANCE = 5e-3  # rad
NORMAL_SPEED = (0.2, 0.5)     # m/s, m/s^2: retract and approach along the normal
ROUTE_CHECK_STEP = 0.1        # m: spacing of the rigid-pose collision checks that order the flight routes
MIN_PIECE = 0.4               # s: the shortest retract, flight or approach
PHASES = ("contact", "settle", "dwell", "retract", "flight", "approach")


@dataclass
class Segment:
    """One piece of the mission's motion: its phase, the surface whose closed loop executes it, the task
    trajectory (controller layout, levels) and the predicted motion."""
    phase: str
    surface: str
    trajectory: PlannedTrajectory
    motion: SimulationResult

    @property
    def duration(self) -> float:
        return float(self.motion.t[-1] - self.motion.t[0])


@dataclass(frozen=True)
class FlightRecord:
    """How a lift's flight was found: `method` line (the straight line), rrt (the free-flight search), routes (a
    fixed detour) or failed; the wall time from the retract's end to the approach found, the flight's duration."""
    method: str
    planning_time_s: float
    duration_s: float


@dataclass
class SurfaceLoop:
    """A surface's scenario (only it flagged inspection), closed loop, search space and planner."""
    name: str
    scenario: Scenario
    loop: ClosedLoop
    space: SearchSpace
    planner: ControlAwarePlanner


class LegFailure(RuntimeError):
    """A leg that could not be planned; `reason` says why, `segments` holds what was simulated validly."""

    def __init__(self, reason: str, segments: list | None = None):
        super().__init__(reason)
        self.reason = reason
        self.segments = segments or []


@dataclass
class Legs:
    """Builds the legs of a mission in one scene: one SurfaceLoop per inspection surface (built on first use)."""
    scenario: Scenario
    config: PlannerConfig = field(default_factory=PlannerConfig)
    loops: dict = field(default_factory=dict)
    warm_up_s: float = 0.0
    shortcut_attempts: int = 0      # control-aware shortcut of every slide's plan (shortcut.py; 0: none)
    flight: str = "rrt"             # an invalid straight flight: the free-flight search (rrt) or the detours (routes)
    last_flight: FlightRecord | None = None     # the last lift's flight

    def __post_init__(self):
        if self.flight not in FLIGHT_MODES:
            raise ValueError(f"flight must be one of {', '.join(FLIGHT_MODES)}, got {self.flight!r}")

    def surface(self, name: str) -> SurfaceLoop:
        """The loop of an inspection surface, or with FREE_FLIGHT the free-flight loop (flight.py: no inspection
        surface, nothing may touch)."""
        if name not in self.loops:
            scenario = (flight_scenario(self.scenario, placeholder_space()) if name == FREE_FLIGHT
                        else self.scenario.on_surface(name))
            loop = ClosedLoop.build(scenario)
            planner = ControlAwarePlanner(loop, self.config)
            self.loops[name] = SurfaceLoop(name, scenario, loop, SearchSpace.of(scenario), planner)
        return self.loops[name]

    def warm_up(self, name: str, state: ClosedLoopState) -> None:
        """Compile or load the kernels and build the surface's lead grids, outside the planning time."""
        began = time.perf_counter()
        self.surface(name).planner.warm_up(state)
        self.warm_up_s += time.perf_counter() - began

    @property
    def dt(self) -> float:
        return self.surface(self.scenario.inspection.name).loop.simulator.config.dt

    # ------------------------------------------------------------------ states
    def rest_state(self, name: str, tip: np.ndarray) -> ClosedLoopState:
        """The robot at rest in contact at `tip` on surface `name`, validated."""
        sl = self.surface(name)
        state = sl.loop.rest_state(tip)
        problem = sl.loop.state_problem(state.q)
        if problem:
            raise LegFailure(f"the robot cannot rest at {np.round(tip, 3).tolist()} on {name!r}: {problem}")
        return state

    # ------------------------------------------------------------------ contact pieces
    def slide(self, name: str, state: ClosedLoopState, target_tip: np.ndarray, should_stop=None) -> tuple:
        """The planner's plan on surface `name` from `state` to `target_tip`, then the settle onto the target;
        returns (segments, plan)."""
        sl = self.surface(name)
        plan = sl.planner.solve(state, target_tip, should_stop)
        if not plan.success:
            raise LegFailure(f"slide on {name!r}: {plan.failure_reason}")
        if self.shortcut_attempts > 0:
            plan = shortcut(sl.planner, plan, ShortcutConfig(attempts=self.shortcut_attempts, seed=self.config.seed))
        segments = [Segment("contact", name, plan.trajectory, plan.motion)]
        segments.append(self.settle(name, plan.motion.final, target_tip))
        return segments, plan

    def settle(self, name: str, state: ClosedLoopState, target_tip: np.ndarray) -> Segment:
        """From the current surface point onto the target (minimum jerk in surface coordinates, base task), then
        held until the tip rests within SETTLE_TOLERANCE of it (SETTLE_LIMIT at most)."""
        sl = self.surface(name)
        model = sl.loop.plant_model
        tip_now = model.end_effector(model.create_data(), state.q).position
        s0 = sl.space.surface_coordinates(tip_now)
        s1 = sl.space.surface_coordinates(target_tip)
        ds = _angle_delta(s1 - s0, sl.space.wrap[:2])
        s1 = s0 + ds
        lim = sl.scenario.limits
        duration = max(0.2, max(_mj_time(abs(d), v, a) for d, v, a in zip(ds, lim.velocity, lim.acceleration)))
        dt = self.dt
        n = int(round(duration / dt))
        n_hold = int(round(SETTLE_LIMIT / dt))
        t = np.arange(n + n_hold + 1) * dt
        x, xd, xdd = minimum_jerk(t, s0, s1, duration)
        base = sl.space.task_space(0)
        reference = base.reference(state.t + t, x, xd, xdd)
        with sl.loop.switching_task_space(base):
            motion = sl.loop.simulator.run(state, reference)
        if not motion.valid:
            raise LegFailure(f"settle on {name!r}: {motion.violation}")
        # cut the hold where the tip rests at the target (the first instant after the move within the tolerance)
        error = np.linalg.norm(motion.tip - sl.scenario.tip_surface.point(s1), axis=1)
        moving = motion.t <= state.t + duration + 1e-9
        calm = np.flatnonzero((~moving) & (error < SETTLE_TOLERANCE))
        k = int(calm[0]) if calm.size else motion.t.shape[0] - 1
        return self._segment("settle", name, reference, motion.truncated(k), state.t)

    def dwell(self, name: str, state: ClosedLoopState, target_tip: np.ndarray, duration: float) -> Segment:
        """The target's surface coordinates held for `duration` (base task)."""
        sl = self.surface(name)
        s = sl.space.surface_coordinates(target_tip)
        n = max(1, int(round(duration / self.dt)))
        t = state.t + np.arange(n + 1) * self.dt
        base = sl.space.task_space(0)
        reference = base.hold(t, s)
        with sl.loop.switching_task_space(base):
            motion = sl.loop.simulator.run(state, reference)
        if not motion.valid:
            raise LegFailure(f"dwell on {name!r}: {motion.violation}")
        return self._segment("dwell", name, reference, motion, state.t)

    # ------------------------------------------------------------------ lift
    def lift(self, from_name: str, state: ClosedLoopState, to_name: str, target_tip: np.ndarray,
             should_stop=None) -> list:
        """Retract from `from_name`, fly, approach `to_name` at `target_tip` (module docstring); the flight's record
        in `last_flight`."""
        self.last_flight = None
        if self.scenario.yaw_follow:
            raise LegFailure("a lift with task.yaw follow is not supported: its retract, straight flight and approach "
                             "hold no yaw reference")
        a, b = self.surface(from_name), self.surface(to_name)
        free = self.surface(FREE_FLIGHT)
        model = a.loop.plant_model
        tip0 = model.end_effector(model.create_data(), state.q).position
        n_a = a.scenario.tip_surface.normal_at(a.space.surface_coordinates(tip0))
        s_b = b.space.surface_coordinates(target_tip)
        p_b = b.scenario.tip_surface.point(s_b)
        n_b = b.scenario.tip_surface.normal_at(s_b)
        reasons = []
        retract, distance = self._retract(a, state, tip0, n_a, reasons)
        c0 = tip0 + distance * n_a
        began = time.perf_counter()
        cache: dict = {}
        poses = (state.q, tip0), self._arrival_pose(b, p_b)
        for distance_b in RETRACT_DISTANCES:
            u_b = p_b + distance_b * n_b
            for pieces, method in self._flights(free, b, retract.motion.final, c0, u_b, -n_a, -n_b, poses, cache,
                                                reasons, should_stop):
                approach = self._line("approach", b, pieces[-1].motion.final, u_b, p_b, -n_b, -n_b, NORMAL_SPEED)
                if approach.motion.valid:
                    self.last_flight = FlightRecord(method, time.perf_counter() - began,
                                                    sum(p.duration for p in pieces))
                    return [retract, *pieces, approach]
                reasons.append(f"approach {distance_b:g} m: {approach.motion.violation}")
                break                   # every flight ends at rest at u_b: try a shorter approach
        self.last_flight = FlightRecord("failed", time.perf_counter() - began, 0.0)
        distinct = list(dict.fromkeys(reasons))
        tried = "on every route tried" if self.flight == "routes" else "(straight line and the free-flight search)"
        raise LegFailure(f"flight from {from_name!r} to {to_name!r} blocked {tried} "
                         f"({len(reasons)} failures): {'; '.join(distinct[:3])}"
                         + (f"; ... ({len(distinct) - 3} more)" if len(distinct) > 3 else ""), [retract])

    def _flights(self, free: SurfaceLoop, b: SurfaceLoop, state: ClosedLoopState, c0: np.ndarray, u_b: np.ndarray,
                 d0: np.ndarray, d1: np.ndarray, poses: tuple, cache: dict, reasons: list, should_stop):
        """The valid flights c0 -> u_b, each as (pieces, method), cheapest first: the straight line, then the
        free-flight search (flight rrt) or the fixed detours (flight routes); violations go to `reasons`."""
        if self.flight == "routes":
            for route, turn in self._prefiltered(free, self._routes(c0, u_b), poses):
                pieces, failed = self._fly(free, state, route, turn, d0, d1, cache)
                if failed is not None:
                    reasons.append(failed)
                    continue
                yield pieces, "line" if len(route) == 2 else "routes"
            return
        pieces, failed = self._fly(free, state, [c0, u_b], 0, d0, d1, cache)
        if failed is None:
            yield pieces, "line"
            return
        reasons.append(failed)
        search = FlightSearch(self.scenario, free.loop, self.config, self.shortcut_attempts).search(
            state, c0, u_b, d0, d1, should_stop)
        if not search.success:
            reasons.append(search.reason)
            return
        plan = search.plan
        rrt = Segment("flight", FREE_FLIGHT, plan.trajectory, plan.motion)
        onto = self._segment("flight", FREE_FLIGHT, search.line_reference, search.line, plan.motion.final.t)
        yield [rrt, onto], "rrt"

    def retract(self, name: str, state: ClosedLoopState) -> Segment:
        """The tip off surface `name` along its normal from `state` (in contact or near it) to rest RETRACT_DISTANCE
        away (or the shorter RETRACT_DISTANCES when that is blocked): a mission canceled in contact ends there."""
        sl = self.surface(name)
        model = sl.loop.plant_model
        tip = model.end_effector(model.create_data(), state.q).position
        n = sl.scenario.tip_surface.normal_at(sl.space.surface_coordinates(tip))
        return self._retract(sl, state, tip, n, [])[0]

    def _retract(self, sl: SurfaceLoop, state: ClosedLoopState, tip: np.ndarray, n: np.ndarray, reasons: list):
        """(the first valid retract of RETRACT_DISTANCES along n, its distance); LegFailure naming every violation."""
        for distance in RETRACT_DISTANCES:
            retract = self._line("retract", sl, state, tip, tip + distance * n, -n, -n, NORMAL_SPEED)
            if retract.motion.valid:
                return retract, distance
            reasons.append(f"retract {distance:g} m: {retract.motion.violation}")
        raise LegFailure(f"no retract from {sl.name!r}: {'; '.join(reasons)}")

    def _arrival_pose(self, sl: SurfaceLoop, tip: np.ndarray):
        """(the rest configuration in contact at `tip`, tip) for the routes' prefilter; None where there is none."""
        try:
            return sl.loop.rest_state(tip, speed_tolerance=1e-4).q, tip
        except (ValueError, RuntimeError):
            return None

    def _prefiltered(self, sl: SurfaceLoop, routes, poses: tuple):
        """The routes, those whose every piece keeps the margin for the robot at rest at the departure (pieces up to
        the turn) and at the arrival (from the turn on), moved rigidly along it every ROUTE_CHECK_STEP, first; the
        others after them (the prefilter only orders the simulations, it rejects nothing)."""
        checked: dict = {}
        deferred = []

        def piece_clear(p, q, pose) -> bool:
            if pose is None:
                return True
            key = (tuple(np.round(p, 9)), tuple(np.round(q, 9)), id(pose))
            if key not in checked:
                q0, tip = pose
                n = max(2, int(np.ceil(np.linalg.norm(q - p) / ROUTE_CHECK_STEP)) + 1)
                checked[key] = True
                for point in np.linspace(p, q, n):
                    config = q0.copy()
                    config[:3] += point - tip
                    if sl.loop.checker.check(config) is not None:
                        checked[key] = False
                        break
            return checked[key]
        for route, turn in routes:
            clear = all(piece_clear(p, q, pose)
                        for k, (p, q) in enumerate(zip(route[:-1], route[1:]))
                        for pose in ((poses[0],) if k < turn else (poses[1],) if k > turn else poses))
            if clear:
                yield route, turn
            else:
                deferred.append((route, turn))
        yield from deferred

    def _fly(self, sl: SurfaceLoop, state: ClosedLoopState, route: list, turn: int, d0: np.ndarray,
             d1: np.ndarray, cache: dict) -> tuple:
        """The route's pieces simulated one after the other (the pointing turned d0 -> d1 on piece `turn`, held
        before and after); (pieces, None) or (None, the first violation). Pieces are cached by their route prefix:
        routes sharing a prefix share its simulation."""
        pieces, current = [], state
        for k, (p, q) in enumerate(zip(route[:-1], route[1:])):
            key = (turn > k, turn == k) + tuple(tuple(np.round(w, 9)) for w in route[:k + 2])
            if key not in cache:
                directions = (d0, d0) if k < turn else (d0, d1) if k == turn else (d1, d1)
                cache[key] = self._line("flight", sl, current, p, q, *directions, FLIGHT_SPEED)
            piece = cache[key]
            if not piece.motion.valid:
                return None, f"flight {np.round(p, 2).tolist()} -> {np.round(q, 2).tolist()}: {piece.motion.violation}"
            pieces.append(piece)
            current = piece.motion.final
        return pieces, None

    def _routes(self, p0: np.ndarray, p1: np.ndarray):
        """(waypoints, index of the piece that turns the pointing): the straight line, then detours with a
        horizontal crossing, each leaving p0 and reaching p1 vertically, first straight above (below) them, then
        from points ESCAPE_OFFSETS aside (horizontally, inside the workspace): all crossing at the top of the
        workspace (over the obstacles), then all at the lower end's height (under them)."""
        yield [p0, p1], 0
        lim = self.scenario.limits
        top = float(lim.workspace_max[2]) - 0.05
        low = min(float(p0[2]), float(p1[2]))
        levels = ([top] if top > max(p0[2], p1[2]) + 0.05 else []) + [low]

        def aside(p, offset):
            q = p + np.array([offset[0], offset[1], 0.0])
            inside = np.all(q[:2] >= lim.workspace_min[:2] + 0.05) and np.all(q[:2] <= lim.workspace_max[:2] - 0.05)
            return q if inside else None
        for level in levels:
            for o0 in ESCAPE_OFFSETS:
                e0 = aside(p0, o0)
                for o1 in ESCAPE_OFFSETS:
                    e1 = aside(p1, o1)
                    if e0 is None or e1 is None:
                        continue
                    c0, c1 = np.array([*e0[:2], level]), np.array([*e1[:2], level])
                    before, after = _distinct([p0, e0, c0]), _distinct([c1, e1, p1])
                    yield before + after, len(before) - 1
        if abs(p0[2] - p1[2]) > 1e-6:       # horizontal first, then vertical
            yield _distinct([p0, np.array([*p1[:2], p0[2]]), p1]), 0

    def _line(self, phase: str, sl: SurfaceLoop, state: ClosedLoopState, p0, p1, d0, d1, speed) -> Segment:
        """A rest-to-rest minimum-jerk line of the tip p0 -> p1, the pointing turned d0 -> d1 (base task)."""
        length = float(np.linalg.norm(p1 - p0))
        angle = float(np.arccos(np.clip(d0 @ d1, -1.0, 1.0)))
        duration = max(MIN_PIECE, _mj_time(length, *speed), _mj_time(angle, *TURN_RATE))
        dt = self.dt
        n = int(round(duration / dt))
        t = np.arange(n + 1) * dt
        p, pd, pdd = minimum_jerk(t, p0, p1, duration)
        columns = [p], [pd], [pdd]
        if sl.scenario.pointing:
            d, dd, ddd = _turn(t, d0, d1, duration)
            for c, v in zip(columns, (d, dd, ddd)):
                c.append(v)
        reference = TaskReference(state.t + t, np.hstack(columns[0]), np.hstack(columns[1]), np.hstack(columns[2]))
        base = sl.space.task_space(0)
        with sl.loop.switching_task_space(base):
            motion = sl.loop.simulator.run(state, reference)
        return self._segment(phase, sl.name, reference, motion, state.t)

    def _segment(self, phase: str, name: str, reference: TaskReference, motion: SimulationResult,
                 t0: float) -> Segment:
        sl = self.surface(name)
        n = int(round((motion.t[-1] - t0) / self.dt)) + 1
        cut = TaskReference(reference.t[:n], reference.y[:n], reference.yd[:n], reference.ydd[:n])
        components = sl.space.base.controller_task().names + sl.space.names
        return Segment(phase, name, PlannedTrajectory.join([(0, cut)], components), motion)


def _ok(segment: Segment, segments: list) -> None:
    if not segment.motion.valid:
        raise LegFailure(f"{segment.phase} at {segment.surface!r}: {segment.motion.violation}", segments[:-1])


def _distinct(points: list) -> list:
    """The points without consecutive repeats (a zero-length piece)."""
    out = [points[0]]
    for p in points[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-9:
            out.append(p)
    return out


def _angle_delta(delta: np.ndarray, wrap) -> np.ndarray:
    out = np.array(delta, dtype=float)
    for i, w in enumerate(wrap):
        if w:
            out[i] = (out[i] + np.pi) % (2 * np.pi) - np.pi
    return out


def _turn(t: np.ndarray, d0: np.ndarray, d1: np.ndarray, duration: float):
    """The unit direction d0 rotated towards d1 about their common normal by a minimum-jerk angle, with its first
    and second time derivatives."""
    axis = np.cross(d0, d1)
    sin = float(np.linalg.norm(axis))
    angle = float(np.arctan2(sin, d0 @ d1))
    n = t.shape[0]
    if angle < 1e-9:
        return np.tile(d0, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))
    if sin < 1e-9:                     # opposite directions: any axis normal to d0
        axis = np.cross(d0, [1.0, 0.0, 0.0] if abs(d0[0]) < 0.9 else [0.0, 1.0, 0.0])
    k = axis / np.linalg.norm(axis)
    phi, phid, phidd = (a[:, 0] for a in minimum_jerk(t, np.zeros(1), np.array([angle]), duration))
    e1, e2 = d0, np.cross(k, d0)       # d(phi) = cos(phi) e1 + sin(phi) e2
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    d = c * e1 + s * e2
    dperp = -s * e1 + c * e2
    dd = phid[:, None] * dperp
    ddd = phidd[:, None] * dperp - (phid ** 2)[:, None] * d
    return d, dd, ddd


def joined_motion(segments: list) -> SimulationResult:
    return concatenate_motions([s.motion for s in segments])
