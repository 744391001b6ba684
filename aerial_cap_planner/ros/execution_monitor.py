"""Execution monitoring: every scene change is checked against the rest of the motion being executed.

While plan_and_execute executes a plan, `ExecutionMonitor.watching(motion, offset, version)` holds the plan's
predicted closed-loop motion (the robot's configurations q(t), on the node's clock t + offset). Each snapshot the
SceneServer applies is checked, on the thread that applied it and before anything else hears of it, against the
configurations still ahead (from the node's clock now to the motion's end, every `every`-th sample) with the
plan's safety margin, through the collision checker's broad phase. Only the obstacles the change brought (new or
changed objects) can invalidate a motion that was valid: they are the ones checked. A violation sets
`watch.invalid` with the reason (which robot shape meets which obstacle, how far ahead); the caller cancels the
controller's execution (the controller then holds the tip, braking to rest) and ends its action with
MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE. A plan made in an older scene than the current one is checked
against the whole current scene when the watch begins.
"""
from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.scene.collision import CollisionChecker


@dataclass
class Watch:
    """One execution being watched; `invalid` is set (once) with `reason` when a scene change invalidates it."""
    t: np.ndarray                      # node clock of each checked configuration [s]
    q: np.ndarray
    version: int
    invalid: threading.Event = field(default_factory=threading.Event)
    reason: str = ""
    detected_after_s: float = 0.0      # wall time from the change's apply to the verdict
    checks: int = 0                    # scene changes checked

    def shift(self, delay: float) -> None:
        """The execution runs `delay` s later than planned (the controller started it on receipt, its planned
        origin past): the configurations ahead are those of the later clock."""
        self.t = self.t + delay            # one assignment: a check on another thread reads the old or the new


class ExecutionMonitor:
    """Checks scene changes against the motion of the execution being watched (one at a time)."""

    def __init__(self, scene, robot, clearance: float, now, logger, every: int = 10):
        """scene: the SceneServer; robot: the plant model; clearance: the plans' margin [m]; now(): the node's
        clock [s]; every: check one configuration in `every` of the motion's samples (1 ms: every 10 ms)."""
        self._scene, self._robot, self._clearance = scene, robot, float(clearance)
        self._now, self._logger, self._every = now, logger, max(1, int(every))
        self._watch: Watch | None = None
        self.last: Watch | None = None        # the last execution watched (its verdict, for reports and tests)
        self._previous = scene.snapshot
        scene.add_listener(self._on_scene)

    @contextmanager
    def watching(self, motion, offset: float, version: int):
        """Watch the motion (core SimulationResult: t, q) executed with its time shifted by `offset` on the node's
        clock, planned in scene `version`; yields the Watch."""
        watch = Watch(np.asarray(motion.t[::self._every], dtype=float) + offset,
                      np.asarray(motion.q[::self._every], dtype=float), int(version))
        current = self._scene.snapshot
        self._watch = self.last = watch
        try:
            if current.version != watch.version:                   # changed between planning and execution
                self._check(watch, current, current.obstacles, time.perf_counter())
            yield watch
        finally:
            self._watch = None

    def _on_scene(self, snapshot) -> None:
        began = time.perf_counter()
        previous, self._previous = self._previous, snapshot
        watch = self._watch
        if watch is None or watch.invalid.is_set():
            return
        kept = {id(o) for o in previous.obstacles}
        brought = [o for o in snapshot.obstacles if id(o) not in kept]
        if brought:
            self._check(watch, snapshot, brought, began)

    def _check(self, watch: Watch, snapshot, obstacles, began: float) -> None:
        watch.checks += 1
        checker = CollisionChecker(self._robot, tuple(obstacles), clearance=self._clearance)
        now = self._now()
        first = int(np.searchsorted(watch.t, now))
        for k in range(first, len(watch.t)):
            contact = checker.check(watch.q[k])
            if contact is not None:
                watch.reason = (f"scene version {snapshot.version}: {contact} {watch.t[k] - now:.2f} s ahead on the "
                                f"motion being executed (t = {watch.t[k]:.3f} s)")
                watch.detected_after_s = time.perf_counter() - began
                watch.invalid.set()
                self._logger.warning(f"execution invalidated: {watch.reason} (checked in "
                                     f"{1000 * watch.detected_after_s:.1f} ms)")
                return
