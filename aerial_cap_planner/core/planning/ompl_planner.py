"""The control-aware planner as an OMPL planner (ompl.base.Planner), for SimpleSetup and ompl.tools.Benchmark.

OMPL sees the search space X_y as a RealVectorStateSpace of dimension 3 D (positions, velocities and
accelerations of the D search coordinates) and the goal as a region of tip positions. What its Python
bindings cannot express stays in our code (docs/toolchain.md): the quasi-metric nearest neighbour, vertices
that carry closed-loop robot states, the steering by closed-loop simulation. The robot's start state is
therefore given to the planner object; OMPL's start state is its task state.

Traps avoided here, all measured with OMPL 2.0.1: start states are read through a fresh
PlannerInputStates (pdef.getStartState segfaults), solve returns an ob.PlannerStatus object, states are
allocated with si.allocState, and the planner never overrides getPlannerData.
"""
from __future__ import annotations

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState
from aerial_cap_planner.core.plan.result import Plan


class TipGoal(ob.GoalRegion):
    """Tip within `threshold` of a goal position on the inspection surface (world frame)."""

    def __init__(self, si, loop: ClosedLoop, goal_tip: np.ndarray, threshold: float):
        super().__init__(si)
        self.goal_tip = np.asarray(goal_tip, dtype=float)
        self._surface = loop.scenario.tip_surface
        self._goal_on_surface = self._surface.point(self._surface.coordinates(self.goal_tip))
        self.setThreshold(float(threshold))

    def distanceGoal(self, state) -> float:
        tip = self._surface.point(np.array([state[0], state[1]]))
        return float(np.linalg.norm(tip - self._goal_on_surface))

    def isSatisfied(self, state) -> bool:
        return bool(self.distanceGoal(state) <= self.getThreshold())


class ControlAwareRRT(ob.Planner):
    """Algorithm 1 behind OMPL's planner interface; the last outcome is kept in `last_plan`."""

    def __init__(self, si, loop: ClosedLoop, start: ClosedLoopState, config: PlannerConfig = PlannerConfig(),
                 name: str = "ControlAwareRRT"):
        super().__init__(si, name)
        self.loop = loop
        self.start = start
        self.config = config
        self.last_plan: Plan | None = None

    def clear(self):
        super().clear()
        self.last_plan = None

    def solve(self, ptc):
        goal = self.getProblemDefinition().getGoal()
        if not isinstance(goal, TipGoal):
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_GOAL)
        planner = ControlAwarePlanner(self.loop, self.config)
        plan = planner.solve(self.start, goal.goal_tip, should_stop=ptc)
        self.last_plan = plan
        if not plan.success:
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_GOAL if plan.stats.iterations == 0
                                    else ob.PlannerStatus.TIMEOUT)
        si = self.getSpaceInformation()
        path = og.PathGeometric(si)
        for row in plan.path_states:
            state = si.allocState()
            for i, value in enumerate(row):
                state[i] = float(value)
            path.append(state)
        self.getProblemDefinition().addSolutionPath(path, False, 0.0, self.getName())
        return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)


def search_state_space(space: SearchSpace) -> ob.RealVectorStateSpace:
    """X_y as an OMPL space: positions within the region, velocities and accelerations within the limits."""
    D = space.dim
    state_space = ob.RealVectorStateSpace(3 * D)
    bounds = ob.RealVectorBounds(3 * D)
    for i in range(D):
        lim = space.limits[i]
        for k, (low, high) in enumerate(((space.lower[i], space.upper[i]), (-lim.v_max, lim.v_max),
                                         (-lim.a_max, lim.a_max))):
            bounds.setLow(k * D + i, float(low))
            bounds.setHigh(k * D + i, float(high))
    state_space.setBounds(bounds)
    return state_space


def simple_setup(loop: ClosedLoop, start: ClosedLoopState, goal_tip: np.ndarray,
                 config: PlannerConfig = PlannerConfig()) -> tuple[og.SimpleSetup, ControlAwareRRT]:
    """An og.SimpleSetup running the control-aware planner from `start` to `goal_tip`."""
    space = SearchSpace.of(loop.scenario)
    setup = og.SimpleSetup(search_state_space(space))
    # Validity lives in the steering method (closed-loop simulation); OMPL's own checker accepts all.
    setup.setStateValidityChecker(lambda state: True)
    si = setup.getSpaceInformation()
    root = si.allocState()
    data = loop.plant_model.create_data()
    tip = loop.plant_model.end_effector(data, start.q).position
    values, rates = space.measure_extras(start.controller.q_d, start.controller.v_d, loop.plant_model)
    x = np.zeros(3 * space.dim)
    x[:2] = space.base.coordinates(tip)
    x[2:space.dim] = values
    x[space.dim + 2:2 * space.dim] = rates
    for i, value in enumerate(x):
        root[i] = float(value)
    setup.setStartState(root)
    setup.setGoal(TipGoal(si, loop, goal_tip, config.goal_tolerance))
    planner = ControlAwareRRT(si, loop, start, config)
    setup.setPlanner(planner)
    return setup, planner
