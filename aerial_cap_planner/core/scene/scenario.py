"""Scenarios: obstacles, the inspection surface, the task's limits and the initial state (YAML files).

The schema is documented in the README ("Scenario files"); every key is checked and a malformed file is
rejected with a ConfigError naming the offending key.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.scene.collision import OBSTACLE_KINDS, Obstacle, TriangleMesh
from aerial_cap_planner.core.config import ConfigError, Section, load_yaml, package_config_dir
from aerial_cap_planner.core.model.robot import RobotModel
from aerial_cap_planner.core.scene.surfaces import (
    CornerSurface,
    CylinderSurface,
    PlaneSurface,
    Surface,
    follow_yaw,
    horizontal_normal,
)
from aerial_cap_planner.core.control.tasks import COMPONENTS


DEFAULT_CLEARANCE = 0.05   # m: task.clearance when the scenario does not give it
YAW_MODES = ("nominal", "follow", "free")
# task.yaw follow: the horizontal part of the normal must be at least this long over the task region (the follow
# yaw is undefined where the normal is vertical and turns fast near it)
FOLLOW_MIN_HORIZONTAL = 0.25
# task.flexible base_pitch / base_roll: the vehicle's tilt (Z-Y-X Euler angles), within this bound [rad]
TILT_COMPONENTS = ("base_pitch", "base_roll")
TILT_LIMIT = 1.2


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
    name: str                  # a tasks.COMPONENTS name: base_height, base_yaw, base_pitch, base_roll
    minimum: float
    maximum: float
    velocity: float
    acceleration: float
    jerk: float
    snap: float


@dataclass(frozen=True)
class NamedSurface:
    """One inspection surface of a scene with several (every obstacle with `inspection: true`), named by its
    obstacle: the obstacle (its inspection flag set) and the region of its surface coordinates the task may use."""
    name: str
    obstacle: Obstacle
    region_min: np.ndarray
    region_max: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """One inspection problem (paper Sec. VII): the robot, the obstacles with the inspection surface the tip
    stays on, whether the last link must point at it, the task limits, the start, the default goal and the
    flexible components."""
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
    clearance: float = DEFAULT_CLEARANCE   # safety margin [m] every robot shape keeps from every obstacle
    yaw: str = "nominal"                # task.yaw: nominal, follow or free (YAW_MODES)
    corner: Obstacle | None = None      # an inside corner: the second inspected plane (`inspection` the first)
    corner_length: float = 0.0          # ... and the arc length of its rounded part [m]
    # Every inspection surface of the scene, the default (`inspection`, task.region) first; one entry for a scene
    # with one surface (or an inside corner, under its first plane's name). `obstacles` flags only the default.
    surfaces: tuple[NamedSurface, ...] = ()

    @property
    def surface_names(self) -> tuple[str, ...]:
        """Names of the inspection surfaces, the default first."""
        return tuple(s.name for s in self.surfaces) or (self.inspection.name,)

    def on_surface(self, name: str) -> "Scenario":
        """The same scene with `name` as the inspection surface: its obstacle the only one the tip may touch, its
        region the task region; the default goal is dropped unless it is the default surface."""
        if name == self.inspection.name:
            return self
        chosen = next((s for s in self.surfaces if s.name == name), None)
        if chosen is None:
            raise ConfigError("surface", f"unknown inspection surface {name!r}; the scene's: "
                              f"{', '.join(self.surface_names)}")
        obstacles = tuple(replace(o, inspection=o.name == name) for o in self.obstacles)
        limits = replace(self.limits, region_min=chosen.region_min, region_max=chosen.region_max)
        return replace(self, obstacles=obstacles, inspection=replace(chosen.obstacle, inspection=True), limits=limits,
                       goal=None, corner=None, corner_length=0.0)

    @property
    def surface(self) -> Surface:
        """The inspection surface itself."""
        if self.corner is not None:
            return corner_surface(self.inspection, self.corner, self.corner_length)
        return inspection_surface(self.inspection)

    @property
    def yaw_follow(self) -> bool:
        """The yaw is part of the base task, a function of the surface point (task.yaw follow)."""
        return self.yaw == "follow"

    @property
    def yaw_branch(self) -> float:
        """The follow yaw is taken within pi of this value: the follow yaw at the task region's centre."""
        centre = 0.5 * (self.limits.region_min + self.limits.region_max)
        return float(follow_yaw(self.tip_surface, centre))

    def task_yaw(self, s: np.ndarray) -> float:
        """The yaw the task gives the vehicle at rest at surface coordinates s: the follow yaw with task.yaw follow
        (and free, where it is defined: the natural posture to start from), the nominal yaw otherwise."""
        if self.yaw == "follow" or (self.yaw == "free" and horizontal_normal(self.tip_surface, np.asarray(s))
                                    >= FOLLOW_MIN_HORIZONTAL):
            return float(follow_yaw(self.tip_surface, np.asarray(s, dtype=float), branch=self.yaw_branch))
        return self.base_yaw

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


