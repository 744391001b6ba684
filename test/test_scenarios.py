"""Scenario files: the shipped ones load and start valid; malformed ones are rejected naming the key."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.config import ConfigError, package_config_dir
from aerial_cap_planner.core.scene.scenario import load_scenario, parse_scenario

SHIPPED = sorted(p.stem for p in (package_config_dir() / "scenarios").glob("*.yaml"))


def test_the_papers_scenarios_are_shipped():
    assert {"pipe", "cluttered"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_starts_valid_with_the_tip_on_the_surface(name):
    scenario = load_scenario(name)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    tip = scenario.robot.end_effector(scenario.robot.create_data(), start.q).position
    assert abs(scenario.tip_surface.signed_distance(tip)) < 1e-5
    assert np.all(tip >= scenario.limits.workspace_min) and np.all(tip <= scenario.limits.workspace_max)
    assert loop.state_problem(start.q) is None


def test_inspection_surfaces(scenarios):
    assert scenarios["cluttered"].surface.kind == "plane"
    pipe = scenarios["pipe"].surface
    assert pipe.kind == "cylinder" and pipe.radius == pytest.approx(0.2)
    assert np.allclose(np.abs(pipe.axis), [1.0, 0.0, 0.0])
    assert scenarios["pipe"].pointing and not scenarios["cluttered"].pointing


def test_cluttered_has_a_u_trap_between_start_and_goal(scenarios):
    s = scenarios["cluttered"]
    walls = [s.obstacle(n) for n in ("u_bottom", "u_north", "u_south")]
    assert all(w.kind == "box" for w in walls)
    # the closed end lies between start and goal along x
    assert s.start_tip[0] < walls[0].placement.translation[0] < s.goal[0]


def pipe_yaml() -> dict:
    return yaml.safe_load((package_config_dir() / "scenarios" / "pipe.yaml").read_text())


@pytest.mark.parametrize("mutate, key", [
    (lambda d: d.update(colour="red"), "colour"),
    (lambda d: d["task"].pop("limits"), "task.limits"),
    (lambda d: d["obstacles"][1].update(radius="wide"), "obstacles[1].radius"),
    (lambda d: d["obstacles"][2].update(size=[0.2, 0.4]), "obstacles[2].size"),
    (lambda d: d["obstacles"][2].update(type="torus"), "obstacles[2].type"),
    (lambda d: d["obstacles"][0].update(inspection=True), "obstacles"),
    (lambda d: d["task"]["limits"].update(velocity=[0.5, -1.0]), "task.limits.velocity"),
    (lambda d: d["initial_state"].update(tip=[0.0, 1.0]), "initial_state.tip"),
    (lambda d: d["task"]["region"].update(min=[2.0, 2.0]), "task.region"),
])
def test_malformed_scenario_is_rejected_naming_the_key(mutate, key):
    data = pipe_yaml()
    mutate(data)
    with pytest.raises(ConfigError) as info:
        parse_scenario(data, package_config_dir() / "scenarios" / "pipe.yaml")
    assert info.value.key == key or str(info.value).startswith(key), str(info.value)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match="shipped: .*pipe"):
        load_scenario("atlantis")


def test_scenario_file_not_found(tmp_path: Path):
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(path=tmp_path / "missing.yaml")
