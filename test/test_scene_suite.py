"""The hard-scene suite: every shipped scenario's goal is a valid goal, and the generated scenes are reproduced
exactly by their generator script and seed."""
import subprocess
import sys

import numpy as np
import pytest
import yaml

from aerial_cap_planner.core.config import package_config_dir
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

SCENARIOS = package_config_dir() / "scenarios"
GENERATOR = SCENARIOS / "generators" / "generate_scenes.py"
SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))
HARD_SUITE = yaml.safe_load((package_config_dir() / "suites" / "hard.yaml").read_text())["scenarios"]


def test_the_hard_suite_is_shipped():
    """The hard suite: a door, a slot, a pipe rack, a trap to start in, a wall, a maze, a forest, a large plant."""
    assert {"two_rooms", "window_slot", "pipe_rack", "trap_start", "vertical_wall", "maze", "forest",
            "large_plant"} <= set(HARD_SUITE) <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_goal_is_a_valid_goal(name):
    """The goal lies on the inspection surface, inside the region and workspace, outside every obstacle, and
    the robot can rest there (the planner's own goal checks)."""
    scenario = load_scenario(name)
    planner = ControlAwarePlanner(ClosedLoop.build(scenario))
    planner.check_goal(scenario.goal)


@pytest.mark.slow
@pytest.mark.parametrize("scene, seed", [("forest", 7), ("large_plant", 11)])
def test_generated_scene_is_reproduced_by_its_script_and_seed(scene, seed):
    out = subprocess.run([sys.executable, str(GENERATOR), scene, "--seed", str(seed)], check=True,
                         capture_output=True, text=True).stdout
    assert out == (SCENARIOS / f"{scene}.yaml").read_text()


@pytest.mark.slow
def test_another_seed_gives_another_scene():
    a = subprocess.run([sys.executable, str(GENERATOR), "forest", "--seed", "8"], check=True,
                       capture_output=True, text=True).stdout
    assert yaml.safe_load(a)["obstacles"] != yaml.safe_load((SCENARIOS / "forest.yaml").read_text())["obstacles"]


def test_large_plant_is_large():
    scenario = load_scenario("large_plant")
    start = np.asarray(yaml.safe_load((SCENARIOS / "large_plant.yaml").read_text())["initial_state"]["tip"])
    assert len(scenario.obstacles) >= 500
    assert np.linalg.norm(scenario.goal - start) >= 30.0


def test_forest_columns_leave_the_vehicle_room():
    """Any two columns stand at least 0.9 m apart surface to surface (the vehicle is 0.72 m across)."""
    columns = [o for o in yaml.safe_load((SCENARIOS / "forest.yaml").read_text())["obstacles"]
               if o["name"].startswith("column_")]
    assert len(columns) >= 15
    for i, a in enumerate(columns):
        for b in columns[i + 1:]:
            gap = np.hypot(a["position"][0] - b["position"][0], a["position"][1] - b["position"][1])
            assert gap - a["radius"] - b["radius"] >= 0.9 - 1e-3
