"""The 3-D figure: a scene, paths, search trees and markers, and the robot animated along a motion (plotly).

`view_figure(scene, motion, paths, trees, markers)` is the one entry point; every input but the scene is
optional, so a plan (plan_file.plan_view), the demo's executed run or a mission with its targets are the same
call. The robot's parts are posed by `robot_geometry.RobotGeometry` (Pinocchio) at `max_frames` instants of the
motion at most, spread evenly over its duration, the last one its last sample; the animation is plotly frames
driven by play / pause buttons and a time slider. Arrays go to plotly as float32 numpy arrays, which plotly
writes as base64 (the page's size is mostly plotly.js itself).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from aerial_cap_planner.core.model.robot import RobotModel
from aerial_cap_planner.core.scene.collision import Obstacle
from aerial_cap_planner.viz import shapes
from aerial_cap_planner.viz.robot_geometry import RobotGeometry

OBSTACLE_COLOR = "#8a96a3"
INSPECTION_COLOR = "#19a974"
PLANE_COLOR = "#c9c3b3"
EDGE_COLOR = "#4a5560"
ROBOT_COLORS = {"vehicle": "#5a6b7d", "rotors": "#1f2a36", "arm": "#ff8c1a", "tip": "#e0245e"}
ROBOT_OPACITY = {"vehicle": 0.35, "rotors": 0.85, "arm": 1.0, "tip": 1.0}
ROBOT_LABELS = {"vehicle": "vehicle (collision envelope)", "rotors": "rotors", "arm": "arm links",
                "tip": "tool tip"}


@dataclass(frozen=True)
class Scene:
    """What the figure draws around the robot: obstacles (their world poses), the robot model, the workspace box
    of the task (the region the view is centred on) and notes shown under the title (e.g. a mesh not found)."""
    name: str
    obstacles: tuple[Obstacle, ...]
    robot: RobotModel | None = None
    workspace: tuple[np.ndarray, np.ndarray] | None = None
    notes: tuple[str, ...] = ()

    @staticmethod
    def from_scenario(scenario) -> "Scene":
        lim = scenario.limits
        return Scene(scenario.name, tuple(scenario.obstacles), scenario.robot,
                     (np.asarray(lim.workspace_min, dtype=float), np.asarray(lim.workspace_max, dtype=float)))


@dataclass(frozen=True)
class Motion:
    """A robot motion: times (n,) [s] and configurations q (n, nq) in Pinocchio's conventions."""
    t: np.ndarray
    q: np.ndarray
    name: str = "robot"

    def __post_init__(self):
        t, q = np.asarray(self.t, dtype=float), np.asarray(self.q, dtype=float)
        if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.shape[0] or t.shape[0] == 0:
            raise ValueError(f"a motion needs n times and n configurations, got t {t.shape} and q {q.shape}")
        if np.any(np.diff(t) < 0):
            raise ValueError("the motion's times must not decrease")


@dataclass(frozen=True)
class Path3D:
    """A polyline (n, 3) [m] with its legend name and style; `visible=False` lists it in the legend only."""
    name: str
    points: np.ndarray
    color: str
    width: float = 4.0
    dash: str = "solid"
    visible: bool = True


@dataclass(frozen=True)
class Tree:
    """A search tree: vertex positions (n, 3) and one polyline per edge."""
    vertices: np.ndarray
    edges: Sequence[np.ndarray] = ()
    name: str = "search tree"
    color: str = "#6fbf73"
    vertex_color: str = "#e6b400"


@dataclass(frozen=True)
class Marker:
    """Points with a symbol (plotly's 3-D symbols: circle, diamond, square, cross, x, and their -open forms)."""
    name: str
    points: np.ndarray
    color: str
    symbol: str = "diamond"
    size: float = 7.0


