"""`aerial-cap robot-info`: the robot's actuation figures (allocation rank, condition number, hover thrusts)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", type=Path, default=None, help="robot YAML (default: the shipped hexarotor)")


def run(args) -> int:
    import numpy as np

    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.model.robot import RobotModel
    from aerial_cap_planner.commands.options import fail

    try:
        robot = RobotModel.from_yaml(args.robot)
    except ConfigError as exc:
        fail(f"invalid robot description: {exc}")
    data = robot.create_data()
    hover = robot.hover_inputs(data, robot.configuration([0.0, 0.0, 1.0]))
    A = robot.allocation
    print(json.dumps({
        "total_mass_kg": robot.total_mass(),
        "rotors": robot.n_rotors,
        "arm_joints": list(robot.arm_joint_names),
        "allocation_rank": int(np.linalg.matrix_rank(A)),
        "allocation_condition_number": float(np.linalg.cond(A)),
        "hover_thrusts_N": [round(float(f), 4) for f in hover[:robot.n_rotors]],
        "hover_joint_torques_Nm": [round(float(t), 4) for t in hover[robot.n_rotors:]],
        "thrust_bounds_N": [robot.actuation.f_min, robot.actuation.f_max],
        "hover_posture_rad": robot.nominal_posture.tolist(),
    }))
    return 0
