"""plan_and_execute's replan begun while the controller brakes (core/replanning/braked_root.py holds the method).

When the execution monitor invalidates the plan being executed, the controller is told to stop and brakes the
plan's reference along its path; its first `stopping` feedback gives the cancel instant. An `EarlyReplan` then, on a
thread of its own: takes the latest measured state, predicts the closed loop from it through the braking and the
hold up to `horizon` s after the cancel (t_r), and plans from that predicted state in the new scene, the plan's
time origin t_r itself, with a search that ends at t_r - SEARCH_BEFORE on the node clock. As soon as that plan is
`usable` (it succeeded, t_r is at least READY_BEFORE ahead and the measured state agrees with the prediction at its
instant), the node stops waiting for the controller's answer to the cancel and sends it: the controller takes the
new goal over from the stopping one, braking until t_r. Otherwise, once the robot rests, it plans from there as
without it.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from aerial_cap_interfaces.msg import ErrorCode

from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.replanning import braked_root, start_deviation

READY_BEFORE = 0.1      # s of node clock: the plan must be sent this long before its origin (transport, checks)
SEARCH_BEFORE = 0.25    # s of node clock: the search (and its shortcutting) ends this long before the origin
STATE_WAIT = 0.5        # s of wall clock: a measured state stamped after the cancel is waited for at most this
# The measured state, when the robot stopped, this close to the prediction at its instant (else the prediction
# is not used): the tracking bound of the validity check is 10 mm.
MAX_VEHICLE_DEVIATION = 0.003   # m
MAX_ANGLE_DEVIATION = 0.01      # rad (attitude, arm joints)


@dataclass(frozen=True)
class ReplanContext:
    """What an early replan needs of the planner node."""
    served_request: Callable        # (PlanRequest, should_stop) -> (Outcome, request id), one request at a time
    measured_state: Callable        # () -> the latest measured ClosedLoopState, moving or not (raises if none)
    now: Callable                   # () -> the node clock [s]
    prediction_loop: Callable       # () -> a core ClosedLoop in the current scene, used by nothing else


class EarlyReplan:
    """One early replan of an invalidated plan (`outcome`: the planner node's Outcome of the plan executing,
    `request` the PlanRequest it answered), through `node` (a ReplanContext)."""

    def __init__(self, node, request, outcome, horizon: float, control_period: float):
        self._node, self._request, self._outcome = node, request, outcome
        self._horizon, self._period = float(horizon), float(control_period)
        self._delay = 0.0                   # the controller's origin minus the planned one (it started late)
        self._thread: threading.Thread | None = None
        self._done = threading.Event()
        self._stop = threading.Event()
        self.root = None
        self.result = None                  # the Outcome of the search, when it ran
        self.rid = 0                        # ... and its request id
        self.taken = False                  # `usable` said yes: the node stopped waiting for the rest to send it
        self.why_not = ""                   # why no early plan is used

    def started_late(self, delay: float) -> None:
        """The controller's origin is `delay` s after the planned one: the cancel and the braked reference follow."""
        self._delay = float(delay)

    def on_feedback(self, feedback) -> None:
        """The controller's execute_task_trajectory feedback: the first `stopping` one starts the replan."""
        if feedback.state != "stopping" or self._thread is not None:
            return
        cancel = self._outcome.origin + self._delay + float(feedback.time_from_start)
        self._thread = threading.Thread(target=self._run, args=(cancel,), name="planner-early-replan", daemon=True)
        self._thread.start()

    def _run(self, cancel: float) -> None:
        try:
            self._plan(cancel)
        except Exception as exc:  # noqa: BLE001 - the node plans from the resting robot instead
            self.why_not = f"the early replan failed: {exc!r}"
        finally:
            self._done.set()

    def _plan(self, cancel: float) -> None:
        node, outcome = self._node, self._outcome
        measured = self._state_after(cancel)
        if measured is None:
            self.why_not = "no measured state after the cancel"
            return
        reference = outcome.reference
        on_node_clock = TaskReference(reference.t + outcome.offset + self._delay, reference.y, reference.yd,
                                      reference.ydd)
        root = braked_root(node.prediction_loop(), on_node_clock, cancel, measured, cancel + self._horizon,
                           self._period)
        self.root = root
        deadline = root.time - SEARCH_BEFORE
        if node.now() >= deadline:
            self.why_not = "the prediction came too late"
            return
        request = replace(self._request, state=root.state, origin=root.time)
        self.result, self.rid = node.served_request(request,
                                                    lambda: self._stop.is_set() or node.now() >= deadline)

    def _state_after(self, cancel: float):
        began = time.perf_counter()
        while time.perf_counter() - began < STATE_WAIT:
            try:
                state = self._node.measured_state()
            except ValueError:                      # none yet, stale, or invalid: the rest replan says why
                state = None
            if state is not None and state.t >= cancel:
                return state
            time.sleep(0.005)
        return None

    def usable(self) -> bool:
        """Without waiting: whether the early plan is done and usable now, against the latest measured state."""
        if not self._done.is_set():
            return False
        try:
            measured = self._node.measured_state()
        except ValueError:
            return False
        self.taken = self.ready(measured) is not None
        return self.taken

    def ready(self, measured) -> object | None:
        """After the stop: the early plan's Outcome when usable now (`measured`: the current ClosedLoopState),
        else None with `why_not` set. Waits for the search, which ends by its deadline. Once `usable` said yes
        the verdict stands (the node stopped waiting for the robot to rest on it)."""
        if self.taken:
            return self.result
        if self._thread is None:
            self.why_not = "no stopping feedback from the controller"
            return None
        self._done.wait()
        result, root = self.result, self.root
        if result is None or result.code != ErrorCode.SUCCESS or result.plan is None:
            self.why_not = self.why_not or f"the early replan did not succeed: {result.message if result else ''}"
            return None
        if self._node.now() >= root.time - READY_BEFORE:
            self.why_not = f"the robot stopped too late for the early plan (origin {root.time:.3f} s)"
            return None
        k = int(np.argmin(np.abs(root.motion.t - measured.t)))
        deviation = start_deviation(root.motion.state_at(k), measured.q)
        if (not deviation["finite"] or deviation["vehicle_m"] > MAX_VEHICLE_DEVIATION
                or max(deviation["attitude_rad"], deviation["joints_rad"]) > MAX_ANGLE_DEVIATION):
            self.why_not = (f"the robot is off the prediction: vehicle {deviation['vehicle_m'] * 1000:.1f} mm, "
                            f"attitude {deviation['attitude_rad']:.4f} rad, joints {deviation['joints_rad']:.4f} rad")
            return None
        return result

    def close(self) -> None:
        """End the search (if any) and wait for it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
