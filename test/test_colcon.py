"""colcon: `colcon build` of both packages in a temporary workspace (a copy of the repository as src/<package>,
the layout of a clone) installs the node executables where `ros2 run` looks (lib/<package>/), the ament index
markers and the parameter files; the interface package's types work from the workspace's install; the installed
executable starts and stops cleanly. Also: the interface build script names missing prerequisites."""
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
INTERFACES = "aerial_cap_interfaces"
EXECUTABLES = ("simulator_node", "controller_node", "planner_node", "viz_node")   # what launch/demo.launch.py starts
SOURCES = ("package.xml", "setup.py", "setup.cfg", "resource", PACKAGE, "config", "launch", "interfaces", "LICENSE")
PY = f"python{sys.version_info.major}.{sys.version_info.minor}"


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
    # The underlay is the venv (what `source /opt/ros/jazzy/setup.bash` is on a real install): its python first
    # on PATH (FindPython3), its prefix for CMake and ament. colcon does not look into a package's folder for more
    # packages, hence the second base path (as the README says).
    venv = Path(sys.prefix)
    underlay = ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH")
    env = {k: v for k, v in os.environ.items() if k not in underlay}
    env.update(PATH=f"{BIN}{os.pathsep}{env.get('PATH', '')}", CMAKE_PREFIX_PATH=str(venv),
               AMENT_PREFIX_PATH=str(venv))
    began = time.perf_counter()
    result = subprocess.run([str(colcon), "build", "--base-paths", "src", f"src/{PACKAGE}/interfaces",
                             "--event-handlers", "console_cohesion+", "--cmake-args", "-DBUILD_TESTING=OFF"],
                            cwd=ws, env=env, capture_output=True, text=True, timeout=900)
    print(f"\ncolcon build of both packages: {time.perf_counter() - began:.1f} s")
    assert result.returncode == 0, result.stdout + result.stderr
    order = [line.split()[-1] for line in result.stdout.splitlines() if line.startswith("Starting >>>")]
    assert order == [INTERFACES, PACKAGE], result.stdout          # exec_depend orders the builds
    return ws, ws / "install" / PACKAGE


def installed_env(prefix: Path) -> dict:
    """What `source install/setup.bash` sets for the two packages: the ament prefixes, their Python paths and the
    interface package's library directory."""
    interfaces = prefix.parent / INTERFACES
    sites = [p / "lib" / PY / "site-packages" for p in (prefix, interfaces)]
    library_path = os.pathsep.join(x for x in (str(interfaces / "lib"), os.environ.get("LD_LIBRARY_PATH")) if x)
    return ros_env({"AMENT_PREFIX_PATH": os.pathsep.join(str(p) for p in (prefix, interfaces)),
                    "PYTHONPATH": os.pathsep.join(str(s) for s in sites), "LD_LIBRARY_PATH": library_path})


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
    # where `ros2 launch aerial_cap_planner demo.launch.py` looks (test_launch.py checks its content)
    launch = prefix / "share" / PACKAGE / "launch" / "demo.launch.py"
    assert launch.is_file() and launch.read_bytes() == (REPO / "launch" / "demo.launch.py").read_bytes()


def test_interface_package_installed(workspace):
    ws, prefix = workspace
    interfaces = ws / "install" / INTERFACES
    assert (interfaces / "share" / "ament_index" / "resource_index" / "packages" / INTERFACES).is_file()
    assert (interfaces / "share" / "ament_index" / "resource_index" / "rosidl_interfaces" / INTERFACES).is_file()
    for name in ("srv/PlanTaskTrajectory.srv", "srv/ApplyScene.srv", "srv/GetScene.srv",
                 "action/ExecuteTaskTrajectory.action", "action/PlanAndExecute.action", "action/ExecuteMission.action",
                 "msg/ErrorCode.msg", "msg/CollisionObject.msg", "msg/Scene.msg", "msg/PlanningStatistics.msg"):
        assert (interfaces / "share" / INTERFACES / name).is_file(), name
    assert list((interfaces / "lib").glob(f"lib{INTERFACES}__rosidl_typesupport_c.so")), "no type support library"


def test_interfaces_work_from_the_workspace(workspace):
    """The workspace's generated module (not the venv's copy) is imported, and its service type works through
    rclpy: a PlanTaskTrajectory round trip in one process, the error code constants and field defaults included."""
    ws, prefix = workspace
    script = textwrap.dedent(f"""
        import threading, rclpy
        from rclpy.executors import SingleThreadedExecutor
        import {INTERFACES}
        from {INTERFACES}.srv import PlanTaskTrajectory
        from {INTERFACES}.action import ExecuteTaskTrajectory, PlanAndExecute
        from {INTERFACES}.msg import ErrorCode
        print("module", {INTERFACES}.__file__)
        rclpy.init()
        node = rclpy.create_node("colcon_interfaces_check")
        def serve(request, response):
            response.error_code.val = ErrorCode.BUSY
            response.message = f"seed {{request.seed}} flexible {{request.flexible!r}}"
            return response
        node.create_service(PlanTaskTrajectory, "colcon_check", serve)
        client = node.create_client(PlanTaskTrajectory, "colcon_check")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        assert client.wait_for_service(timeout_sec=60)
        future = client.call_async(PlanTaskTrajectory.Request())
        executor.spin_until_future_complete(future, timeout_sec=60)
        print("response", future.result().error_code.val, future.result().message)
    """)
    result = subprocess.run([sys.executable, "-c", script], env=installed_env(prefix), capture_output=True, text=True,
                            timeout=180, cwd=ws)
    assert result.returncode == 0, result.stderr
    lines = dict(line.split(" ", 1) for line in result.stdout.strip().splitlines())
    assert Path(lines["module"]).is_relative_to(ws / "install" / INTERFACES)
    assert lines["response"] == "-6 seed -1 flexible ''"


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


def test_interface_build_names_missing_prerequisites(tmp_path):
    """interfaces/build_into_venv.sh checks before building: without cmake and compilers on PATH it stops with
    a message naming each missing one (and builds nothing)."""
    tools = tmp_path / "bin"
    tools.mkdir()
    for tool in ("bash", "sed", "sort", "dirname", "date", "mkdir", "tail", "env"):
        found = shutil.which(tool)
        assert found, tool
        (tools / tool).symlink_to(found)
    env = {k: v for k, v in os.environ.items() if k not in ("CC", "CXX")}
    env["PATH"] = str(tools)
    result = subprocess.run([str(tools / "bash"), str(REPO / "interfaces" / "build_into_venv.sh"), sys.prefix],
                            env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "cannot build aerial_cap_interfaces: missing" in result.stderr
    for what in ("CMake >= 3.21 (no cmake on PATH)", "a C compiler", "a C++ compiler"):
        assert what in result.stderr, result.stderr
    assert "Python" not in result.stderr and "building" not in result.stdout   # the headers are here; no build
