"""A planned mission leg (core/mission) in the messages the controller and the planner's topics take."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from nav_msgs.msg import Path
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aerial_cap_planner.core.mission.legs import joined_motion
from aerial_cap_planner.core.plan.result import PlannedTrajectory
from aerial_cap_planner.ros.conversions.frames import seconds, time_msg
from aerial_cap_planner.ros.conversions.plans import planned_reference, predicted_paths, reference_to_msg


@dataclass
class LegMessages:
    """A leg's controller reference and predicted tip / vehicle Paths, built ahead (while the leg before executes)
    with time 0 at the leg's first instant; `at(origin)` stamps them for an execution from `origin`."""
    trajectory: MultiDOFJointTrajectory
    tip_path: Path
    base_path: Path

    def at(self, origin: float) -> "LegMessages":
        self.trajectory.header.stamp = time_msg(origin)
        for path in (self.tip_path, self.base_path):
            path.header.stamp = time_msg(seconds(path.header.stamp) + origin)
            for pose in path.poses:
                pose.header.stamp = time_msg(seconds(pose.header.stamp) + origin)
        return self


def leg_messages(leg, space, robot) -> LegMessages:
    """The leg's segments joined into one controller reference (planned_reference: the base task when no segment
    left search level 0) and its predicted Paths (LegMessages).

    Every sample is sent: a segment may start with a step of the reference (the settle from the measured tip, the
    retract from where the dwell left it), which an interpolation between coarser samples would smooth over."""
    motion = joined_motion(leg.segments)
    reference, task = planned_reference(_joined([s.trajectory for s in leg.segments]), motion, space, robot)
    tip_path, base_path = predicted_paths(motion, robot, -float(motion.t[0]))
    return LegMessages(reference_to_msg(reference, task), tip_path, base_path)


def _joined(trajectories: list) -> PlannedTrajectory:
    """Consecutive task trajectories as one, the instant two share with the LATER one's values: each segment's
    simulation started there with its own first sample (core/mission/record.join_trajectories keeps the earlier
    one's, for the leg files, which are re-executed segment by segment)."""
    first = trajectories[0]

    def cat(name):
        return np.concatenate([getattr(tr, name)[:-1] for tr in trajectories[:-1]]
                              + [getattr(trajectories[-1], name)])
    return PlannedTrajectory(cat("t"), cat("level"), first.components, cat("y"), cat("yd"), cat("ydd"))
