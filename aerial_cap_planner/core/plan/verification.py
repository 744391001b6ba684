"""Executing a plan again through the closed loop, as a user would from plan.json.

The task trajectory is taken at the file's resolution (every 10 ms), interpolated back to the controller
rate by quintic Hermite interpolation (TaskReference.interpolate), and simulated from the plan's start
state with the same controller, task levels switching where the plan switched them. The deviation from the
predicted motion measures how faithfully the file describes the motion; the verdict whether the
re-executed motion is still valid (collision-free, within every bound).
"""
from __future__ import annotations

import numpy as np

from aerial_cap_planner.core.plan.file_format import PERIOD, trajectory_from_dict, trajectory_to_dict
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.plan.result import Plan, PlannedTrajectory, replay
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.planning.task_space import scenario_base_dim


def upsample(trajectory: PlannedTrajectory, base_dim: int, dt: float) -> PlannedTrajectory:
    """The trajectory at period dt, segment by segment (samples at the same instants as the plan's)."""
    runs = []
    for level, segment in trajectory.segments(base_dim):
        n = int(round((segment.t[-1] - segment.t[0]) / dt))
        t = segment.t[0] + np.arange(n + 1) * dt
        # the segment's own end instant: t_0 + n dt rounds past it by an ulp at times, and an instant after t_N is
        # interpolated as the reference at rest there (zero rates: a jump in the reference where the task switches)
        t[-1] = segment.t[-1]
        runs.append((level, TaskReference(t, *segment.interpolate(t))))
    return PlannedTrajectory.join(runs, trajectory.components)


def max_deviation(a_t, a, b_t, b) -> float:
    """Largest |a - b| at the instants both motions recorded."""
    _, ia, ib = np.intersect1d(np.round(a_t, 6), np.round(b_t, 6), return_indices=True)
    return float(np.linalg.norm(a[ia] - b[ib], axis=1).max()) if ia.size else float("nan")


def replay_from_file_samples(loop, plan: Plan, period: float = PERIOD) -> dict:
    """Re-execute a plan from its task trajectory sampled every `period`; compare with the prediction."""
    space = SearchSpace.of(loop.scenario)
    base_dim = scenario_base_dim(loop.scenario)
    coarse = trajectory_from_dict(trajectory_to_dict(plan.trajectory.every(period), period=period))
    fine = upsample(coarse, base_dim, loop.simulator.config.dt)
    motion = replay(loop, plan.start, fine, space)
    return {
        "valid": motion.valid,
        "violation": str(motion.violation) if motion.violation else None,
        "max_tip_deviation_m": max_deviation(motion.t, motion.tip, plan.motion.t, plan.motion.tip),
        "max_tip_tracking_error_m": float(motion.tip_error.max()),
        "period_s": period,
    }
