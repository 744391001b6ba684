"""The mission file (YAML, docs/file_formats.md "Mission file"): the scene, the targets and how to visit them.

A target is a point on one of the scene's inspection surfaces (world `point` or surface `coordinates`) where
the tip dwells in contact for `dwell` seconds. Between two consecutive targets on one surface the tip slides
(stays in contact, the paper's task) or lifts (retract, free flight, approach); between surfaces it always
lifts. Every key is checked; a bad file is refused with a ConfigError naming the key.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerial_cap_planner.core.config import ConfigError, Section, load_yaml
from aerial_cap_planner.core.scene.scenario import Scenario, load_scenario

ORDERS = ("given", "optimize")
TRANSITIONS = ("slide", "lift")
ON_FAILURE = ("continue", "stop")
SURFACE_TOLERANCE = 0.03      # m: how far off its surface a world `point` may be (the planner's goal tolerance)


@dataclass(frozen=True)
class MissionPoint:
    """A point of the mission on a named inspection surface: its surface coordinates and the tip-centre position
    in contact there (world)."""
    surface: str
    coordinates: np.ndarray
    tip: np.ndarray


@dataclass(frozen=True)
class Target:
    """One measurement: where (`point`), how long the tip holds still in contact, and how it arrives from the
    previous target when that one is on the same surface (`slide` or `lift`)."""
    name: str
    point: MissionPoint
    dwell: float
    arrive: str
    index: int                # position in the file

    @property
    def surface(self) -> str:
        return self.point.surface


@dataclass(frozen=True)
class Mission:
    """A parsed, validated mission file."""
    scenario: Scenario
    targets: tuple[Target, ...]
    order: str                      # given | optimize
    on_failure: str                 # continue | stop: after a target that cannot be reached
    start: MissionPoint
    return_to: MissionPoint | None
    source: Path | None = None

    def target(self, name: str) -> Target:
        return next(t for t in self.targets if t.name == name)


def load_mission(path: str | os.PathLike) -> Mission:
    path = Path(path)
    return parse_mission(load_yaml(path), path)


def parse_mission(data: dict, path: Path | None = None) -> Mission:
    """Check and read a mission (module docstring); ConfigError names the offending key."""
    root = Section(data, "")
    scenario = _scenario(root.string("scenario"), path)
    order = root.string("order", "given", choices=ORDERS)
    on_failure = root.string("on_failure", "continue", choices=ON_FAILURE)
    default_arrive = root.string("transition", "slide", choices=TRANSITIONS)
    if root.has("start"):
        start = _point(root.section("start"), scenario)
    else:
        surface = scenario.inspection.name
        start = MissionPoint(surface, scenario.tip_surface.coordinates(scenario.start_tip),
                             scenario.tip_surface.point(scenario.tip_surface.coordinates(scenario.start_tip)))
    return_to = _point(root.section("return_to"), scenario) if root.has("return_to") else None
    targets = []
    for k, section in enumerate(root.sections("targets")):
        name = section.string("name")
        if any(t.name == name for t in targets):
            raise ConfigError(section.key("name"), f"duplicate target name {name!r}")
        dwell = section.number("dwell", 0.0)
        if not dwell >= 0.0:
            raise ConfigError(section.key("dwell"), f"must be >= 0 s, got {dwell}")
        arrive = section.string("arrive", default_arrive, choices=TRANSITIONS)
        if section.has("pointing") and section.boolean("pointing") != scenario.pointing:
            raise ConfigError(section.key("pointing"), f"the scene's task.pointing is {scenario.pointing} for every "
                              "surface; a target cannot change it")
        point = _point(section, scenario, close=False)
        section.close()
        targets.append(Target(name, point, float(dwell), arrive, k))
    if not targets:
        raise ConfigError("targets", "a mission needs at least one target")
    root.close()
    return Mission(scenario, tuple(targets), order, on_failure, start, return_to, path)


def _scenario(name: str, path: Path | None) -> Scenario:
    """A shipped scenario by name, or a scenario file (a path relative to the mission file)."""
    if name.endswith((".yaml", ".yml")):
        base = path.parent if path is not None else Path.cwd()
        return load_scenario(path=(base / name).resolve())
    try:
        return load_scenario(name)
    except ConfigError as exc:
        raise ConfigError("scenario", str(exc)) from None


def _point(section: Section, scenario: Scenario, close: bool = True) -> MissionPoint:
    """`surface` with `point` (world, within SURFACE_TOLERANCE of it) or `coordinates` (its surface coordinates),
    inside that surface's task region."""
    surface_name = section.string("surface", scenario.inspection.name)
    if surface_name not in scenario.surface_names:
        raise ConfigError(section.key("surface"), f"unknown inspection surface {surface_name!r}; the scene's: "
                          f"{', '.join(scenario.surface_names)}")
    on = scenario.on_surface(surface_name)
    tip_surface = on.tip_surface
    if section.has("point") == section.has("coordinates"):
        raise ConfigError(section.key("point"), "give exactly one of `point` (world) or `coordinates` (surface)")
    if section.has("point"):
        key = section.key("point")
        world = section.vector("point", 3)
        off = float(on.surface.signed_distance(world))
        if min(abs(off), abs(off - on.tip_radius)) > SURFACE_TOLERANCE:
            raise ConfigError(key, f"{np.round(world, 3).tolist()} is {off:.3f} m off surface {surface_name!r} "
                              f"(tolerance {SURFACE_TOLERANCE} m)")
        s = tip_surface.coordinates(world)
    else:
        key = section.key("coordinates")
        s = section.vector("coordinates", 2)
    lim = on.limits
    if tip_surface.wrap[1]:
        s[1] = (s[1] - lim.region_min[1]) % (2 * np.pi) + lim.region_min[1]
    if np.any(s < lim.region_min - 1e-9) or np.any(s > lim.region_max + 1e-9):
        raise ConfigError(key, f"surface coordinates {np.round(s, 3).tolist()} are outside the region of "
                          f"{surface_name!r} [{lim.region_min.tolist()}, {lim.region_max.tolist()}] "
                          f"({tip_surface.describe_basis()})")
    if close:
        section.close()
    return MissionPoint(surface_name, np.asarray(s, dtype=float), tip_surface.point(s))
