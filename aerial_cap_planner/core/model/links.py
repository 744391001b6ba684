"""Where the robot's links are: the placement in `world` of every body frame of the model at a configuration q
(forward kinematics, eq. (2) of the paper applied to every link instead of the tip alone)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class LinkPlacement:
    """One link (a body frame of the URDF: base_link, arm links, end_effector) in world."""
    name: str
    rotation: np.ndarray      # 3 x 3, link to world
    translation: np.ndarray   # 3, origin of the link frame in world


def link_names(robot) -> tuple[str, ...]:
    """The body frames of the robot's model, root first (Pinocchio's frame order)."""
    return tuple(f.name for f in robot.model.frames if f.type == pin.FrameType.BODY)


def link_placements(robot, data: pin.Data, q: np.ndarray) -> list[LinkPlacement]:
    """Every link's placement at q = [p, quaternion x y z w, q_arm] (Pinocchio's configuration)."""
    model = robot.model
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    out = []
    for index, frame in enumerate(model.frames):
        if frame.type == pin.FrameType.BODY:
            placement = data.oMf[index]
            out.append(LinkPlacement(frame.name, placement.rotation.copy(), placement.translation.copy()))
    return out
