"""The 3-D page of an executed run (the demo through the ROS nodes, or a recorded one): the robot animated along
the executed motion, the executed and the predicted tip, the predicted vehicle path, the search tree, the goal.

The inputs are arrays, whatever they were read from (live topics, a bag): `write_run_page` is what `aerial-cap
demo` calls with the nodes' odometry and joint states.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from aerial_cap_planner.viz.figure import Marker, Motion, Path3D, Scene, Tree, ViewOptions, view_figure
from aerial_cap_planner.viz.page import PageInfo, write_page
from aerial_cap_planner.viz.plan_file import TIP_COLOR, VEHICLE_COLOR

EXECUTED_COLOR = "#111111"


@dataclass(frozen=True)
class RunRecord:
    """An executed run: times t (n,) [s], configurations q (n, nq) (vehicle pose from odometry, arm joints), the
    executed tip (n, 3); the planner's predicted tip and vehicle paths, its tree, the goal (all optional)."""
    t: np.ndarray
    q: np.ndarray
    executed_tip: np.ndarray
    predicted_tip: np.ndarray | None = None
    predicted_vehicle: np.ndarray | None = None
    tree_vertices: np.ndarray | None = None
    tree_edges: Sequence[np.ndarray] = field(default=())
    goal: np.ndarray | None = None


def write_run_page(path: Path, scenario, run: RunRecord, title: str, lines: tuple[str, ...] = (),
                   options: ViewOptions = ViewOptions()) -> PageInfo:
    paths = [Path3D("tip, executed", run.executed_tip, EXECUTED_COLOR, width=4)]
    if run.predicted_tip is not None and len(run.predicted_tip):
        paths.append(Path3D("tip, predicted", run.predicted_tip, TIP_COLOR, width=6))
    if run.predicted_vehicle is not None and len(run.predicted_vehicle):
        paths.append(Path3D("vehicle, predicted", run.predicted_vehicle, VEHICLE_COLOR, width=4))
    trees = []
    if run.tree_vertices is not None and len(run.tree_vertices):
        trees.append(Tree(run.tree_vertices, list(run.tree_edges)))
    markers = [Marker("start", np.asarray(run.executed_tip)[0], "#2ca02c", "circle", 6)]
    if run.goal is not None:
        markers.append(Marker("goal", run.goal, "#d62728", "diamond", 7))
    figure = view_figure(Scene.from_scenario(scenario), Motion(run.t, run.q, "robot (executed)"), paths, trees,
                         markers, options=options)
    return write_page(figure, path, title, lines)
