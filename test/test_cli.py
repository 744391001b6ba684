"""The `aerial-cap` command line, run as a user would."""
import json
import subprocess
import sys

import pytest


def aerial_cap(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "aerial_cap_planner.cli", *args], capture_output=True, text=True,
                            timeout=600)
    if check and result.returncode != 0:
        raise AssertionError(f"exit {result.returncode}\n{result.stdout}\n{result.stderr}")
    return result


def test_simulate_writes_plot_and_summary(tmp_path):
    result = aerial_cap("simulate", "--scenario", "pipe", "--hover", "0.2", "--duration", "1.5", "--settle", "0.2",
                        "--out", str(tmp_path))
    assert "validity: valid" in result.stdout
    summary = json.loads((tmp_path / "simulate_pipe.json").read_text())
    assert summary["valid"] and summary["max_tip_error_m"] < 1e-3
    assert (tmp_path / "simulate_pipe.png").stat().st_size > 10_000


def test_simulate_reports_an_invalid_motion_with_exit_1(tmp_path):
    result = aerial_cap("simulate", "--scenario", "cluttered", "--duration", "0.4", "--displacement", "2", "0",
                        "--out", str(tmp_path), check=False)
    assert result.returncode == 1
    assert "INVALID, input_saturation" in result.stdout


def test_bad_scenario_file_exits_2_naming_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nobstacles: []\nwobble: 1\n")
    result = aerial_cap("simulate", "--scenario-file", str(bad), "--out", str(tmp_path), check=False)
    assert result.returncode == 2
    assert "invalid scenario" in result.stderr and "obstacles" in result.stderr


def test_bench_sim_prints_one_json_line():
    result = aerial_cap("bench-sim", "--seconds", "2", "--repeat", "1")
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1
    figures = json.loads(lines[0])
    assert figures["scenario"] == "pipe" and figures["valid"]
    assert figures["us_per_step"] > 0 and figures["steps"] >= 2000


