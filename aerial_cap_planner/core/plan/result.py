"""A planner's result: the task trajectory x_y^d(t), the predicted motion, statistics, and their replay.

The task trajectory is stored in the controller's reference layout (what Gamma_IK takes): the tip position,
the pointing axis when the task has one, then every flexible component, NaN where a component is not part
of the task at that instant (its search level is lower); a sample where the level changes carries the
components of both motions it joins. Feeding it, level by level, to the same controller
from the same start state reproduces the predicted motion (`replay`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationResult
from aerial_cap_planner.core.control.tasks import COMPONENTS, TaskReference
from aerial_cap_planner.core.planning.task_space import scenario_base_dim


@dataclass
class PlannedTrajectory:
    """The planned task trajectory x_y^d(t) in the controller's reference layout (module docstring): what
    Gamma_IK tracks, level by level (flexible task, paper Sec. IV), to reproduce the predicted motion."""
    t: np.ndarray                    # (N,), every dt
    level: np.ndarray                # (N,) search level of the motion that ENDS at each sample (sample 0: first)
    components: tuple[str, ...]      # column groups of y: tip_position, [tip_pointing], flexible names
    y: np.ndarray                    # (N, m) NaN where inactive
    yd: np.ndarray
    ydd: np.ndarray

    @staticmethod
    def join(runs: list[tuple[int, TaskReference]], components: tuple[str, ...]) -> "PlannedTrajectory":
        """Consecutive references (level, reference), each starting at the previous one's last sample, as one
        trajectory; the shared sample keeps the earlier values and gains the columns the later run adds."""
        width = sum(COMPONENTS[name].dim for name in components)
        t, level, blocks = [], [], {"y": [], "yd": [], "ydd": []}
        for k, (run_level, ref) in enumerate(runs):
            rows = slice(0 if k == 0 else 1, None)
            t.append(ref.t[rows])
            level.append(np.full(ref.t[rows].shape[0], run_level))
            for name, block in blocks.items():
                values = getattr(ref, name)
                m = values.shape[1]
                if k:
                    shared = block[-1][-1, :m]
                    shared[np.isnan(shared)] = values[0][np.isnan(shared)]
                padded = np.full((values[rows].shape[0], width), np.nan)
                padded[:, :m] = values[rows]
                block.append(padded)
        return PlannedTrajectory(np.concatenate(t), np.concatenate(level), components,
                                 np.vstack(blocks["y"]), np.vstack(blocks["yd"]), np.vstack(blocks["ydd"]))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def tip(self) -> np.ndarray:
        return self.y[:, :3]

    def segments(self, base_dim: int) -> list[tuple[int, TaskReference]]:
        """Runs of constant level as controller references; consecutive runs share their boundary sample.

        `base_dim` = columns of the base task (3, or 6 with pointing); a level L adds L flexible columns."""
        out = []
        start = 0
        n = self.t.shape[0]
        while start < n - 1:
            level = int(self.level[start + 1])
            end = start + 1
            while end + 1 < n and int(self.level[end + 1]) == level:
                end += 1
            cols = slice(0, base_dim + level)
            rows = slice(start, end + 1)
            out.append((level, TaskReference(self.t[rows], self.y[rows, cols], self.yd[rows, cols],
                                             self.ydd[rows, cols])))
            start = end
        return out

    def every(self, period: float) -> "PlannedTrajectory":
        """Every k-th sample (k = period / dt, at least 1), the last one, and both samples around every
        change of level, so that the task switches at the same instant when the samples are interpolated."""
        dt = float(self.t[1] - self.t[0]) if self.t.shape[0] > 1 else period
        k = max(1, int(round(period / dt)))
        changes = np.flatnonzero(np.diff(self.level) != 0)
        idx = np.unique(np.concatenate([np.arange(0, self.t.shape[0], k), [self.t.shape[0] - 1], changes,
                                        changes + 1]))
        return PlannedTrajectory(self.t[idx], self.level[idx], self.components, self.y[idx], self.yd[idx],
                                 self.ydd[idx])


# Where a search spends its time: steering (trajectory generation and closed-loop simulation), collision checking,
# nearest-vertex search, extracting the best path, computing the geometric lead.
TIME_PARTS = ("steering", "collision", "neighbor", "path", "guide")


@dataclass
class PlanStats:
    """Figures of one planning query: budget used, tree growth, rejections by reason, where the time went,
    flexible-task enlargements and the shortcut's effect (the columns of Table I, paper Sec. VII)."""
    planning_time_s: float = 0.0
    iterations: int = 0
    accepted_nodes: int = 0
    rejected_nodes: int = 0
    partial_extensions: int = 0                         # accepted up to shortly before a violation
    metric_evaluations: int = 0                         # quasi-metric estimates computed by the neighbour searches
    indexed_queries: int = 0                            # neighbour searches over the index's candidates ...
    certified_queries: int = 0                          # ... of which known to be the exact nearest vertex
    rejections: dict = field(default_factory=dict)      # violation or reason -> count (partial ones included)
    trajectory_time_s: float = 0.0                      # until the tip rests at the goal
    path_length_m: float = 0.0                          # of the desired tip path
    time_s: dict = field(default_factory=lambda: dict.fromkeys(TIME_PARTS, 0.0))
    guide: dict | None = None                           # the geometric lead, when the search used one
    enlargements: list = field(default_factory=list)
    closest_goal_distance_m: float = math.inf
    shortcut: dict | None = None
    min_clearance_m: float | None = None                # smallest obstacle distance along the planned motion
    min_clearance_pair: str | None = None               # "shape-obstacle" attaining it
    clearance_m: float = 0.0                            # the safety margin the plan was planned with
    settle_time_s: float | None = None                  # from the arrival until the whole robot rests (None: not)
    final_speed: float | None = None                    # largest generalized velocity at the plan's end

    @property
    def time_share(self) -> dict:
        total = sum(self.time_s.values())
        return {k: (v / total if total > 0 else 0.0) for k, v in self.time_s.items()}

    def as_dict(self) -> dict:
        return {
            "planning_time_s": self.planning_time_s, "iterations": self.iterations,
            "accepted_nodes": self.accepted_nodes, "rejected_nodes": self.rejected_nodes,
            "partial_extensions": self.partial_extensions, "rejections": dict(self.rejections),
            "metric_evaluations": self.metric_evaluations,
            "indexed_queries": self.indexed_queries, "certified_queries": self.certified_queries,
            "trajectory_time_s": self.trajectory_time_s,
            "path_length_m": self.path_length_m, "time_share": self.time_share, "time_s": dict(self.time_s),
            "enlargements": list(self.enlargements),
            "closest_goal_distance_m": None if math.isinf(self.closest_goal_distance_m)
            else self.closest_goal_distance_m,
            "shortcut": self.shortcut, "guide": self.guide,
            "clearance_m": self.clearance_m,
            "min_clearance_m": self.min_clearance_m, "min_clearance_pair": self.min_clearance_pair,
            "settle_time_s": self.settle_time_s, "final_speed": self.final_speed,
        }


