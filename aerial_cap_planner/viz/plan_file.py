"""A plan.json (docs/file_formats.md, "Plan file format") as the inputs of the 3-D view.

The scene is rebuilt from the plan's own resolved scenario (obstacle world poses, mesh files, the robot
description), not from the scenario file, so the view shows what the planner planned in. A mesh file or a robot
description that no longer exists where the plan says is reported in the page's notes (the mesh left out, the
shipped robot used when its joints match) instead of failing the whole page.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.plan.file_format import FORMAT
from aerial_cap_planner.core.scene.collision import Obstacle, TriangleMesh
from aerial_cap_planner.viz.figure import Marker, Motion, Path3D, Scene, Tree

TIP_COLOR = "#d62728"
VEHICLE_COLOR = "#1f5fbf"
REFERENCE_COLOR = "#9467bd"


class PlanFileError(ValueError):
    """The file is not a plan.json this version can draw (the message says why)."""


@dataclass(frozen=True)
class PlanView:
    """Everything view_figure takes, and the page's title and header lines."""
    scene: Scene
    motion: Motion | None
    paths: tuple[Path3D, ...]
    trees: tuple[Tree, ...]
    markers: tuple[Marker, ...]
    title: str
    lines: tuple[str, ...] = field(default=())


def read_plan(path: Path) -> dict:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise PlanFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlanFileError(f"{path}: not a JSON file ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise PlanFileError(f"{path}: not a plan file (expected \"format\": {FORMAT!r})")
    if not isinstance(data.get("scenario"), dict):
        raise PlanFileError(f"{path}: the plan has no scenario")
    return data


def _array(values, width: int, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] != width:
        raise PlanFileError(f"{what}: expected rows of {width} numbers, got shape {array.shape}")
    return array


def _obstacle(entry: dict, notes: list[str]) -> Obstacle | None:
    kind, name = entry["type"], entry["name"]
    inspection = bool(entry.get("inspection", False))
    if kind == "plane":
        return Obstacle(name, kind, pin.SE3.Identity(), normal=np.asarray(entry["normal"], dtype=float),
                        offset=float(entry["offset"]), inspection=inspection)
    placement = pin.SE3(np.asarray(entry["rotation"], dtype=float), np.asarray(entry["position"], dtype=float))
    if kind == "box":
        return Obstacle(name, kind, placement, size=tuple(entry["size"]), inspection=inspection)
    if kind == "sphere":
        return Obstacle(name, kind, placement, size=(float(entry["radius"]),), inspection=inspection)
    if kind in ("cylinder", "capsule"):
        return Obstacle(name, kind, placement, size=(float(entry["radius"]), float(entry["length"])),
                        inspection=inspection)
    if kind == "mesh":
        file = Path(entry["file"])
        if not file.is_file():
            notes.append(f"mesh {name!r} not drawn: {file} not found")
            return None
        return Obstacle(name, kind, placement, mesh=TriangleMesh.load(file, tuple(entry.get("scale", (1, 1, 1)))),
                        inspection=inspection)
    notes.append(f"obstacle {name!r} not drawn: unknown type {kind!r}")
    return None


def _robot(entry: dict, notes: list[str]):
    from aerial_cap_planner.core.model.robot import RobotModel
    description = entry.get("description")
    if description and Path(description).is_file():
        return RobotModel.from_yaml(description)
    robot = RobotModel.from_yaml()
    if list(robot.arm_joint_names) != list(entry.get("joints", robot.arm_joint_names)):
        raise PlanFileError(f"the plan's robot description {description} is not here and the shipped robot has "
                            f"other joints ({list(robot.arm_joint_names)} vs {entry.get('joints')})")
    if description:
        notes.append(f"robot description {description} not found: drawn with the shipped robot")
    return robot


def scene_from_plan(data: dict) -> Scene:
    scenario = data["scenario"]
    notes: list[str] = []
    obstacles = tuple(o for o in (_obstacle(e, notes) for e in scenario.get("obstacles", ())) if o is not None)
    workspace = scenario.get("task", {}).get("workspace")
    box = None if workspace is None else (np.asarray(workspace["min"], dtype=float),
                                          np.asarray(workspace["max"], dtype=float))
    return Scene(scenario.get("name", "scenario"), obstacles, _robot(scenario.get("robot", {}), notes), box,
                 tuple(notes))


def plan_view(data: dict) -> PlanView:
    """The view of a plan: its scene, the robot along the predicted motion, the predicted tip and vehicle paths,
    the task reference (legend only: it lies under the predicted tip), the search tree, the start and the goal."""
    scene = scene_from_plan(data)
    motion, paths, trees, markers = None, [], [], []
    robot = data.get("robot_trajectory")
    if data.get("success") and robot:
        q = _array(robot["q"], scene.robot.nq, "robot_trajectory.q")
        motion = Motion(np.asarray(robot["t"], dtype=float), q)
        tip = _array(robot["tip"], 3, "robot_trajectory.tip")
        paths.append(Path3D("tip, predicted", tip, TIP_COLOR, width=6))
        paths.append(Path3D("vehicle, predicted", q[:, :3], VEHICLE_COLOR, width=4))
        task = data.get("task_trajectory") or {}
        if task.get("y"):
            reference = np.array([[np.nan if v is None else v for v in row[:3]] for row in task["y"]], dtype=float)
            paths.append(Path3D("tip reference x_y^d(t)", reference, REFERENCE_COLOR, width=3, dash="dash",
                                visible=False))
    tree = data.get("tree")
    if tree and tree.get("vertices"):
        trees.append(Tree(_array(tree["vertices"], 3, "tree.vertices"),
                          [np.asarray(e, dtype=float).reshape(-1, 3) for e in tree.get("edges", ())]))
    start = data["scenario"].get("initial_state", {}).get("tip")
    if robot and robot.get("tip"):
        start = robot["tip"][0]
    if start is not None:
        markers.append(Marker("start", np.asarray(start, dtype=float), "#2ca02c", "circle", 6))
    if data.get("goal") is not None:
        markers.append(Marker("goal", np.asarray(data["goal"], dtype=float), "#d62728", "diamond", 7))
    stats = data.get("stats") or {}
    if data.get("success"):
        outcome = (f"planned in {stats.get('planning_time_s', float('nan')):.2f} s, {stats.get('iterations')} "
                   f"iterations, {stats.get('accepted_nodes')} tree vertices accepted; trajectory "
                   f"{stats.get('trajectory_time_s', float('nan')):.2f} s, tip path "
                   f"{stats.get('path_length_m', float('nan')):.2f} m")
        if stats.get("min_clearance_m") is not None:
            outcome += (f", closest approach {1000 * stats['min_clearance_m']:.0f} mm "
                        f"({stats.get('min_clearance_pair')})")
    else:
        outcome = f"planning failed: {data.get('failure_reason')}"
    lines = (outcome, "Drag to rotate, scroll to zoom, click a legend entry to hide it; "
                      "play, pause and the slider move the robot along the plan.") + scene.notes
    return PlanView(scene, motion, tuple(paths), tuple(trees), tuple(markers),
                    f"{scene.name}: plan to {_point(data.get('goal'))}", lines)


def _point(p) -> str:
    return "?" if p is None else "[" + ", ".join(f"{float(x):.2f}" for x in p) + "]"