@pytest.mark.slow
def test_plan_writes_the_documented_plan_file(tmp_path):
    # no safety margin: the plan of the scene as designed (the margin's own tests: test_scene_geometry.py)
    aerial_cap("plan", "--scenario", "pipe", "--seed", "3", "--max-iterations", "1500", "--time-limit", "300",
               "--shortcut", "3", "--clearance", "0", "--out", str(tmp_path))
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["success"] is True and plan["failure_reason"] is None
    assert plan["goal"] == pytest.approx([1.0, -0.11, 1.57])
    stats = plan["stats"]
    for key in ("planning_time_s", "accepted_nodes", "rejected_nodes", "trajectory_time_s", "path_length_m"):
        assert stats[key] > 0, key
    assert set(stats["time_share"]) == {"steering", "collision", "neighbor", "path", "guide"}
    assert set(stats["time_s"]) == set(stats["time_share"])
    assert 0.5 * stats["planning_time_s"] <= sum(stats["time_s"].values()) <= stats["planning_time_s"]
    assert stats["clearance_m"] == 0.0 and plan["scenario"]["task"]["clearance"] == 0.0
    assert stats["min_clearance_m"] > 0.0 and "-" in stats["min_clearance_pair"]
    task, robot = plan["task_trajectory"], plan["robot_trajectory"]
    assert max(b - a for a, b in zip(task["t"], task["t"][1:])) <= 0.010 + 1e-9
    assert len(task["y"]) == len(task["yd"]) == len(task["ydd"]) == len(task["t"])
    assert len(robot["q"][0]) == 9 and len(robot["v"][0]) == 8 and len(robot["u"][0]) == 8
    assert len(plan["tree"]["vertices"]) == len(plan["tree"]["parents"]) >= 2
    assert {o["name"] for o in plan["scenario"]["obstacles"]} >= {"pipe", "valve"}
    for name in ("plan_tree.png", "plan_tracking.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_plan_rejects_a_negative_clearance(tmp_path):
    result = aerial_cap("plan", "--scenario", "pipe", "--clearance", "-0.1", "--out", str(tmp_path), check=False)
    assert result.returncode == 2 and "--clearance" in result.stderr


def test_plan_exits_2_with_the_reason_on_a_bad_goal(tmp_path):
    result = aerial_cap("plan", "--scenario", "pipe", "--goal", "0", "0", "1.62", "--out", str(tmp_path), check=False)
    assert result.returncode == 2
    assert "inside obstacle 'valve'" in result.stdout
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["success"] is False and "valve" in plan["failure_reason"]


@pytest.mark.slow
def test_benchmark_writes_table_i_and_figures(tmp_path):
    result = aerial_cap("benchmark", "--scenario", "pipe", "--runs", "2", "--max-iterations", "1500",
                        "--time-limit", "300", "--shortcut", "2", "--processes", "2", "--clearance", "0",
                        "--out", str(tmp_path))
    assert "2/2" in result.stdout + result.stderr
    table = (tmp_path / "benchmark_pipe.md").read_text()
    assert "2/2 runs succeeded" in table and "Neighbor search" in table and "median" in table
    assert "Safety margin 0 m; minimum clearance of the plans" in table and "p90" in table
    rows = (tmp_path / "benchmark_pipe.csv").read_text().strip().splitlines()
    assert len(rows) >= 2
    for name in ("benchmark_pipe_tree.png", "benchmark_pipe_tracking.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    runs = json.loads((tmp_path / "benchmark_pipe.json").read_text())["runs"]
    assert [r["seed"] for r in runs] == [0, 1] and all(r["replay"]["valid"] for r in runs)


@pytest.mark.parametrize("argv", [["--help"], ["simulate", "--help"]])
def test_help(argv):
    assert "usage" in aerial_cap(*argv).stdout


@pytest.mark.slow
def test_benchmark_suite_writes_one_table_of_every_scenario(tmp_path):
    result = aerial_cap("benchmark", "--suite", "shipped", "--runs", "1", "--time-limit", "300", "--shortcut", "0",
                        "--processes", "1", "--out", str(tmp_path))
    table = (tmp_path / "benchmark_suite_shipped.md").read_text()
    for name in ("cluttered", "pipe", "low_passage", "u_trap"):
        assert f"| `{name}` | 1/1 |" in table
        assert (tmp_path / f"benchmark_{name}.md").is_file()
    summaries = json.loads((tmp_path / "benchmark_suite_shipped.json").read_text())["summaries"]
    assert set(summaries) == {"cluttered", "pipe", "low_passage", "u_trap"}
    assert all(s["planning_time_s"]["p90"] <= s["planning_time_s"]["max"] for s in summaries.values())
    assert result.returncode == 0


def test_benchmark_unknown_suite_names_the_shipped_ones(tmp_path):
    result = aerial_cap("benchmark", "--suite", "nope", "--runs", "1", "--out", str(tmp_path), check=False)
    assert result.returncode == 2 and "unknown suite 'nope'" in result.stderr and "hard" in result.stderr


def test_bench_ros_refuses_a_non_positive_repeat_before_starting_nodes():
    result = aerial_cap("bench-ros", "--repeat", "0", check=False)
    assert result.returncode == 2 and "--repeat must be > 0" in result.stderr


def test_warm_up_compiles_or_loads_every_kernel_group():
    out = aerial_cap("warm-up").stdout
    for part in ("planner search", "plant step (euler)", "plant step (rk4)", "controller step"):
        assert part in out, out
    assert "kernels ready after" in out


def test_every_ablation_names_its_benchmark_files_and_table():
    """A benchmark with a non-default switch never overwrites the defaults' files, and its table says which."""
    from aerial_cap_planner.commands.benchmark import _guide, _variant
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    assert _variant(PlannerConfig()) == "" and _guide(PlannerConfig()) == "lead"
    ablations = {"guide": "off", "guide_narrow": "off", "guide_posture": "off", "partial_edges": "on",
                 "nearest": "scan", "flexible": "local", "nearest_candidates": 16, "nearest_exact_below": 500,
                 "auto_posture": "off"}
    suffixes = {_variant(PlannerConfig(**{name: value})) for name, value in ablations.items()}
    assert "" not in suffixes and len(suffixes) == len(ablations)
    assert _guide(PlannerConfig(guide_posture="off")) == "lead (posture off)"
    assert _guide(PlannerConfig(guide_narrow="off", guide_posture="off")) == "lead (narrow, posture off)"
    # without a lead the lead's switches change nothing, and are not named
    assert _variant(PlannerConfig(guide="off", guide_posture="off")) == "_guide_off"
