"""The `execute_mission` action of planner_node (aerial_cap_interfaces/action/ExecuteMission): an inspection mission
(core/mission, docs/file_formats.md "Mission file") planned and executed leg after leg.

The legs are the core's (core/mission/runner.plan_leg: slide or lift, settle, dwell), planned by a planning thread
of the goal in this process: the first from the current state (the robot at rest in contact with one of the
scenario's inspection surfaces, the measured state as planner_node's plan services take it; the mission file's
`start` is not used), each next one from the predicted
final state of the one before, so the next leg is planned (and its messages built) while the current one executes.
Each leg is sent as one reference (its segments joined, every sample) to the controller's execute_task_trajectory
action, stamped START_DELAY s ahead of the node clock; its predicted tip and vehicle paths are published on
predicted_path / predicted_base_path with the same origin. Between two legs the controller holds the last one's
final value (the dwell's target), so the leg after starts from the rest its prediction starts from. A target whose
leg cannot be planned is reported with the reason and, with the mission's `on_failure: continue`, the next one is
planned from where the robot stays.

Goal checks (the goal is accepted, then aborted with INVALID_REQUEST and the reason): exactly one of mission_file /
mission_yaml, the mission file's own checks (core/mission/file.py: unknown surface, region, ...), the mission's
scenario the node's, `order` given | optimize. Cancel: the planning thread stops at its next check, the execution
is canceled (the controller's cancel: the reference braked along its path, held where it rests; in flight see
docs/limitations.md); once the robot rests, if the tip is in contact with a surface it retracts along its normal
(core Legs.retract: 0.2 m, or 0.1 m when that is blocked, planned and checked like a leg) and CANCELED is sent with
the message saying so. The mission
plans in the scenario's obstacles (the live scene's changes are not applied to it, and the execution monitor does
not watch a mission). A leg whose segments
switch surfaces (a lift from one to another) is one reference of the base task like any other: the controller's
task does not depend on the surface, the simulator's contacts are those of all of them (test_ros_mission:
inspection_plant's low_pipe to tank).
"""
from __future__ import annotations

import math
import queue
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml
from aerial_cap_interfaces.action import ExecuteMission
from aerial_cap_interfaces.msg import ErrorCode
from rclpy.action import ActionServer, CancelResponse

from aerial_cap_planner.core.config import ConfigError
from aerial_cap_planner.core.mission.file import (
    ORDERS,
    SURFACE_TOLERANCE,
    Mission,
    MissionPoint,
    Target,
    load_mission,
    parse_mission,
)
from aerial_cap_planner.core.mission.legs import LegFailure, Legs
from aerial_cap_planner.core.mission.result import Leg, TargetOutcome
from aerial_cap_planner.core.mission.runner import plan_leg, visits as visits_of, warm_up_surfaces
from aerial_cap_planner.core.planning.planner import PlannerConfig
from aerial_cap_planner.ros.conversions import error_name, time_msg
from aerial_cap_planner.ros.conversions.mission import LegMessages, leg_messages
from aerial_cap_planner.ros.node_runtime import OneGoalAtATime

START_DELAY = 0.2         # s of node clock between sending a leg and its origin (the controller starts it then)
POLL = 0.05               # s of wall clock between looks at a leg being planned (feedback `planning`, cancel)


class MissionRequestError(ValueError):
    """A goal that cannot be served; str() is the reason."""


@dataclass
class PlannedLeg:
    """What the planning thread hands over: the target, its leg (None: not planned) and outcome, when ready."""
    target: Target
    leg: object
    outcome: TargetOutcome
    ready: float                      # perf_counter
    messages: LegMessages | None = None