@dataclass(frozen=True)
class ViewOptions:
    """How the figure is built: at most `max_frames` animation frames (the page's size grows with them), played
    at `speed` x real time; the view box is the region of interest padded by `margin` [m] and grown to the
    obstacles within `context` [m] of it; `edge_points` and
    `path_points` cap the points drawn per tree edge and per path."""
    max_frames: int = 150
    speed: float = 1.0
    margin: float = 0.3
    context: float = 1.5
    segments: int = 8
    edge_points: int = 10
    path_points: int = 600
    camera_eye: tuple[float, float, float] = (0.42, 0.85, 0.08)
    height: int | None = None
    extra_bounds: tuple[np.ndarray, ...] = field(default=())

    def __post_init__(self):
        if self.max_frames < 2:
            raise ValueError(f"max_frames must be >= 2, got {self.max_frames}")
        if not self.speed > 0:
            raise ValueError(f"speed must be > 0, got {self.speed}")


def frame_indices(t: np.ndarray, max_frames: int) -> np.ndarray:
    """Sample indices of the animation frames: at most `max_frames`, evenly spread in time, first and last
    sample included."""
    t = np.asarray(t, dtype=float)
    if t.shape[0] <= max_frames:
        return np.arange(t.shape[0])
    targets = np.linspace(t[0], t[-1], max_frames)
    indices = np.unique(np.clip(np.searchsorted(t, targets), 0, t.shape[0] - 1))
    indices[-1] = t.shape[0] - 1
    return indices


def _thin(points: np.ndarray, limit: int) -> np.ndarray:
    """At most `limit` points of a polyline, evenly by index, both ends kept."""
    points = np.asarray(points, dtype=float)
    if points.shape[0] <= limit:
        return points
    keep = np.unique(np.round(np.linspace(0, points.shape[0] - 1, limit)).astype(int))
    return points[keep]


def _f32(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float32)


def _polylines(lines) -> np.ndarray:
    """Polylines joined into one (n, 3) array, a NaN row between them (one plotly trace, gaps between lines)."""
    rows = []
    for line in lines:
        line = np.asarray(line, dtype=float)
        if line.shape[0] == 0:
            continue
        rows.append(line)
        rows.append(np.full((1, 3), np.nan))
    return np.vstack(rows) if rows else np.zeros((0, 3))


def _mesh_trace(go, vertices, triangles, name, color, opacity=1.0, legendgroup=None, flat=True, showlegend=True):
    return go.Mesh3d(x=_f32(vertices[:, 0]), y=_f32(vertices[:, 1]), z=_f32(vertices[:, 2]),
                     i=np.asarray(triangles[:, 0], dtype=np.int32), j=np.asarray(triangles[:, 1], dtype=np.int32),
                     k=np.asarray(triangles[:, 2], dtype=np.int32), color=color, opacity=opacity, name=name,
                     flatshading=flat, showlegend=showlegend, legendgroup=legendgroup or name, hoverinfo="name",
                     lighting=dict(ambient=0.55, diffuse=0.8, specular=0.15, roughness=0.6, fresnel=0.1),
                     lightposition=dict(x=1000, y=500, z=2000))


def _line_trace(go, points, name, color, width, dash="solid", visible=True, legendgroup=None, showlegend=True):
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return go.Scatter3d(x=_f32(points[:, 0]), y=_f32(points[:, 1]), z=_f32(points[:, 2]), mode="lines", name=name,
                        line=dict(color=color, width=width, dash=dash), visible=True if visible else "legendonly",
                        legendgroup=legendgroup or name, showlegend=showlegend, hoverinfo="name")


def _obstacle_surface(obstacle: Obstacle, segments: int) -> shapes.Surface:
    if obstacle.kind == "box":
        local = shapes.box(obstacle.size)
    elif obstacle.kind == "cylinder":
        local = shapes.cylinder(*obstacle.size, segments=4 * segments)
    elif obstacle.kind == "sphere":
        local = shapes.sphere(obstacle.size[0], 3 * segments)
    elif obstacle.kind == "capsule":
        local = shapes.capsule(*obstacle.size, segments=3 * segments)
    elif obstacle.kind == "mesh":
        local = (obstacle.mesh.vertices, obstacle.mesh.triangles)
    else:
        raise ValueError(f"no bounded surface for a {obstacle.kind}")
    return shapes.transformed(local, obstacle.placement.rotation, obstacle.placement.translation)


