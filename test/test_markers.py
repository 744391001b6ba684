"""The `ros` marker is enforced (conftest.py): a test not marked `ros` cannot initialize rclpy, in this process
or in any process it starts, so `pytest -m "not ros"` starts no node; a test marked `ros` runs unhindered."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import NOT_A_ROS_TEST

rclpy = pytest.importorskip("rclpy")

TRY_INIT = "import rclpy; rclpy.init(); print('initialized')"


def test_an_unmarked_test_cannot_initialize_rclpy_here():
    context = rclpy.Context()
    with pytest.raises(RuntimeError, match="test_markers.py::test_an_unmarked_test_cannot_initialize_rclpy_here "
                                           "is not marked ros"):
        rclpy.init(context=context)
    assert not context.ok()


def test_an_unmarked_test_cannot_initialize_rclpy_in_a_child_process():
    done = subprocess.run([sys.executable, "-c", TRY_INIT], capture_output=True, text=True, timeout=60)
    assert os.environ["ROS_DOMAIN_ID"] == NOT_A_ROS_TEST
    assert done.returncode != 0 and "initialized" not in done.stdout
    assert "ROS_DOMAIN_ID is not an integral number" in done.stderr, done.stderr[-2000:]


@pytest.mark.ros
def test_a_ros_test_initializes_rclpy_in_its_session_domain():
    assert os.environ["ROS_DOMAIN_ID"].isdigit() and os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        assert context.ok() and context.get_domain_id() == int(os.environ["ROS_DOMAIN_ID"])
    finally:
        rclpy.try_shutdown(context=context)