def corner_surface(a: Obstacle, b: Obstacle, length: float) -> CornerSurface:
    """The inside corner of two inspected planes (their normals towards the free side), rounded over `length`."""
    pa, pb = inspection_surface(a), inspection_surface(b)
    return CornerSurface(pa.normal, pa.offset, pb.normal, pb.offset, length)


def with_yaw(scenario: Scenario, mode: str) -> Scenario:
    """The scenario with task.yaw = mode (`--yaw`), checked as the file's key would be."""
    if mode not in YAW_MODES:
        raise ConfigError("task.yaw", f"must be one of {', '.join(YAW_MODES)}, got {mode!r}")
    changed = replace(scenario, yaw=mode)
    _check_yaw(changed)
    return changed


def inspection_surface(obstacle: Obstacle) -> Surface:
    if obstacle.kind == "plane":
        n = np.asarray(obstacle.normal, dtype=float)
        axes = None if obstacle.axes is None else (obstacle.axes[0].copy(), obstacle.axes[1].copy())
        return PlaneSurface(normal=n / np.linalg.norm(n), offset=obstacle.offset / np.linalg.norm(n), axes=axes)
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

    regions: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    obstacles = tuple(_obstacle(s, base, regions) for s in root.sections("obstacles"))
    names = [o.name for o in obstacles]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate is not None:
        raise ConfigError("obstacles", f"duplicate obstacle name {duplicate!r}")
    inspections = [o for o in obstacles if o.inspection]
    # Two inspected planes without regions of their own: an inside corner; any other set of inspected obstacles:
    # several surfaces, the first the default (task.region), each other one with its own `region`.
    corner = len(inspections) == 2 and all(o.kind == "plane" for o in inspections) and not regions
    if not inspections:
        raise ConfigError("obstacles", "at least one obstacle must have `inspection: true`")
    for other in ([] if corner else inspections[1:]):
        if other.name not in regions:
            raise ConfigError(f"obstacles.{other.name}.region", "required key is missing: every inspection surface "
                              "after the first needs the region of its surface coordinates (min, max)")
    for o in inspections:
        inspection_surface(o)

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
    clearance = task.number("clearance", DEFAULT_CLEARANCE, nonnegative=True)
    yaw = task.string("yaw", "nominal", choices=YAW_MODES)
    corner_length = _corner_length(task, inspections, corner)
    task.close()

    start = root.section("initial_state")
    start_tip = start.vector("tip", 3)
    base_yaw = start.number("base_yaw", 0.0)
    start.close()
    goal = root.vector("goal", 3, None) if root.has("goal") else None
    if inspections[0].name in regions:
        raise ConfigError(f"obstacles.{inspections[0].name}.region", "the first inspection surface uses task.region")
    surfaces = (NamedSurface(inspections[0].name, inspections[0], limits.region_min, limits.region_max),)
    if not corner:
        surfaces += tuple(NamedSurface(o.name, o, *regions[o.name]) for o in inspections[1:])
        obstacles = tuple(o if o is inspections[0] or not o.inspection else replace(o, inspection=False)
                          for o in obstacles)
    scenario = Scenario(
        name=root.string("name"), description=root.string("description", ""), source=path, robot=robot,
        obstacles=obstacles, inspection=inspections[0], pointing=pointing, limits=limits, start_tip=start_tip,
        base_yaw=base_yaw, goal=goal, flexible=flexible, clearance=clearance, yaw=yaw,
        corner=inspections[1] if corner else None, corner_length=corner_length, surfaces=surfaces,
    )
    root.close()
    _check_region(scenario)
    _check_yaw(scenario)
    for other in surfaces[1:]:
        _check_yaw(scenario.on_surface(other.name))
    return scenario


