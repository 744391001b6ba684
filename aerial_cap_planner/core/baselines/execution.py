"""What every method's execution is measured by, the same way for all of them.

A method (the control-aware planner, a baseline) produces a motion of the robot in the simulator: a
`SimulationResult` (records every 10 ms). `execution_metrics` measures it with the scenario's own checker and
bounds, independently of how the motion was produced:

* collisions: `CollisionChecker.first_collision` on every recorded q (tip contact with the inspection
  surface allowed, as everywhere in the core);
* input bounds: a recorded required input u_required outside [u_min, u_max] (what the controller asked for;
  the plant applied the saturated one), or the run's first violation being `input_saturation` (checked at
  every 1 ms step);
* state bounds: joint limits, joint and vehicle velocity bounds (`Plant.bounds_violation`) on every record;
* tip tracking error |p_E - p_E^d| (methods that track a reference; for NSB the reference is the reactive
  layer's own reference configuration q^d), and the contact error, the tip centre's distance from the
  surface it must stay on (inspection surface offset by the tip radius);
* clearance: the smallest distance between a robot shape and an obstacle over the records (coal distances on
  the scene's geometry, `clearance_pairs`: self-collision pairs excluded, and the arm's shapes against the
  inspection surface, which they touch or nearly touch by the task; the vehicle body against it counts);
* reaching: the final tip within the goal tolerance of the goal (on the tip surface).

`success` = the motion is valid in the sense of the core's validity test (no violation of any kind during
the whole execution, the core's 10 mm tracking bound and manipulability bound included) AND the goal is
reached at the end.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.simulation.plant import Plant
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.simulation.simulator import SimulationResult
from aerial_cap_planner.core.simulation.validity import Violation


@dataclass
class MethodResult:
    """One run of one method on one scenario (plan, then execution)."""
    method: str
    scenario: str
    planned: bool                          # a plan was found (NSB: always True, it is the loop itself)
    planning_time_s: float
    failure_reason: str | None = None
    trajectory_time_s: float | None = None  # duration of the plan until it reaches the goal
    motion: SimulationResult | None = None  # nominal execution
    metrics: dict = field(default_factory=dict)   # execution_metrics of `motion`
    info: dict = field(default_factory=dict)      # method-specific figures (iterations, states, ...)

    @property
    def success(self) -> bool:
        return bool(self.planned and self.metrics.get("success", False))


def goal_on_surface(scenario: Scenario, goal_tip: np.ndarray) -> np.ndarray:
    """The tip-centre point the goal means: the goal projected on the tip surface."""
    surface = scenario.tip_surface
    return surface.point(surface.coordinates(np.asarray(goal_tip, dtype=float)))


class ClearanceMeter:
    """Smallest robot-obstacle distance at q over `clearance_pairs` (self pairs and the arm against the
    inspection surface excluded; negative in penetration) and the pair that attains it."""

    def __init__(self, robot, scenario: Scenario):
        self.robot = robot
        self.gm, self.gd, self.pairs = clearance_pairs(robot, scenario)
        for request in self.gd.distanceRequests:
            request.enable_signed_distance = True
        self.data = robot.create_data()

    def __call__(self, q: np.ndarray) -> tuple[float, str]:
        pin.updateGeometryPlacements(self.robot.model, self.data, self.gm, self.gd, q)
        pin.computeDistances(self.gm, self.gd)
        distances = [r.min_distance for r in self.gd.distanceResults]
        k = int(np.argmin(distances))
        return float(distances[k]), f"{self.pairs[k][0]}-{self.pairs[k][1]}"


@dataclass
class _RecordScan:
    """What the records of a motion show: first collision and its pairs, first bound violation and its kinds,
    smallest clearance."""
    collision_time: float | None = None
    collision_pairs: list = field(default_factory=list)
    bound_time: float | None = None
    bound_kinds: list = field(default_factory=list)
    min_clearance: float = math.inf
    clearance_pair: str = ""

    def add_first_violation(self, first: Violation | None) -> None:
        """The simulator's own first violation (checked every step, not only at records) counts too."""
        if first is None:
            return
        if first.kind in ("joint_limit", "velocity_limit") and first.kind not in self.bound_kinds:
            self.bound_kinds.append(first.kind)
            self.bound_time = first.time if self.bound_time is None else min(self.bound_time, first.time)
        if first.kind == "collision" and self.collision_time is None:
            self.collision_time = first.time


