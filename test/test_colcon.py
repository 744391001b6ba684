"""colcon: `colcon build` of this package in a temporary workspace (a copy of the package source) installs the
node executables where `ros2 run` looks (lib/<package>/), the ament index marker and the parameter files, and
the installed executable starts and stops cleanly."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ros_helpers import BIN, REPO, ros_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PACKAGE = "aerial_cap_planner"
EXECUTABLES = ("simulator_node", "controller_node", "planner_node")
SOURCES = ("package.xml", "setup.py", "setup.cfg", "resource", PACKAGE, "config")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    colcon = BIN / "colcon"
    assert colcon.exists(), "colcon is not installed in the venv: pip install -r requirements.txt -c constraints.txt"
    ws = tmp_path_factory.mktemp("colcon_ws")
    source = ws / "src" / PACKAGE
    source.mkdir(parents=True)
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, source / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
        else:
            shutil.copy2(path, source / name)
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH")}
    began = time.perf_counter()
    result = subprocess.run([str(colcon), "build", "--base-paths", "src", "--event-handlers", "console_cohesion+"],
                            cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    print(f"\ncolcon build: {time.perf_counter() - began:.1f} s")
    assert result.returncode == 0, result.stdout + result.stderr
    return ws, ws / "install" / PACKAGE


def installed_env(prefix: Path) -> dict:
    """What `source install/setup.bash` sets for this package: the ament prefix and its Python path."""
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    env = ros_env({"AMENT_PREFIX_PATH": str(prefix), "PYTHONPATH": str(site)})
    return env


def test_executables_marker_and_share(workspace):
    _, prefix = workspace
    for name in EXECUTABLES:
        path = prefix / "lib" / PACKAGE / name
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (prefix / "share" / PACKAGE / "package.xml").is_file()
    for name in EXECUTABLES:
        assert (prefix / "share" / PACKAGE / "config" / "params" / f"{name}.yaml").is_file(), name
    assert (prefix / "share" / PACKAGE / "config" / "scenarios" / "pipe.yaml").is_file()


def test_ament_index_resolves_like_ros2_run(workspace):
    _, prefix = workspace
    script = textwrap.dedent(f"""
        import os
        from ament_index_python.packages import get_package_prefix, get_package_share_directory
        prefix = get_package_prefix({PACKAGE!r})
        lib = os.path.join(prefix, "lib", {PACKAGE!r})          # where ros2 run looks for executables
        print("prefix", prefix)
        print("executables", " ".join(sorted(f for f in os.listdir(lib) if os.access(os.path.join(lib, f), os.X_OK))))
        print("share", get_package_share_directory({PACKAGE!r}))
        import aerial_cap_planner
        from aerial_cap_planner.core.config import package_config_dir
        print("module", aerial_cap_planner.__file__)
        print("config", package_config_dir())
    """)
    # cwd outside the source tree: `python -c` puts the working directory first on sys.path
    result = subprocess.run([sys.executable, "-c", script], env=installed_env(prefix), capture_output=True, text=True,
                            timeout=120, cwd=workspace[0])
    assert result.returncode == 0, result.stderr
    lines = dict(line.split(" ", 1) for line in result.stdout.strip().splitlines())
    assert Path(lines["prefix"]) == prefix
    assert set(EXECUTABLES) <= set(lines["executables"].split())
    assert Path(lines["share"]) == prefix / "share" / PACKAGE
    assert Path(lines["module"]).is_relative_to(prefix)                 # the installed copy, not the source tree
    assert Path(lines["config"]) == prefix / "share" / PACKAGE / "config"


def test_installed_executable_runs(workspace):
    """The installed simulator_node starts (entry point of the installed distribution, rclpy, the node, the
    installed parameter file) and ends at once with status 2 on a bad parameter value, before building its closed
    loop: a full start from a fresh install path would first compile the numba kernels there (cached per source
    path), which takes tens of seconds; tests/test_ros_*.py start the nodes for real."""
    _, prefix = workspace
    executable = prefix / "lib" / PACKAGE / "simulator_node"
    params = prefix / "share" / PACKAGE / "config" / "params" / "simulator_node.yaml"
    began = time.perf_counter()
    process = subprocess.Popen([str(executable), "--ros-args", "--params-file", str(params), "-r",
                                "__node:=colcon_simulator", "-p", "failsafe:=explode"],
                               env=installed_env(prefix), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True, cwd=workspace[0])
    try:
        output, _ = process.communicate(timeout=90)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    print(f"installed simulator_node ran in {time.perf_counter() - began:.1f} s")
    assert process.returncode == 2, output
    assert "failsafe must be one of" in output, output