def _corner_length(task: Section, inspections: list[Obstacle], corner: bool) -> float:
    """task.corner_length: required for two inspected planes (an inside corner), refused otherwise."""
    if not corner:
        if task.has("corner_length"):
            raise ConfigError(task.key("corner_length"), "applies only to an inside corner (two inspected planes)")
        return 0.0
    if not task.has("corner_length"):
        raise ConfigError(task.key("corner_length"), "required key is missing: two inspected planes make an inside "
                          "corner, whose rounded profile needs the arc length of its rounded part [m]")
    length = task.number("corner_length", positive=True)
    a, b = (inspection_surface(o) for o in inspections)
    cos_beta = float(a.normal @ b.normal)
    if abs(cos_beta) > 1.0 - 1e-6:
        raise ConfigError("obstacles", f"the inspected planes {inspections[0].name!r} and {inspections[1].name!r} are "
                          "parallel: an inside corner needs two intersecting planes")
    if cos_beta < -1e-9:
        raise ConfigError("obstacles", f"the inspected planes {inspections[0].name!r} and {inspections[1].name!r} "
                          f"meet at {np.degrees(np.arccos(cos_beta)):.0f} deg between their normals: more than 90 "
                          "deg is a corner the rounding would have to leave the walls for")
    return length


def _check_yaw(scenario: Scenario) -> None:
    """task.yaw follow: defined (the normal not vertical) and continuous (within pi of the region centre's yaw)
    over the whole task region, and not also a flexible component."""
    if scenario.yaw == "nominal":
        return
    if scenario.yaw == "follow" and any(c.name == "base_yaw" for c in scenario.flexible):
        raise ConfigError("task.flexible", "base_yaw conflicts with task.yaw: follow (the task gives the yaw)")
    if scenario.yaw != "follow":
        return
    lim, surface = scenario.limits, scenario.tip_surface
    grid = np.stack(np.meshgrid(np.linspace(lim.region_min[0], lim.region_max[0], 21),
                                np.linspace(lim.region_min[1], lim.region_max[1], 41), indexing="ij"), axis=-1)
    h = horizontal_normal(surface, grid)
    k = np.unravel_index(np.argmin(h), h.shape)
    if h[k] < FOLLOW_MIN_HORIZONTAL:
        raise ConfigError("task.yaw", f"follow needs a normal that is not (nearly) vertical over the task region: at "
                          f"surface coordinates {np.round(grid[k], 3).tolist()} its horizontal part is {h[k]:.2f} "
                          f"(at least {FOLLOW_MIN_HORIZONTAL}); restrict task.region or use nominal or free")
    psi = follow_yaw(surface, grid, branch=scenario.yaw_branch)
    far = np.abs(psi - scenario.yaw_branch)
    k = np.unravel_index(np.argmax(far), far.shape)
    if far[k] > np.pi - 0.2:
        raise ConfigError("task.yaw", f"follow turns the vehicle by {far[k]:.2f} rad over the task region (at "
                          f"{np.round(grid[k], 3).tolist()}): at most pi - 0.2 from the region's centre, or the yaw "
                          "reference would jump; restrict task.region")


def _check_region(scenario: Scenario) -> None:
    """The start and the goal must lie in task.region, in the coordinates of the inspection surface's basis
    (named in the message, so that a user can write the region)."""
    surface = scenario.tip_surface
    lim = scenario.limits
    for what, point in (("initial_state.tip", scenario.start_tip), ("goal", scenario.goal)):
        if point is None:
            continue
        s = surface.coordinates(np.asarray(point, dtype=float))
        if surface.wrap[1]:        # a cylinder's angle, within the region's range (it may straddle +-pi)
            s[1] = (s[1] - lim.region_min[1]) % (2 * np.pi) + lim.region_min[1]
        if np.any(s < lim.region_min) or np.any(s > lim.region_max):
            raise ConfigError("task.region", f"{what} has surface coordinates {np.round(s, 3).tolist()}, outside "
                              f"[{lim.region_min.tolist()}, {lim.region_max.tolist()}]; the coordinates of "
                              f"{scenario.inspection.name!r}: {surface.describe_basis()}")


def _positive(section: Section, key: str) -> np.ndarray:
    values = section.vector(key, 2)
    if np.any(values <= 0):
        raise ConfigError(section.key(key), "every limit must be > 0")
    return values


def _placement(section: Section) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*section.vector("rpy", 3, [0.0, 0.0, 0.0])), section.vector("position", 3))


