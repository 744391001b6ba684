"""The free flight of a lift, searched by the control-aware RRT (paper Sec. VI, Algorithm 1) in a task space without a
constraint surface.

The task is the tip's 3-D world position (surfaces.FreeSpace: coordinates = position, projection = identity),
bounded by the scenario's workspace, the pointing turned from the departing to the arriving surface's -n with the
progress along the chord from the retract point to the approach point (held before, held after), the vehicle's
yaw as the scenario's task.yaw has it: nominal, left to the null space; free, searched as in a slide (the search
space's flexible yaw); with follow a lift is refused (legs.py). The scene is the mission's with no
inspection surface: every obstacle, the surfaces of the departure and the arrival included, is an obstacle the
whole robot keeps the safety margin from, so nothing may touch during the flight.

`FlightSearch` runs ControlAwarePlanner (planner.py) on that task space from the closed-loop state after the
retract to the approach point: every edge a minimum-time task trajectory (Sec. VI-A step 1) simulated on the
closed loop (step 2) and validated with the margin, bounds, saturation and tracking (step 3); no lead, no sealed
goal test (both are grids over a surface), no flexible enlargement; the found flight shortened by the control-aware
shortcut (shortcut.py) as a slide's plan is. The RRT stops within its goal tolerance of
the approach point; a minimum-jerk line in the same task space then brings the tip onto it at rest, so the
approach along the arriving normal starts where every lift's approach starts.

Its axis bounds keep the turn within TURN_RATE: the pointing turns at beta 1.875 |p_dot . e| / L at most
(surfaces.FreeSpace), so the speed along each axis is at most TURN_RATE L / (1.875 beta sum |e_i|) (and
FLIGHT_SPEED), the acceleration likewise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
from aerial_cap_planner.core.planning.task_space import TaskSpace, minimum_jerk
from aerial_cap_planner.core.plan.result import Plan
from aerial_cap_planner.core.scene.scenario import Scenario, TaskLimits
from aerial_cap_planner.core.scene.surfaces import FreeSpace
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationResult

FREE_FLIGHT = "free_flight"     # the `surface` of a flight segment: the free-flight loop executes it
FLIGHT_SPEED = (0.5, 0.8)       # m/s, m/s^2: free flight
TURN_RATE = (0.8, 1.5)          # rad/s, rad/s^2: the pointing direction's turn during the flight
FLIGHT_MODES = ("rrt", "routes")   # an invalid straight flight: searched by the RRT, or the fixed detours (legs.py)


@dataclass(frozen=True)
class FlightScenario(Scenario):
    """The mission's scene for a free flight: no obstacle is an inspection surface, the task space is `free`."""
    free: FreeSpace | None = None

    @property
    def surface(self) -> FreeSpace:
        return self.free


def flight_limits(scenario: Scenario, free: FreeSpace) -> TaskLimits:
    """The flight's task limits (module docstring): the workspace as the region, the turn within TURN_RATE, jerk and
    snap the scenario's first surface coordinate's."""
    lim = scenario.limits
    speed, acceleration = FLIGHT_SPEED
    if free.turn_angle > 1e-9:
        e = (np.asarray(free.end) - np.asarray(free.start)) / free.length
        scale = free.length / (1.875 * free.turn_angle * float(np.abs(e).sum()))
        speed, acceleration = min(speed, TURN_RATE[0] * scale), min(acceleration, TURN_RATE[1] * scale)
    three = np.ones(3)
    return TaskLimits(lim.workspace_min.copy(), lim.workspace_max.copy(), speed * three, acceleration * three,
                      float(lim.jerk[0]) * three, float(lim.snap[0]) * three, lim.workspace_min.copy(),
                      lim.workspace_max.copy())


def flight_scenario(scenario: Scenario, free: FreeSpace) -> FlightScenario:
    """`scenario` with every obstacle a plain one (inspection off) and the free space `free` as its task space."""
    values = {f.name: getattr(scenario, f.name) for f in fields(scenario)}
    values.update(obstacles=tuple(replace(o, inspection=False) for o in scenario.obstacles),
                  inspection=replace(scenario.inspection, inspection=False), limits=flight_limits(scenario, free),
                  goal=None, corner=None, corner_length=0.0, surfaces=(), free=free)
    return FlightScenario(**values)


