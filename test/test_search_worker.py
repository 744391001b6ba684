"""The planner node's search process (ros/search_worker.py), without ROS: the same plan as the search in this
process, a failure of the worker reported and the worker replaced, a search cut short by cancel()."""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.ros.search_worker import (
    ScenarioSource,
    SearchJob,
    SearchWorker,
    SearchWorkerError,
    run_search,
)

pytestmark = pytest.mark.slow

NEAR_GOAL = np.array([-0.7, 0.0, 1.615])
FAR_GOAL = np.array([1.0, -0.11, 1.57])


@pytest.fixture(scope="module")
def loop():
    return ClosedLoop.build(load_scenario("pipe"))


@pytest.fixture
def worker():
    w = SearchWorker(ScenarioSource("pipe"))
    yield w
    w.close()


def test_the_worker_plans_what_this_process_plans(loop, worker):
    job = SearchJob(loop.start_state(), NEAR_GOAL, PlannerConfig(seed=3, time_limit=120.0), ShortcutConfig(seed=3))
    assert worker.wait_ready(300.0) and worker.warm_up_s is not None
    began = time.perf_counter()
    remote = worker.search(job)
    round_trip = time.perf_counter() - began
    local = run_search(ControlAwarePlanner(loop, job.config), job)
    assert remote.plan.success and local.plan.success
    assert remote.plan.stats.iterations == local.plan.stats.iterations
    np.testing.assert_allclose(remote.plan.trajectory.y, local.plan.trajectory.y, atol=1e-12)
    np.testing.assert_allclose(remote.plan.motion.q, local.plan.motion.q, atol=1e-12)
    assert remote.plan.tree_vertices.shape == local.plan.tree_vertices.shape
    assert remote.plan.edges == []                    # the per-edge simulations stay in the worker
    # The worker's wall times: the planner's own planning time within the worker's search time, the worker's core
    # time (search + shortcutting) within this process's round trip.
    assert remote.plan.stats.planning_time_s <= remote.search_time_s <= remote.core_time_s < round_trip


def test_a_dead_worker_is_reported_and_replaced(loop, worker):
    assert worker.wait_ready(300.0)
    first = worker.pid
    os.kill(first, signal.SIGKILL)
    job = SearchJob(loop.start_state(), NEAR_GOAL, PlannerConfig(time_limit=120.0), None)
    with pytest.raises(SearchWorkerError, match="died"):
        worker.search(job)
    assert worker.pid != first
    assert worker.search(job).plan.success


def test_cancel_ends_a_search_early(loop, worker):
    import threading
    assert worker.wait_ready(300.0)
    config = PlannerConfig(time_limit=300.0, max_iterations=10 ** 6, goal_tolerance=1e-6)
    job = SearchJob(loop.start_state(), FAR_GOAL, config, None)
    box = {}
    thread = threading.Thread(target=lambda: box.update(result=worker.search(job)))
    began = time.perf_counter()
    thread.start()
    worker.cancel()          # the search ends at its next iteration, wherever it is
    thread.join(120.0)
    assert not thread.is_alive()
    assert time.perf_counter() - began < 120.0
    assert box["result"].search_time_s < 120.0
