"""Starting the three nodes as separate processes, as `ros2 launch` would: the process side of `aerial-cap demo`
and `aerial-cap bench-ros`.

`NodeLauncher` starts the real executables (`simulator_node`, `controller_node`, `planner_node` with
`--ros-args --params-file config/params/<node>.yaml -p ...`) each in a process group of its own, logs to
files, and stops every one of them (SIGINT, wait, SIGTERM, SIGKILL) whatever happens; the children also get
SIGTERM from the kernel should this process die without cleaning up (PR_SET_PDEATHSIG).

Every node process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (unless set otherwise) and this process's
ROS_DOMAIN_ID (a random one when unset): `ros_environment()` sets both in os.environ before any ROS use.
"""
from __future__ import annotations

import ctypes
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path


NODES = ("simulator_node", "controller_node", "planner_node")
PACKAGE = "aerial_cap_planner"


class DemoError(RuntimeError):
    """The demo cannot go on; str() says why (node logs are appended by the caller)."""


# ------------------------------------------------------------------------------------------------ environment
def ros_environment() -> dict:
    """Make this process (and so every child) use LOCALHOST discovery and a domain of its own.

    ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST (no DDS multicast off this machine) and ROS_DOMAIN_ID
    to a random 1..100 when unset; returns the two values."""
    if not os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if not os.environ.get("ROS_DOMAIN_ID"):
        os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 100))
    os.environ["PYTHONUNBUFFERED"] = "1"
    return {k: os.environ[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")}


def executable_path(name: str) -> Path:
    """The node executable as `ros2 run` would find it (lib/<package>/<name> of the ament prefix), else the
    console script next to this interpreter, else on PATH."""
    candidates = []
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import PackageNotFoundError, get_package_prefix
            try:
                candidates.append(Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / name)
            except PackageNotFoundError:
                pass
        except ImportError:
            pass
    candidates.append(Path(sys.executable).parent / name)
    found = shutil.which(name)
    if found:
        candidates.append(Path(found))
    for candidate in candidates:
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise DemoError(f"executable {name} not found (looked at {', '.join(map(str, candidates))})")


def params_file(name: str) -> Path:
    from aerial_cap_planner.core.config import package_config_dir
    return package_config_dir() / "params" / f"{name}.yaml"


def _die_with_parent() -> None:
    """Child side of Popen: SIGTERM when the parent dies (Linux); harmless elsewhere."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


# ------------------------------------------------------------------------------------------------ processes
@dataclass
class NodeProcess:
    """A node executable started as a child process, with its command line and log file."""

    name: str
    args: list
    log_path: Path
    process: subprocess.Popen
    log_file: object = field(repr=False, default=None)

    @property
    def pid(self) -> int:
        return self.process.pid

    def alive(self) -> bool:
        return self.process.poll() is None

    def log_tail(self, chars: int = 3000) -> str:
        try:
            if self.log_file is not None and not self.log_file.closed:
                self.log_file.flush()
            return self.log_path.read_text(errors="replace")[-chars:]
        except OSError:
            return ""


class NodeLauncher:
    """Starts node executables as separate processes and stops all of them (`stop_all`, also on errors)."""

    def __init__(self, log_dir: Path, overrides: dict | None = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.overrides = dict(overrides or {})          # -p name:=value for every node (scenario, ...)
        self.nodes: list[NodeProcess] = []

    def start(self, executable: str, parameters: dict | None = None, remaps: dict | None = None,
              name: str | None = None) -> NodeProcess:
        args = [str(executable_path(executable)), "--ros-args", "--params-file", str(params_file(executable))]
        for key, value in {**self.overrides, **(parameters or {})}.items():
            args += ["-p", f"{key}:={value}"]
        for key, value in (remaps or {}).items():
            args += ["-r", f"{key}:={value}"]
        name = name or executable
        log_path = self.log_dir / f"{name}.log"
        log_file = open(log_path, "wb")
        env = dict(os.environ)
        if env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") is None or not env.get("ROS_DOMAIN_ID"):
            raise DemoError("call ros_environment() first: ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_DOMAIN_ID unset")
        process = subprocess.Popen(args, env=env, stdout=log_file, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   start_new_session=True, preexec_fn=_die_with_parent)
        node = NodeProcess(name, args, log_path, process, log_file)
        self.nodes.append(node)
        return node

    def check_alive(self) -> None:
        for node in self.nodes:
            if not node.alive():
                raise DemoError(f"{node.name} exited with status {node.process.returncode}:\n{node.log_tail()}")

    def stop_all(self, timeout: float = 10.0) -> dict:
        """SIGINT to every process group (the nodes shut down cleanly), then SIGTERM, then SIGKILL; returns
        {name: exit status}. A second Ctrl-C meanwhile does not cut the cleanup short."""
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            return self._stop_all(timeout)
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)

    def _stop_all(self, timeout: float) -> dict:
        pending = [n for n in self.nodes if n.alive()]
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            for node in pending:
                try:
                    os.killpg(node.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for node in pending:
                try:
                    node.process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
            pending = [n for n in pending if n.alive()]
            if not pending:
                break
        for node in self.nodes:
            # Anything the node left in its group (there should be nothing) goes too.
            try:
                os.killpg(node.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            if node.log_file is not None and not node.log_file.closed:
                node.log_file.close()
        return {n.name: n.process.returncode for n in self.nodes}

    def logs(self, chars: int = 2500) -> str:
        return "\n".join(f"----- {n.name} (pid {n.pid}, status {n.process.poll()}): {n.log_path}\n{n.log_tail(chars)}"
                         for n in self.nodes)
