"""`aerial-cap benchmark --scaling` (named scenes) and `--halls`: the scaling figures of every run, from the same
per-run record (commands/scaling.py), run as a user would."""
import json
import subprocess
import sys

import numpy as np
import pytest


def aerial_cap(*args):
    return subprocess.run([sys.executable, "-m", "aerial_cap_planner.cli", *args], capture_output=True, text=True,
                          timeout=600)


def _check_summary(summary, runs):
    ok = [r for r in runs if r["success"]]
    assert summary["runs"] == len(runs) and summary["successes"] == len(ok)
    shares = [r["lead_s"] / r["planning_time_s"] for r in runs]
    assert summary["lead_share"] == np.median(shares) and summary["lead_share_max"] == max(shares)
    over = [(r["planning_time_s"] / r["trajectory_time_s"]) / (r["floor_s"] / r["final_trajectory_time_s"])
            for r in ok]
    assert np.isclose(summary["over_floor"], np.median(over)) and np.isclose(summary["over_floor_max"], max(over))
    for r in runs:
        assert r["grid_build_s"] > 0 and 0 < r["lead_s"] < r["planning_time_s"]
    for r in ok:
        assert r["floor_s"] > 0 and r["replay"]["valid"] and r["replay"]["max_tip_deviation_m"] < 1e-6


@pytest.mark.slow
def test_scaling_figures_of_a_named_scene_and_of_a_hall(tmp_path):
    result = aerial_cap("benchmark", "--scenario", "cluttered", "--scaling", "--runs", "2", "--processes", "1",
                        "--time-limit", "300", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    table = (tmp_path / "benchmark_scaling_cluttered.md").read_text()
    assert "| scene (obstacles) |" in table and "| `cluttered` (12) | 2/2 |" in table and "floor" in table
    data = json.loads((tmp_path / "benchmark_scaling_cluttered.json").read_text())
    assert data["scenes"] == ["cluttered"] and [r["seed"] for r in data["runs"]] == [0, 1]
    _check_summary(data["summaries"]["cluttered"], data["runs"])
    # Two runs in one process share the scene's grids: both report the one build.
    assert data["runs"][0]["grid_build_s"] == data["runs"][1]["grid_build_s"]

    result = aerial_cap("benchmark", "--halls", "12", "--runs", "1", "--processes", "1", "--time-limit", "300",
                        "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / "benchmark_halls_12_lead_fast.json").read_text())
    assert "| hall (columns) |" in (tmp_path / "benchmark_halls_12_lead_fast.md").read_text()
    assert data["runs"][0]["columns"] == 12 and data["summaries"]["12"]["columns"] == data["runs"][0]["obstacles"]
    _check_summary(data["summaries"]["12"], data["runs"])


def test_scaling_of_a_suite_refuses_a_goal(tmp_path):
    result = aerial_cap("benchmark", "--suite", "hard", "--scaling", "--goal", "1", "2", "3", "--out", str(tmp_path))
    assert result.returncode == 2 and "--goal does not apply to a suite" in result.stderr
