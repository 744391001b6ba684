"""mission.json and the leg files (docs/file_formats.md "Mission result"), and re-executing a mission from them.

Every planned leg is written in the plan file format (core/plan/file_format.py: `format`, `task_trajectory`,
`robot_trajectory`, `scenario`, ...) so that whatever reads a plan.json reads a leg; its `mission_leg` entry adds
the segments (phase, the surface whose closed loop executes it, its own task trajectory every 10 ms). A leg may
switch loops (retract on the surface it leaves, flight on the free-flight loop, approach on the surface it arrives
at), so re-execution runs segment after segment on its surface's loop, each from the re-executed end state of the
previous one, the first from the mission's start (the rest state the mission file gives): the joined motion is
compared with the predicted one the files hold.
"""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from aerial_cap_planner.core.mission.file import Mission, MissionPoint
from aerial_cap_planner.core.mission.legs import Legs, joined_motion
from aerial_cap_planner.core.mission.result import Leg, MissionResult
from aerial_cap_planner.core.plan.file_format import (
    FORMAT,
    PERIOD,
    _list,
    scenario_to_dict,
    trajectory_from_dict,
    trajectory_to_dict,
)
from aerial_cap_planner.core.plan.result import PlannedTrajectory, PlanStats, concatenate_motions, path_length, replay
from aerial_cap_planner.core.plan.verification import max_deviation, upsample
from aerial_cap_planner.core.planning.planner import PlannerConfig
from aerial_cap_planner.core.planning.task_space import scenario_base_dim

MISSION_FORMAT = "aerial_cap_planner/mission/1"
LEG_DIR = "legs"


def join_trajectories(trajectories: list) -> PlannedTrajectory:
    """Consecutive task trajectories (each starting at the previous one's last instant) as one; the shared sample
    keeps the earlier one's values."""
    first = trajectories[0]
    if any(tr.components != first.components for tr in trajectories):
        raise ValueError("the segments' task trajectories have different components")

    def cat(name):
        return np.concatenate([getattr(tr, name) if k == 0 else getattr(tr, name)[1:]
                               for k, tr in enumerate(trajectories)])
    return PlannedTrajectory(cat("t"), cat("level"), first.components, cat("y"), cat("yd"), cat("ydd"))


def leg_file_name(order: int, target: str) -> str:
    return f"{LEG_DIR}/{order + 1:02d}_{target}.json"


def leg_to_dict(leg: Leg, outcome, mission: Mission, config: PlannerConfig, goal: np.ndarray) -> dict:
    """One leg in the plan file format, with `mission_leg` (module docstring)."""
    motion = joined_motion(leg.segments)
    trajectory = join_trajectories([s.trajectory for s in leg.segments])
    stats = PlanStats(planning_time_s=outcome.planning_time_s, trajectory_time_s=leg.duration,
                      path_length_m=path_length(motion.tip), clearance_m=mission.scenario.clearance)
    return {
        "format": FORMAT, "success": True, "failure_reason": None, "goal": _list(goal),
        "stats": stats.as_dict(), "planner": asdict(config),
        "scenario": scenario_to_dict(mission.scenario.on_surface(outcome.surface)),
        "task_trajectory": trajectory_to_dict(trajectory.every(PERIOD)),
        "robot_trajectory": {"t": motion.t.tolist(), "q": motion.q.tolist(), "v": motion.v.tolist(),
                             "u": motion.u.tolist(), "tip": motion.tip.tolist()},
        "mission_leg": {
            "target": leg.target, "order": outcome.order, "arrive": outcome.arrive,
            "segments": [{"phase": s.phase, "surface": s.surface, "t_start_s": float(s.motion.t[0]),
                          "t_end_s": float(s.motion.t[-1]),
                          "task_trajectory": trajectory_to_dict(s.trajectory.every(PERIOD))}
                         for s in leg.segments],
        },
    }


def _point(p: MissionPoint) -> dict:
    return {"surface": p.surface, "coordinates": p.coordinates.tolist(), "tip": p.tip.tolist()}


