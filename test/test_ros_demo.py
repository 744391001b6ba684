"""`aerial-cap demo`: the main job end to end (three node processes, plan, execution, comparison, report), and
its clean shutdown on Ctrl-C (no node process left behind). A nearby goal keeps it short."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time

import pytest

pytest.importorskip("rclpy")

from ros_helpers import BIN, REPO, ros_env  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

NEAR_GOAL = ["-0.7", "0.0", "1.615"]


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # a zombie is gone too (nothing runs); the demo reaps its children, so this should not happen
    try:
        with open(f"/proc/{pid}/status") as f:
            return any(line.startswith("State:") and "Z" in line for line in f)
    except OSError:
        return True


def started_pids(output: str) -> dict:
    return {name: int(pid) for name, pid in re.findall(r"started (\w+) \(pid (\d+)\)", output)}


def test_demo_runs_to_success_and_writes_its_report(tmp_path):
    result = subprocess.run([str(BIN / "aerial-cap"), "demo", "--scenario", "pipe", "--goal", *NEAR_GOAL,
                             "--out", str(tmp_path)], env=ros_env(), cwd=str(REPO), capture_output=True, text=True,
                            timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    report = json.loads((tmp_path / "demo_pipe.json").read_text())
    assert report["success"] is True
    assert report["planning"]["outcome"] == "success" and report["planning"]["accepted_nodes"] >= 1
    # planned through plan_task_trajectory, executed through execute_task_trajectory, its feedback shown
    assert report["planning"]["error_code"] == "SUCCESS"
    assert report["execution"]["result"]["error_code"] == "SUCCESS"
    assert report["execution"]["feedback"]["messages"] >= 5 and report["execution"]["feedback"]["rate_hz"] >= 5.0
    assert "executing" in output and "%" in output
    execution = report["execution"]
    print(f"\ndemo: executed vs predicted max {execution['executed_vs_predicted_tip']['max_m'] * 1000:.4f} mm "
          f"({execution['executed_vs_predicted_tip_at_predicted_instants']['max_m']:.2e} m at the predicted instants), "
          f"real-time factor {execution['simulator_real_time_factor']['overall']:.3f}, "
          f"{report['wall_time_s']:.1f} s")
    # Lockstep (the demo's default) integrates every control period with the controller's command for that
    # period's state: at the predicted instants the executed states are the predicted ones, to rounding, whatever
    # the machine's load (3.5e-10 m). Between them the comparison interpolates the 10 ms prediction linearly, which
    # alone errs by 0.0108 mm on this motion (the same in three runs at load averages 6-10, docs/testing.md).
    exact = execution["executed_vs_predicted_tip_at_predicted_instants"]
    assert exact["samples"] > 50 and exact["max_m"] < 1e-7
    assert execution["executed_vs_predicted_tip"]["max_m"] < 2e-5
    assert execution["executed_vs_predicted_tip"]["samples"] > 100
    assert report["node_exit_status"] == {"simulator_node": 0, "controller_node": 0, "planner_node": 0}, output
    for key in ("tracking", "plan"):
        assert os.path.getsize(report["files"][key]) > 10_000, (key, output)
    for phrase in ("nodes up", "planner: success", "executing", "executed vs predicted tip", "stopped"):
        assert phrase in output, (phrase, output)
    assert all(gone(pid) for pid in started_pids(output).values()), output


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_demo_interrupted_stops_every_node(tmp_path, inherited):
    """Ctrl-C stops the demo and its nodes, also when the demo inherited SIGINT ignored (a background job of a
    non-interactive shell does)."""
    def disposition():
        if inherited == "ignored":
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    process = subprocess.Popen([str(BIN / "aerial-cap"), "demo", "--scenario", "pipe", "--goal", *NEAR_GOAL,
                                "--out", str(tmp_path)], env=ros_env(), cwd=str(REPO), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True, preexec_fn=disposition)
    lines = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line)
            if "nodes up" in line:
                break
        pids = started_pids("".join(lines))
        assert len(pids) == 3, "".join(lines)
        process.send_signal(signal.SIGINT)          # Ctrl-C
        rest, _ = process.communicate(timeout=60)
        lines.append(rest)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    output = "".join(lines)
    assert process.returncode == 130, output
    assert "interrupted" in output
    assert all(gone(pid) for pid in pids.values()), output
