"""Post-processing by control-aware shortcutting (the paper's future work, Sec. VIII).

A shortcut replaces the path between two vertices i < j by one local task trajectory. Because the robot's
state at j after the shortcut differs from the one the tree stored (another history, other null-space motion),
the shortcut AND every later edge, up to the hold at the goal, are re-simulated through the closed loop from
the new states and validated; the shortcut is kept only if all of that is valid and the arrival is earlier.
The result therefore stays a prediction of what the controller will do.
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.planning.planner import (
    ControlAwarePlanner,
    Edge,
    confirmation_hold,
    record_min_clearance,
    settle_at_goal,
    stitch,
)
from aerial_cap_planner.core.plan.result import Plan, path_length
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.parameters import check_fields, non_negative, param, positive
from aerial_cap_planner.core.planning.trajectory import TaskState, TrajectoryInfeasible, plan_task_trajectory


@dataclass(frozen=True)
class ShortcutConfig:
    """Attempts and wall-clock budget of the control-aware shortcut (a found plan shortened, every shortcut
    re-simulated through the closed loop and kept only if valid)."""

    attempts: int = field(default=30, metadata=param(
        help="control-aware shortcut attempts after a success (0: none)", check=non_negative))
    time_budget: float = field(default=3.0, metadata=param(
        unit="s of wall clock", help="shortcutting budget", check=positive))
    seed: int = 0

    def __post_init__(self):
        check_fields(self)


def shortcut(planner: ControlAwarePlanner, plan: Plan, config: ShortcutConfig = ShortcutConfig(),
             should_stop=None) -> Plan:
    """A shortened copy of a successful plan with its own statistics (the search's, then the shortcut's, the
    shortened motion's end and clearance); the plan itself when nothing shorter is valid. `should_stop()` ends the
    attempts early (the shortcuts accepted so far are kept)."""
    if not plan.success or len(plan.edges) < 3:
        return plan
    # Re-simulated edges switch the shared loop's task level by level (flexible task).
    with planner.loop.switching_task_space(planner.space.task_space(0)):
        return _shortcut(planner, plan, config, should_stop or (lambda: False))


def _shortcut(planner: ControlAwarePlanner, plan: Plan, config: ShortcutConfig, should_stop) -> Plan:
    began = time.perf_counter()
    rng = np.random.default_rng(config.seed)
    edges = list(plan.edges)                     # path edges, the last one the hold at the goal ...
    edges[-1] = confirmation_hold(planner, edges[-1])   # ... without its settling (done again at the end)
    states = plan.path_states.copy()             # search state of each path vertex (index 0 = start)
    before_time = _arrival(edges) - float(edges[0].t[0])
    before_length = path_length(stitch(edges, planner.space)[0].tip)
    accepted = attempts = 0
    while (attempts < config.attempts and time.perf_counter() - began < config.time_budget
           and not should_stop()):
        n_vertices = len(edges)                  # vertices 0..n_vertices-1 are edge starts; last = goal
        if n_vertices < 3:
            break
        attempts += 1
        i, j = sorted(rng.choice(n_vertices, size=2, replace=False))
        if j - i < 2:
            continue
        candidate = _try(planner, edges, states, i, j)
        if candidate is not None and _arrival(candidate[0]) < _arrival(edges) - 1e-9:
            edges, states = candidate
            accepted += 1
    trajectory, motion = stitch(edges, planner.space)
    stats = copy.deepcopy(plan.stats)      # the plan given keeps figures that describe it
    after_time = _arrival(edges) - float(edges[0].t[0])
    stats.shortcut = {
        "attempts": attempts, "accepted": accepted, "time_s": time.perf_counter() - began,
        "trajectory_time_before_s": before_time, "trajectory_time_after_s": after_time,
        "path_length_before_m": before_length, "path_length_after_m": path_length(trajectory.tip),
    }
    stats.trajectory_time_s = after_time
    stats.path_length_m = path_length(trajectory.tip)
    shortened = Plan(True, None, plan.goal, stats, start=plan.start, trajectory=trajectory, motion=motion,
                     arrival_time=_arrival(edges), path_states=states, edges=edges, tree_vertices=plan.tree_vertices,
                     tree_parents=plan.tree_parents, tree_edges=plan.tree_edges)
    settle_at_goal(planner, shortened)
    record_min_clearance(planner.loop.checker, shortened)
    return shortened


def _arrival(edges: list[Edge]) -> float:
    """Time the tip reaches the goal: the start of the final hold."""
    return float(edges[-1].t[0])


def _try(planner: ControlAwarePlanner, edges: list[Edge], states: np.ndarray, i: int, j: int):
    """Edges and vertex states with vertices i..j joined directly, re-simulated to the end; None if invalid."""
    space, dt = planner.space, planner.dt
    level = max(e.level for e in edges[i:j])
    cols = space.columns(level)
    start = edges[i].motion.state_at(0)          # edge k leaves vertex k
    try:
        trajectory = plan_task_trajectory(TaskState.from_vector(states[i][cols]),
                                          TaskState.from_vector(states[j][cols]),
                                          space.axis_limits(level), space.axis_wrap(level),
                                          quantum=planner.loop.simulator.control_period)
    except TrajectoryInfeasible:
        return None
    n = int(round(trajectory.duration / dt))
    old_duration = float(edges[j - 1].t[-1] - edges[i].t[0])
    if n * dt >= old_duration:
        return None
    t_local = np.arange(n + 1) * dt
    x, xd, xdd = trajectory.sample_state(t_local)
    if not np.all(space.inside(x, level)):
        return None
    reference = space.task_space(level).reference(start.t + t_local, x, xd, xdd)
    tips = reference.y[:, :3]
    if np.any(tips < space.workspace_min) or np.any(tips > space.workspace_max):
        return None
    new_edges = edges[:i]
    motion = _simulate(planner, level, start, reference)
    if not motion.valid:
        return None
    new_edges.append(Edge(level, reference.t, x, xd, xdd, reference, motion))
    state = motion.final
    shift = n * dt - old_duration
    for edge in edges[j:]:
        ref = edge.reference
        shifted = TaskReference(ref.t + shift, ref.y, ref.yd, ref.ydd)
        motion = _simulate(planner, edge.level, state, shifted)
        if not motion.valid:
            return None
        new_edges.append(Edge(edge.level, shifted.t, edge.x, edge.xd, edge.xdd, shifted, motion))
        state = motion.final
    if new_edges[-1].motion.tip_error[-1] > planner.config.goal_tolerance:
        return None
    new_states = np.vstack([states[:i + 1], states[j:]])
    return new_edges, new_states


def _simulate(planner: ControlAwarePlanner, level: int, start, reference: TaskReference):
    planner.loop.set_task_space(planner.space.task_space(level))
    return planner.loop.simulator.run(start, reference)