def placeholder_space() -> FreeSpace:
    """A FreeSpace for the shared free-flight loop, whose references are built outside it (straight lines, detours,
    re-execution): only its task's components matter there."""
    down = np.array([0.0, 0.0, -1.0])
    return FreeSpace(np.zeros(3), np.array([1.0, 0.0, 0.0]), down, down)


@dataclass
class FlightResult:
    """A searched flight: the RRT's plan and, when it succeeded, the line onto the approach point (its reference and
    simulated motion)."""
    plan: Plan
    line: SimulationResult | None = None
    line_reference: TaskReference | None = None

    @property
    def success(self) -> bool:
        return self.plan.success and self.line is not None and self.line.valid

    @property
    def reason(self) -> str:
        if not self.plan.success:
            return f"free-flight search: {self.plan.failure_reason}"
        return f"free-flight line onto the approach point: {self.line.violation}"


@dataclass
class FlightSearch:
    """The control-aware RRT over the free-flight task space (module docstring), on the shared free-flight loop."""
    scenario: Scenario
    loop: ClosedLoop                    # the free-flight loop (flight_scenario of a placeholder_space)
    config: PlannerConfig = field(default_factory=PlannerConfig)
    shortcut_attempts: int = 0          # the control-aware shortcut of the found flight, as of the slides (0: none)

    def search(self, state: ClosedLoopState, start: np.ndarray, end: np.ndarray, d0: np.ndarray,
               d1: np.ndarray, should_stop=None) -> FlightResult:
        """From `state` (the tip at rest at `start`, pointing d0) to the tip at rest at `end` pointing d1."""
        free = FreeSpace(np.asarray(start, dtype=float), np.asarray(end, dtype=float), d0, d1)
        scenario = flight_scenario(self.scenario, free)
        loop = replace(self.loop, scenario=scenario, task_space=TaskSpace.of(scenario))
        config = replace(self.config, guide="off", sealed_check="off", flexible="off", record_tree=False)
        planner = ControlAwarePlanner(loop, config)
        plan = planner.solve(state, end, should_stop)
        if plan.success and self.shortcut_attempts > 0:
            plan = shortcut(planner, plan, ShortcutConfig(attempts=self.shortcut_attempts, seed=config.seed))
        result = FlightResult(plan)
        if plan.success:
            result.line, result.line_reference = self._onto(planner, plan, end)
        return result

    def _onto(self, planner: ControlAwarePlanner, plan: Plan, end: np.ndarray):
        """A rest-to-rest minimum-jerk line in the flight's task space from the plan's last task point (the RRT
        stops within its goal tolerance) onto `end`, simulated from the plan's final state (base task)."""
        hold = plan.edges[-1]
        x0 = hold.x[-1]
        x1 = x0.copy()
        x1[:3] = end
        lim = planner.space.limits
        distance = float(np.linalg.norm(end - x0[:3]))
        duration = max(0.2, mj_time(distance, lim[0].v_max, lim[0].a_max))
        dt = planner.dt
        t = np.arange(int(round(duration / dt)) + 1) * dt
        x, xd, xdd = minimum_jerk(t, x0, x1, duration)
        state = plan.motion.final
        space = planner.space.task_space(0)
        reference = space.reference(state.t + t, x, xd, xdd)
        with planner.loop.switching_task_space(space):
            motion = planner.loop.simulator.run(state, reference)
        return motion, reference


def mj_time(distance: float, v_max: float, a_max: float) -> float:
    """Duration of a rest-to-rest minimum-jerk move over `distance` within a peak speed and acceleration
    (peaks 1.875 d / T and 5.774 d / T^2)."""
    if distance <= 0.0:
        return 0.0
    return max(1.875 * distance / v_max, math.sqrt(5.7735 * distance / a_max))
