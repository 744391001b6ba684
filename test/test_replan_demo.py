"""`aerial-cap replan-demo`: the three nodes as processes, a box put on the robot's way while it executes a plan
on pipe; the robot stops, replans and reaches the goal; the report's fields; the executed motion (recorded odom +
joint_states against the scene in force at each instant) free of collisions with the margin kept. The check of
the executed motion itself (core/scene/executed_clearance.py) is shown to find a robot inside a box, and the
command's refusals of bad input."""
from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pinocchio as pin
import pytest

from ros_helpers import BIN, REPO, ros_env

RUN_FIELDS = ("run", "seed", "success", "failure", "insertion", "stopped", "change_to_stop_wall_s",
              "change_to_stop_sim_s", "change_to_new_plan_wall_s", "change_to_new_plan_sim_s",
              "replan_planning_time_s", "replans", "goal_distance_m", "final_tip", "events_sim_s", "executed",
              "load_average")
EXECUTED_FIELDS = ("samples", "collisions", "margin_violations", "min_clearance_m", "min_clearance_pair",
                   "margin_m", "span_s", "max_gap_s", "phases")


@pytest.mark.ros
@pytest.mark.slow
def test_one_run_on_pipe_stops_replans_and_reaches_the_goal_clear_of_everything(tmp_path):
    # Seed 16 puts the box before the valve. After a stop beside the valve the controller's hold took the vehicle
    # within 18.7-48.8 mm of it (margin 50 mm) in 6 of 20 runs (docs/results/2026-12-22-replan-demo.md): that is
    # measured there, not hidden here; this run checks the whole loop where the hold has room.
    result = subprocess.run([str(BIN / "aerial-cap"), "replan-demo", "--scenario", "pipe", "--runs", "1",
                             "--seed", "16", "--out", str(tmp_path)], env=ros_env(), cwd=str(REPO),
                            capture_output=True, text=True, timeout=900)
    report = json.loads((tmp_path / "replan_demo_pipe.json").read_text())
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-3000:]
    assert report["scenario"] == "pipe" and report["lockstep"] is True and len(report["runs"]) == 1
    run = report["runs"][0]
    assert all(field in run for field in RUN_FIELDS), sorted(set(RUN_FIELDS) - set(run))
    assert all(field in run["executed"] for field in EXECUTED_FIELDS)
    assert run["success"] and run["failure"] is None and run["stopped"] and run["replans"] >= 1
    assert run["goal_distance_m"] <= report["tolerance_m"]
    # the new plan was made in the scene with the box, the box appeared with the robot away from it
    assert run["last_plan"]["scene_version"] == run["box_version"]
    assert run["insertion"]["robot_to_box_m"] >= 0.2
    # the order of the events on the simulated clock: change, stop, new plan, end
    events = run["events_sim_s"]
    assert (events["first_plan_origin"] <= events["change_sent"] <= events["change_answered"] <= events["stop"]
            < events["new_plan_origin"] < events["end"])
    assert 0.0 <= run["change_to_stop_sim_s"] < run["change_to_new_plan_sim_s"]
    assert run["change_to_stop_wall_s"] < run["change_to_new_plan_wall_s"]
    assert run["replan_planning_time_s"] > 0.0
    # the executed motion: every state recorded (200 Hz, none lost for long) from the goal to the end, and clear
    executed = run["executed"]
    assert executed["span_s"] >= events["end"] - events["goal_sent"] - 0.1 and executed["max_gap_s"] <= 0.05
    assert executed["collisions"] == 0 and executed["margin_violations"] == 0, executed
    assert executed["min_clearance_m"] >= report["margin_m"]
    assert sum(p["samples"] for p in executed["phases"].values()) == executed["samples"]
    assert executed["phases"]["stop_and_hold"]["samples"] > 0
    summary = report["summary"]
    assert summary["successes"] == 1 and summary["change_to_stop_wall_s"]["n"] == 1
    assert "successes 1/1" in result.stdout and "run 1/1" in result.stdout


def test_the_executed_check_finds_a_robot_inside_a_box_only_while_the_box_is_there(scenarios, start_states):
    from aerial_cap_planner.core.scene.collision import Obstacle
    from aerial_cap_planner.core.scene.executed_clearance import ScenePhase, motion_clearance
    scenario = scenarios["pipe"]
    q = start_states["pipe"].q
    vehicle = q[:3]
    box = Obstacle("box", "box", pin.SE3(np.eye(3), vehicle.copy()), (0.1, 0.1, 0.1))
    near = Obstacle("near", "box", pin.SE3(np.eye(3), vehicle + [0.0, 0.0, 0.5]), (0.1, 0.1, 0.1))
    t = np.arange(6) * 0.1
    phases = [ScenePhase(-math.inf, scenario.obstacles), ScenePhase(0.25, scenario.obstacles + (box,))]
    found = motion_clearance(scenario.robot, phases, t, np.tile(q, (6, 1)), scenario.clearance)
    assert found.touching.tolist() == [False, False, False, True, True, True]
    before, after = found.within(until=0.25), found.within(since=0.25)
    assert before["collisions"] == 0 and before["margin_violations"] == 0 and before["min_clearance_m"] > 0.05
    assert after["collisions"] == 3 and after["min_clearance_m"] < 0 and after["first_collision"].endswith("at t=0.300")
    # a box near the robot but clear of it: no contact; the margin broken exactly when it exceeds the clearance
    scene = [ScenePhase(-math.inf, (near,))]
    clear = motion_clearance(scenario.robot, scene, t[:1], q[None], 0.0).within()
    assert clear["collisions"] == 0 and clear["margin_violations"] == 0 and 0.0 < clear["min_clearance_m"] < 0.5
    assert clear["min_clearance_pair"].endswith("-near")
    wider = motion_clearance(scenario.robot, scene, t[:1], q[None], clear["min_clearance_m"] + 0.01).within()
    assert wider["collisions"] == 0 and wider["margin_violations"] == 1


@pytest.mark.parametrize("argv, message", [(["--scenario", "maze"], "unknown scenario 'maze'"),
                                           (["--runs", "0"], "--runs must be >= 1")])
def test_bad_input_is_refused_with_a_reason(argv, message):
    result = subprocess.run([str(BIN / "aerial-cap"), "replan-demo", *argv], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2 and message in result.stderr
