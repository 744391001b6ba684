"""`aerial-cap simulate --engine mujoco` and the arithmetic of `aerial-cap bench-physics` (its ROS runs are what
docs/results measures; test_ros_mujoco.py covers the node in lockstep)."""
from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from aerial_cap_planner.cli import main
from aerial_cap_planner.commands.bench_physics import LEVELS, _param, _split
from aerial_cap_planner.core.scene.collision import Obstacle
from aerial_cap_planner.core.scene.scenario import inspection_surface


def test_simulate_on_mujoco_tracks_like_the_native_plant(tmp_path):
    """pipe's default manoeuvre: MuJoCo's execution within 0.1 mm of the native one's tip error, no collision."""
    assert main(["simulate", "--scenario", "pipe", "--out", str(tmp_path)]) == 0
    assert main(["simulate", "--scenario", "pipe", "--engine", "mujoco", "--out", str(tmp_path)]) == 0
    native = json.loads((tmp_path / "simulate_pipe.json").read_text())
    mujoco = json.loads((tmp_path / "simulate_pipe_mujoco.json").read_text())
    assert abs(mujoco["max_tip_error_m"] - native["max_tip_error_m"]) < 1e-4
    assert mujoco["collisions"] == [] and mujoco["valid"]
    assert mujoco["tip_in_contact_share"] > 0.5        # the tip rests on the pipe (zero distance: not always)
    assert (tmp_path / "simulate_pipe_mujoco.png").is_file()


def test_simulate_refuses_rk4_on_mujoco(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["simulate", "--scenario", "pipe", "--engine", "mujoco", "--integrator", "rk4", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "euler" in capsys.readouterr().err


def test_normal_and_tangential_force_on_the_surface():
    floor = inspection_surface(Obstacle("floor", "plane", pin.SE3.Identity(), normal=np.array([0.0, 0.0, 1.0]),
                                        offset=0.0, inspection=True))
    wrenches = np.array([[0.10, 1.0, 0.0, 3.0, 0, 0, 0], [0.20, 0.0, -2.0, 0.5, 0, 0, 0]])
    tips = np.array([[0.0, 0.10, 0.0, 0.0, 0.015], [0.0, 0.20, 0.5, 0.0, 0.015]])   # (wall, stamp, x, y, z)
    normal, tangential = _split(floor, wrenches, tips)
    np.testing.assert_allclose(normal, [3.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(tangential, [1.0, 2.0], atol=1e-6)


def test_levels_are_node_parameters():
    from aerial_cap_planner.ros.parameters import SIMULATOR
    names = {p.name for p in SIMULATOR}
    assert all(set(level) <= names for level in LEVELS.values())
    assert _param([1.0, 0.5, 0.0]) == "[1.0, 0.5, 0.0]" and _param(0.2) == "0.2"