@dataclass
class Plan:
    """The control-aware planner's result (Algorithm 1, paper Sec. VI): success or the reason of failure, the
    task trajectory to give the controller, the predicted closed-loop motion and the statistics."""
    success: bool
    failure_reason: str | None
    goal: np.ndarray | None                 # requested tip goal (world)
    stats: PlanStats
    start: ClosedLoopState | None = None
    trajectory: PlannedTrajectory | None = None
    motion: SimulationResult | None = None  # predicted closed-loop motion, every 10 ms
    arrival_time: float | None = None       # when the task trajectory reaches the goal (then it holds)
    path_states: np.ndarray | None = None   # search states [y, y_dot, y_ddot] of the path's vertices
    edges: list = field(default_factory=list)  # planner.Edge of the path, the last one the hold at the goal
    tree_vertices: np.ndarray | None = None  # tip position (world) of every vertex
    tree_parents: np.ndarray | None = None
    tree_edges: list = field(default_factory=list)   # desired tip polyline of every edge (world)


def path_length(tip: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(tip, axis=0), axis=1).sum())


def concatenate_motions(motions: list[SimulationResult]) -> SimulationResult:
    """One predicted motion from consecutive simulations (dropping each repeated first record); task errors
    of different widths are padded with NaN."""
    def cat(name):
        arrays = [getattr(m, name) if k == 0 else getattr(m, name)[1:] for k, m in enumerate(motions)]
        if arrays[0].ndim == 2:
            width = max(a.shape[1] for a in arrays)
            arrays = [a if a.shape[1] == width else np.hstack([a, np.full((a.shape[0], width - a.shape[1]), np.nan)])
                      for a in arrays]
        return np.concatenate(arrays)
    return SimulationResult(t=cat("t"), q=cat("q"), v=cat("v"), v_dot=cat("v_dot"), u=cat("u"),
                            u_required=cat("u_required"), tip=cat("tip"), tip_desired=cat("tip_desired"),
                            task_error=cat("task_error"), controller=cat("controller"),
                            violation=next((m.violation for m in motions if m.violation), None),
                            final=motions[-1].final, steps=sum(m.steps for m in motions), dt=motions[0].dt,
                            timing={"collision": sum(m.timing.get("collision", 0.0) for m in motions)})


def replay(loop, start: ClosedLoopState, trajectory: PlannedTrajectory, search_space) -> SimulationResult:
    """Execute a planned trajectory through the closed loop of `loop`, switching the task level by level."""
    base_dim = scenario_base_dim(loop.scenario)
    state, motions = start, []
    with loop.switching_task_space(search_space.task_space(0)):
        for level, reference in trajectory.segments(base_dim):
            loop.set_task_space(search_space.task_space(level))
            motion = loop.simulator.run(state, reference)
            motions.append(motion)
            state = motion.final
            if not motion.valid and loop.simulator.config.stop_at_violation:
                break
    return concatenate_motions(motions)
