"""The planner node's search in a process of its own.

A search is CPU-bound Python (plus compiled kernels) holding the GIL for most of its time; in the process that
also spins the node's executor it competes with the state callbacks and the service threads for that lock and
ran 1.6-3 x slower than `aerial-cap plan` on the same query. `SearchWorker` runs it in a worker process started
with `spawn` (never `fork`: the parent has DDS threads) that builds its own ClosedLoop and ControlAwarePlanner
from the scenario (OMPL-style objects and the compiled loop do not pickle; the kernels load from numba's
cache) and warms them up once. A request crosses the pipe as a `SearchJob` (start state, goal, configs) and
comes back as a `SearchResult` (the Plan without its per-edge simulations, which the node never reads).

The worker runs `search_niceness` nicer than the node (the simulator and the controller keep their share of
the cores), ignores SIGINT (the node stops it), dies with its parent (PR_SET_PDEATHSIG) and exits on EOF.
"""
from __future__ import annotations

import ctypes
import dataclasses
import multiprocessing
import os
import signal
import threading
import time
import traceback
from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
from aerial_cap_planner.core.plan.result import Plan
from aerial_cap_planner.core.scene.live_scene import SceneSnapshot, use_scene
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState

POLL_PERIOD = 0.02       # s between checks of the worker's liveness while waiting for a result
PROGRESS_PERIOD = 0.2    # s between progress() calls during a search


class SearchWorkerError(RuntimeError):
    """The worker process failed (died, or raised); str() says how."""


@dataclass(frozen=True)
class SearchJob:
    """One request's work, as it crosses the pipe."""

    start: ClosedLoopState
    goal: np.ndarray
    config: PlannerConfig
    shortcut: ShortcutConfig | None        # None: no shortcutting
    scene: SceneSnapshot | None = None     # the live scene to plan in (None: the one the worker holds)


@dataclass
class SearchResult:
    """The plan of a SearchJob and its wall times."""

    plan: Plan
    search_time_s: float                   # the search (Algorithm 1), wall
    core_time_s: float                     # search + shortcutting, wall


def run_search(planner: ControlAwarePlanner, job: SearchJob, should_stop=None) -> SearchResult:
    """The core's work for one request: the search, then control-aware shortcutting of a success."""
    began = time.perf_counter()
    plan = planner.solve(job.start, job.goal, should_stop=should_stop)
    search_time = time.perf_counter() - began
    stopped = should_stop is not None and should_stop()
    if plan.success and job.shortcut is not None and job.shortcut.attempts > 0 and not stopped:
        plan = shortcut(planner, plan, job.shortcut, should_stop)
    return SearchResult(plan, search_time, time.perf_counter() - began)


@dataclass(frozen=True)
class ScenarioSource:
    """What load_scenario needs in the worker: a file path, else a shipped name; and the node's clearance
    (None: the scenario's), so that the worker plans in the scenario the node serves."""
    name: str
    path: str = ""
    clearance: float | None = None

    def load(self):
        from dataclasses import replace

        from aerial_cap_planner.core.scene.scenario import load_scenario
        scenario = load_scenario(path=self.path) if self.path else load_scenario(self.name)
        return scenario if self.clearance is None else replace(scenario, clearance=self.clearance)


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _worker_main(conn, source: ScenarioSource, niceness: int, stop, cancel) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    if niceness > 0:
        os.nice(niceness)
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    try:
        loop = ClosedLoop.build(source.load())
        began = time.perf_counter()
        ControlAwarePlanner(loop).warm_up(loop.start_state())
        conn.send(("ready", time.perf_counter() - began))
        version = 0                        # the live scene's version 0 is the scenario's
    except Exception as exc:  # noqa: BLE001 - reported to the node, which cannot plan without it
        conn.send(("error", f"the search process could not start: {exc!r}"))
        return
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        try:
            if job.scene is not None and job.scene.version != version:
                use_scene(loop, job.scene)         # a changed scene: its checker, and its lead grids (warm-up)
                ControlAwarePlanner(loop, job.config).prepare_lead()
                version = job.scene.version
            result = run_search(ControlAwarePlanner(loop, job.config), job,
                                lambda: stop.is_set() or cancel.is_set())
            result.plan = dataclasses.replace(result.plan, edges=[])
            conn.send(("result", result))
        except Exception as exc:  # noqa: BLE001 - the node reports it and goes on serving
            conn.send(("error", f"{exc!r}\n{traceback.format_exc(limit=8)}"))


