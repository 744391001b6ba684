"""Assembly of the closed loop for a scenario: plant, controller, collision checker and simulator.

This is where the robot, the scenario's task space and the (optional) model error meet; planners,
baselines, the CLI and the ROS nodes all build their closed loop here.
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.control.controllers import TaskController, settle
from aerial_cap_planner.core.model.robot import ModelError, RobotModel
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.simulation.simulator import (
    ClosedLoopSimulator,
    ClosedLoopState,
    SimulationConfig,
)
from aerial_cap_planner.core.planning.task_space import TaskSpace
from aerial_cap_planner.core.planning.search_space import EULER_INDEX, euler_zyx


class StartStateError(ValueError):
    """The requested start is not a valid state of the robot in this scenario."""


@dataclass
class ClosedLoop:
    """The closed loop of paper Sec. V for a scenario: the controller on the nominal model, the plant model
    (the true `RobotModel`, off by a model error if asked), the collision checker and the simulator; the
    planner's steering engine (Sec. VI-A), shared by planners, baselines, the CLI and the ROS nodes."""
    scenario: Scenario
    task_space: TaskSpace
    plant_model: RobotModel
    controller: TaskController
    checker: CollisionChecker
    simulator: ClosedLoopSimulator

    @staticmethod
    def build(scenario: Scenario, plant_error: ModelError = ModelError(),
              config: SimulationConfig = SimulationConfig(), extra: tuple[str, ...] = ()) -> "ClosedLoop":
        """The controller uses the nominal model; the plant is off by `plant_error` (exact by default)."""
        nominal = scenario.robot
        plant_model = nominal if plant_error.is_exact() else nominal.with_model_error(plant_error)
        task_space = TaskSpace.of(scenario, tuple(extra))
        controller = TaskController(nominal, task_space.controller_task(), yaw_nominal=scenario.base_yaw)
        checker = CollisionChecker(plant_model, scenario.obstacles, clearance=scenario.clearance)
        return ClosedLoop(scenario, task_space, plant_model, controller, checker,
                          ClosedLoopSimulator(plant_model, controller, checker, config))

    def set_task_space(self, task_space: TaskSpace) -> None:
        """Flexible task: the controller now tracks the extra components the planner searches over."""
        self.task_space = task_space
        self.controller.set_task(task_space.controller_task())

    @contextmanager
    def switching_task_space(self, task_space: TaskSpace) -> Iterator[None]:
        """`task_space` in force now; whatever the body switches to, the loop leaves with this one in force
        again (the loop is shared: the next planning query, replay or node callback expects it)."""
        self.set_task_space(task_space)
        try:
            yield
        finally:
            self.set_task_space(task_space)

    def search_point(self, tip: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
        """Search-space coordinates of a tip position (and the extra components measured on q)."""
        s = self.task_space.coordinates(np.asarray(tip, dtype=float))
        extra = []
        for name in self.task_space.extra:
            if q is None:
                raise ValueError("a configuration is needed to measure the extra task components")
            extra.append(q[2] if name == "base_height" else _euler(q)[EULER_INDEX[name]])
        return np.concatenate([s, extra])

    def rest_state(self, tip: np.ndarray, yaw: float | None = None, guess: np.ndarray | None = None,
                   speed_tolerance: float = 1e-8, extras: np.ndarray | None = None) -> ClosedLoopState:
        """The closed loop at rest with the tip in contact at (the surface projection of) `tip`; `guess` (a
        configuration near the answer) and a looser `speed_tolerance` of the settling make it cheaper. `extras`:
        the values at which the task space's extra components (flexible task, Sec. IV) are held.

        The vehicle's yaw is the one the task gives it there (`Scenario.task_yaw`; `yaw` overrides it): the
        nominal yaw, or the follow yaw of the surface point, which with task.yaw follow is part of the task. With
        task.yaw free the yaw is planned, so the rest holds it in the task too (the null space would turn the
        vehicle back to the nominal yaw)."""
        scenario = self.scenario
        s = self.task_space.coordinates(np.asarray(tip, dtype=float))
        yaw = scenario.task_yaw(s) if yaw is None else yaw
        space = self.task_space
        if extras is not None and len(extras) != len(space.extra):
            raise ValueError(f"rest_state: {len(extras)} extra values for the task space's {list(space.extra)}")
        if scenario.yaw == "free" and "base_yaw" not in space.extra:
            extras = np.concatenate([self.search_point(tip, self._q_at_yaw(yaw))[2:] if extras is None else extras,
                                     [yaw]])
            with self.switching_task_space(space):
                self.set_task_space(space.with_extra("base_yaw"))
                return self._settle_at(tip, yaw, guess, speed_tolerance, extras)
        return self._settle_at(tip, yaw, guess, speed_tolerance, extras)

    def _q_at_yaw(self, yaw: float) -> np.ndarray:
        return self.plant_model.configuration([0, 0, 0], [0, 0, yaw])

    def _settle_at(self, tip, yaw: float, guess, speed_tolerance: float, extras) -> ClosedLoopState:
        x = self.search_point(tip, self._q_at_yaw(yaw))
        if extras is not None:
            x[2:] = extras
        y_hold = self.task_space.hold(np.zeros(1), x).y[0]
        q_zero = self.controller.robot.configuration([0.0, 0.0, 0.0], [0.0, 0.0, yaw])
        offset = self.controller.robot.end_effector(self.controller.robot.create_data(), q_zero).position
        if guess is None:
            guess = q_zero.copy()
            guess[:3] = y_hold[:3] - offset
        try:
            q = settle(self.controller, y_hold, guess, speed_tolerance=speed_tolerance)
        except RuntimeError as exc:
            raise StartStateError(f"no rest configuration with the tip at {np.round(tip, 3).tolist()}: {exc}"
                                  f"{self.unreachable_reason(tip)}") from exc
        return ClosedLoopState.at_rest(q)

    def unreachable_reason(self, tip: np.ndarray) -> str:
        """Which part of the task makes a tip position unreachable at rest (after the settling failed): the vehicle's
        yaw (the arm's plane does not hold the surface normal, see `yaw_hint`), the pointing, or the tip position."""
        hint = self.yaw_hint(tip)
        if hint:
            return hint
        if self.scenario.pointing:
            return ("; the component that makes it unreachable is tip_pointing (the last link normal to the surface) "
                    "or the tip position itself (out of the arm's reach)")
        return "; the component that makes it unreachable is tip_position (out of the arm's reach at rest)"

    def yaw_hint(self, tip: np.ndarray) -> str:
        """With the last link normal to the surface at the nominal yaw: why that yaw cannot serve there (the arm's
        plane off the normal, or the arm facing away from the surface) and the yaw task.yaw follow would give; ""
        when the nominal yaw is the follow yaw there (within a degree) or the normal is vertical."""
        scenario = self.scenario
        if not scenario.pointing or scenario.yaw != "nominal":
            return ""
        n = scenario.tip_surface.normal_at(self.task_space.coordinates(np.asarray(tip, dtype=float)))
        if np.hypot(n[0], n[1]) < 1e-3:
            return ""
        psi = scenario.base_yaw
        follow = float(np.arctan2(-n[1], -n[0]))
        if abs((follow - psi + np.pi) % (2 * np.pi) - np.pi) < np.radians(1.0):
            return ""
        body_x, body_y = np.array([np.cos(psi), np.sin(psi), 0.0]), np.array([-np.sin(psi), np.cos(psi), 0.0])
        off = float(np.degrees(np.arcsin(min(1.0, abs(body_y @ n)))))
        why = (f"the arm's plane is {off:.0f} deg off the surface normal there, so the last link cannot be normal to "
               f"the surface (tip_pointing)" if off > 1.0 else "the arm faces away from the surface there")
        if off <= 1.0 and body_x @ n < 0:
            return ""
        return (f"; the component that makes it unreachable is base_yaw: at the nominal yaw {psi:.3f} rad {why}; "
                f"task.yaw: follow would turn the vehicle to {follow:.3f} rad there")

    def start_state(self) -> ClosedLoopState:
        """The scenario's initial state, validated (collision-free, within joint limits)."""
        state = self.rest_state(self.scenario.start_tip)
        problem = self.state_problem(state.q)
        if problem:
            raise StartStateError(f"scenario {self.scenario.name!r}: the initial state is invalid: {problem}"
                                  f"{self.yaw_hint(self.scenario.start_tip)}")
        return state

    def state_problem(self, q: np.ndarray) -> str | None:
        """Why configuration q is not a valid rest state (limits, collision, clearance, manipulability), or None."""
        return self._joint_limit_problem(q) or self.contact_problem(q) or self._manipulability_problem(q)

    def arm_problem(self, q: np.ndarray) -> str | None:
        """The part of state_problem that moving the whole robot rigidly does not change (joint limits, the arm's
        manipulability: the tip's linear Jacobian is only rotated), or None."""
        return self._joint_limit_problem(q) or self._manipulability_problem(q)

    def contact_problem(self, q: np.ndarray) -> str | None:
        """Collision or clearance violation of configuration q, or None."""
        contact = self.checker.check(q)
        return None if contact is None else str(contact)

    def _joint_limit_problem(self, q: np.ndarray) -> str | None:
        robot = self.plant_model
        arm = robot.arm
        margin = robot.limits.joint_limit_margin
        for name, value, low, high in zip(robot.arm_joint_names, q[7:], arm.lower + margin, arm.upper - margin):
            if not low <= value <= high:
                return f"{name} = {value:.3f} rad outside [{low:.3f}, {high:.3f}]"
        return None

    def _manipulability_problem(self, q: np.ndarray) -> str | None:
        robot = self.plant_model
        w = robot.arm_manipulability(robot.create_data(), q)
        if w < robot.limits.manipulability:
            return f"arm manipulability {w:.4f} below {robot.limits.manipulability}"
        return None


def _euler(q: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of the vehicle (Z-Y-X Euler angles)."""
    return euler_zyx(RobotModel.base_rotation(q), np.zeros(3))[0]
