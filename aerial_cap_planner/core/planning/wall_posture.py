"""The vehicle's pitch and height as flexible components of a wall's task, taken by the planner on its own (Sec. IV).

The paper's flexible task (Sec. IV) lets the planner take over components the controller's null space would
otherwise drive; a scenario lists them (`task.flexible`). On a wall (an inspection plane whose normal is
horizontal) with the last link held normal to it (`pointing: true`), the arm of a fully actuated vehicle reaches
around what protrudes from the wall only with the vehicle tilted and at a height of its own: with the tip and the
pointing fixed, the vehicle's pitch and its height above the tip are what is left to choose (the yaw is the arm's
plane through the normal). When such a scenario lists no flexible components, the search space has these two
(`automatic_components`; the planner's `auto_posture` switch, `--auto-posture off` the ablation):

* `base_pitch`, within the tilt at which the robot hovers with every rotor at least `THRUST_RESERVE` of its
  largest thrust from both of its thrust bounds (`hover_tilt_range`, the robot at its nominal posture tilted about
  its body y axis), with the bounds `TILT_LIMITS`;
* `base_height`, over the heights of the task region's tip points plus and minus the arm's reach, with the bounds of
  the tip's surface coordinate along the wall's vertical (e1 of a wall, "+z projected on the plane"), so that a
  vehicle held at a height above the tip moves with it under the same profile.
"""
from __future__ import annotations

import functools

import numpy as np

from aerial_cap_planner.core.model.robot import RobotModel
from aerial_cap_planner.core.scene.scenario import FlexibleComponent, Scenario
from aerial_cap_planner.core.scene.surfaces import PlaneSurface

TILT_LIMITS = (0.3, 0.6, 2.0, 10.0)   # rad/s, rad/s^2, ^3, ^4: the automatic pitch's bounds
THRUST_RESERVE = 1.0 / 16.0           # of f_max, kept from both thrust bounds by every rotor at the hover tilt
TILT_STEP = 0.01                      # rad: the resolution of hover_tilt_range
HORIZONTAL = 1e-6                     # |n_z| below this: the plane is a wall


def is_wall(scenario: Scenario) -> bool:
    """The inspection surface is a plane with a horizontal normal and the last link is held normal to it."""
    surface = scenario.tip_surface
    return bool(scenario.pointing and isinstance(surface, PlaneSurface)
                and abs(float(np.asarray(surface.normal, dtype=float)[2])) < HORIZONTAL)


def automatic_components(scenario: Scenario) -> tuple[FlexibleComponent, ...]:
    """(base_pitch, base_height) for a wall (`is_wall`) whose scenario lists no flexible components and does not
    search the yaw (task.yaw free); () otherwise (module docstring)."""
    if scenario.flexible or scenario.yaw == "free" or not is_wall(scenario):
        return ()
    low, high = hover_tilt_range(scenario.robot)
    lim = scenario.limits
    surface = scenario.tip_surface
    corners = np.array([[a, b] for a in (lim.region_min[0], lim.region_max[0])
                        for b in (lim.region_min[1], lim.region_max[1])], dtype=float)
    z = surface.point(corners)[:, 2]
    reach = arm_reach(scenario.robot)
    height = FlexibleComponent("base_height", float(z.min() - reach), float(z.max() + reach),
                               float(lim.velocity[0]), float(lim.acceleration[0]), float(lim.jerk[0]),
                               float(lim.snap[0]))
    return (FlexibleComponent("base_pitch", low, high, *TILT_LIMITS), height)


@functools.lru_cache(maxsize=8)
def _tilt_range(robot: RobotModel) -> tuple[float, float]:
    data = robot.create_data()
    reserve = THRUST_RESERVE * robot.actuation.f_max
    low_bound, high_bound = robot.actuation.f_min + reserve, robot.actuation.f_max - reserve
    bounds = []
    for sign in (-1.0, 1.0):
        pitch = 0.0
        while abs(pitch) < 1.2:
            q = robot.configuration([0.0, 0.0, 0.0], [0.0, pitch + sign * TILT_STEP, 0.0])
            thrust = robot.hover_inputs(data, q)[:robot.n_rotors]
            if thrust.min() < low_bound or thrust.max() > high_bound:
                break
            pitch += sign * TILT_STEP
        bounds.append(round(pitch, 6))
    return bounds[0], bounds[1]


def hover_tilt_range(robot: RobotModel) -> tuple[float, float]:
    """[lowest, highest] pitch (rad, nose up negative) at which the robot at its nominal posture hovers with every
    rotor within THRUST_RESERVE * f_max of neither thrust bound, in TILT_STEP steps from level."""
    return _tilt_range(robot)


def arm_reach(robot: RobotModel) -> float:
    """The largest distance from the vehicle origin to the tip: the sum of the offsets along the arm's chain."""
    model = robot.model
    frame = model.frames[robot.ee_frame_id]
    reach = float(np.linalg.norm(frame.placement.translation))
    joint = frame.parentJoint
    while joint > 1:
        reach += float(np.linalg.norm(model.jointPlacements[joint].translation))
        joint = model.parents[joint]
    return reach