def _obstacle_outline(obstacle: Obstacle, segments: int) -> list[np.ndarray]:
    """Edges that make a shape readable: a box's 12 edges, a cylinder's rims (none for round or mesh shapes)."""
    R, p = obstacle.placement.rotation, obstacle.placement.translation
    if obstacle.kind == "box":
        return [seg @ R.T + p for seg in shapes.box_edges(obstacle.size)]
    if obstacle.kind == "cylinder":
        return [line @ R.T + p for line in shapes.cylinder_outline(*obstacle.size, segments=4 * segments)]
    return []


def _aabb(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return vertices.min(axis=0), vertices.max(axis=0)


def _view_box(scene: Scene, points: list[np.ndarray], margin: float, context: float) -> tuple[np.ndarray, np.ndarray]:
    """The region of interest (workspace, paths, trees, markers, robot) padded by `margin`, then grown to take in
    the obstacles within `context` of it (the wall beside the task, the floor under it), by `context` at most;
    the bounded obstacles when there is nothing else."""
    rows = [np.asarray(p, dtype=float).reshape(-1, 3) for p in points if np.size(p)]
    if scene.workspace is not None:
        rows.append(np.array(scene.workspace, dtype=float))
    if not rows:
        rows = [np.vstack(_aabb(_obstacle_surface(o, 4)[0])) for o in scene.obstacles if o.bounded]
    if not rows:
        rows = [np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]])]
    allpoints = np.vstack(rows)
    allpoints = allpoints[np.all(np.isfinite(allpoints), axis=1)]
    lower, upper = allpoints.min(axis=0) - margin, allpoints.max(axis=0) + margin
    grown_lower, grown_upper = lower.copy(), upper.copy()
    for obstacle in scene.obstacles:
        if obstacle.kind == "plane":
            # An axis-aligned plane (the floor, a wall) near the region: the box reaches it.
            n = np.asarray(obstacle.normal, dtype=float)
            axis = int(np.argmax(np.abs(n)))
            if abs(n[axis]) < 1.0 - 1e-9:
                continue
            at = obstacle.offset / n[axis]
            if lower[axis] - context <= at < lower[axis]:
                grown_lower[axis] = min(grown_lower[axis], at)
            elif upper[axis] < at <= upper[axis] + context:
                grown_upper[axis] = max(grown_upper[axis], at)
            continue
        lo, hi = _aabb(_obstacle_surface(obstacle, 4)[0])
        gap = np.maximum(np.maximum(lower - hi, lo - upper), 0.0)
        if np.linalg.norm(gap) <= context:
            grown_lower = np.minimum(grown_lower, np.maximum(lo, lower - context))
            grown_upper = np.maximum(grown_upper, np.minimum(hi, upper + context))
    return grown_lower, grown_upper


