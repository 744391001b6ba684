"""`order: optimize`: an estimate of every leg's duration, and the open tour through the targets that minimises it.

The estimate of a leg from target i to target j (its motion; the dwells do not depend on the order):

- a lift (another surface, or `arrive: lift`): the durations legs.py gives its route (retract, flight with the
  pointing turned, approach; the same minimum-jerk time formula), plus the settle; the route is the straight one
  when the robot at rest at either end, moved rigidly along it, keeps the margin, the detour over the top
  otherwise (the detours beside the ends, ESCAPE_OFFSETS, are not estimated).
- a slide: the quasi-metric of the planner (metric.py: the duration of the steering method's rest-to-rest
  trajectory between the two surface points, per axis limits), stretched by the lead's detour (`lead`: the
  length of the planner's geometric lead over the straight surface distance) or not (`quasi`).

Each kind is then mapped to planned seconds by the affine fit `CALIBRATION` (intercept, slope), measured on the
shipped missions' planned legs (docs/results/2026-12-22-missions.md): the planner's slides are several times
slower than the minimum-time estimate, and the comparison between a slide and a lift needs both in the same unit.

The tour: start -> every target once -> the end (`return_to`, or a free end: an open tour), solved by OR-Tools'
routing solver (first solution by the cheapest arc, then guided local search for SOLUTION_LIMIT solutions or
`time_limit`, 0.05 s per target up to 2 s) on the matrix of estimates in milliseconds.
"""
from __future__ import annotations

import time

import numpy as np

from aerial_cap_planner.core.mission.file import Mission, MissionPoint
from aerial_cap_planner.core.mission.legs import (
    FLIGHT_SPEED,
    MIN_PIECE,
    NORMAL_SPEED,
    RETRACT_DISTANCE,
    TURN_RATE,
    Legs,
    _mj_time,
)
from aerial_cap_planner.core.planning.guide import GuideConfig
from aerial_cap_planner.core.planning.lead_cache import compute_fast_lead
from aerial_cap_planner.core.planning.metric import quasi_metric

ESTIMATES = ("lead", "quasi")
# The guided local search stops after SOLUTION_LIMIT solutions (the same tour whatever the machine's speed) or at
# the time limit, whichever comes first: 14 targets stop on the solutions (0.5 s at load 16), 40 on the time.
SOLUTION_LIMIT = 50
REST_SPEED_TOLERANCE = 1e-4   # of the rest poses the lift estimate checks along the straight flight
SETTLE_ESTIMATE = 0.21       # s: the settle after a lift (measured: 0.21 s on every lifted leg of the shipped missions)
# (intercept [s], slope) per estimate and leg kind: least-squares fits of the planned leg motion (slides shortened
# by 30 shortcut attempts, seed 0) on the estimates, over the 54 legs of the two shipped missions
# (docs/results/2026-12-22-missions.md). Slides (35): lead rmse 0.83 s, Spearman 0.78; quasi rmse 0.86 s, 0.76.
# Lifts (19): the route estimate is the planned duration within 0.12 s rmse (slope 1.01): left uncalibrated.
CALIBRATION = {
    "lead": {"slide": (1.64, 0.99), "lift": (0.0, 1.0)},
    "quasi": {"slide": (1.87, 0.95), "lift": (0.0, 1.0)},
}


def lift_estimate(legs: Legs, a: MissionPoint, b: MissionPoint, poses: dict | None = None) -> float:
    """Retract, flight and approach as legs.lift times them, plus the settle [s]: the straight flight when the
    robot, at rest at either end and moved rigidly along it every 0.1 m, keeps the margin there; otherwise the
    detour over the top (climb, across, descent)."""
    na = legs.surface(a.surface).scenario.tip_surface.normal_at(a.coordinates)
    nb = legs.surface(b.surface).scenario.tip_surface.normal_at(b.coordinates)
    up_a, up_b = a.tip + RETRACT_DISTANCE * na, b.tip + RETRACT_DISTANCE * nb
    normal = max(MIN_PIECE, _mj_time(RETRACT_DISTANCE, *NORMAL_SPEED))
    angle = float(np.arccos(np.clip(na @ nb, -1.0, 1.0)))

    def piece(p, q, turn=0.0):
        return max(MIN_PIECE, _mj_time(float(np.linalg.norm(q - p)), *FLIGHT_SPEED), _mj_time(turn, *TURN_RATE))
    route = [up_a, up_b]
    top = float(legs.scenario.limits.workspace_max[2]) - 0.05
    poses = {} if poses is None else poses
    if top > max(up_a[2], up_b[2]) + 0.05 and not _straight_clear(legs, a, b, up_a, up_b, poses):
        route = [up_a, np.array([*up_a[:2], top]), np.array([*up_b[:2], top]), up_b]
    across = int(np.argmax([np.linalg.norm(q - p) for p, q in zip(route[:-1], route[1:])]))
    flight = sum(piece(p, q, angle if k == across else 0.0) for k, (p, q) in enumerate(zip(route[:-1], route[1:])))
    return 2 * normal + flight + SETTLE_ESTIMATE


