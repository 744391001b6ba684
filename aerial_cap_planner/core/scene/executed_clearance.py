"""Collisions and clearance of an executed motion in a scene that changes while it is executed.

The planner checks its predicted motion (the safety margin of Sec. VI's collision check, every sample of the
closed-loop prediction); an execution that was stopped and replanned after a scene change also holds a motion
nobody predicted (the controller braking to a hold). This checks what was executed: the robot's configurations
q(t) as measured, each against the scene in force at its instant (`ScenePhase`: a scene and the instant it took
effect), with the same collision checker and margin as the planner.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.core.model.robot import RobotModel
from aerial_cap_planner.core.scene.collision import CollisionChecker, Obstacle


@dataclass(frozen=True)
class ScenePhase:
    """A scene (its obstacles) in force from the instant `since` [s] on, until the next phase's."""
    since: float
    obstacles: tuple[Obstacle, ...]


@dataclass
class MotionClearance:
    """The executed motion against the scenes, per sample: a contact (margin 0), a margin check, the clearance."""
    margin_m: float
    t: np.ndarray                    # s, the samples' instants
    touching: np.ndarray             # bool: a robot shape touches an obstacle (or itself)
    violating: np.ndarray            # bool: closer than the margin to an obstacle (touching included)
    clearance: np.ndarray            # m: smallest distance over the pairs the margin applies to (CollisionChecker)
    pairs: list[str]                 # "<shape>-<obstacle>" of each sample's smallest distance (or first contact)

    def within(self, since: float = -math.inf, until: float = math.inf) -> dict:
        """Counts and the smallest clearance over the samples with since <= t < until."""
        inside = (self.t >= since) & (self.t < until)
        if not inside.any():
            return {"samples": 0, "collisions": 0, "margin_violations": 0, "min_clearance_m": math.nan,
                    "min_clearance_pair": "", "min_clearance_t": math.nan, "first_collision": ""}
        index = np.flatnonzero(inside)
        k = int(index[np.argmin(self.clearance[index])])
        hits = index[self.touching[index]]
        return {"samples": int(index.size), "collisions": int(hits.size),
                "margin_violations": int(self.violating[index].sum()),
                "min_clearance_m": float(self.clearance[k]), "min_clearance_pair": self.pairs[k],
                "min_clearance_t": float(self.t[k]),
                "first_collision": f"{self.pairs[hits[0]]} at t={self.t[hits[0]]:.3f}" if hits.size else ""}


def motion_clearance(robot: RobotModel, phases: list[ScenePhase], t: np.ndarray, q: np.ndarray,
                     margin: float) -> MotionClearance:
    """Check every configuration q[k] (n x nq, the plant's) at instant t[k] against the phase in force then (the
    last whose `since` <= t[k]; phases sorted by `since`, the first from before t[0]). Raises ValueError when a
    sample precedes every phase."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.shape[0] != q.shape[0]:
        raise ValueError(f"{t.shape[0]} instants for {q.shape[0]} configurations")
    starts = np.array([p.since for p in phases], dtype=float)
    if np.any(np.diff(starts) < 0):
        raise ValueError("scene phases must be sorted by their instant")
    which = np.searchsorted(starts, t, side="right") - 1
    if t.size and which.min() < 0:
        raise ValueError(f"the sample at t = {t[np.argmin(which)]:.3f} s precedes every scene phase")
    checkers: dict[int, CollisionChecker] = {}
    n = t.shape[0]
    touching, violating, clearance = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool), np.zeros(n)
    pairs = []
    for k in range(n):
        phase = int(which[k])
        if phase not in checkers:
            checkers[phase] = CollisionChecker(robot, phases[phase].obstacles, clearance=margin)
        checker = checkers[phase]
        contact = checker.first_collision(q[k])
        touching[k] = contact is not None
        violating[k] = touching[k] or checker.check(q[k]) is not None
        clearance[k], pair = checker.clearance_at(q[k])
        pairs.append("-".join(contact if contact is not None else pair))
    return MotionClearance(float(margin), t, touching, violating, clearance, pairs)
