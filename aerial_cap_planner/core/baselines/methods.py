"""Every method the comparison runs behind one interface: `Method.plan` then `Method.execute`.

The comparison of paper Sec. I and VII and of its technical report (Sec. II, "comparison with only local
control strategy").

A method is the control-aware planner (Sec. IV-VI, with the control-aware shortcut) or one of the baselines it
is compared with: `nsb` (reactive, it has no plan: its execution is the loop itself), the `kinematic` variants
(one geometric plan, time-parameterized per variant) and the `kinodynamic-*` OMPL control planners. `REGISTRY`
maps each method's name to a `MethodSpec`: how to configure it from the compare command's options or from its
own config object, which methods share one planning job, and how long a job is expected to take (the pool
schedules the longest first). `aerial-cap compare` and `robustness.execute` look methods up here.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from aerial_cap_planner.core.baselines.robustness import Perturbation
from aerial_cap_planner.core.scene.scenario import Scenario
from aerial_cap_planner.core.simulation.simulator import SimulationResult


@dataclass
class MethodPlan:
    """What `Method.plan` found: whether it planned, how long planning took, the planned motion's duration, why
    it failed, method-specific figures, and the method's own plan object for `Method.execute`."""
    planned: bool
    planning_time_s: float
    trajectory_time_s: float | None = None
    failure_reason: str | None = None
    info: dict = field(default_factory=dict)
    plan: Any = None      # Plan (control-aware), KinematicPlan, KinodynamicPlan; None for NSB


Execution = tuple[SimulationResult, dict]
"""A method's motion and its `execution.execution_metrics`."""


class Method(Protocol):
    """One planning method: plan once, then execute the plan on a (perturbed) plant as many times as asked."""

    name: str

    def plan(self, scenario: Scenario, goal_tip: np.ndarray, shared: dict) -> MethodPlan:
        """Plan from the scenario's start to goal_tip; `shared` is scratch common to the methods of one job."""

    def execute(self, scenario: Scenario, plan: Any, perturbation: Perturbation,
                goal_tip: np.ndarray | None = None) -> Execution:
        """Execute the method's own plan object (MethodPlan.plan) on the plant perturbed by `perturbation`."""

    def execution_info(self, plan: MethodPlan, nominal: Execution | None, perturbed: Execution | None) -> dict:
        """Figures about the executions worth keeping with the plan's info."""


def _goal(scenario: Scenario, goal_tip) -> np.ndarray:
    return scenario.goal if goal_tip is None else np.asarray(goal_tip, dtype=float)


@dataclass
class ControlAwareMethod:
    """The control-aware planner (Algorithm 1) followed by `shortcut_attempts` control-aware shortcuts; its
    task trajectory is executed through the (perturbed) closed loop as planned (`plan.result.replay`)."""
    config: Any                          # PlannerConfig
    shortcut_attempts: int = 0
    name: str = "control-aware"

    def plan(self, scenario: Scenario, goal_tip: np.ndarray, shared: dict) -> MethodPlan:
        from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
        from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
        from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
        loop = ClosedLoop.build(scenario)
        planner = ControlAwarePlanner(loop, self.config)
        plan = planner.solve(loop.start_state(), goal_tip)
        info = {"iterations": plan.stats.iterations, "search_time_s": plan.stats.planning_time_s}
        planning_time = plan.stats.planning_time_s
        if plan.success and self.shortcut_attempts > 0:
            began = time.perf_counter()
            plan = shortcut(planner, plan, ShortcutConfig(attempts=self.shortcut_attempts, seed=self.config.seed))
            planning_time += time.perf_counter() - began
        return MethodPlan(plan.success, planning_time, plan.stats.trajectory_time_s if plan.success else None,
                          plan.failure_reason, info, plan)

    def execute(self, scenario: Scenario, plan: Any, perturbation: Perturbation,
                goal_tip: np.ndarray | None = None) -> Execution:
        from aerial_cap_planner.core.baselines.execution import execution_metrics
        from aerial_cap_planner.core.plan.result import replay
        from aerial_cap_planner.core.planning.search_space import SearchSpace
        from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
        from aerial_cap_planner.core.simulation.simulator import SimulationConfig
        loop = ClosedLoop.build(scenario, plant_error=perturbation.model_error,
                                config=SimulationConfig(stop_at_violation=False,
                                                        disturbance=perturbation.disturbance))
        motion = replay(loop, plan.start, plan.trajectory, SearchSpace.of(scenario))
        return motion, execution_metrics(scenario, loop.checker, motion, _goal(scenario, goal_tip),
                                         self.config.goal_tolerance, tracked=True)

    def execution_info(self, plan: MethodPlan, nominal: Execution | None, perturbed: Execution | None) -> dict:
        return {}