class SearchWorker:
    """One persistent search process; `search(job)` runs one job there and waits for its result."""

    def __init__(self, source: ScenarioSource, niceness: int = 0):
        self._source = source
        self._niceness = niceness
        self._mp = multiprocessing.get_context("spawn")
        self._stop = self._mp.Event()          # the node stops: every search ends
        self._cancel = self._mp.Event()        # this request's search ends (cleared for each job)
        self.warm_up_s: float | None = None
        self._lock = threading.Lock()          # one conversation with the worker at a time
        self._start()

    def _start(self) -> None:
        self._conn, child = self._mp.Pipe()
        self._process = self._mp.Process(target=_worker_main,
                                         args=(child, self._source, self._niceness, self._stop, self._cancel),
                                         name="planner-search", daemon=True)
        self._process.start()
        child.close()
        self._ready = False
        self._scene_version = 0            # a new worker holds the scenario's scene

    def _replace(self) -> SearchWorkerError:
        """A new worker for the next request (unless stopping); the error describing the dead one."""
        if self._process.is_alive():           # its pipe is gone: it cannot serve another request
            self._process.terminate()
            self._process.join(2.0)
        code = self._process.exitcode
        self._conn.close()
        if not self._stop.is_set():
            self._start()
        return SearchWorkerError(f"the search process died (exit code {code}); a new one is starting")

    @property
    def ready(self) -> bool:
        return self._ready

    @property
    def pid(self) -> int | None:
        return self._process.pid

    def _receive(self, timeout: float | None, on_poll=None):
        """The worker's next message; SearchWorkerError when it dies first (then a new worker is started).
        `on_poll()` is called between polls."""
        deadline = None if timeout is None else time.perf_counter() + timeout
        try:
            while not self._conn.poll(POLL_PERIOD):
                if on_poll is not None:
                    on_poll()
                if not self._process.is_alive() and not self._conn.poll(0):
                    raise self._replace()
                if deadline is not None and time.perf_counter() > deadline:
                    return None
            return self._conn.recv()
        except (EOFError, OSError):
            # The worker's end of the pipe closed under us: killed, it resets the connection (ConnectionResetError)
            # or leaves an end of file, depending on when the kernel noticed; either way it died.
            self._process.join(5.0)
            raise self._replace() from None

    def wait_ready(self, timeout: float | None = None) -> bool:
        """True once the worker has built its planner and loaded (or compiled) the kernels."""
        with self._lock:
            return self._wait_ready(timeout)

    def _wait_ready(self, timeout: float | None) -> bool:
        if self._ready:
            return True
        message = self._receive(timeout)
        if message is None:
            return False
        kind, value = message
        if kind != "ready":
            raise SearchWorkerError(value)
        self._ready, self.warm_up_s = True, value
        return True

    def search(self, job: SearchJob, should_stop=None, progress=None) -> SearchResult:
        """Run `job` in the worker and wait for it; `should_stop()` true ends the search at its next iteration
        (an action's cancel), `progress()` is called every PROGRESS_PERIOD s meanwhile (its feedback)."""
        next_progress = [time.perf_counter() + PROGRESS_PERIOD]

        def on_poll():
            if should_stop is not None and should_stop():
                self._cancel.set()
            if progress is not None and time.perf_counter() >= next_progress[0]:
                progress()
                next_progress[0] = time.perf_counter() + PROGRESS_PERIOD
        with self._lock:
            self._wait_ready(None)
            self._cancel.clear()
            if job.scene is not None and job.scene.version == self._scene_version:
                job = dataclasses.replace(job, scene=None)         # the worker holds it: not pickled again
            try:
                self._conn.send(job)
                if job.scene is not None:
                    self._scene_version = job.scene.version
            except OSError:              # the worker has gone (its end of the pipe is closed)
                self._process.join(1.0)
                raise self._replace() from None
            kind, value = self._receive(None, on_poll)
        if kind != "result":
            raise SearchWorkerError(value)
        return value

    def cancel(self) -> None:
        """End a search in progress at its next iteration (and every later one: the node is stopping)."""
        self._stop.set()

    def close(self, timeout: float = 10.0) -> None:
        """Stop a search in progress (it ends at its next iteration) and the process."""
        self._stop.set()
        try:
            self._conn.send(None)
        except (OSError, ValueError):
            pass
        self._process.join(timeout)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(2.0)
        self._conn.close()