def _straight_clear(legs: Legs, a: MissionPoint, b: MissionPoint, up_a: np.ndarray, up_b: np.ndarray,
                    poses: dict) -> bool:
    """Whether the robot at rest at a's and at b's target, moved rigidly along the straight flight, keeps the
    margin at every 0.1 m (the checker of the surface first in name order: the answer serves both directions,
    cached in `poses`)."""
    ends = sorted([(a.surface, *np.round(a.coordinates, 9)), (b.surface, *np.round(b.coordinates, 9))])
    key = ("straight", *ends)
    if key in poses:
        return poses[key]
    checker = legs.surface(ends[0][0]).loop.checker
    poses[key] = _segment_clear(legs, checker, a, b, up_a, up_b, poses)
    return poses[key]


def _segment_clear(legs: Legs, checker, a: MissionPoint, b: MissionPoint, up_a: np.ndarray, up_b: np.ndarray,
                   poses: dict) -> bool:
    n = max(2, int(np.ceil(np.linalg.norm(up_b - up_a) / 0.1)) + 1)
    for point in (a, b):
        q0 = _rest_q(legs, point, poses)
        if q0 is None:
            continue
        qs = np.tile(q0, (n, 1))
        qs[:, :3] += np.linspace(up_a, up_b, n) - point.tip
        if not checker.free_many(qs).all():      # check()'s verdicts, the obstacles gathered once per metre
            return False
    return True


def _rest_q(legs: Legs, point: MissionPoint, poses: dict):
    """The rest configuration in contact at `point` (cached in `poses`), None where there is none."""
    key = (point.surface, *np.round(point.coordinates, 9))
    if key not in poses:
        loop = legs.surface(point.surface).loop
        try:     # a looser settle than the legs' (1e-8): the pose only places the robot for collision checks
            q = loop.rest_state(point.tip, speed_tolerance=REST_SPEED_TOLERANCE).q
        except (ValueError, RuntimeError):      # StartStateError: no rest configuration there
            q = None
        poses[key] = q if q is not None and loop.state_problem(q) is None else None
    return poses[key]


def slide_estimate(legs: Legs, a: MissionPoint, b: MissionPoint, method: str) -> float:
    """The quasi-metric between the two surface points at rest, stretched by the lead's detour for `lead` [s]."""
    sl = legs.surface(a.surface)
    space = sl.space
    zeros = np.zeros(2)
    delta = b.coordinates - a.coordinates
    for i, w in enumerate(space.wrap[:2]):
        if w:
            delta[i] = (delta[i] + np.pi) % (2 * np.pi) - np.pi
    estimate = quasi_metric(np.concatenate([a.coordinates, zeros, zeros]),
                            np.concatenate([a.coordinates + delta, zeros, zeros]),
                            space.axis_limits(0), space.axis_wrap(0))
    if method == "lead":
        straight = float(np.linalg.norm(b.tip - a.tip))
        if straight > 1e-6:
            cfg = sl.planner.config
            guide = GuideConfig(bias=cfg.guide_bias, narrow=cfg.guide_narrow, posture=cfg.guide_posture)
            with sl.loop.switching_task_space(space.task_space(0)):
                lead, _ = compute_fast_lead(sl.loop, a.coordinates, b.coordinates, space.lower[:2],
                                            space.upper[:2], guide, flexible=sl.planner._lead_flexible())
            if lead is not None:
                estimate *= max(1.0, lead.length_m / straight)
    return estimate


