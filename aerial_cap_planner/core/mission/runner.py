"""Planning a mission: the targets in their order, leg after leg, each from the previous leg's end state.

A target whose leg cannot be planned is reported with the reason; the robot stays where the previous leg left
it, and the mission goes on with the next target (on_failure: continue) or stops there (on_failure: stop).
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from aerial_cap_planner.core.mission.file import Mission, MissionPoint, Target
from aerial_cap_planner.core.mission.legs import LegFailure, Legs
from aerial_cap_planner.core.mission.result import Leg, MissionResult, TargetOutcome, max_dwell_error
from aerial_cap_planner.core.planning.planner import PlannerConfig

RETURN = "return_to"      # the name of the leg to the mission's return point


def warm_up_surfaces(legs: Legs, mission: Mission, state) -> None:
    """Every surface the mission touches made ready (kernels, the lead's grids) from `state`, before any leg is
    timed."""
    for surface in sorted({mission.start.surface, *(t.surface for t in mission.targets)}):
        legs.warm_up(surface, state)


def visits(mission: Mission, names: list) -> list[Target]:
    """The targets named in `names`, in that order, then the return point (reached by a lift) if the file has one."""
    out = [mission.target(n) for n in names]
    if mission.return_to is not None:
        out.append(Target(RETURN, mission.return_to, 0.0, "lift", len(mission.targets)))
    return out


def plan_mission(mission: Mission, config: PlannerConfig = PlannerConfig(), order: list | None = None,
                 on_leg: Callable[[Leg, TargetOutcome], None] | None = None, legs: Legs | None = None,
                 should_stop: Callable[[], bool] | None = None,
                 on_order: Callable[[list, dict | None], None] | None = None) -> MissionResult:
    """Plan every leg of `mission` in `order` (target names; default: the file's order, or with `order: optimize`
    the tour order.optimize_order finds, within the planning time). `on_order(names, ordering)` is called once the
    order is known, `on_leg(leg, outcome)` as soon as each leg is planned (an executor may start it)."""
    legs = legs or Legs(mission.scenario, config)
    start = legs.rest_state(mission.start.surface, mission.start.tip)
    warm_up_surfaces(legs, mission, start)
    began = time.perf_counter()
    ordering = None
    if order is not None:
        names = list(order)
    elif mission.order == "optimize":
        from aerial_cap_planner.core.mission.order import optimize_order
        names, ordering = optimize_order(mission, legs)
    else:
        names = [t.name for t in mission.targets]
    if on_order is not None:
        on_order(names, ordering)
    result = MissionResult(order=names + ([RETURN] if mission.return_to is not None else []), outcomes=[], legs=[],
                           start=start, warm_up_s=legs.warm_up_s, ordering=ordering)
    state, here = start, mission.start
    for k, target in enumerate(visits(mission, names)):
        if should_stop is not None and should_stop():
            result.stopped = "cancelled"
            break
        outcome = TargetOutcome(target.name, target.surface, target.index, k)
        t0 = time.perf_counter()
        try:
            leg = plan_leg(legs, state, here, target, outcome, should_stop)
        except LegFailure as exc:
            outcome.reason = exc.reason
            outcome.planning_time_s = time.perf_counter() - t0
            result.outcomes.append(outcome)
            if on_leg is not None:
                on_leg(None, outcome)
            if mission.on_failure == "stop":
                result.stopped = f"target {target.name!r} not reached: {exc.reason}"
                break
            continue
        outcome.planning_time_s = time.perf_counter() - t0
        outcome.reached = True
        record_clearance(legs, leg, outcome)
        result.legs.append(leg)
        result.outcomes.append(outcome)
        if result.first_leg_ready_s is None:
            result.first_leg_ready_s = time.perf_counter() - began
        if on_leg is not None:
            on_leg(leg, outcome)
        state, here = leg.segments[-1].motion.final, target.point
    result.planning_time_s = time.perf_counter() - began
    if ordering is not None:
        ordering["planned_cost_s"] = result.duration
    return result


def record_clearance(legs: Legs, leg: Leg, outcome: TargetOutcome) -> None:
    """The leg's smallest distance between a robot shape and an obstacle over its recorded motion (every 10 ms),
    each segment against its own surface's obstacles (the margin's pairs, CollisionChecker.clearance_at)."""
    best, pair = float("inf"), ("", "")
    for segment in leg.segments:
        checker = legs.surface(segment.surface).loop.checker
        for q in segment.motion.q:
            distance, where = checker.clearance_at(q)
            if distance < best:
                best, pair = distance, where
    outcome.min_clearance_m = float(best)
    outcome.min_clearance_pair = f"{pair[0]}-{pair[1]}"


def plan_leg(legs: Legs, state, here: MissionPoint, target: Target, outcome: TargetOutcome, should_stop=None) -> Leg:
    """The leg from `state` (the tip at `here`) to `target`: slide or lift, settle, dwell."""
    leg = Leg(target.name, state)
    lift = target.surface != here.surface or target.arrive == "lift"
    outcome.arrive = "lift" if lift else "slide"
    if lift:
        try:
            leg.segments += legs.lift(here.surface, state, target.surface, target.point.tip, should_stop)
        finally:                        # a failed flight is reported with its method and time too
            flight = legs.last_flight
            if flight is not None:
                outcome.flight, outcome.flight_planning_time_s, outcome.flight_duration_s = (
                    flight.method, flight.planning_time_s, flight.duration_s)
        leg.segments.append(legs.settle(target.surface, leg.segments[-1].motion.final, target.point.tip))
    else:
        segments, _ = legs.slide(target.surface, state, target.point.tip, should_stop)
        leg.segments += segments
    if target.dwell > 0:
        dwell = legs.dwell(target.surface, leg.segments[-1].motion.final, target.point.tip, target.dwell)
        leg.segments.append(dwell)
        outcome.dwell_s = target.dwell
        outcome.dwell_start_s = float(dwell.motion.t[0])
        outcome.dwell_max_tip_error_m = max_dwell_error(dwell.motion, target.point.tip)
        q = dwell.motion.q
        outcome.dwell_max_base_displacement_m = float(np.linalg.norm(q[:, :3] - q[0, :3], axis=1).max())
        outcome.dwell_max_joint_change_rad = float(np.abs(q[:, 7:] - q[0, 7:]).max())
    outcome.leg_duration_s = leg.duration
    outcome.time_in_contact_s = sum(s.duration for s in leg.segments if s.phase in ("contact", "settle", "dwell"))
    return leg
