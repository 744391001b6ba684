"""Robustness: every method's plan executed on a plant whose model is wrong and which is pushed by a constant
wrench (the controller keeps the nominal model).

Perturbations (`perturbation(seed)`, reproducible): every body's mass x (1 +- 10 %), the vehicle's rotational
inertia x (1 +- 20 %) (signs drawn at random: the corners of the ranges, not their inside), the vehicle's
CoM moved by 1 cm in a random direction (ModelError); a constant world-frame wrench on the vehicle: a
horizontal force of `force` N in a random direction and a torque of `torque` N m about a random axis
(SimulationConfig.disturbance). The defaults, 1 N (7 % of the robot's weight) and 0.05 N m, stand for a
steady wind and an unmodelled cable.

What "execute a plan" means for each method (the plan itself is never re-planned):

* control-aware planner: its task trajectory through the closed loop (`solution.replay`), as planned;
* kinematic baseline: its time-parameterized reference (task reference, or configuration trajectory for the
  joint-space variant) through the same executor as nominally;
* NSB: the reactive loop itself, from the same start (it has no plan: it reacts to the perturbed motion);
* kinodynamic baseline: its open-loop control sequence, when one was found.

Each execution is measured by `baselines.common.execution_metrics` (success, max tip error, min obstacle
clearance via CollisionChecker.clearance on the recorded q, collisions, bound violations).

Batched dynamics (pin.abaInParallel) were considered and not used: every execution here is a closed loop
whose controller needs the state of the previous step, and the perturbed plants differ in their inertial
parameters, while abaInParallel evaluates one model on a batch of states; the only batchable case, many
open-loop replays of one control sequence on the same plant, is not one this study needs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.simulation.simulator import SimulationConfig


@dataclass(frozen=True)
class Perturbation:
    """The model error and disturbance wrench of one perturbed execution, drawn from a seed."""

    model_error: ModelError
    disturbance: tuple[float, ...]
    seed: int

    def as_dict(self) -> dict:
        e = self.model_error
        return {"seed": self.seed, "mass_scale": e.mass_scale, "inertia_scale": e.inertia_scale,
                "com_offset_m": list(e.com_offset), "disturbance": list(self.disturbance)}


def perturbation(seed: int, mass: float = 0.10, inertia: float = 0.20, com: float = 0.01, force: float = 1.0,
                 torque: float = 0.05) -> Perturbation:
    rng = np.random.default_rng(104729 + int(seed))
    mass_scale = 1.0 + mass * float(rng.choice([-1.0, 1.0]))
    inertia_scale = 1.0 + inertia * float(rng.choice([-1.0, 1.0]))
    direction = rng.normal(size=3)
    com_offset = tuple(float(c) for c in com * direction / np.linalg.norm(direction))
    angle = rng.uniform(0.0, 2.0 * np.pi)
    axis = rng.normal(size=3)
    axis = torque * axis / np.linalg.norm(axis)
    wrench = (force * np.cos(angle), force * np.sin(angle), 0.0, *axis)
    return Perturbation(ModelError(mass_scale, inertia_scale, com_offset), tuple(float(w) for w in wrench), int(seed))


NOMINAL = Perturbation(ModelError(), (0.0,) * 6, -1)


def execute_control_aware(scenario: Scenario, plan, p: Perturbation = NOMINAL):
    """(checker, motion): the plan's task trajectory through the (perturbed) closed loop, run to its end."""
    from aerial_cap_planner.core.plan.result import replay
    loop = ClosedLoop.build(scenario, plant_error=p.model_error,
                            config=SimulationConfig(stop_at_violation=False, disturbance=p.disturbance))
    motion = replay(loop, plan.start, plan.trajectory, SearchSpace.of(scenario))
    return loop.checker, motion


def execute(method: str, scenario: Scenario, plan, p: Perturbation = NOMINAL, goal_tip=None, config=None):
    """A method's plan executed under a perturbation, as a baselines.common.MethodResult-like dict of metrics.

    `plan`: control-aware: a solution.Plan; kinematic*: a KinematicPlan; kinodynamic-*: a KinodynamicPlan;
    nsb: ignored (`config` is its NSBConfig)."""
    from aerial_cap_planner.core.baselines import kinematic, kinodynamic, nsb
    from aerial_cap_planner.core.baselines.execution import execution_metrics
    goal_tip = scenario.goal if goal_tip is None else np.asarray(goal_tip, dtype=float)
    if method == "control-aware":
        checker, motion = execute_control_aware(scenario, plan, p)
        tolerance = config.goal_tolerance if config is not None else 0.02
        return motion, execution_metrics(scenario, checker, motion, goal_tip, tolerance, tracked=True)
    if method in kinematic.VARIANTS:
        result = kinematic.run_kinematic(scenario, goal_tip, config or kinematic.KinematicConfig(), p.model_error,
                                         p.disturbance, plan=plan, variant=method)
        return result.motion, result.metrics
    if method == "nsb":
        result = nsb.run_nsb(scenario, goal_tip, config or nsb.NSBConfig(), p.model_error, p.disturbance)
        return result.motion, result.metrics
    if method.startswith("kinodynamic"):
        result = kinodynamic.run_kinodynamic(scenario, goal_tip, config or kinodynamic.KinodynamicConfig(),
                                             plan=plan, plant_error=p.model_error, disturbance=p.disturbance)
        return result.motion, result.metrics
    raise ValueError(f"unknown method {method!r}")
