"""Shared fixtures. Scenarios and their closed loops are built once per session (numba kernels are compiled
or loaded from cache on first use)."""
from __future__ import annotations

import os
import random

import pytest

# Any ROS node a test starts stays on this machine and in a domain of this session's own.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))


@pytest.fixture(scope="session")
def robot():
    from aerial_cap_planner.core.model.robot import RobotModel
    return RobotModel.from_yaml()


@pytest.fixture(scope="session")
def scenarios():
    from aerial_cap_planner.core.scene.scenario import load_scenario
    return {name: load_scenario(name) for name in ("pipe", "cluttered")}


@pytest.fixture(scope="session")
def start_states(scenarios):
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    return {name: ClosedLoop.build(s).start_state() for name, s in scenarios.items()}


@pytest.fixture(scope="module")
def loop():
    """The pipe scenario's ClosedLoop, for the ROS tests' references and plans."""
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    return ClosedLoop.build(load_scenario("pipe"))


@pytest.fixture(scope="module")
def context():
    """An rclpy context of the test module's own (the ROS tests' in-process nodes and recorders)."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