def leg_kind(here: MissionPoint, target) -> str:
    return "lift" if target.surface != here.surface or target.arrive == "lift" else "slide"


def leg_estimate(legs: Legs, here: MissionPoint, target, method: str = "lead", poses: dict | None = None) -> float:
    """The calibrated estimate of the leg's motion from `here` to `target` (module docstring) [s]."""
    kind = leg_kind(here, target)
    raw = (lift_estimate(legs, here, target.point, poses) if kind == "lift"
           else slide_estimate(legs, here, target.point, method))
    intercept, slope = CALIBRATION[method][kind]
    return intercept + slope * raw


def cost_matrix(mission: Mission, legs: Legs, method: str = "lead") -> np.ndarray:
    """(n + 2) x (n + 2) estimated leg durations [s]: node 0 the start, 1..n the targets in file order, n + 1 the
    end (return_to, or free: 0 from every node); entries that no tour uses are 0."""
    n = len(mission.targets)
    cost = np.zeros((n + 2, n + 2))
    sources = [mission.start] + [t.point for t in mission.targets]
    poses: dict = {}
    for i, here in enumerate(sources):
        for j, target in enumerate(mission.targets, start=1):
            if i != j:
                cost[i, j] = leg_estimate(legs, here, target, method, poses)
        if mission.return_to is not None and i > 0:
            from aerial_cap_planner.core.mission.runner import RETURN
            from aerial_cap_planner.core.mission.file import Target
            cost[i, n + 1] = leg_estimate(legs, here, Target(RETURN, mission.return_to, 0.0, "lift", n), method,
                                          poses)
    return cost


def tour_cost(cost: np.ndarray, tour: list) -> float:
    """The estimated motion time of visiting the targets (1-based node indices) in `tour` from the start."""
    nodes = [0, *tour, cost.shape[0] - 1]
    return float(sum(cost[a, b] for a, b in zip(nodes[:-1], nodes[1:])))


def solve_open_tour(cost: np.ndarray, time_limit: float = 1.0) -> list:
    """The order of the targets (1-based node indices) minimising tour_cost, by OR-Tools' routing solver."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    n = cost.shape[0]
    if n <= 3:
        return list(range(1, n - 1))
    manager = pywrapcp.RoutingIndexManager(n, 1, [0], [n - 1])
    routing = pywrapcp.RoutingModel(manager)
    millis = np.rint(1000.0 * cost).astype(np.int64)

    def arc(i, j):
        return int(millis[manager.IndexToNode(i), manager.IndexToNode(j)])
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitCallback(arc))
    parameters = pywrapcp.DefaultRoutingSearchParameters()
    parameters.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    parameters.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    parameters.time_limit.FromMilliseconds(max(1, int(1000 * time_limit)))
    parameters.solution_limit = SOLUTION_LIMIT
    solution = routing.SolveWithParameters(parameters)
    if solution is None:
        raise RuntimeError("the routing solver found no tour")
    tour, index = [], routing.Start(0)
    while not routing.IsEnd(index):
        node = manager.IndexToNode(index)
        if node != 0:
            tour.append(node)
        index = solution.Value(routing.NextVar(index))
    return tour


def optimize_order(mission: Mission, legs: Legs, method: str = "lead", time_limit: float | None = None) -> tuple:
    """(target names in the optimized order, the `ordering` entry of mission.json: estimates of the chosen and the
    given order, times)."""
    began = time.perf_counter()
    cost = cost_matrix(mission, legs, method)
    estimated = time.perf_counter() - began
    n = len(mission.targets)
    limit = time_limit if time_limit is not None else min(2.0, 0.05 * n)
    tour = solve_open_tour(cost, limit)
    dwell = sum(t.dwell for t in mission.targets)
    given = list(range(1, n + 1))
    return [mission.targets[k - 1].name for k in tour], {
        "estimate": method,
        "solver": f"ortools routing (PATH_CHEAPEST_ARC, GUIDED_LOCAL_SEARCH, {SOLUTION_LIMIT} solutions)",
        "solver_time_limit_s": limit, "estimate_time_s": estimated,
        "time_s": time.perf_counter() - began,
        "estimated_cost_s": tour_cost(cost, tour) + dwell,
        "given_estimated_cost_s": tour_cost(cost, given) + dwell,
        "planned_cost_s": None, "given_planned_cost_s": None,
    }
