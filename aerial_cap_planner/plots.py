"""Figures (matplotlib, written to files; no display needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def tracking_figure(path: Path, t: np.ndarray, tip: np.ndarray, tip_desired: np.ndarray, q: np.ndarray,
                    u: np.ndarray, f_bounds: tuple[float, float], joint_names: tuple[str, ...],
                    title: str) -> Path:
    """Tip tracking and configuration variables (like Fig. 2 of the paper's technical report), thrusts."""
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    labels = ("x", "y", "z")
    stride = max(1, t.shape[0] // 60)
    for i, label in enumerate(labels):
        line, = axes[0].plot(t, tip[:, i], label=f"${label}_E$")
        axes[0].plot(t[::stride], tip_desired[::stride, i], "o", mfc="none", color=line.get_color(), ms=4)
    axes[0].set_ylabel("tip [m]")
    axes[0].legend(loc="best", ncol=3, fontsize=8, title="lines: executed, circles: desired", title_fontsize=7)
    error_mm = np.linalg.norm(tip - tip_desired, axis=1) * 1000.0
    axes[1].plot(t, error_mm, color="crimson")
    axes[1].set_ylabel("|tip error| [mm]")
    for i, label in enumerate(labels):
        axes[2].plot(t, q[:, i], label=f"${label}_R$")
    axes[2].set_ylabel("vehicle [m]")
    axes[2].legend(loc="best", ncol=3, fontsize=8)
    for j, name in enumerate(joint_names):
        axes[3].plot(t, q[:, 7 + j], label=name)
    axes[3].set_ylabel("joints [rad]")
    axes[3].legend(loc="best", fontsize=8)
    n_rotors = u.shape[1] - len(joint_names)
    for i in range(n_rotors):
        axes[4].plot(t, u[:, i], label=f"$f_{i + 1}$")
    for bound in f_bounds:
        axes[4].axhline(bound, color="k", ls="--", lw=0.8)
    axes[4].set_ylabel("thrust [N]")
    axes[4].set_xlabel("t [s]")
    axes[4].legend(loc="best", ncol=6, fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _box_edges(center, rotation, size):
    half = np.asarray(size) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    corners = corners @ np.asarray(rotation).T + center
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return [corners[[a, b]] for a, b in pairs]


def _cylinder_lines(center, rotation, radius, length, n=24):
    angles = np.linspace(0, 2 * np.pi, n + 1)
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros_like(angles)], axis=1)
    lines = []
    for z in (-length / 2, length / 2):
        lines.append((ring + [0, 0, z]) @ np.asarray(rotation).T + center)
    for a in angles[:-1:3]:
        seg = np.array([[radius * np.cos(a), radius * np.sin(a), -length / 2],
                        [radius * np.cos(a), radius * np.sin(a), length / 2]])
        lines.append(seg @ np.asarray(rotation).T + center)
    return lines


def _clip_segment(a, b, lo, hi):
    """The part of segment a-b inside the box [lo, hi] (Liang-Barsky), or None."""
    d = b - a
    t0, t1 = 0.0, 1.0
    for i in range(3):
        if abs(d[i]) < 1e-12:
            if not lo[i] <= a[i] <= hi[i]:
                return None
            continue
        ta, tb = sorted(((lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]))
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return None
    return np.array([a + t0 * d, a + t1 * d])


def _clipped(line, view):
    """A polyline cut to the view box: matplotlib's 3D axes draw whatever lies outside their limits."""
    if view is None:
        return [line]
    lo, hi = view
    return [seg for a, b in zip(line[:-1], line[1:]) if (seg := _clip_segment(a, b, lo, hi)) is not None]


def _draw_triangle_edges(ax, obstacle, color, view) -> None:
    """A wireframe of the obstacle's triangles (every edge once), cut to the view box, as one collection."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection
    vertices, triangles = obstacle.surface_triangles()
    world = vertices @ obstacle.placement.rotation.T + obstacle.placement.translation
    edges = np.unique(np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]),
                              axis=1), axis=0)
    segments = []
    for a, b in edges:
        segments += _clipped(world[[a, b]], view)
    if segments:
        ax.add_collection3d(Line3DCollection(segments, colors=color, linewidths=0.4))


def draw_scene(ax, scenario, extent=None, view=None) -> None:
    """Obstacles as wireframes on a 3D axis (the inspection surface in green, planes as their extent), cut to
    the view box (lo, hi) when given."""
    for obstacle in scenario.obstacles:
        color = "tab:green" if obstacle.inspection else "0.45"
        if obstacle.kind == "box":
            lines = _box_edges(obstacle.placement.translation, obstacle.placement.rotation, obstacle.size)
        elif obstacle.kind == "cylinder":
            lines = _cylinder_lines(obstacle.placement.translation, obstacle.placement.rotation, *obstacle.size)
        elif obstacle.kind in ("sphere", "capsule", "mesh"):
            _draw_triangle_edges(ax, obstacle, color, view)
            continue
        else:
            if extent is None:
                continue
            (x0, x1), (y0, y1) = extent[0], extent[1]
            n, d = np.asarray(obstacle.normal), obstacle.offset
            if abs(n[2]) < 0.5:
                continue
            xs, ys = np.meshgrid([x0, x1], [y0, y1])
            zs = (d - n[0] * xs - n[1] * ys) / n[2]
            if view is not None and not view[0][2] <= zs.mean() <= view[1][2]:
                continue
            ax.plot_surface(xs, ys, zs, color=color, alpha=0.15 if obstacle.inspection else 0.08)
            continue
        for line in lines:
            for piece in _clipped(np.asarray(line, dtype=float), view):
                ax.plot(piece[:, 0], piece[:, 1], piece[:, 2], color=color, lw=0.8)


def plan_figure(path: Path, scenario, plan, title: str) -> Path:
    """The search tree and the solution in 3D (like Fig. 5 of the paper): vertices yellow, edges green,
    the desired task trajectory red, the goal a star, the executed vehicle path blue."""
    fig = plt.figure(figsize=(9, 7))
    ax = fig.add_subplot(111, projection="3d")
    lim = scenario.limits
    extent = [(lim.workspace_min[i], lim.workspace_max[i]) for i in range(3)]
    # Equal scaling around the workspace and the vehicle's path; the scene is cut to that box.
    mins = np.array([e[0] for e in extent])
    maxs = np.array([e[1] for e in extent])
    if plan.success:
        base = plan.motion.q[:, :3]
        mins, maxs = np.minimum(mins, base.min(0)), np.maximum(maxs, base.max(0))
    centre, span = (mins + maxs) / 2, (maxs - mins).max() / 2
    lo = np.array([centre[0] - span, centre[1] - span, max(centre[2] - span, mins[2] - 0.1)])
    hi = centre + span
    draw_scene(ax, scenario, extent, view=(lo, hi))
    if plan.tree_vertices is not None:
        for edge in plan.tree_edges:
            edge = np.asarray(edge)
            if edge.shape[0]:
                ax.plot(edge[:, 0], edge[:, 1], edge[:, 2], color="tab:green", lw=0.5, alpha=0.7)
        v = plan.tree_vertices
        ax.scatter(v[:, 0], v[:, 1], v[:, 2], color="gold", s=4)
    if plan.success:
        tip = plan.trajectory.tip
        ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], color="red", lw=2.0, label="desired tip trajectory")
        base = plan.motion.q[:, :3]
        ax.plot(base[:, 0], base[:, 1], base[:, 2], color="tab:blue", lw=1.0, label="vehicle (predicted)")
    if plan.goal is not None:
        ax.scatter(*plan.goal, color="red", marker="*", s=120, label="goal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