@dataclass
class MissionReport:
    """The result's per-target columns, filled target after target."""
    targets: list = field(default_factory=list)
    surfaces: list = field(default_factory=list)
    reached: list = field(default_factory=list)
    reasons: list = field(default_factory=list)
    time_in_contact: list = field(default_factory=list)
    dwell_max_tip_error: list = field(default_factory=list)
    max_tracking_error: list = field(default_factory=list)
    planning_time: list = field(default_factory=list)
    wait_for_planning: list = field(default_factory=list)
    origins: list = field(default_factory=list)
    executed_duration: float = 0.0

    def add(self, planned: PlannedLeg, waited: float, reached: bool, reason: str, execution=None) -> None:
        o = planned.outcome
        self.targets.append(o.name)
        self.surfaces.append(o.surface)
        self.reached.append(reached)
        self.reasons.append(reason)
        self.time_in_contact.append(o.time_in_contact_s if planned.leg is not None else 0.0)
        self.dwell_max_tip_error.append(math.nan if o.dwell_max_tip_error_m is None else o.dwell_max_tip_error_m)
        self.max_tracking_error.append(execution.max_tracking_error if execution is not None else math.nan)
        self.planning_time.append(o.planning_time_s)
        self.wait_for_planning.append(waited)
        self.origins.append(time_msg(execution.origin if execution is not None else 0.0))
        if execution is not None:
            self.executed_duration += execution.executed_duration

    def result(self, code: int, message: str) -> ExecuteMission.Result:
        result = ExecuteMission.Result(error_code=ErrorCode(val=code), message=message)
        for name in ("targets", "surfaces", "reached", "reasons", "time_in_contact", "dwell_max_tip_error",
                     "max_tracking_error", "planning_time", "wait_for_planning", "origins"):
            setattr(result, name, getattr(self, name))
        result.executed_duration = self.executed_duration
        return result


