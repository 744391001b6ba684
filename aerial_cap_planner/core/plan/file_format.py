"""plan.json: the planner's result as a file (format: docs/file_formats.md, "Plan file format").

`write_plan` writes it; `read_trajectory` reads the task trajectory back (what a user needs to execute the plan
again, as `verification.replay_from_file_samples` does).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from aerial_cap_planner.core.planning.planner import PlannerConfig
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.plan.result import Plan, PlannedTrajectory

FORMAT = "aerial_cap_planner/plan/1"
PERIOD = 0.01   # s between the samples written


def _list(array: np.ndarray):
    """Nested lists with NaN (inactive task components) written as null."""
    out = np.asarray(array, dtype=float).tolist()

    def clean(x):
        if isinstance(x, list):
            return [clean(v) for v in x]
        return None if math.isnan(x) else x
    return clean(out)


def scenario_to_dict(scenario: Scenario) -> dict:
    robot = scenario.robot
    obstacles = []
    for o in scenario.obstacles:
        entry = {"name": o.name, "type": o.kind, "inspection": o.inspection}
        if o.kind == "plane":
            entry.update(normal=np.asarray(o.normal).tolist(), offset=o.offset)
            if o.axes is not None:
                entry.update(axes=np.asarray(o.axes).tolist())
        else:
            entry.update(position=o.placement.translation.tolist(), rotation=o.placement.rotation.tolist())
            if o.kind == "box":
                entry.update(size=list(o.size))
            elif o.kind == "sphere":
                entry.update(radius=o.size[0])
            elif o.kind == "mesh":
                entry.update(file=str(o.mesh.source), scale=list(o.mesh.scale), triangles=len(o.mesh.triangles))
            else:
                entry.update(radius=o.size[0], length=o.size[1])
        obstacles.append(entry)
    surface = scenario.surface
    surface_entry = {"type": surface.kind, "obstacle": scenario.inspection.name, "tip_radius": scenario.tip_radius}
    if surface.kind == "plane":
        surface_entry.update(normal=surface.normal.tolist(), offset=float(surface.offset),
                             axes=[np.asarray(e).tolist() for e in surface.basis])
    elif surface.kind == "corner":
        surface_entry.update(obstacles=[scenario.inspection.name, scenario.corner.name],
                             normals=[surface.normal_a.tolist(), surface.normal_b.tolist()],
                             offsets=[float(surface.offset_a), float(surface.offset_b)], length=float(surface.length),
                             axis=surface.axis.tolist())
    else:
        surface_entry.update(center=surface.center.tolist(), axis=surface.axis.tolist(), radius=float(surface.radius))
    lim = scenario.limits
    return {
        "name": scenario.name,
        "source": str(scenario.source) if scenario.source else None,
        "robot": {
            "description": str(robot.source) if robot.source else None,
            "mass_kg": robot.total_mass(),
            "joints": list(robot.arm_joint_names),
            "rotors": robot.n_rotors,
            "thrust_bounds_N": [robot.actuation.f_min, robot.actuation.f_max],
            "joint_lower": robot.arm.lower.tolist(), "joint_upper": robot.arm.upper.tolist(),
            "joint_velocity": robot.arm.velocity.tolist(), "joint_effort": robot.arm.effort.tolist(),
            "limits": asdict(robot.limits),
        },
        "obstacles": obstacles,
        "surface": surface_entry,
        "task": {
            "pointing": scenario.pointing,
            "yaw": scenario.yaw,
            "corner_length": scenario.corner_length if scenario.corner is not None else None,
            "clearance": scenario.clearance,
            "region": {"min": lim.region_min.tolist(), "max": lim.region_max.tolist()},
            "workspace": {"min": lim.workspace_min.tolist(), "max": lim.workspace_max.tolist()},
            "limits": {"velocity": lim.velocity.tolist(), "acceleration": lim.acceleration.tolist(),
                       "jerk": lim.jerk.tolist(), "snap": lim.snap.tolist()},
            "flexible": [asdict(f) for f in scenario.flexible],
        },
        "initial_state": {"tip": scenario.start_tip.tolist(), "base_yaw": scenario.base_yaw},
    }


def plan_to_dict(plan: Plan, scenario: Scenario, config: PlannerConfig) -> dict:
    data = {
        "format": FORMAT,
        "success": plan.success,
        "failure_reason": plan.failure_reason,
        "goal": None if plan.goal is None else _list(plan.goal),
        "stats": plan.stats.as_dict(),
        "planner": asdict(config),
        "scenario": scenario_to_dict(scenario),
    }
    if plan.success:
        data["task_trajectory"] = trajectory_to_dict(plan.trajectory.every(PERIOD), plan.arrival_time)
        motion = plan.motion
        data["robot_trajectory"] = {
            "t": motion.t.tolist(), "q": motion.q.tolist(), "v": motion.v.tolist(), "u": motion.u.tolist(),
            "tip": motion.tip.tolist(),
        }
    if plan.tree_vertices is not None:
        data["tree"] = {
            "vertices": plan.tree_vertices.tolist(), "parents": plan.tree_parents.tolist(),
            "edges": [np.asarray(e).tolist() for e in plan.tree_edges],
        }
    return data


def write_plan(path: Path, plan: Plan, scenario: Scenario, config: PlannerConfig) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(plan_to_dict(plan, scenario, config), allow_nan=False))


def trajectory_to_dict(trajectory: PlannedTrajectory, arrival_time: float | None = None,
                       period: float = PERIOD) -> dict:
    """The `task_trajectory` entry of plan.json (NaN, an inactive component, written as null)."""
    return {
        "components": list(trajectory.components), "period_s": period, "arrival_time_s": arrival_time,
        "t": trajectory.t.tolist(), "level": trajectory.level.tolist(),
        "y": _list(trajectory.y), "yd": _list(trajectory.yd), "ydd": _list(trajectory.ydd),
    }


def trajectory_from_dict(task: dict) -> PlannedTrajectory:
    """The inverse of `trajectory_to_dict`: null entries back to NaN."""
    def array(key):
        return np.array([[np.nan if v is None else v for v in row] for row in task[key]], dtype=float)
    return PlannedTrajectory(np.asarray(task["t"], dtype=float), np.asarray(task["level"], dtype=np.int64),
                             tuple(task["components"]), array("y"), array("yd"), array("ydd"))


def read_trajectory(path: Path) -> PlannedTrajectory:
    """The task trajectory of a plan.json written by `write_plan`; ValueError for another file or a failed plan."""
    data = json.loads(Path(path).read_text())
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path}: not a plan file (expected format {FORMAT!r})")
    if "task_trajectory" not in data:
        raise ValueError(f"{path}: the plan failed ({data.get('failure_reason')}), it has no task trajectory")
    return trajectory_from_dict(data["task_trajectory"])
