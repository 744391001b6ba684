"""Scenarios: obstacles, the inspection surface, the task's limits and the initial state (YAML files).

The schema is documented in the README ("Scenario files"); every key is checked and a malformed file is
rejected with a ConfigError naming the offending key.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.scene.collision import Obstacle
from aerial_cap_planner.core.config import ConfigError, Section, load_yaml, package_config_dir
from aerial_cap_planner.core.model.robot import RobotModel
from aerial_cap_planner.core.scene.surfaces import CylinderSurface, PlaneSurface, Surface
from aerial_cap_planner.core.control.tasks import COMPONENTS


@dataclass(frozen=True)
class TaskLimits:
    """Bounds on the task trajectory in surface coordinates (Sec. VI-A: x_y^d(t) in X_y)."""
    region_min: np.ndarray     # sampling region of the surface coordinates
    region_max: np.ndarray
    velocity: np.ndarray       # per coordinate: |s_dot| <= v_max, ...
    acceleration: np.ndarray
    jerk: np.ndarray
    snap: np.ndarray
    workspace_min: np.ndarray  # world box the tip must stay inside
    workspace_max: np.ndarray


@dataclass(frozen=True)
class FlexibleComponent:
    """An extra task component the planner may take over from the controller (Sec. IV), with its range."""
    name: str                  # a tasks.COMPONENTS name: base_height, base_yaw
    minimum: float
    maximum: float
    velocity: float
    acceleration: float
    jerk: float
    snap: float


@dataclass(frozen=True)
class Scenario:
    """One planning problem: the robot, the obstacles, the inspection surface, the task limits, start and goal."""

    name: str
    description: str
    source: Path | None
    robot: RobotModel
    obstacles: tuple[Obstacle, ...]
    inspection: Obstacle
    pointing: bool                      # the last link must be normal to the surface
    limits: TaskLimits
    start_tip: np.ndarray               # requested world position of the tip at the start
    base_yaw: float                     # nominal yaw of the vehicle (start and null-space objective)
    goal: np.ndarray | None             # default goal of the tip (world)
    flexible: tuple[FlexibleComponent, ...] = field(default=())

    @property
    def surface(self) -> Surface:
        """The inspection surface itself."""
        return inspection_surface(self.inspection)

    @property
    def tip_radius(self) -> float:
        tips = [s for s in self.robot.collision_shapes if s.tool_tip]
        return tips[0].dims[0] if tips and tips[0].kind == "sphere" else 0.0

    @property
    def tip_surface(self) -> Surface:
        """Where the tip-sphere centre (the end-effector frame) lies while in contact."""
        return self.surface.offset_by(self.tip_radius)

    def obstacle(self, name: str) -> Obstacle:
        for obstacle in self.obstacles:
            if obstacle.name == name:
                return obstacle
        raise KeyError(name)


def inspection_surface(obstacle: Obstacle) -> Surface:
    if obstacle.kind == "plane":
        n = np.asarray(obstacle.normal, dtype=float)
        return PlaneSurface(normal=n / np.linalg.norm(n), offset=obstacle.offset / np.linalg.norm(n))
    if obstacle.kind == "cylinder":
        return CylinderSurface(center=obstacle.placement.translation.copy(),
                               axis=obstacle.placement.rotation[:, 2].copy(), radius=obstacle.size[0])
    raise ConfigError(f"obstacles.{obstacle.name}", "an inspection surface must be a plane or a cylinder")


def scenario_path(name: str) -> Path:
    path = package_config_dir() / "scenarios" / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (package_config_dir() / "scenarios").glob("*.yaml"))
        raise ConfigError("scenario", f"unknown scenario {name!r}; shipped: {', '.join(known)}")
    return path


def load_scenario(name: str | None = None, path: str | os.PathLike | None = None) -> Scenario:
    """Load a shipped scenario by name or any scenario file by path."""
    if (name is None) == (path is None):
        raise ValueError("give exactly one of a scenario name or a scenario file")
    path = scenario_path(name) if path is None else Path(path)
    return parse_scenario(load_yaml(path), path)


def parse_scenario(data: dict, path: Path | None = None) -> Scenario:
    root = Section(data, "")
    base = path.parent if path is not None else package_config_dir() / "scenarios"
    robot_file = root.string("robot", "")
    robot = RobotModel.from_yaml((base / robot_file).resolve() if robot_file else None)

    obstacles = tuple(_obstacle(s) for s in root.sections("obstacles"))
    names = [o.name for o in obstacles]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate is not None:
        raise ConfigError("obstacles", f"duplicate obstacle name {duplicate!r}")
    inspections = [o for o in obstacles if o.inspection]
    if len(inspections) != 1:
        raise ConfigError("obstacles", f"exactly one obstacle must have `inspection: true`, found {len(inspections)}")
    inspection_surface(inspections[0])

    task = root.section("task")
    region = task.section("region")
    workspace = task.section("workspace")
    limits_section = task.section("limits")
    limits = TaskLimits(
        region_min=region.vector("min", 2), region_max=region.vector("max", 2),
        velocity=_positive(limits_section, "velocity"), acceleration=_positive(limits_section, "acceleration"),
        jerk=_positive(limits_section, "jerk"), snap=_positive(limits_section, "snap"),
        workspace_min=workspace.vector("min", 3), workspace_max=workspace.vector("max", 3),
    )
    for section in (region, workspace, limits_section):
        section.close()
    if np.any(limits.region_min >= limits.region_max):
        raise ConfigError("task.region", "min must be below max in both coordinates")
    if np.any(limits.workspace_min >= limits.workspace_max):
        raise ConfigError("task.workspace", "min must be below max on every axis")
    flexible = tuple(_flexible(s) for s in task.sections("flexible", []))
    pointing = task.boolean("pointing", False)
    task.close()

    start = root.section("initial_state")
    start_tip = start.vector("tip", 3)
    base_yaw = start.number("base_yaw", 0.0)
    start.close()
    goal = root.vector("goal", 3, None) if root.has("goal") else None
    scenario = Scenario(
        name=root.string("name"), description=root.string("description", ""), source=path, robot=robot,
        obstacles=obstacles, inspection=inspections[0], pointing=pointing, limits=limits, start_tip=start_tip,
        base_yaw=base_yaw, goal=goal, flexible=flexible,
    )
    root.close()
    return scenario


def _positive(section: Section, key: str) -> np.ndarray:
    values = section.vector(key, 2)
    if np.any(values <= 0):
        raise ConfigError(section.key(key), "every limit must be > 0")
    return values


def _placement(section: Section) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*section.vector("rpy", 3, [0.0, 0.0, 0.0])), section.vector("position", 3))


def _obstacle(section: Section) -> Obstacle:
    name = section.string("name")
    kind = section.string("type", choices=("box", "cylinder", "plane"))
    inspection = section.boolean("inspection", False)
    if kind == "box":
        size = section.vector("size", 3)
        if np.any(size <= 0):
            raise ConfigError(section.key("size"), "box sides must be > 0")
        obstacle = Obstacle(name, kind, _placement(section), size=tuple(size), inspection=inspection)
    elif kind == "cylinder":
        size = (section.number("radius", positive=True), section.number("length", positive=True))
        obstacle = Obstacle(name, kind, _placement(section), size=size, inspection=inspection)
    else:
        normal = section.vector("normal", 3)
        if np.linalg.norm(normal) < 1e-9:
            raise ConfigError(section.key("normal"), "must be a non-zero vector")
        obstacle = Obstacle(name, kind, pin.SE3.Identity(), normal=normal / np.linalg.norm(normal),
                            offset=section.number("offset", 0.0) / np.linalg.norm(normal), inspection=inspection)
    section.close()
    return obstacle


def _flexible(section: Section) -> FlexibleComponent:
    name = section.string("component", choices=tuple(n for n in COMPONENTS if n.startswith("base_")))
    component = FlexibleComponent(
        name=name, minimum=section.number("min"), maximum=section.number("max"),
        velocity=section.number("velocity", positive=True), acceleration=section.number("acceleration", positive=True),
        jerk=section.number("jerk", positive=True), snap=section.number("snap", positive=True),
    )
    section.close()
    if component.minimum >= component.maximum:
        raise ConfigError(section.key("min"), "must be below max")
    return component