@dataclass
class KinematicMethod:
    """One variant of the kinematic baseline (kinematic.VARIANTS). The variants of one job share one geometric
    plan (planned once, in `shared`), each with its own time parameterization and executor."""
    config: Any                          # KinematicConfig
    name: str = "kinematic"

    def plan(self, scenario: Scenario, goal_tip: np.ndarray, shared: dict) -> MethodPlan:
        from aerial_cap_planner.core.baselines.kinematic import VARIANTS, plan_kinematic
        key = ("kinematic", scenario.name)
        if key not in shared:
            variants = tuple(m for m in shared.get("methods", (self.name,)) if m in VARIANTS)
            shared[key] = plan_kinematic(scenario, goal_tip, self.config, variants)
        plan = shared[key]
        info = {k: v for k, v in plan.info.items() if k != "config"}
        if not plan.planned:
            return MethodPlan(False, plan.planning_time_s, None, plan.info.get("reason"), info, plan)
        reference = plan.references[self.name]
        return MethodPlan(True, plan.planning_time_s + reference.parameterization_time_s,
                          reference.trajectory_time_s, None, info, plan)

    def execute(self, scenario: Scenario, plan: Any, perturbation: Perturbation,
                goal_tip: np.ndarray | None = None) -> Execution:
        from aerial_cap_planner.core.baselines.kinematic import run_kinematic
        result = run_kinematic(scenario, _goal(scenario, goal_tip), self.config, perturbation.model_error,
                               perturbation.disturbance, plan=plan, variant=self.name)
        return result.motion, result.metrics

    def execution_info(self, plan: MethodPlan, nominal: Execution | None, perturbed: Execution | None) -> dict:
        from aerial_cap_planner.core.baselines.kinematic import vehicle_deviation
        if not plan.planned:
            return {}
        reference = plan.plan.references[self.name]
        return {"max_vehicle_deviation_m": vehicle_deviation(nominal[0], reference) if nominal else None,
                "max_vehicle_deviation_perturbed_m": vehicle_deviation(perturbed[0], reference)
                if perturbed else None}


@dataclass
class NSBMethod:
    """Null-space-based behavioural control: no plan, the reactive loop runs from the start on every plant."""
    config: Any                          # NSBConfig
    name: str = "nsb"

    def plan(self, scenario: Scenario, goal_tip: np.ndarray, shared: dict) -> MethodPlan:
        return MethodPlan(True, 0.0, None, None, {"deterministic": True})

    def execute(self, scenario: Scenario, plan: Any, perturbation: Perturbation,
                goal_tip: np.ndarray | None = None) -> Execution:
        """The reactive run; a successful one also reports how long it took to reach the goal."""
        from aerial_cap_planner.core.baselines.nsb import run_nsb
        result = run_nsb(scenario, _goal(scenario, goal_tip), self.config, perturbation.model_error,
                         perturbation.disturbance)
        metrics = dict(result.metrics)
        if metrics["success"]:
            t = result.motion.t
            metrics["time_to_goal_s"] = round(float(t[-1] - t[0]), 4) if t.shape[0] else None
        return result.motion, metrics

    def execution_info(self, plan: MethodPlan, nominal: Execution | None, perturbed: Execution | None) -> dict:
        return {}


@dataclass
class KinodynamicMethod:
    """An OMPL control planner in the full state space (KinodynamicConfig.planner); its control sequence is
    executed open loop."""
    config: Any                          # KinodynamicConfig

    @property
    def name(self) -> str:
        return f"kinodynamic-{self.config.planner}"

    def plan(self, scenario: Scenario, goal_tip: np.ndarray, shared: dict) -> MethodPlan:
        from aerial_cap_planner.core.baselines.kinodynamic import plan_kinodynamic
        plan = plan_kinodynamic(scenario, goal_tip, self.config)
        info = {k: v for k, v in plan.info.items() if k != "config"}
        if plan.planned:
            return MethodPlan(True, plan.planning_time_s, float(np.sum(plan.durations)), None, info, plan)
        closest = info.get("closest_goal_distance_m")
        reason = (f"no exact solution within {self.config.time_limit:g} s"
                  + (f", closest tip approach {closest:.2f} m" if closest is not None else ""))
        return MethodPlan(False, plan.planning_time_s, None, reason, info, plan)

    def execute(self, scenario: Scenario, plan: Any, perturbation: Perturbation,
                goal_tip: np.ndarray | None = None) -> Execution:
        from aerial_cap_planner.core.baselines.kinodynamic import run_kinodynamic
        result = run_kinodynamic(scenario, _goal(scenario, goal_tip), self.config, plan=plan,
                                 plant_error=perturbation.model_error, disturbance=perturbation.disturbance)
        return result.motion, result.metrics

    def execution_info(self, plan: MethodPlan, nominal: Execution | None, perturbed: Execution | None) -> dict:
        return {}


