"""Shared fixtures. Scenarios and their closed loops are built once per session (numba kernels are compiled
or loaded from cache on first use). A test not marked `ros` cannot start ROS: see pytest_runtest_protocol."""
from __future__ import annotations

import os
import random

import pytest

# Any ROS node a test starts stays on this machine and in a domain of this session's own.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))

# ROS_DOMAIN_ID while a test not marked `ros` runs: not a number, so rcl refuses to initialize in every process
# started meanwhile ("ROS_DOMAIN_ID is not an integral number"), whatever starts it (node executables, demo, CLI).
NOT_A_ROS_TEST = "none_in_a_test_not_marked_ros"


def _refuse_rclpy_init(monkeypatch: pytest.MonkeyPatch, nodeid: str) -> None:
    """rclpy.init and Context.init in this process raise, naming the test (rclpy.init goes through Context.init)."""
    try:
        import rclpy.context
    except ImportError:          # no rclpy, no ROS to guard
        return

    def refuse(self, *args, **kwargs):
        raise RuntimeError(f"{nodeid} is not marked ros but initializes rclpy: mark it @pytest.mark.ros")
    monkeypatch.setattr(rclpy.context.Context, "init", refuse)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Setup, call and teardown of a test not marked `ros` (its module and session fixtures included) run with
    rclpy.init refused in this process and a ROS_DOMAIN_ID that rcl refuses in child processes: such a test
    fails if it starts rclpy or a node, so `pytest -m "not ros"` starts none."""
    if item.get_closest_marker("ros") is not None:
        return (yield)
    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.setenv("ROS_DOMAIN_ID", NOT_A_ROS_TEST)
        _refuse_rclpy_init(monkeypatch, item.nodeid)
        return (yield)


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
