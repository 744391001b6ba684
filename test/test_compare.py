"""`aerial-cap compare` on a reduced run count and budgets: one complete report (every method x scenario in both
tables), figures and the JSON record."""
import json
import subprocess
import sys

import pytest

from aerial_cap_planner.commands.compare import METHODS

pytestmark = pytest.mark.slow


def test_compare_writes_a_complete_report(tmp_path):
    scenarios = ["u_trap", "cluttered", "pipe"]
    argv = ["compare", "--runs", "2", "--out", str(tmp_path), "--scenarios", *scenarios, "--processes", "2",
            "--kinodynamic-runs", "1", "--kinodynamic-budget", "1", "--planner-max-iterations", "300",
            "--shortcut", "3", "--kinematic-budget", "3", "--nsb-duration", "3", "--no-nsb-sweep",
            # The methods' mechanics on this small budget, without the safety margin (with it the pipe's valve
            # passage needs more than 300 iterations: docs/planner.md).
            "--clearance", "0"]
    result = subprocess.run([sys.executable, "-m", "aerial_cap_planner.cli", *argv], capture_output=True, text=True,
                            timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "compare [" in result.stderr                      # the progress bar
    report = (tmp_path / "compare.md").read_text()
    nominal, perturbed = report.split("## Results, nominal plant")[1].split("## Results, model error")
    perturbed = perturbed.split("## What was measured")[0]
    for table in (nominal, perturbed):
        rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| Scenario")]
        assert len(rows) == len(scenarios) * len(METHODS)
        for scenario in scenarios:
            for method in METHODS:
                assert any(row.startswith(f"| {scenario} | {method} |") for row in rows), (scenario, method)
    assert "aerial-cap compare --runs 2" in report
    for name in ("compare_nsb_u_trap.png", "compare_tracking.png", *(f"compare_{s}_paths.png" for s in scenarios)):
        assert (tmp_path / name).stat().st_size > 10_000
        assert name in report
    data = json.loads((tmp_path / "compare.json").read_text())
    assert len(data["summaries"]) == len(scenarios) * len(METHODS)
    runs = {(s["scenario"], s["method"]): s["runs"] for s in data["summaries"]}
    assert runs[("pipe", "control-aware")] == 2 and runs[("pipe", "kinodynamic-RRT")] == 1
    nsb = [r for r in data["records"] if r["method"] == "nsb"]
    assert sum(r["nominal"] is not None for r in nsb) == len(scenarios)     # deterministic: one nominal run each
    # The values, not only the shape. Reactive control is trapped in the U (Sec. I): NSB's nominal run on u_trap
    # neither succeeds nor reaches the goal and ends far from it.
    summary = {(s["scenario"], s["method"]): s for s in data["summaries"]}
    trapped = summary[("u_trap", "nsb")]["nominal"]
    assert trapped["executed"] == 1 and trapped["success"] == 0 and trapped["reached"] == 0
    assert trapped["median_final_distance_m"] > 1.0
    # Control-aware: every plan found executes as predicted on the nominal plant (valid, at the goal, no
    # collision), and the pipe is planned within this budget.
    for scenario in scenarios:
        aware = summary[(scenario, "control-aware")]
        assert aware["nominal"]["success"] == aware["planned"] == aware["nominal"]["executed"], (scenario, aware)
        assert aware["nominal"]["collisions"] == 0 and aware["nominal"]["bound_violations"] == 0
    assert summary[("pipe", "control-aware")]["planned"] >= 1
    assert summary[("pipe", "control-aware")]["nominal"]["worst_tip_error_m"] < 0.01     # the 10 mm tracking bound
    # Per scene, the control-aware planner's median planning time over the kinematic-joint one's, from the same run.
    section = report.split("### Planning time: control-aware versus kinematic-joint, per scene")[1].split("###")[0]
    assert "Both keep the same margin from the obstacles" in section          # --kinematic-margin's default
    for scenario in scenarios:
        row = next(line for line in section.splitlines() if line.startswith(f"| `{scenario}` |"))
        a = summary[(scenario, "control-aware")]["median_planning_time_s"]
        b = summary[(scenario, "kinematic-joint")]["median_planning_time_s"]
        both = summary[(scenario, "control-aware")]["planned"] and summary[(scenario, "kinematic-joint")]["planned"]
        assert row.split("|")[2].strip() == f"{a:.2f}"
        assert row.split("|")[4].strip() == (f"{a / b:.2f}" if both else "—")     # no ratio without plans
