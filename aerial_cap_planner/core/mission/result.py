"""The mission's result: per target the outcome, the legs with their segments, the statistics."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.simulation.simulator import ClosedLoopState


@dataclass
class TargetOutcome:
    """What became of one target: reached or not and why, the contact and dwell figures."""
    name: str
    surface: str
    index: int                           # position in the file
    order: int                           # position in the visiting order
    reached: bool = False
    reason: str | None = None
    arrive: str = ""                     # slide | lift (as planned: between surfaces always lift)
    planning_time_s: float = 0.0         # planning this target's leg (planner, settle, dwell, lift pieces)
    leg_duration_s: float = 0.0          # of the motion from the previous target's dwell end to this dwell's end
    time_in_contact_s: float = 0.0       # of this leg, the tip on a surface (slide, settle, dwell)
    dwell_s: float = 0.0
    dwell_max_tip_error_m: float | None = None   # largest tip distance to the target during the dwell
    dwell_start_s: float | None = None   # mission time the dwell starts
    dwell_max_base_displacement_m: float | None = None   # the vehicle's largest distance from where the dwell began
    dwell_max_joint_change_rad: float | None = None      # the arm joints' largest change over the dwell
    min_clearance_m: float | None = None  # smallest robot-obstacle distance of this leg (the margin's pairs)
    min_clearance_pair: str | None = None
    flight: str | None = None            # a lift's flight: line, rrt or routes (legs.FlightRecord)
    flight_planning_time_s: float | None = None   # from the retract's end until a valid flight and approach
    flight_duration_s: float | None = None        # of the flight's motion (retract and approach excluded)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class Leg:
    """The motion to one target (or to the return point): its segments, from the end state of the previous."""
    target: str
    start: ClosedLoopState
    segments: list = field(default_factory=list)

    @property
    def duration(self) -> float:
        return sum(s.duration for s in self.segments)


@dataclass
class MissionResult:
    """Order, legs and outcomes of a mission, and when the first leg could start."""
    order: list                          # target names in the visiting order
    outcomes: list                       # TargetOutcome, in the visiting order
    legs: list                           # Leg, in the visiting order (only the planned ones)
    start: ClosedLoopState
    first_leg_ready_s: float | None = None   # planning time until the first leg was ready to execute
    planning_time_s: float = 0.0         # the whole mission
    warm_up_s: float = 0.0               # kernels and lead grids, outside the planning time
    ordering: dict | None = None         # optimize: estimated and planned costs (core/mission/order.py)
    stopped: str | None = None           # on_failure: stop: why the mission stopped early

    @property
    def segments(self) -> list:
        return [s for leg in self.legs for s in leg.segments]

    @property
    def duration(self) -> float:
        return sum(leg.duration for leg in self.legs)

    @property
    def complete(self) -> bool:
        return all(o.reached for o in self.outcomes) and self.stopped is None

    def statistics(self) -> dict:
        errors = [o.dwell_max_tip_error_m for o in self.outcomes if o.dwell_max_tip_error_m is not None]
        clearances = [o.min_clearance_m for o in self.outcomes if o.min_clearance_m is not None]
        phases: dict = {}
        for s in self.segments:
            phases[s.phase] = phases.get(s.phase, 0.0) + s.duration
        return {
            "targets": len(self.outcomes), "reached": sum(o.reached for o in self.outcomes),
            "complete": self.complete, "stopped": self.stopped,
            "planning_time_s": self.planning_time_s, "first_leg_ready_s": self.first_leg_ready_s,
            "warm_up_s": self.warm_up_s,
            "mission_duration_s": self.duration, "time_by_phase_s": phases,
            "dwell_max_tip_error_m": max(errors) if errors else None,
            "dwell_max_base_displacement_m": max((o.dwell_max_base_displacement_m for o in self.outcomes
                                                  if o.dwell_max_base_displacement_m is not None), default=None),
            "legs": len(self.legs), "segments": len(self.segments),
            "min_clearance_m": min(clearances) if clearances else None,
        }


def max_dwell_error(motion, target_tip: np.ndarray) -> float:
    return float(np.linalg.norm(motion.tip - target_tip, axis=1).max())