def _focus(scene: Scene, interest: list[np.ndarray], lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The centre of the region of interest in plotly's camera coordinates."""
    rows = [np.asarray(p, dtype=float).reshape(-1, 3) for p in interest if np.size(p)]
    if scene.workspace is not None:
        rows.append(np.array(scene.workspace, dtype=float))
    if not rows:
        return np.zeros(3)
    points = np.vstack(rows)
    points = points[np.all(np.isfinite(points), axis=1)]
    middle = (points.min(axis=0) + points.max(axis=0)) / 2
    return (middle - (lower + upper) / 2) / (upper - lower).max()


def _robot_frames(geometry: RobotGeometry, motion: Motion, options: ViewOptions):
    t = np.asarray(motion.t, dtype=float)
    q = np.asarray(motion.q, dtype=float)
    indices = frame_indices(t, options.max_frames)
    return t[indices], [geometry.pose(q[k]) for k in indices]


def _robot_traces(go, geometry: RobotGeometry, pose, label: str) -> list:
    traces = []
    for part, vertices in pose.vertices.items():
        traces.append(_mesh_trace(go, vertices, geometry.triangles[part], f"{label}: {ROBOT_LABELS[part]}",
                                  ROBOT_COLORS[part], ROBOT_OPACITY[part], legendgroup=label, flat=part != "tip",
                                  showlegend=True))
    traces.append(_line_trace(go, pose.skeleton, f"{label}: rotor arms and joints", "#111111", 5, legendgroup=label))
    return traces


def _robot_frame_data(go, pose) -> list:
    data = [go.Mesh3d(x=_f32(v[:, 0]), y=_f32(v[:, 1]), z=_f32(v[:, 2])) for v in pose.vertices.values()]
    s = pose.skeleton
    data.append(go.Scatter3d(x=_f32(s[:, 0]), y=_f32(s[:, 1]), z=_f32(s[:, 2])))
    return data


def view_figure(scene: Scene, motion: Motion | None = None, paths: Sequence[Path3D] = (),
                trees: Sequence[Tree] = (), markers: Sequence[Marker] = (), title: str = "",
                options: ViewOptions = ViewOptions()):
    """The plotly figure of a scene with paths, trees and markers, and the robot animated along `motion` (frames,
    play / pause, time slider). Without a motion the robot is not drawn."""
    import plotly.graph_objects as go

    geometry = None
    frame_times, poses = np.zeros(0), []
    if motion is not None:
        if scene.robot is None:
            raise ValueError("a motion needs the scene's robot model")
        if np.asarray(motion.q).shape[1] != scene.robot.nq:
            raise ValueError(f"the motion's configurations have {np.asarray(motion.q).shape[1]} values, the robot "
                             f"model {scene.robot.nq}")
        geometry = RobotGeometry(scene.robot, options.segments)
        frame_times, poses = _robot_frames(geometry, motion, options)

    interest = [p.points for p in paths] + [t.vertices for t in trees] + [m.points for m in markers]
    interest += [np.vstack(list(pose.vertices.values())) for pose in poses[:: max(1, len(poses) // 20)]]
    interest += list(options.extra_bounds)
    lower, upper = _view_box(scene, interest, options.margin, options.context)
    focus = _focus(scene, interest, lower, upper)

    traces = []
    # The robot first: frames address its traces by index 0 .. n-1.
    if poses:
        traces += _robot_traces(go, geometry, poses[0], motion.name)
    robot_trace_count = len(traces)

    solid, outline, planes, inspection = [], [], [], []
    for obstacle in scene.obstacles:
        if obstacle.kind == "plane":
            polygon = shapes.plane_in_box(obstacle.normal, obstacle.offset, lower, upper)
            if polygon is not None:
                (inspection if obstacle.inspection else planes).append((obstacle.name, polygon))
            continue
        surface = _obstacle_surface(obstacle, options.segments)
        lo, hi = _aabb(surface[0])
        if np.any(hi < lower) or np.any(lo > upper):
            continue            # wholly outside the view: costs page size, shows nothing
        (inspection if obstacle.inspection else solid).append((obstacle.name, surface))
        outline += _obstacle_outline(obstacle, options.segments)
    if solid:
        v, t = shapes.merge(s for _, s in solid)
        traces.append(_mesh_trace(go, v, t, f"obstacles ({len(solid)})", OBSTACLE_COLOR, 1.0))
    if outline:
        traces.append(_line_trace(go, _polylines(outline), "obstacle edges", EDGE_COLOR, 2, legendgroup="obstacles",
                                  showlegend=False))
    if planes:
        v, t = shapes.merge(s for _, s in planes)
        traces.append(_mesh_trace(go, v, t, "planes: " + ", ".join(n for n, _ in planes), PLANE_COLOR, 0.45))
    for name, surface in inspection:
        traces.append(_mesh_trace(go, *surface, f"inspection surface: {name}", INSPECTION_COLOR, 0.9, flat=False))

    for tree in trees:
        edges = [_thin(e, options.edge_points) for e in tree.edges if len(e)]
        if edges:
            traces.append(_line_trace(go, _polylines(edges), tree.name, tree.color, 2, legendgroup=tree.name))
        v = np.asarray(tree.vertices, dtype=float).reshape(-1, 3)
        if len(v):
            traces.append(go.Scatter3d(x=_f32(v[:, 0]), y=_f32(v[:, 1]), z=_f32(v[:, 2]), mode="markers",
                                       name=f"{tree.name}: {len(v)} vertices", legendgroup=tree.name,
                                       marker=dict(size=2.5, color=tree.vertex_color), hoverinfo="name"))
    for path in paths:
        traces.append(_line_trace(go, _thin(path.points, options.path_points), path.name, path.color, path.width,
                                  path.dash, path.visible))
    for marker in markers:
        p = np.asarray(marker.points, dtype=float).reshape(-1, 3)
        traces.append(go.Scatter3d(x=_f32(p[:, 0]), y=_f32(p[:, 1]), z=_f32(p[:, 2]), mode="markers",
                                   name=marker.name, hoverinfo="name",
                                   marker=dict(size=marker.size, color=marker.color, symbol=marker.symbol,
                                               line=dict(color="#222222", width=1))))

    figure = go.Figure(data=traces)
    span = upper - lower
    figure.update_layout(
        template="plotly_white", title=dict(text=title, x=0.01, font=dict(size=15)),
        # The bottom margin holds the animation's buttons and slider, below the scene.
        margin=dict(l=0, r=0, t=40 if title else 10, b=70 if poses else 0), height=options.height,
        legend=dict(x=0.005, y=0.99, bgcolor="rgba(255,255,255,0.85)", bordercolor="#cccccc", borderwidth=1,
                    font=dict(size=11), itemsizing="constant", groupclick="toggleitem", tracegroupgap=4),
        scene=dict(
            domain=dict(x=[0.12, 1.0], y=[0.0, 1.0]),
            xaxis=dict(title="x [m]", range=[lower[0], upper[0]]),
            yaxis=dict(title="y [m]", range=[lower[1], upper[1]]),
            zaxis=dict(title="z [m]", range=[lower[2], upper[2]]),
            # Equal scale on the three axes: the box's proportions are the data's.
            aspectmode="manual", aspectratio=dict(x=span[0] / span.max(), y=span[1] / span.max(),
                                                  z=span[2] / span.max()),
            # Looking at the region of interest (plotly's camera coordinates: the box is centred on 0 and its
            # longest side is 1).
            camera=dict(center=dict(zip("xyz", focus)), eye=dict(zip("xyz", focus + np.asarray(options.camera_eye))),
                        up=dict(x=0, y=0, z=1)),
        ),
    )
    if poses:
        _animate(go, figure, frame_times, poses, robot_trace_count, options)
    return figure


def _animate(go, figure, frame_times, poses, robot_trace_count, options: ViewOptions) -> None:
    """Frames (the robot's traces only), play / pause / restart buttons and a time slider."""
    targets = list(range(robot_trace_count))
    figure.frames = [go.Frame(name=str(k), data=_robot_frame_data(go, pose), traces=targets)
                     for k, pose in enumerate(poses)]
    step_s = (frame_times[-1] - frame_times[0]) / max(1, len(frame_times) - 1)
    duration = max(1, int(round(1000.0 * step_s / options.speed)))
    play = dict(frame=dict(duration=duration, redraw=True), transition=dict(duration=0), fromcurrent=True,
                mode="immediate")
    figure.update_layout(
        updatemenus=[dict(
            type="buttons", direction="left", x=0.01, y=-0.01, xanchor="left", yanchor="top",
            pad=dict(r=6, t=6), showactive=False, bgcolor="#f3f3f3", font=dict(size=13),
            buttons=[
                dict(label="\u25b6 play", method="animate", args=[None, play]),
                dict(label="\u275a\u275a pause", method="animate",
                     args=[[None], dict(frame=dict(duration=0, redraw=False), transition=dict(duration=0),
                                        mode="immediate")]),
                dict(label="\u21ba from the start", method="animate",
                     args=[None, dict(play, fromcurrent=False)]),
            ])],
        sliders=[dict(
            active=0, x=0.3, len=0.68, y=-0.01, yanchor="top", pad=dict(t=28, b=0),
            currentvalue=dict(prefix="t = ", suffix=" s", font=dict(size=13, color="#333333"), xanchor="left"),
            # Step labels hidden (150 of them would overlap); the current one is shown above the slider.
            font=dict(color="rgba(0,0,0,0)", size=1), ticklen=0, minorticklen=0,
            steps=[dict(label=f"{t - frame_times[0]:.2f}", method="animate",
                        args=[[str(k)], dict(frame=dict(duration=0, redraw=True), transition=dict(duration=0),
                                             mode="immediate")])
                   for k, t in enumerate(frame_times)],
        )],
    )