class MissionServer:
    """The execute_mission action on `server` (planner_node's companion node), with the planner node's scenario,
    robot model, current state (`current_state(deadline)`), controller client (TaskExecutionClient), settings,
    clock and path publisher."""

    def __init__(self, server, name: str, scenario, robot, current_state, execution, settings, now, publish_paths,
                 stop: threading.Event, logger, lost_timeout: float, callback_group):
        self._scenario = scenario
        self._robot = robot
        self._current_state = current_state
        self._execution = execution
        self._settings = settings
        self._now = now
        self._publish_paths = publish_paths
        self._stop = stop
        self._logger = logger
        self._lost_timeout = lost_timeout
        self.name = name
        gate = OneGoalAtATime(logger, "execute_mission")
        self.action_server = ActionServer(server, ExecuteMission, name, goal_callback=gate.on_goal,
                                          execute_callback=gate.serving(self._execute, self._failed),
                                          cancel_callback=lambda goal: CancelResponse.ACCEPT,
                                          callback_group=callback_group)

    # ------------------------------------------------------------------------------------ the goal
    def _mission(self, goal) -> Mission:
        """The goal's mission, checked (module docstring); MissionRequestError says why not."""
        if bool(goal.mission_file) == bool(goal.mission_yaml):
            raise MissionRequestError("give exactly one of mission_file or mission_yaml")
        try:
            if goal.mission_file:
                path = Path(goal.mission_file)
                if not path.is_file():
                    raise MissionRequestError(f"mission_file {goal.mission_file!r}: no such file")
                mission = load_mission(path)
            else:
                data = yaml.safe_load(goal.mission_yaml)
                if not isinstance(data, dict):
                    raise MissionRequestError("mission_yaml is not a YAML mapping (docs/file_formats.md "
                                              "\"Mission file\")")
                mission = parse_mission(data)
        except (ConfigError, yaml.YAMLError) as exc:
            raise MissionRequestError(f"invalid mission: {exc}") from None
        if mission.scenario.name != self._scenario.name:
            raise MissionRequestError(f"the mission's scenario is {mission.scenario.name!r}, the node's "
                                      f"{self._scenario.name!r}")
        if goal.order and goal.order not in ORDERS:
            raise MissionRequestError(f"order must be one of {', '.join(ORDERS)} (empty: the mission's), got "
                                      f"{goal.order!r}")
        # planned in the node's scenario (its clearance parameter), the points are the file's
        return replace(mission, scenario=self._scenario, order=goal.order or mission.order)

    def _contact(self, state) -> MissionPoint:
        """The inspection surface the tip of `state` is in contact with (within the mission file's
        SURFACE_TOLERANCE, as a target's `point`): where the first leg starts."""
        tip = self._robot.end_effector(self._robot.create_data(), state.q).position
        for name in self._scenario.surface_names:
            on = self._scenario.on_surface(name)
            off = float(on.surface.signed_distance(tip))
            if min(abs(off), abs(off - on.tip_radius)) <= SURFACE_TOLERANCE:
                s = on.tip_surface.coordinates(tip)
                return MissionPoint(name, s, on.tip_surface.point(s))
        raise MissionRequestError(f"the tip at {[round(float(x), 3) for x in tip]} touches none of the inspection "
                                  f"surfaces ({', '.join(self._scenario.surface_names)}): a mission starts in contact")

    def _failed(self, goal_handle, exc):
        goal_handle.abort()
        return MissionReport().result(ErrorCode.INTERNAL_ERROR, f"internal error: {exc!r}")

    def _execute(self, goal_handle):
        began = time.perf_counter()
        report = MissionReport()
        feedback = ExecuteMission.Feedback(phase="planning")
        goal_handle.publish_feedback(feedback)
        try:
            mission = self._mission(goal_handle.request)
        except MissionRequestError as exc:
            return self._end(goal_handle, report, ErrorCode.INVALID_REQUEST, f"rejected: {exc}")
        settings = self._settings()
        seed = goal_handle.request.seed if goal_handle.request.seed >= 0 else settings["seed"]
        config = PlannerConfig(time_limit=settings["time_limit"], max_iterations=settings["max_iterations"], seed=seed)
        legs = Legs(mission.scenario, config, shortcut_attempts=settings["shortcut_attempts"])
        try:
            state = self._current_state(time.perf_counter() + settings["time_limit"])
        except ValueError as exc:            # planner_node's RequestError: no state, a moving robot, ...
            return self._end(goal_handle, report, getattr(exc, "code", ErrorCode.NO_STATE),
                             f"no start for the mission: {exc}")
        try:
            here = self._contact(state)
        except MissionRequestError as exc:
            return self._end(goal_handle, report, ErrorCode.INVALID_START, f"no start for the mission: {exc}")
        cancel = (lambda: goal_handle.is_cancel_requested or self._stop.is_set())
        warm_up_surfaces(legs, mission, state)
        names = [t.name for t in mission.targets]
        if mission.order == "optimize":
            from aerial_cap_planner.core.mission.order import optimize_order
            names, _ = optimize_order(mission, legs)
        visits = visits_of(mission, names)
        feedback.targets = len(visits)
        planned: queue.Queue = queue.Queue()
        planner = threading.Thread(target=self._plan, args=(legs, mission, visits, state, here, planned, cancel),
                                   name="mission-planner", daemon=True)
        planner.start()
        try:
            return self._run(goal_handle, legs, visits, planned, report, feedback, cancel, began)
        finally:
            planner.join()

    def _plan(self, legs: Legs, mission: Mission, visits: list, state, here: MissionPoint, planned: queue.Queue,
              cancel) -> None:
        """The planning thread: plan_leg target after target, each from the previous leg's predicted final state."""
        for k, target in enumerate(visits):
            if cancel():
                return
            outcome = TargetOutcome(target.name, target.surface, target.index, k)
            began = time.perf_counter()
            try:
                leg = plan_leg(legs, state, here, target, outcome, cancel)
            except LegFailure as exc:
                leg, outcome.reason = None, exc.reason
            except Exception as exc:  # noqa: BLE001 - the execution waits for every leg: it gets a reason
                leg, outcome.reason = None, f"internal error: {exc!r}"
            outcome.planning_time_s = time.perf_counter() - began
            outcome.reached = leg is not None
            # the messages too are built here, while the leg before executes
            messages = (leg_messages(leg, legs.surface(leg.segments[-1].surface).space, self._robot)
                        if leg is not None else None)
            planned.put(PlannedLeg(target, leg, outcome, time.perf_counter(), messages))
            if leg is None:
                if mission.on_failure == "stop":
                    return
                continue
            state, here = leg.segments[-1].motion.final, target.point

    def _next(self, goal_handle, planned: queue.Queue, feedback, cancel, k: int):
        """The k-th planned leg once ready (feedback `planning` meanwhile); None when canceled first."""
        feedback.phase = "planning"
        feedback.target_index, feedback.leg_fraction = k, 0.0
        feedback.progress = k / max(feedback.targets, 1)
        while True:
            try:
                item = planned.get(timeout=POLL)
                feedback.target_name = item.target.name
                return item
            except queue.Empty:
                if cancel():
                    return None
                goal_handle.publish_feedback(feedback)

    def _run(self, goal_handle, legs, visits, planned, report: MissionReport, feedback, cancel, began: float):
        """Execute the legs as they come (module docstring); the action's result."""
        ended = began                       # when the previous leg's execution ended (wall)
        failures = []
        for k in range(len(visits)):
            item = self._next(goal_handle, planned, feedback, cancel, k)
            if item is None:
                return self._end(goal_handle, report, ErrorCode.CANCELED, "canceled while planning "
                                 f"{visits[k].name!r}" if not self._stop.is_set() else "node shutting down")
            waited = max(0.0, item.ready - ended)
            if item.leg is None:
                report.add(item, waited, False, item.outcome.reason)
                failures.append(f"{item.target.name!r}: {item.outcome.reason}")
                self._logger.warning(f"execute_mission: target {item.target.name!r} not reached: "
                                     f"{item.outcome.reason}")
                continue
            execution = self._execute_leg(goal_handle, item, feedback, cancel)
            ended = time.perf_counter()
            reached = execution.code == ErrorCode.SUCCESS
            report.add(item, waited, reached, "" if reached else f"{execution.name}: {execution.message}", execution)
            self._logger.info(f"execute_mission: [{k + 1}/{len(visits)}] {item.target.name}: "
                              f"{execution.name} (planned in {item.outcome.planning_time_s:.2f} s, waited "
                              f"{waited:.2f} s for it; max tracking error {execution.max_tracking_error:.2e} m)")
            if not reached:
                message = f"target {item.target.name!r}: execution {execution.name}: {execution.message}"
                if execution.code == ErrorCode.CANCELED and goal_handle.is_cancel_requested:
                    message += self._retract_after_cancel(goal_handle, legs, feedback)
                return self._end(goal_handle, report, execution.code, message)
        if len(report.targets) < len(visits) or failures:
            return self._end(goal_handle, report, ErrorCode.PLANNING_FAILED,
                             f"{sum(report.reached)}/{len(visits)} targets reached; not reached: "
                             + "; ".join(failures))
        return self._end(goal_handle, report, ErrorCode.SUCCESS, f"{len(visits)}/{len(visits)} targets reached "
                         f"in {time.perf_counter() - began:.1f} s")

    def _retract_after_cancel(self, goal_handle, legs, feedback) -> str:
        """A canceled mission whose robot stopped with the tip in contact retracts along the surface's normal
        (Legs.retract, planned and checked like every leg, then executed); what happened, for the result message."""
        deadline = time.perf_counter() + 10.0
        while True:                     # the controller's rest (its rest_speed) may not be the planner's start yet
            try:
                state = self._current_state(deadline)
                break
            except ValueError as exc:
                if time.perf_counter() + POLL > deadline or self._stop.is_set():
                    return f"; not retracted: {exc}"
                time.sleep(POLL)
        try:
            here = self._contact(state)
        except MissionRequestError:
            return "; the tip was not in contact: no retract"
        try:
            segment = legs.retract(here.surface, state)
        except LegFailure as exc:
            return f"; not retracted: {exc}"
        leg = Leg("retract", state, [segment])
        messages = leg_messages(leg, legs.surface(here.surface).space, self._robot).at(self._now() + START_DELAY)
        self._publish_paths(messages.tip_path, messages.base_path)
        feedback.phase = "retract"
        goal_handle.publish_feedback(feedback)
        execution = self._execution.execute(messages.trajectory, lost_timeout=self._lost_timeout)
        moved = math.dist(segment.motion.tip[-1].tolist(), segment.motion.tip[0].tolist())
        return f"; retracted from {here.surface!r} ({moved:.2f} m along its normal): {execution.name}"

    def _execute_leg(self, goal_handle, item: PlannedLeg, feedback, cancel):
        """One leg through the controller's action, its predicted paths published first; the ExecutionResult."""
        leg = item.leg
        messages = item.messages.at(self._now() + START_DELAY)
        self._publish_paths(messages.tip_path, messages.base_path)
        t0 = float(leg.segments[0].motion.t[0])
        ends = [float(s.motion.t[-1]) for s in leg.segments]
        feedback.phase = leg.segments[0].phase
        goal_handle.publish_feedback(feedback)

        def progress(fb):
            t = t0 + max(fb.time_from_start, 0.0)
            feedback.phase = next((s.phase for s, end in zip(leg.segments, ends) if t < end), leg.segments[-1].phase)
            feedback.leg_fraction = fb.fraction
            feedback.progress = (feedback.target_index + fb.fraction) / max(feedback.targets, 1)
            feedback.tracking_error = fb.tracking_error
            goal_handle.publish_feedback(feedback)
        return self._execution.execute(messages.trajectory, feedback=progress, should_cancel=cancel,
                                       lost_timeout=self._lost_timeout)

    def _end(self, goal_handle, report: MissionReport, code: int, message: str):
        if code == ErrorCode.SUCCESS:
            goal_handle.succeed()
        elif code == ErrorCode.CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        self._logger.info(f"execute_mission: {error_name(code)}: {message}")
        return report.result(code, message)
