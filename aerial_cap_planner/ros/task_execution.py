"""A blocking client of the controller's `execute_task_trajectory` action (aerial_cap_interfaces), with the
watchdog a plain rclpy ActionClient lacks: a controller that dies or restarts during an execution never sends
its result, and a client waiting for it would wait forever. Used by planner_node (plan_and_execute) and by
`aerial-cap demo`.

The client has a companion node of its own (`<owner>_execution`), spun by a thread of its own, so that
`execute()` can block the caller's thread (an action or service callback, a script) while the action's
messages keep flowing.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from aerial_cap_interfaces.action import ExecuteTaskTrajectory
from aerial_cap_interfaces.msg import ErrorCode
from rclpy.action import ActionClient

from aerial_cap_planner.ros.conversions import error_name, seconds
from aerial_cap_planner.ros.node_runtime import CompanionNode, call_on_executor


@dataclass
class ExecutionResult:
    """The outcome of one execute_task_trajectory goal, as the controller reported it or as the client saw it."""

    code: int                       # aerial_cap_interfaces/ErrorCode value
    message: str
    max_tracking_error: float = 0.0
    executed_duration: float = 0.0
    origin: float = 0.0             # the controller's time origin of the trajectory [s, its clock]
    feedbacks: int = 0              # feedback messages received

    @property
    def name(self) -> str:
        return error_name(self.code)


class TaskExecutionClient:
    """execute(trajectory) sends one goal and returns its ExecutionResult, whatever happens to the controller."""

    def __init__(self, owner, action: str = "execute_task_trajectory"):
        """owner: the node whose context and namespace the client's node shares; action: the action's name."""
        self._companion = CompanionNode(owner, "execution")
        self.client = ActionClient(self._companion.node, ExecuteTaskTrajectory, action)
        self.action = action
        self._stop = threading.Event()
        self._companion.start()

    def server_is_ready(self) -> bool:
        return self.client.server_is_ready()

    def execute(self, trajectory, feedback=None, should_cancel=None, lost_timeout: float = 5.0,
                start_timeout: float = 30.0, should_abandon=None) -> ExecutionResult:
        """Send `trajectory` (MultiDOFJointTrajectory) and wait for the result.

        feedback(msg): called with every ExecuteTaskTrajectory.Feedback. should_cancel(): polled; once true the
        goal is canceled (the controller holds the tip and answers CANCELED at rest). should_abandon(): polled
        once the goal is canceled; once true the result is not waited for (CANCELED, "abandoned": the caller sends
        the next goal, which the controller takes over from the stopping one). CONTROLLER_LOST when no
        server within `start_timeout`, no goal response within it, or nothing (feedback, result) for
        `lost_timeout` s of wall clock once accepted; BUSY when the controller rejects the goal (one executing)."""
        deadline = time.perf_counter() + start_timeout
        while not self.client.server_is_ready():
            if time.perf_counter() > deadline or self._stop.is_set():
                return ExecutionResult(ErrorCode.CONTROLLER_LOST, f"no {self.action} action server within "
                                                                  f"{start_timeout:g} s (is controller_node running?)")
            time.sleep(0.02)
        received = {"count": 0, "last": time.perf_counter()}
        lock = threading.Lock()

        def on_feedback(msg):
            with lock:
                received["count"] += 1
                received["last"] = time.perf_counter()
            if feedback is not None:
                feedback(msg.feedback)
        event = threading.Event()
        executor = self._companion.executor
        try:
            sent = call_on_executor(executor, self.client.send_goal_async,
                                    ExecuteTaskTrajectory.Goal(trajectory=trajectory), feedback_callback=on_feedback,
                                    timeout=start_timeout)
        except TimeoutError as exc:
            return ExecutionResult(ErrorCode.INTERNAL_ERROR, f"the client's executor is stuck: {exc}")
        sent.add_done_callback(lambda _: event.set())
        if not event.wait(start_timeout):
            return ExecutionResult(ErrorCode.CONTROLLER_LOST, f"no answer to the goal within {start_timeout:g} s")
        handle = sent.result()
        if not handle.accepted:
            return ExecutionResult(ErrorCode.BUSY, "the controller rejected the goal: another one is executing")
        with lock:
            received["last"] = time.perf_counter()
        done = threading.Event()
        result_future = call_on_executor(executor, handle.get_result_async, timeout=start_timeout)
        result_future.add_done_callback(lambda _: done.set())
        canceled = False
        while not done.wait(0.02):
            if not canceled and should_cancel is not None and should_cancel():
                call_on_executor(executor, handle.cancel_goal_async, timeout=start_timeout)
                canceled = True
            if canceled and should_abandon is not None and should_abandon():
                with lock:
                    count = received["count"]
                return ExecutionResult(ErrorCode.CANCELED, "canceled; the result not waited for (abandoned: the next "
                                                           "goal takes over from the stopping one)", feedbacks=count)
            with lock:
                silent = time.perf_counter() - received["last"]
            if silent > lost_timeout:
                if not canceled:                    # a controller that is only slow stops the motion
                    call_on_executor(executor, handle.cancel_goal_async, timeout=start_timeout)
                with lock:
                    count = received["count"]
                return ExecutionResult(ErrorCode.CONTROLLER_LOST,
                                       f"nothing from the controller for {silent:.1f} s during the execution "
                                       f"(crashed or restarted?); the goal is given up", feedbacks=count)
        wrapped = result_future.result()
        result = wrapped.result
        with lock:
            count = received["count"]
        return ExecutionResult(result.error_code.val, result.message, result.max_tracking_error,
                               result.executed_duration, seconds(result.origin), count)

    def close(self) -> None:
        self._stop.set()
        self._companion.close(self.client)