def mission_to_dict(result: MissionResult, mission: Mission, config: PlannerConfig) -> dict:
    """mission.json: the order, per target the outcome, the legs (their files and segments), the statistics."""
    legs, files = [], {}
    for leg in result.legs:
        outcome = next(o for o in result.outcomes if o.name == leg.target)
        files[leg.target] = leg_file_name(outcome.order, leg.target)
        legs.append({"target": leg.target, "file": files[leg.target], "start_s": float(leg.segments[0].motion.t[0]),
                     "end_s": float(leg.segments[-1].motion.t[-1]),
                     "segments": [{"phase": s.phase, "surface": s.surface, "t_start_s": float(s.motion.t[0]),
                                   "t_end_s": float(s.motion.t[-1])} for s in leg.segments]})
    return {
        "format": MISSION_FORMAT,
        "mission_file": str(mission.source) if mission.source else None,
        "scenario": mission.scenario.name,
        "order_mode": mission.order, "on_failure": mission.on_failure,
        "order": list(result.order), "ordering": result.ordering,
        "start": _point(mission.start),
        "return_to": _point(mission.return_to) if mission.return_to is not None else None,
        "targets": [{"name": t.name, "dwell_s": t.dwell, "arrive": t.arrive, **_point(t.point)}
                    for t in mission.targets],
        "outcomes": [o.as_dict() for o in result.outcomes],
        "legs": legs,
        "statistics": result.statistics(),
        "planner": asdict(config),
    }


def write_mission(out: Path, result: MissionResult, mission: Mission, config: PlannerConfig) -> Path:
    """DIR/mission.json and DIR/legs/NN_<target>.json; returns the path of mission.json."""
    out = Path(out)
    (out / LEG_DIR).mkdir(parents=True, exist_ok=True)
    for leg in result.legs:
        outcome = next(o for o in result.outcomes if o.name == leg.target)
        goal = (mission.return_to.tip if mission.return_to is not None and leg.target not in
                {t.name for t in mission.targets} else mission.target(leg.target).point.tip)
        data = leg_to_dict(leg, outcome, mission, config, goal)
        (out / leg_file_name(outcome.order, leg.target)).write_text(json.dumps(data, allow_nan=False))
    path = out / "mission.json"
    path.write_text(json.dumps(mission_to_dict(result, mission, config), allow_nan=False, indent=1))
    return path


def read_legs(mission_json: Path) -> list:
    """The leg files mission.json names, in the visiting order (each a plan-format dict)."""
    mission_json = Path(mission_json)
    data = json.loads(mission_json.read_text())
    if data.get("format") != MISSION_FORMAT:
        raise ValueError(f"{mission_json}: not a mission result (expected format {MISSION_FORMAT!r})")
    return [json.loads((mission_json.parent / leg["file"]).read_text()) for leg in data["legs"]]


def reexecute(mission: Mission, leg_files: list, legs: Legs | None = None) -> dict:
    """Execute the legs again from their files (module docstring): the largest tip deviation from the predicted
    motion at the instants both recorded, and whether the re-executed motion is valid."""
    legs = legs or Legs(mission.scenario)
    state = legs.rest_state(mission.start.surface, mission.start.tip)
    motions, predicted_t, predicted_tip = [], [], []
    for data in leg_files:
        for segment in data["mission_leg"]["segments"]:
            sl = legs.surface(segment["surface"])
            coarse = trajectory_from_dict(segment["task_trajectory"])
            fine = upsample(coarse, scenario_base_dim(sl.scenario), sl.loop.simulator.config.dt)
            motion = replay(sl.loop, state, fine, sl.space)
            motions.append(motion)
            state = motion.final
        predicted_t.append(np.asarray(data["robot_trajectory"]["t"]))
        predicted_tip.append(np.asarray(data["robot_trajectory"]["tip"]))
    motion = concatenate_motions(motions)
    return {
        "valid": motion.valid, "violation": str(motion.violation) if motion.violation else None,
        "max_tip_deviation_m": max_deviation(motion.t, motion.tip, np.concatenate(predicted_t),
                                             np.concatenate(predicted_tip)),
        "duration_s": float(motion.t[-1] - motion.t[0]), "motion": motion,
    }