def _scan_records(scenario: Scenario, checker: CollisionChecker, motion: SimulationResult,
                  clearance_every: int) -> _RecordScan:
    """Collisions and state bounds on every record, the clearance every `clearance_every` records and at the end."""
    robot = checker.robot
    plant = Plant(robot)
    meter = ClearanceMeter(robot, scenario)
    scan = _RecordScan()
    n = motion.t.shape[0]
    for k in range(n):
        q, t = motion.q[k], float(motion.t[k])
        pair = checker.first_collision(q)
        if pair is not None:
            if scan.collision_time is None:
                scan.collision_time = t
            name = f"{pair[0]}-{pair[1]}"
            if name not in scan.collision_pairs:
                scan.collision_pairs.append(name)
        violation = plant.bounds_violation(q, motion.v[k], t)
        if violation is not None:
            if scan.bound_time is None:
                scan.bound_time = t
            if violation.kind not in scan.bound_kinds:
                scan.bound_kinds.append(violation.kind)
        if k % clearance_every == 0 or k == n - 1:
            d, p = meter(q)
            if d < scan.min_clearance:
                scan.min_clearance, scan.clearance_pair = d, p
    return scan


def _saturation(robot, motion: SimulationResult) -> tuple[np.ndarray, float | None]:
    """Records whose required input is outside the bounds, and the first instant of saturation."""
    tol = 1e-9
    below = motion.u_required < robot.u_min - tol
    above = motion.u_required > robot.u_max + tol
    rows = np.flatnonzero(np.any(below | above, axis=1))
    when = float(motion.t[rows[0]]) if rows.size else None
    first = motion.violation
    if first is not None and first.kind == "input_saturation":
        when = first.time if when is None else min(when, first.time)
    return rows, when


def execution_metrics(scenario: Scenario, checker: CollisionChecker, motion: SimulationResult,
                      goal_tip: np.ndarray, goal_tolerance: float, tracked: bool = True,
                      clearance_every: int = 1) -> dict:
    """The figures of one executed motion (see the module docstring); plain Python values only."""
    goal = goal_on_surface(scenario, goal_tip)
    n = motion.t.shape[0]
    first = motion.violation
    scan = _scan_records(scenario, checker, motion, clearance_every)
    scan.add_first_violation(first)
    saturated_rows, saturation_time = _saturation(checker.robot, motion)
    contact = np.abs(scenario.tip_surface.signed_distance(motion.tip))
    final_distance = float(np.linalg.norm(motion.tip[-1] - goal))
    reached = final_distance <= goal_tolerance
    tip_error = motion.tip_error if tracked else None
    valid = first is None and scan.collision_time is None and saturation_time is None and scan.bound_time is None
    return {
        "success": bool(valid and reached),
        "valid": bool(valid),
        "violation": str(first) if first is not None else None,
        "violation_kind": first.kind if first is not None else None,
        "reached": bool(reached),
        "final_tip_distance_m": final_distance,
        "closest_tip_distance_m": float(np.linalg.norm(motion.tip - goal, axis=1).min()),
        "max_tip_error_m": float(tip_error.max()) if tip_error is not None and tip_error.size else None,
        "max_contact_error_m": float(contact.max()) if contact.size else None,
        "collision": scan.collision_time is not None,
        "collision_time_s": scan.collision_time,
        "collision_pairs": scan.collision_pairs,
        "input_saturation": saturation_time is not None,
        "input_saturation_time_s": saturation_time,
        "saturated_fraction": float(saturated_rows.size / max(n, 1)),
        "bound_violation": scan.bound_time is not None,
        "bound_violation_kinds": scan.bound_kinds,
        "min_clearance_m": float(scan.min_clearance),
        "min_clearance_pair": scan.clearance_pair,
        "duration_s": float(motion.t[-1] - motion.t[0]) if n else 0.0,
        "path_length_m": float(np.linalg.norm(np.diff(motion.tip, axis=0), axis=1).sum()) if n > 1 else 0.0,
    }


def clearance_pairs(robot, scenario: Scenario):
    """A geometry model of the robot and the scene whose pairs are the ones an obstacle margin applies to:
    every robot shape against every obstacle, except the arm's shapes (links, tip) against the inspection
    surface, which they touch or nearly touch by the task (link 2 ends 20 mm above the surface). The vehicle
    body keeps its pair with the inspection surface. Returns (geometry model, geometry data, [(shape,
    obstacle, parent joint)])."""
    checker = CollisionChecker(robot, scenario.obstacles)
    gm = checker.geometry_model
    gm.removeAllCollisionPairs()
    pairs = []
    for spec in robot.collision_shapes:
        rid = gm.getGeometryId(spec.name)
        joint = gm.geometryObjects[rid].parentJoint
        for obstacle in scenario.obstacles:
            if obstacle.inspection and (spec.tool_tip or joint != 1):
                continue
            gm.addCollisionPair(pin.CollisionPair(rid, gm.getGeometryId(obstacle.name)))
            pairs.append((spec.name, obstacle.name, joint))
    return gm, pin.GeometryData(gm), pairs


def rotation_yaw(R: np.ndarray) -> float:
    return float(np.arctan2(R[1, 0], R[0, 0]))


def violation_at(kind: str, t: float, detail: str, value: float = 0.0, limit: float = 0.0) -> Violation:
    return Violation(kind, float(t), float(value), float(limit), detail)