# ---------------------------------------------------------------------------------------------------- registry
@dataclass(frozen=True)
class MethodSpec:
    """How a method is configured and scheduled.

    `configure(options, seed)` builds it from the compare command's options (budgets, margins); `from_config`
    from its own config object (None: the defaults). The methods of one `family` are planned in one job (the
    kinematic variants share their geometric plan); families run in `job_order` within a scenario; `runs` names
    the option giving its number of seeds; `cost(scenario, options, n_methods)` is the expected seconds of a
    job; a `deterministic` method gives the same nominal execution for every seed (NSB), so its nominal run is
    done once."""
    configure: Callable[[dict, int], Method]
    from_config: Callable[[Any], Method]
    family: str
    job_order: int
    runs: str
    cost: Callable[[str, dict, int], float]
    deterministic: bool = False


def _control_aware(options: dict, seed: int) -> Method:
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    return ControlAwareMethod(PlannerConfig(time_limit=options["planner_time_limit"],
                                            max_iterations=options["planner_max_iterations"], seed=seed,
                                            record_tree=False), options["shortcut"])


def _control_aware_cost(scenario: str) -> float:
    return 15.0 if scenario == "cluttered" else 5.0


def _control_aware_from(config) -> Method:
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    return ControlAwareMethod(config or PlannerConfig())


def _kinematic(variant: str) -> tuple[Callable[[dict, int], Method], Callable[[Any], Method]]:
    def configure(options: dict, seed: int) -> Method:
        from aerial_cap_planner.core.baselines.kinematic import KinematicConfig
        return KinematicMethod(KinematicConfig(time_limit=options["kinematic_budget"], seed=seed,
                                               clearance_margin=options["kinematic_margin"]), variant)

    def from_config(config) -> Method:
        from aerial_cap_planner.core.baselines.kinematic import KinematicConfig
        return KinematicMethod(config or KinematicConfig(), variant)
    return configure, from_config


def _nsb(options: dict, seed: int) -> Method:
    from aerial_cap_planner.core.baselines.nsb import NSBConfig
    return NSBMethod(NSBConfig(duration=options["nsb_duration"]))


def _nsb_from(config) -> Method:
    from aerial_cap_planner.core.baselines.nsb import NSBConfig
    return NSBMethod(config or NSBConfig())


def _kinodynamic(planner: str) -> tuple[Callable[[dict, int], Method], Callable[[Any], Method]]:
    def configure(options: dict, seed: int) -> Method:
        from aerial_cap_planner.core.baselines.kinodynamic import KinodynamicConfig
        return KinodynamicMethod(KinodynamicConfig(planner=planner, time_limit=options["kinodynamic_budget"],
                                                   seed=seed))

    def from_config(config) -> Method:
        from aerial_cap_planner.core.baselines.kinodynamic import KinodynamicConfig
        return KinodynamicMethod(config or KinodynamicConfig(planner=planner))
    return configure, from_config


def _kinematic_spec(variant: str) -> MethodSpec:
    return MethodSpec(*_kinematic(variant), family="kinematic", job_order=2, runs="runs",
                      cost=lambda scenario, options, n: 4.0 + 2 * n)


def _kinodynamic_spec(planner: str) -> MethodSpec:
    return MethodSpec(*_kinodynamic(planner), family=f"kinodynamic-{planner}", job_order=0,
                      runs="kinodynamic_runs", cost=lambda scenario, options, n: options["kinodynamic_budget"] + 5)


REGISTRY: dict[str, MethodSpec] = {
    "control-aware": MethodSpec(_control_aware, _control_aware_from, family="control-aware", job_order=1,
                                runs="runs", cost=lambda scenario, options, n: _control_aware_cost(scenario)),
    "nsb": MethodSpec(_nsb, _nsb_from, family="nsb", job_order=3, runs="runs",
                      cost=lambda scenario, options, n: 6.0, deterministic=True),
    "kinematic": _kinematic_spec("kinematic"),
    "kinematic-joint": _kinematic_spec("kinematic-joint"),
    "kinematic+vehicle": _kinematic_spec("kinematic+vehicle"),
    "kinodynamic-RRT": _kinodynamic_spec("RRT"),
    "kinodynamic-KPIECE1": _kinodynamic_spec("KPIECE1"),
    "kinodynamic-EST": _kinodynamic_spec("EST"),
}


def spec(name: str) -> MethodSpec:
    """The registry entry of a method, with a clear error for an unknown name."""
    if name not in REGISTRY:
        raise ValueError(f"unknown method {name!r}; known: {', '.join(REGISTRY)}")
    return REGISTRY[name]
