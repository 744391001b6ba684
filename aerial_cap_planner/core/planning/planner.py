"""Control-aware motion planner: Algorithm 1 of the paper (Sec. VI), an RRT in the task state space X_y.

Each vertex holds a desired task state x_y^d and the closed-loop state reached there (robot q, v and the
controller's internal state); each edge holds the local task trajectory and the simulated motion. One
iteration: sample a task state (goal bias), take the nearest vertex by the approximate quasi-metric
(Sec. VI-B), extend = local minimum-time task trajectory (Sec. VI-A step 1) + closed-loop simulation from the
vertex's closed-loop state (step 2) + validity (step 3). The goal is reached when a vertex is at the goal
task state at rest and the robot stays valid while holding it.

Flexible task (Sec. IV): when the distance to the goal has not improved for `stall_iterations`, the
search space is enlarged by the next flexible component (vehicle height, then yaw, ...), which the planner
samples and the controller tracks. `global` (the default) enlarges it everywhere and shrinks back to the
surface coordinates once the search has come `shrink_distance` closer to the goal than where it stalled
(the paper's temporary enlargement); `local` enlarges it only for samples within `flexible_radius` of the tip
position where the search stalled. An edge planned in the smaller space hands the component back to the
controller's null space. On a wall whose scenario lists no flexible components, the vehicle's pitch and height are
the flexible components (`auto_posture`, wall_posture.py); the lead's held posture is sampled with a height that
moves and rises with the sampled tip (`_moved_posture`).

This module is free of OMPL and ROS; ompl_planner.py wraps it as an ompl.base.Planner.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.scene.collision import CollisionChecker, tip_obstruction
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
from aerial_cap_planner.core.planning.metric import LimitsArray, nearest, quasi_metric_many
from aerial_cap_planner.core.planning.neighbors import IndexConfig, VertexIndex
from aerial_cap_planner.core.planning.guide import (
    FlexibleRange,
    GuideConfig,
    Lead,
    compute_lead,
    rigid_displacement,
    rigid_rate,
)
from aerial_cap_planner.core.planning.lead_cache import compute_fast_lead, prepare_scene_lead
from aerial_cap_planner.core.planning.sealed import seal_grid, sealed_goal
from aerial_cap_planner.core.scene.surfaces import CylinderSurface
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationResult
from aerial_cap_planner.core.plan.result import (
    Plan,
    PlannedTrajectory,
    PlanStats,
    concatenate_motions,
    path_length,
)
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.parameters import check_fields, non_negative, one_of, param, positive, within
from aerial_cap_planner.core.planning.trajectory import TaskState, TrajectoryInfeasible, plan_task_trajectory


@dataclass(frozen=True)
class PlannerConfig:
    """Budgets and parameters of the control-aware planner (Algorithm 1, paper Sec. VI): time and iteration
    limits, goal bias and tolerance, RRT step, valid-prefix rule, flexible-task mode (Sec. IV)."""

    time_limit: float = field(default=30.0, metadata=param(
        unit="s of wall clock", help="search budget per query", check=positive))
    max_iterations: int = field(default=20000, metadata=param(help="search iterations per query", check=positive))
    seed: int = field(default=0, metadata=param(
        help="random seed of the search (the same query gives the same plan)", check=non_negative))
    goal_bias: float = field(default=0.1, metadata=param(
        help="probability of sampling the goal", check=within(0.0, 1.0)))
    goal_tolerance: float = field(default=0.02, metadata=param(
        unit="m", help="goal reached when the tip rests this close to the goal", check=positive))
    surface_tolerance: float = 0.03      # m: how far off the inspection surface a requested goal may be
    max_extension_time: float = 2.0      # s: local trajectories are cut to this duration (the RRT step)
    velocity_fraction: float = 0.5       # sampled task velocities within +-fraction * v_max
    hold_at_goal: float = 0.5            # s held at the goal to confirm the robot stays valid at rest
    rest_speed: float = 1e-3             # m/s, rad/s: the whole robot rests when no velocity exceeds this
    settle_limit: float = 10.0           # s: the final hold is extended until the robot rests, this long at most
    partial_edges: str = field(default="off", metadata=param(
        help="off: the paper's rule, a vertex only when the whole extension is valid; on: an invalid extension "
             "keeps its valid part (RRT 'extend')", check=one_of("on", "off")))   # the valid part ...
    prefix_backoff: float = 0.2          # ... ending this long before the violation ...
    min_extension_time: float = 0.2      # ... if that part is at least this long
    flexible: str = field(default="global", metadata=param(
        help="flexible task: enlarge the search space with the scenario's flexible components when stalled",
        check=one_of("off", "local", "global")))
    stall_iterations: int = 60           # iterations without progress before enlarging the search space
    flexible_radius: float = 0.8         # m: "local": extent of an enlargement around the stalled tip
    shrink_distance: float = 1.5         # m: "global": shrink back once this much closer to the goal
    record_tree: bool = True
    guide: str = field(default="lead", metadata=param(
        help="lead: bias part of the samples along a geometric lead through the free task region "
             "(core/planning/guide.py), computed first; lazy: the same lead, computed only once the search "
             "stalls (guide_stall iterations without getting closer to the goal); off: the paper's uniform "
             "sampling", check=one_of("off", "lead", "lazy")))
    guide_stall: int = field(default=30, metadata=param(
        help="guide lazy: iterations without progress towards the goal before the lead is computed",
        check=positive))
    guide_bias: float = field(default=0.5, metadata=param(
        help="fraction of the non-goal samples drawn along the lead", check=within(0.0, 1.0)))
    nearest: str = field(default="index", metadata=param(
        help="index: the pruned scan while the tree is small (nearest_exact_below vertices), then the pruned "
             "search over the nearest_candidates vertices of smallest distance bound, from a grid index "
             "(core/planning/neighbors.py; approximate); pruned: the scan skipping vertices whose lower bound "
             "exceeds the best estimate found, at every size (core/planning/metric.py); scan: every vertex's "
             "estimate", check=one_of("index", "pruned", "scan")))
    nearest_candidates: int = field(default=64, metadata=param(
        help="nearest index: vertices taken from the index per query", check=positive))
    nearest_exact_below: int = field(default=2000, metadata=param(
        help="nearest index: the whole tree is searched (pruned scan) while it has fewer vertices",
        check=positive))
    guide_narrow: str = field(default="on", metadata=param(
        help="on: in a passage narrower than the lead's spread, samples stay within its free width and move along "
             "the lead; off: the same spread and uniform velocities everywhere", check=one_of("on", "off")))
    guide_posture: str = field(default="on", metadata=param(
        help="on: where the robot's nominal posture does not pass, the lead tries postures of the flexible "
             "components (vehicle lowered, ...), starts the search with them and samples them along the lead "
             "within the postures that fit; off: such a passage gets the tip's lead", check=one_of("on", "off")))
    auto_posture: str = field(default="on", metadata=param(
        help="on: on a wall (an inspection plane with a horizontal normal, the last link normal to it) whose scenario "
             "lists no flexible components, the vehicle's pitch and height are flexible components of the search "
             "(core/planning/wall_posture.py); off: the scenario's components only", check=one_of("on", "off")))
    lead: str = field(default="fast", metadata=param(
        help="fast: the lead from free-space grids built once per scene (at the warm-up) and a compiled corridor A* "
             "(core/planning/lead_cache.py); reference: the first lead, a Python A* checking the cells it meets "
             "at every query (core/planning/guide.py)", check=one_of("fast", "reference")))
    sealed_check: str = field(default="on", metadata=param(
        help="on: a goal that no motion of the tip on the surface reaches from the start (walled off by obstacles "
             "and the task region's edges, a conservative test over a per-scene grid: core/planning/sealed.py) is "
             "refused before the search, naming the obstacles; off: the search spends its budget on it",
        check=one_of("on", "off")))
    rejection_memo: str = field(default="on", metadata=param(
        help="on: an extension from the same vertex towards the same sample at the same level as one already "
             "rejected (a goal sample whose nearest vertex has not changed) is rejected again without steering and "
             "simulating it: the closed loop is deterministic, so the verdict, the tree and the statistics are "
             "those of simulating it again; off: every extension is steered and simulated",
        check=one_of("on", "off")))

    def __post_init__(self):
        check_fields(self)

    @property
    def keep_valid_prefix(self) -> bool:
        return self.partial_edges == "on"


@dataclass
class Edge:
    """Local task trajectory sampled every dt (search coordinates of its level) and the simulated motion."""
    level: int
    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    reference: TaskReference
    motion: SimulationResult


class GoalError(ValueError):
    """A goal that cannot be planned for (off the surface, outside the workspace, in collision)."""


class ControlAwarePlanner:
    """Algorithm 1 on a ClosedLoop (scenario, controller, plant, collision checker)."""

    def __init__(self, loop: ClosedLoop, config: PlannerConfig = PlannerConfig()):
        self.loop = loop
        self.config = config
        self.space = SearchSpace.of(loop.scenario, automatic=config.auto_posture == "on")
        self.dt = loop.simulator.config.dt
        # task.yaw free: the yaw (level 1) is searched whatever the flexible mode
        self._levels_allowed = max(self.space.levels if config.flexible != "off" else 1, self.space.min_level + 1)

    # ------------------------------------------------------------------ goal handling
    def goal_point(self, goal_tip: np.ndarray) -> np.ndarray:
        """Search coordinates of a requested tip goal; raises GoalError when it cannot be a goal."""
        scenario = self.loop.scenario
        goal_tip = np.asarray(goal_tip, dtype=float)
        if goal_tip.shape != (3,) or not np.all(np.isfinite(goal_tip)):
            raise GoalError(f"the goal must be 3 finite numbers, got {goal_tip.tolist()}")
        off = float(scenario.surface.signed_distance(goal_tip))
        # The tip centre rests at the tip radius above the surface; accept either point within tolerance.
        if min(abs(off), abs(off - scenario.tip_radius)) > self.config.surface_tolerance:
            raise GoalError(f"the goal is {off:.3f} m off the inspection surface {scenario.inspection.name!r} "
                            f"(tolerance {self.config.surface_tolerance} m)")
        s = self.space.surface_coordinates(goal_tip)
        tip = scenario.tip_surface.point(s)
        if not self.space.inside(s[None, :], 0)[0]:
            raise GoalError(f"the goal's surface coordinates {np.round(s, 3).tolist()} are outside the task "
                            f"region {self.space.lower[:2].tolist()} .. {self.space.upper[:2].tolist()}")
        if np.any(tip < self.space.workspace_min) or np.any(tip > self.space.workspace_max):
            raise GoalError(f"the goal {np.round(tip, 3).tolist()} is outside the workspace "
                            f"{self.space.workspace_min.tolist()} .. {self.space.workspace_max.tolist()}")
        blocked = tip_obstruction(scenario, tip)
        if blocked:
            raise GoalError(f"the goal is inside obstacle {blocked!r}")
        return s

    def _lead_flexible(self) -> tuple[FlexibleRange, ...]:
        """Only the components the search may add (flexible off: none) are postures the lead may use."""
        return tuple(FlexibleRange(name, float(lo), float(hi)) for name, lo, hi in
                     zip(self.space.names, self.space.lower[2:], self.space.upper[2:]))[:self._levels_allowed - 1]

    def warm_up(self, start: ClosedLoopState) -> None:
        """Compile (or load from numba's cache) the kernels a search runs, outside any planning budget: 20 ms
        of the closed loop holding the start, and one quasi-metric evaluation and neighbour search of each kind."""
        with self.loop.switching_task_space(self.space.task_space(0)):
            tip = self.loop.plant_model.end_effector(self.loop.plant_model.create_data(), start.q).position
            t = start.t + np.arange(21) * self.loop.simulator.config.dt
            self.loop.simulator.run(start, self.loop.task_space.hold(t, self.loop.search_point(tip)))
        top = self.space.levels - 1
        n = 3 * (2 + top)
        quasi_metric_many(np.zeros((1, n)), np.ones(n), self.space.axis_limits(top), self.space.axis_wrap(top))
        for level in range(self.space.levels):
            k = 3 * (2 + level)
            columns = self.space.columns(level).astype(np.int64)
            limits = LimitsArray.of(self.space.axis_limits(level))
            nearest(np.zeros((2, 3 * (2 + top))), np.ones(k), limits, self.space.axis_wrap(level), columns=columns)
            VertexIndex(columns, limits, self.space.axis_wrap(level), IndexConfig(exact_below=1)).query(
                np.arange(2 * 3 * (2 + top), dtype=float).reshape(2, -1), 2, np.ones(k))
        self.prepare_lead()

    def prepare_lead(self) -> None:
        """The lead's per-scene grids, once per scene and process (lead_cache.py), and its kernels, and the sealed-goal
        test's grid (sealed.py): at the warm-up, and when the loop's scene changes (a live scene), outside any
        planning budget."""
        if self.config.guide != "off" and self.config.lead == "fast":
            with self.loop.switching_task_space(self.space.task_space(0)):
                self.lead_build_s = prepare_scene_lead(self.loop, self.space.lower[:2], self.space.upper[:2],
                                                       self._lead_flexible(),
                                                       GuideConfig(posture=self.config.guide_posture))
        if self.config.sealed_check == "on":
            seal_grid(self.loop, self.space.lower[:2], self.space.upper[:2], self._surface_speed())

    def _surface_speed(self) -> np.ndarray:
        return np.array([lim.v_max for lim in self.space.limits[:2]])

    # ------------------------------------------------------------------ the search
    def solve(self, start: ClosedLoopState, goal_tip: np.ndarray, should_stop=None) -> Plan:
        """Plan from a closed-loop state to a tip goal. `should_stop()` may end the search early."""
        began = time.perf_counter()
        stats = PlanStats()
        # Every query starts, and leaves the shared loop, with the base task: the search switches the
        # controller to enlarged ones (flexible task).
        with self.loop.switching_task_space(self.space.task_space(0)):
            try:
                self._check_start(start)
                goal_s = self.check_goal(goal_tip)
                self._check_sealed(start, goal_s)
            except GoalError as exc:
                stats.planning_time_s = time.perf_counter() - began
                return Plan(False, str(exc), np.asarray(goal_tip, dtype=float), stats)
            plan = _Search(self, start, goal_s, stats, should_stop).run(began)
        plan.goal = np.asarray(goal_tip, dtype=float)
        if plan.success:
            t0 = time.perf_counter()
            settle_at_goal(self, plan)
            stats.time_s["path"] += time.perf_counter() - t0
            stats.planning_time_s = time.perf_counter() - began
        record_min_clearance(self.loop.checker, plan)
        return plan

    def _check_start(self, start: ClosedLoopState) -> None:
        """GoalError when the start itself is invalid (joint limits, collision, within the margin, manipulability):
        every edge's simulation checks its first instant, so the tree could not leave such a root and the search
        would only spend its budget."""
        problem = self.loop.state_problem(start.q)
        if problem:
            raise GoalError(f"the start is not a valid state: {problem}")

    def check_goal(self, goal_tip: np.ndarray) -> np.ndarray:
        """Search coordinates of a tip goal the robot can reach and rest at; GoalError says why not."""
        goal_s = self.goal_point(goal_tip)
        self._check_goal_rest(goal_s)
        return goal_s

    def _check_sealed(self, start: ClosedLoopState, goal_s: np.ndarray) -> None:
        """sealed_check on: GoalError when no motion of the tip on the surface joins the start to the goal (sealed.py:
        a conservative test, it never refuses a goal a path reaches)."""
        if self.config.sealed_check != "on":
            return
        tip = self.loop.plant_model.end_effector(self.loop.plant_model.create_data(), start.q).position
        sealed = sealed_goal(self.loop, self.space.lower[:2], self.space.upper[:2], self._surface_speed(),
                             self.space.surface_coordinates(tip), goal_s, self.config.goal_tolerance)
        if sealed is not None:
            raise GoalError(sealed.reason())

    def _check_goal_rest(self, goal_s: np.ndarray) -> None:
        """The robot must be able to rest at the goal: its rest configuration valid (not in collision)."""
        loop = self.loop
        tip = loop.scenario.tip_surface.point(goal_s)
        try:
            state = loop.rest_state(tip)
        except StartStateError as exc:
            raise GoalError(f"the goal is unreachable: {exc}") from None
        problem = loop.state_problem(state.q)
        if problem:
            raise GoalError(f"the robot cannot rest at the goal: {problem}{loop.yaw_hint(tip)}")


class _Search:
    """One planning query: the tree and the loop of Algorithm 1."""

    def __init__(self, planner: ControlAwarePlanner, start: ClosedLoopState, goal_s: np.ndarray, stats: PlanStats,
                 should_stop):
        self.p = planner
        self.loop = planner.loop
        self.space = planner.space
        self.cfg = planner.config
        self.dt = planner.dt
        self.stats = stats
        self.should_stop = should_stop
        self.rng = np.random.default_rng(self.cfg.seed)
        self.guide_config = GuideConfig(bias=self.cfg.guide_bias, narrow=self.cfg.guide_narrow,
                                        posture=self.cfg.guide_posture)
        self.surface = planner.loop.scenario.tip_surface
        self.goal_s = goal_s
        self.goal_tip = self.loop.scenario.tip_surface.point(goal_s)
        D = self.space.dim
        self.X = np.zeros((1024, 3 * D))       # lifted task state of every vertex
        self.level = np.zeros(1024, dtype=np.int64)
        self.parent = np.full(1024, -1, dtype=np.int64)
        self.tip = np.zeros((1024, 3))
        self.states: list[ClosedLoopState] = []
        self.edges: list[Edge | None] = []
        self.n = 0
        self.enlargements: list[tuple[int, np.ndarray]] = []   # (level, tip centre) of each enlargement
        self.best_distance = math.inf
        self.last_progress = 0
        self.controller_level = -1
        self.global_level = self.space.min_level   # flexible == "global": the current level everywhere
        self.enlarged_distance = math.inf  # best goal distance when the global level was last raised
        # Per level: the columns of X the quasi-metric reads, its limits and wrapped axes (built once).
        self.metric_args = [(self.space.columns(lvl).astype(np.int64), LimitsArray.of(self.space.axis_limits(lvl)),
                             self.space.axis_wrap(lvl)) for lvl in range(self.space.levels)]
        # `pruned` is the index that never leaves its exact pruned scan.
        exact_below = self.cfg.nearest_exact_below if self.cfg.nearest == "index" else sys.maxsize
        index = IndexConfig(candidates=self.cfg.nearest_candidates, exact_below=exact_below)
        self.indexes = [VertexIndex(*args, index) for args in self.metric_args]
        # (vertex, sample bytes, level) -> the kind of the rejection its extension met (rejection_memo).
        self.rejected: dict[tuple[int, bytes, int], str] | None = {} if self.cfg.rejection_memo == "on" else None
        self._last_rejection = ""
        self._add_root(start)
        self.lead = self._compute_lead(start) if self.cfg.guide == "lead" else None
        self.lead_pending = self.cfg.guide == "lazy"
        self._enlarge_for_lead()

    # ------------------------------------------------------------------ tree
    def _grow(self):
        if self.n == self.X.shape[0]:
            self.X = np.vstack([self.X, np.zeros_like(self.X)])
            self.level = np.concatenate([self.level, np.zeros_like(self.level)])
            self.parent = np.concatenate([self.parent, np.full_like(self.parent, -1)])
            self.tip = np.vstack([self.tip, np.zeros_like(self.tip)])

    def _lifted_state(self, x_planned: np.ndarray, level: int, state: ClosedLoopState) -> np.ndarray:
        """Full search state: the planned coordinates, the others measured on the controller's reference."""
        D = self.space.dim
        x = np.zeros(3 * D)
        d = self.space.coordinates(level)
        k = d.shape[0]
        x[d] = x_planned[:k]
        x[D + d] = x_planned[k:2 * k]
        x[2 * D + d] = x_planned[2 * k:]
        if self.space.names:
            values, rates = self.space.measure_extras(state.controller.q_d, state.controller.v_d,
                                                      self.loop.plant_model)
            k0 = self.space.base.surface_dim
            for j in range(k0 + level, D):
                x[j] = values[j - k0]
                x[D + j] = rates[j - k0]
        return x

    def _add_vertex(self, x: np.ndarray, level: int, state: ClosedLoopState, parent: int, edge: Edge | None,
                    tip: np.ndarray) -> int:
        self._grow()
        i = self.n
        self.X[i] = x
        self.level[i] = level
        self.parent[i] = parent
        self.tip[i] = tip
        self.states.append(state)
        self.edges.append(edge)
        self.n += 1
        return i

    def _add_root(self, start: ClosedLoopState) -> None:
        data = self.loop.plant_model.create_data()
        tip = self.loop.plant_model.end_effector(data, start.q).position
        s = self.space.surface_coordinates(tip)
        # Algorithm 1 line 1: the initial task state by forward kinematics, at rest in the task.
        x = np.concatenate([s, np.zeros_like(s), np.zeros_like(s)])
        self._add_vertex(self._lifted_state(x, 0, start), 0, start.copy(), -1, None, tip)
        self._update_progress(0)

    def _lead_hint(self) -> str:
        """What the lead knew of a query the search did not solve: no path for the robot at rest (only for the tip
        alone) hints that none exists at this clearance."""
        if self.lead is None or self.lead.footprint != "tip":
            return ""
        tried = self.cfg.guide_posture == "on" and self.p._levels_allowed > 1
        postures = " or in any posture of its flexible components tried" if tried else ""
        return (f"; the lead found no free path for the robot at rest at its nominal posture{postures}, only for "
                f"the tip alone: the query may have no solution at clearance {self.loop.checker.margin:.3f} m")

    def _maybe_lead(self) -> None:
        """guide lazy: the lead once the search has stalled, from the root; the vertices grown so far advance its
        progress."""
        if self.lead_pending and self.stats.iterations - self.last_progress >= self.cfg.guide_stall:
            self.lead_pending = False
            self.lead = self._compute_lead(self.states[0])
            if self.lead is not None:
                for i in range(self.n):
                    self.lead.update(self.tip[i])
            self.stats.guide["iteration"] = self.stats.iterations
            self._enlarge_for_lead()

    def _compute_lead(self, start: ClosedLoopState) -> Lead | None:
        """The geometric lead from the root's tip to the goal (its cost is part of the planning time)."""
        t0 = time.perf_counter()
        budget = self.guide_config.budget_fraction * self.cfg.time_limit
        flexible = self.p._lead_flexible()
        built = None
        if self.cfg.lead == "fast":
            lead, built = compute_fast_lead(self.loop, self.X[0, :2].copy(), self.goal_s, self.space.lower[:2],
                                            self.space.upper[:2], self.guide_config, budget, flexible)
        else:
            lead = compute_lead(self.loop, start.q, self.X[0, :2].copy(), self.goal_s, self.space.lower[:2],
                                self.space.upper[:2], self.guide_config, budget, flexible)
        self.stats.time_s["guide"] = time.perf_counter() - t0
        if lead is None:
            self.stats.guide = {"lead": False, "time_s": self.stats.time_s["guide"], "budget_s": budget}
        else:
            self.stats.guide = {"lead": True, "time_s": self.stats.time_s["guide"], "length_m": lead.length_m,
                                "points": len(lead.points), "footprint": lead.footprint, "free_cells": lead.free_cells,
                                "checked_cells": lead.checked_cells}
            if lead.footprint == "posture":
                self.stats.guide["posture_components"] = list(self.space.names[:lead.posture_level])
                self.stats.guide["postures_solved"] = lead.postures_solved
        if built is not None:       # grids built inside this query (0: the scene's, from the warm-up or before)
            self.stats.guide["grid_build_s"] = built
        return lead

    def _enlarge_for_lead(self) -> None:
        """A lead through postures of the flexible components: the search has those components from the start
        where the lead needs them (instead of after stall_iterations without progress), and shrinks back only
        once shrink_distance past the last such lead point (global), or has them around those points (local)."""
        lead = self.lead
        if lead is None or lead.footprint != "posture" or not lead.needs_posture.any():
            return
        level, needed = lead.posture_level, lead.tips[lead.needs_posture]
        if self.cfg.flexible == "global":
            if level <= self.global_level:
                return
            self.global_level = level
            self.enlarged_distance = float(np.min(np.linalg.norm(needed - self.goal_tip, axis=1)))
        else:
            self.enlargements.extend((level, tip.copy()) for tip in needed)
        self._record_change("lead", level, needed[0])

    # ------------------------------------------------------------------ Algorithm 1
    def run(self, began: float) -> Plan:
        cfg, stats = self.cfg, self.stats
        deadline = began + cfg.time_limit
        solution: int | None = None
        hold: Edge | None = None
        while stats.iterations < cfg.max_iterations:
            if time.perf_counter() >= deadline or (self.should_stop is not None and self.should_stop()):
                break
            stats.iterations += 1
            x_rand, level, is_goal = self._sample()
            t0 = time.perf_counter()
            near = self._nearest(x_rand, 0 if is_goal else level)
            stats.time_s["neighbor"] += time.perf_counter() - t0
            if is_goal:
                # The goal fixes the surface coordinates only: flexible components keep their current value.
                k = self.space.base.surface_dim
                x_rand[k:self.space.dim] = self.X[near, k:self.space.dim]
            new = self._extend(near, x_rand, level)
            if new is None:
                continue
            self._update_progress(new)
            if self.lead is not None:
                self.lead.update(self.tip[new])
            if self._at_goal(new):
                hold = self._hold_at_goal(new)
                if hold is not None:
                    solution = new
                    break
            self._maybe_lead()
            self._maybe_enlarge()
        stats.planning_time_s = time.perf_counter() - began
        if solution is None:
            reason = (f"no valid path within the budget ({stats.iterations} iterations, "
                      f"{stats.planning_time_s:.1f} s); closest approach to the goal "
                      f"{stats.closest_goal_distance_m:.3f} m{self._lead_hint()}")
            return self._plan(False, reason, None, None)
        t0 = time.perf_counter()
        plan = self._plan(True, None, solution, hold)
        stats.time_s["path"] += time.perf_counter() - t0
        stats.planning_time_s = time.perf_counter() - began
        return plan

    def _sample(self) -> tuple[np.ndarray, int, bool]:
        """x_y^{d,rand}: a task state in X_y (positions in the region, velocities within the limits)."""
        space, cfg, D, k = self.space, self.cfg, self.space.dim, self.space.base.surface_dim
        if self.rng.random() < cfg.goal_bias:
            x = np.zeros(3 * D)
            x[:k] = self.goal_s
            return x, self._level_at(self.goal_tip, goal=True), True
        y = self.rng.uniform(space.lower, space.upper)
        v_max = np.array([lim.v_max for lim in space.limits])
        yd = self.rng.uniform(-1.0, 1.0, D) * cfg.velocity_fraction * v_max
        if self.lead is not None and self.rng.random() < self.guide_config.bias:
            y[:2], yd[:2], j = self._sample_along_lead(yd[:2], v_max[:2])
            self._lead_posture(j, y, yd)
        x = np.concatenate([y, yd, np.zeros(D)])
        return x, self._level_at(space.base.surface.point(y[:k])), False

    def _lead_posture(self, j: int, y: np.ndarray, yd: np.ndarray) -> None:
        """The flexible components of a sample (y, yd, in place) at surface coordinates y[:2] from lead point j: the
        posture the lead holds there, else one of its solved postures that fit, else uniform within the span of
        the postures that fit (guide_posture on). Where the nominal posture does not fit or the posture is held,
        at rest rates (a random rate would carry the vehicle out of the band that fits) but for a held height,
        which rises with the tip (on a wall the vehicle keeps its height above the tip)."""
        flexible = self.lead.flexible_range(j)
        if flexible is None:
            return
        L = len(flexible)
        held = self.lead.posture_held is not None and bool(np.all(np.isfinite(self.lead.posture_held[j])))
        if held:
            y[2:2 + L] = self.lead.posture_held[j]
        elif self.lead.posture_choices is not None:
            choices = self.lead.posture_choices[j]
            y[2:2 + L] = choices[self.rng.integers(len(choices))]
        else:
            y[2:2 + L] = self.rng.uniform(flexible[:, 0], flexible[:, 1])
        y[2:2 + L] = self._moved_posture(y[2:2 + L], self.lead.points[j], y[:2])
        if self.lead.needs_posture[j] or held:
            yd[2:2 + L] = 0.0
            rise = float(rigid_rate(self.surface, yd[:2])[2])
            for c, name in enumerate(self.space.names[:L]):
                if name == "base_height":
                    yd[2 + c] = rise

    def _moved_posture(self, values: np.ndarray, lead_point: np.ndarray, s: np.ndarray) -> np.ndarray:
        """A posture of the lead point, for a sample at surface coordinates s near it: a held height moves with the
        rigid move of the robot from the lead point's tip to s, as the lead's footprint moves it (on a wall, the
        vehicle stays as high above the tip; on a floor the move is level and the values are unchanged)."""
        rise = float(rigid_displacement(self.surface, lead_point, s)[2])
        if rise == 0.0:
            return values
        values = values.copy()
        for k, name in enumerate(self.space.names[:len(values)]):
            if name == "base_height":
                values[k] = np.clip(values[k] + rise, self.space.lower[2 + k], self.space.upper[2 + k])
        return values

    def _sample_along_lead(self, yd: np.ndarray, v_max: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Surface coordinates near the lead, a little ahead of the tree's progress along it, and their rates: in
        a passage narrower than the spread the sampled velocity follows the lead (a random sideways velocity would
        carry the local trajectory into the walls), elsewhere it is the uniform one; and the lead point's index."""
        surface = self.loop.scenario.tip_surface
        metric = np.array([1.0, surface.radius if isinstance(surface, CylinderSurface) else 1.0])
        j = self.lead.sample(self.rng, self.guide_config)
        s = self.lead.points[j] + self.rng.normal(0.0, self.lead.spread[j], 2) / metric
        tangent = self.lead.direction(j, metric) / metric
        if self.lead.narrow(j, self.guide_config) and np.any(tangent):
            speed = self.rng.uniform(0.0, self.cfg.velocity_fraction) / np.max(np.abs(tangent) / v_max)
            yd = speed * tangent
        return np.clip(s, self.space.lower[:2], self.space.upper[:2]), yd, j

    def _level_at(self, tip: np.ndarray, goal: bool = False) -> int:
        """Search level of a sample at this tip position (flexible task, Sec. IV)."""
        if self.cfg.flexible == "global":
            return self.global_level
        if goal or not self.enlargements:
            return self.space.min_level
        level = self.space.min_level
        for lvl, centre in self.enlargements:
            if np.linalg.norm(tip - centre) <= self.cfg.flexible_radius:
                level = max(level, lvl)
        return level

    def _nearest(self, x_rand: np.ndarray, level: int) -> int:
        """The vertex with the smallest quasi-metric to x_rand (Sec. VI-B): by the index (approximate on large
        trees), the pruned scan or the full one."""
        cols, limits, wrap = self.metric_args[level]
        if self.cfg.nearest == "scan":
            return int(np.argmin(quasi_metric_many(self.X[:self.n], x_rand[cols], limits, wrap, columns=cols)))
        answer = self.indexes[level].query(self.X, self.n, x_rand[cols])
        self.stats.metric_evaluations += answer.evaluated
        self.stats.indexed_queries += answer.indexed
        self.stats.certified_queries += answer.indexed and answer.certified
        return answer.row

    def _extend(self, near: int, x_rand: np.ndarray, level: int) -> int | None:
        """Steering method (Sec. VI-A): steer (local trajectory), propagate (closed-loop simulation), accept
        (validity; with partial_edges on, the valid prefix of an invalid motion); the new vertex or None. With
        rejection_memo on, an extension already rejected (same vertex, sample and level) is rejected again at once
        with the kind it met: steering and simulation are deterministic functions of the vertex's closed-loop state
        and the sample, so nothing but the time differs (test_planning_floor.py)."""
        t0 = time.perf_counter()
        key = None
        if self.rejected is not None:
            key = (near, x_rand.tobytes(), level)
            kind = self.rejected.get(key)
            if kind is not None:
                return self._reject(kind, t0)
        rejections = self.stats.rejected_nodes
        steered = self._steer(near, x_rand, level, t0)
        new = None
        if steered is not None:
            x, xd, xdd, reference = steered
            motion = self._propagate(level, self.states[near], reference, t0)
            new = self._accept(near, level, x, xd, xdd, reference, motion)
        if key is not None and self.stats.rejected_nodes > rejections:
            self.rejected[key] = self._last_rejection
        return new

    def _steer(self, near: int, x_rand: np.ndarray, level: int, t0: float):
        """Step 1: the local task trajectory from vertex `near` towards x_rand, sampled every dt, and its
        controller reference; None (rejection recorded) when infeasible or outside the task region/workspace."""
        space = self.space
        cols = space.columns(level)
        try:
            trajectory = plan_task_trajectory(TaskState.from_vector(self.X[near][cols]),
                                              TaskState.from_vector(x_rand[cols]),
                                              space.axis_limits(level), space.axis_wrap(level),
                                              quantum=self.loop.simulator.control_period)
        except TrajectoryInfeasible:
            return self._reject("trajectory", t0)
        duration = trajectory.duration
        if duration <= self.dt:
            return self._reject("duplicate", t0)
        # The duration is a whole number of controller periods: the last sample is the end state.
        n = int(round(min(duration, self.cfg.max_extension_time) / self.dt))
        t_local = np.arange(n + 1) * self.dt
        x, xd, xdd = trajectory.sample_state(t_local)
        if not np.all(space.inside(x, level)):
            return self._reject("task_region", t0)
        reference = space.task_space(level).reference(self.states[near].t + t_local, x, xd, xdd)
        tips = reference.y[:, :3]
        if np.any(tips < space.workspace_min) or np.any(tips > space.workspace_max):
            return self._reject("workspace", t0)
        return x, xd, xdd, reference

    def _propagate(self, level: int, start: ClosedLoopState, reference: TaskReference, t0: float
                   ) -> SimulationResult:
        """Step 2: the closed loop along the reference; steering time counted without the collision checks."""
        motion = self._simulate(level, start, reference)
        collision = motion.timing.get("collision", 0.0)
        self.stats.time_s["collision"] += collision
        self.stats.time_s["steering"] += time.perf_counter() - t0 - collision
        return motion

    def _accept(self, near: int, level: int, x, xd, xdd, reference: TaskReference,
                motion: SimulationResult) -> int | None:
        """Step 3: a valid motion becomes a vertex; an invalid one is rejected (the paper's rule, the default) or,
        with partial_edges on, its valid prefix becomes one if long enough."""
        stats, start = self.stats, self.states[near]
        end = x.shape[0] - 1
        if not motion.valid:
            kind = motion.violation.kind
            stats.rejections[kind] = stats.rejections.get(kind, 0) + 1
            k = self._valid_prefix(motion)
            if k is None:
                stats.rejected_nodes += 1
                self._last_rejection = kind
                return None
            stats.partial_extensions += 1
            motion = motion.truncated(k)
            end = int(round((motion.t[-1] - start.t) / self.dt))
            reference = TaskReference(reference.t[:end + 1], reference.y[:end + 1], reference.yd[:end + 1],
                                      reference.ydd[:end + 1])
        x_end = np.concatenate([x[end], xd[end], xdd[end]])
        state = motion.final
        edge = Edge(level, reference.t, x[:end + 1], xd[:end + 1], xdd[:end + 1], reference, motion)
        new = self._add_vertex(self._lifted_state(x_end, level, state), level, state, near, edge, reference.y[-1, :3])
        stats.accepted_nodes += 1
        return new

    def _valid_prefix(self, motion: SimulationResult) -> int | None:
        """Index of the last record at least `prefix_backoff` before the violation, if the prefix is long enough."""
        cfg = self.cfg
        if not cfg.keep_valid_prefix:
            return None
        t_stop = motion.violation.time - cfg.prefix_backoff
        k = int(np.searchsorted(motion.t, t_stop, side="right")) - 1
        if k < 1 or motion.t[k] - motion.t[0] < cfg.min_extension_time:
            return None
        return k

    def _simulate(self, level: int, start: ClosedLoopState, reference: TaskReference) -> SimulationResult:
        """Closed-loop simulation with the controller tracking the task of this search level."""
        if level != self.controller_level:
            self.loop.set_task_space(self.space.task_space(level))
            self.controller_level = level
        return self.loop.simulator.run(start, reference)

    def _reject(self, reason: str, t0: float) -> None:
        self._last_rejection = reason
        self.stats.rejected_nodes += 1
        self.stats.rejections[reason] = self.stats.rejections.get(reason, 0) + 1
        self.stats.time_s["steering"] += time.perf_counter() - t0
        return None

    # ------------------------------------------------------------------ goal
    def _update_progress(self, i: int) -> None:
        distance = float(np.linalg.norm(self.tip[i] - self.goal_tip))
        if distance < self.stats.closest_goal_distance_m:
            self.stats.closest_goal_distance_m = distance
        if distance < self.best_distance - 0.05:
            self.best_distance = distance
            self.last_progress = self.stats.iterations
            lowest = self.space.min_level
            if self.global_level > lowest and distance < self.enlarged_distance - self.cfg.shrink_distance:
                # Past the place where the search was stuck: shrink back to the original task space.
                self.global_level = lowest
                self._record_change("shrink", lowest, self.tip[i])

    def _at_goal(self, i: int) -> bool:
        """The vertex's task state rests (planned coordinates) within tolerance of the goal."""
        D = self.space.dim
        d = self.space.coordinates(int(self.level[i]))
        at_rest = np.all(np.abs(self.X[i, D + d]) < 1e-9) and np.all(np.abs(self.X[i, 2 * D + d]) < 1e-9)
        return bool(at_rest and np.linalg.norm(self.tip[i] - self.goal_tip) <= self.cfg.goal_tolerance)

    def _hold_at_goal(self, i: int) -> Edge | None:
        """Hold the goal for `hold_at_goal` s: the robot must stay valid and settle within tolerance."""
        level = int(self.level[i])
        edge = hold_edge(self.p, level, self.states[i], self.X[i][self.space.coordinates(level)],
                         self.cfg.hold_at_goal)
        self.controller_level = level
        self.stats.time_s["steering"] += edge.motion.timing.get("wall", 0.0)
        if not edge.motion.valid or edge.motion.tip_error[-1] > self.cfg.goal_tolerance:
            return None
        return edge

    # ------------------------------------------------------------------ flexible task
    def _maybe_enlarge(self) -> None:
        if self.p._levels_allowed <= 1 or self.stats.iterations - self.last_progress < self.cfg.stall_iterations:
            return
        self.last_progress = self.stats.iterations
        best = int(np.argmin(np.linalg.norm(self.tip[:self.n] - self.goal_tip, axis=1)))
        centre = self.tip[best].copy()
        if self.cfg.flexible == "global":
            if self.global_level + 1 >= self.p._levels_allowed:
                return
            self.global_level += 1
            self.enlarged_distance = self.best_distance
            level = self.global_level
        else:
            # A stall near an earlier local enlargement enlarges that region by one more component.
            level = 1 + max((lvl for lvl, c in self.enlargements
                             if np.linalg.norm(c - centre) <= self.cfg.flexible_radius), default=0)
            if level >= self.p._levels_allowed:
                return
        self.enlargements.append((level, centre))
        self._record_change("enlarge", level, centre)

    def _record_change(self, kind: str, level: int, centre: np.ndarray) -> None:
        self.stats.enlargements.append({"kind": kind, "iteration": self.stats.iterations, "level": level,
                                        "components": list(self.space.names[:level]), "center": centre.tolist()})

    # ------------------------------------------------------------------ result
    def _path(self, i: int) -> list[int]:
        path = []
        while i >= 0:
            path.append(i)
            i = int(self.parent[i])
        return path[::-1]

    def _plan(self, success: bool, reason: str | None, goal_vertex: int | None, hold: Edge | None) -> Plan:
        plan = Plan(success, reason, None, self.stats, start=self.states[0])
        if self.cfg.record_tree:
            plan.tree_vertices = self.tip[:self.n].copy()
            plan.tree_parents = self.parent[:self.n].copy()
            plan.tree_edges = [e.reference.y[::20, :3] if e is not None else np.zeros((0, 3)) for e in self.edges]
        if not success:
            return plan
        path = self._path(goal_vertex)
        plan.path_states = self.X[path].copy()
        plan.edges = [self.edges[i] for i in path[1:]] + [hold]
        plan.trajectory, plan.motion = stitch(plan.edges, self.space)
        plan.arrival_time = float(hold.t[0])
        self.stats.trajectory_time_s = plan.arrival_time - float(plan.trajectory.t[0])
        self.stats.path_length_m = path_length(plan.trajectory.tip)
        return plan


def hold_edge(planner: ControlAwarePlanner, level: int, start: ClosedLoopState, x_goal: np.ndarray,
              duration: float) -> Edge:
    """The closed loop holding the task state x_goal (planned coordinates of `level`, at rest) for `duration`
    from `start`; the motion's timing holds its wall time under "wall"."""
    t0 = time.perf_counter()
    n = max(1, int(round(duration / planner.dt)))
    t_local = np.arange(n + 1) * planner.dt
    x = np.tile(x_goal, (n + 1, 1))
    zeros = np.zeros_like(x)
    reference = planner.space.task_space(level).reference(start.t + t_local, x, zeros, zeros)
    planner.loop.set_task_space(planner.space.task_space(level))
    motion = planner.loop.simulator.run(start, reference)
    motion.timing["wall"] = time.perf_counter() - t0
    return Edge(level, start.t + t_local, x, zeros, zeros, reference, motion)


def settle_at_goal(planner: ControlAwarePlanner, plan: Plan) -> Plan:
    """Extend the final hold of a successful plan until the whole robot rests (no generalized velocity above
    `rest_speed`) or `settle_limit` has passed: the tip rests at the goal before the vehicle and arm do, as the
    null space (Sec. V) brings them to rest after it. Records the settle time (from the arrival) and the final
    speed in the plan's stats; an extension that would be invalid is not taken (the plan then ends unsettled)."""
    if not plan.success or not plan.edges:
        return plan
    cfg = planner.config
    hold = confirmation_hold(planner, plan.edges[-1])
    with planner.loop.switching_task_space(planner.space.task_space(0)):
        limit = cfg.hold_at_goal + cfg.settle_limit
        while _speed(hold.motion.final.v) > cfg.rest_speed and hold.t[-1] - hold.t[0] < limit:
            more = hold_edge(planner, hold.level, hold.motion.final, hold.x[-1], cfg.hold_at_goal)
            if not more.motion.valid:
                break
            hold = _joined(hold, more)
    plan.edges[-1] = hold
    plan.trajectory, plan.motion = stitch(plan.edges, planner.space)
    speeds = np.max(np.abs(hold.motion.v), axis=1)
    moving = np.flatnonzero(speeds > cfg.rest_speed)
    if speeds[-1] > cfg.rest_speed:
        plan.stats.settle_time_s = None
    else:
        plan.stats.settle_time_s = float(hold.motion.t[moving[-1] + 1] - hold.t[0]) if moving.size else 0.0
    plan.stats.final_speed = float(speeds[-1])
    return plan


def _speed(v: np.ndarray) -> float:
    return float(np.max(np.abs(v)))


def confirmation_hold(planner: ControlAwarePlanner, edge: Edge) -> Edge:
    """The first `hold_at_goal` seconds of a final hold (the part the search validated), its motion cut at the
    same instant: what the shortcut re-simulates before the plan is settled again."""
    n = int(round(planner.config.hold_at_goal / planner.dt)) + 1
    if edge.t.shape[0] <= n:
        return edge
    t_end = edge.t[n - 1]
    k = int(np.searchsorted(edge.motion.t, t_end + 1e-9)) - 1
    ref = edge.reference
    return Edge(edge.level, edge.t[:n], edge.x[:n], edge.xd[:n], edge.xdd[:n],
                TaskReference(ref.t[:n], ref.y[:n], ref.yd[:n], ref.ydd[:n]), edge.motion.truncated(k))


def _joined(a: Edge, b: Edge) -> Edge:
    """Two consecutive edges as one (b starts where a ends)."""
    ra, rb = a.reference, b.reference
    reference = TaskReference(np.concatenate([ra.t, rb.t[1:]]), np.vstack([ra.y, rb.y[1:]]),
                              np.vstack([ra.yd, rb.yd[1:]]), np.vstack([ra.ydd, rb.ydd[1:]]))
    return Edge(a.level, reference.t, np.vstack([a.x, b.x[1:]]), np.vstack([a.xd, b.xd[1:]]),
                np.vstack([a.xdd, b.xdd[1:]]), reference, concatenate_motions([a.motion, b.motion]))


def record_min_clearance(checker: CollisionChecker, plan: Plan) -> None:
    """The plan's smallest distance between a robot shape and an obstacle over its recorded motion (the pairs the
    safety margin applies to, CollisionChecker.clearance_at), into its stats; measured after the search, outside
    the planning time."""
    plan.stats.clearance_m = checker.margin
    if not plan.success or plan.motion is None:
        return
    best, pair = math.inf, ("", "")
    for q in plan.motion.q:
        distance, where = checker.clearance_at(q)
        if distance < best:
            best, pair = distance, where
    plan.stats.min_clearance_m = float(best)
    plan.stats.min_clearance_pair = f"{pair[0]}-{pair[1]}"


def stitch(edges: list[Edge], space: SearchSpace) -> tuple[PlannedTrajectory, SimulationResult]:
    """Consecutive edges as one planned trajectory (controller layout, all flexible columns) and one motion."""
    components = space.base.controller_task().names + space.names
    trajectory = PlannedTrajectory.join([(edge.level, edge.reference) for edge in edges], components)
    return trajectory, concatenate_motions([e.motion for e in edges])