def _obstacle(section: Section, base: Path, regions: dict | None = None) -> Obstacle:
    name = section.string("name")
    kind = section.string("type", choices=OBSTACLE_KINDS)
    inspection = section.boolean("inspection", False)
    if section.has("region"):
        # the task region of a further inspection surface (scenes with several), in its surface coordinates
        if not inspection:
            raise ConfigError(section.key("region"), "applies only to an obstacle with `inspection: true`")
        region = section.section("region")
        low, high = region.vector("min", 2), region.vector("max", 2)
        region.close()
        if np.any(low >= high):
            raise ConfigError(section.key("region"), "min must be below max in both coordinates")
        if regions is not None:
            regions[name] = (low, high)
    if kind == "box":
        size = section.vector("size", 3)
        if np.any(size <= 0):
            raise ConfigError(section.key("size"), "box sides must be > 0")
        obstacle = Obstacle(name, kind, _placement(section), size=tuple(size), inspection=inspection)
    elif kind in ("cylinder", "capsule"):
        size = (section.number("radius", positive=True), section.number("length", positive=True))
        obstacle = Obstacle(name, kind, _placement(section), size=size, inspection=inspection)
    elif kind == "sphere":
        obstacle = Obstacle(name, kind, _placement(section), size=(section.number("radius", positive=True),),
                            inspection=inspection)
    elif kind == "mesh":
        obstacle = Obstacle(name, kind, _placement(section), mesh=_mesh(section, base), inspection=inspection)
    else:
        normal = section.vector("normal", 3)
        if np.linalg.norm(normal) < 1e-9:
            raise ConfigError(section.key("normal"), "must be a non-zero vector")
        normal = normal / np.linalg.norm(normal)
        axes = _plane_axes(section, normal) if section.has("axes") else None
        obstacle = Obstacle(name, kind, pin.SE3.Identity(), normal=normal,
                            offset=section.number("offset", 0.0) / np.linalg.norm(section.vector("normal", 3)),
                            inspection=inspection, axes=axes)
    section.close()
    return obstacle


MESH_SUFFIXES = (".stl", ".obj", ".dae")


def _mesh(section: Section, base: Path) -> TriangleMesh:
    """`file` relative to the scenario file, `scale` optional; read by coal's MeshLoader."""
    file = section.string("file")
    path = (base / file).resolve()
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ConfigError(section.key("file"), f"{file!r}: a mesh must be STL, OBJ or DAE ({', '.join(MESH_SUFFIXES)})")
    if not path.is_file():
        raise ConfigError(section.key("file"), f"mesh file not found: {path}")
    scale = section.vector("scale", 3, [1.0, 1.0, 1.0])
    if np.any(scale <= 0):
        raise ConfigError(section.key("scale"), "every scale factor must be > 0")
    try:
        mesh = TriangleMesh.load(path, tuple(scale))
    except Exception as exc:          # assimp's reasons are many; the user needs the file and the reason
        raise ConfigError(section.key("file"), f"cannot read mesh {path}: {exc}") from None
    if len(mesh.triangles) == 0:
        raise ConfigError(section.key("file"), f"mesh {path} has no triangles")
    return mesh


def _plane_axes(section: Section, normal: np.ndarray) -> np.ndarray:
    """Two explicit in-plane axes: unit, orthogonal to the normal and to each other."""
    raw = section.raw("axes")
    try:
        axes = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        axes = None
    if axes is None or axes.shape != (2, 3) or not np.all(np.isfinite(axes)):
        raise ConfigError(section.key("axes"), f"expected two 3-vectors [[x, y, z], [x, y, z]], got {raw!r}")
    tolerance = 1e-6
    for k, axis in enumerate(axes):
        if abs(np.linalg.norm(axis) - 1.0) > tolerance:
            raise ConfigError(f"{section.key('axes')}[{k}]",
                              f"must be a unit vector, its norm is {np.linalg.norm(axis):.6g}")
        if abs(axis @ normal) > tolerance:
            raise ConfigError(f"{section.key('axes')}[{k}]",
                              f"must lie in the plane: its dot product with the unit normal is {axis @ normal:.6g}")
    if abs(axes[0] @ axes[1]) > tolerance:
        raise ConfigError(section.key("axes"),
                          f"the two axes must be orthogonal: their dot product is {axes[0] @ axes[1]:.6g}")
    return axes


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
    if name in TILT_COMPONENTS and max(abs(component.minimum), abs(component.maximum)) >= TILT_LIMIT:
        raise ConfigError(section.key("min" if abs(component.minimum) >= TILT_LIMIT else "max"),
                          f"{name} must stay within +-{TILT_LIMIT:.2f} rad (Z-Y-X Euler angles are singular at a "
                          "pitch of +-pi/2); the rotors' thrust limits bound it much closer to level")
    return component
