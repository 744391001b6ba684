"""The compare report's figures: executed paths (top view), tip tracking errors, NSB against the plan."""
from __future__ import annotations

from pathlib import Path

COLORS = {"control-aware": "tab:red", "nsb": "tab:purple", "kinematic": "tab:blue", "kinematic+vehicle": "tab:cyan",
          "kinematic-joint": "tab:green", "kinodynamic-RRT": "tab:orange", "kinodynamic-KPIECE1": "tab:brown",
          "kinodynamic-EST": "tab:olive"}


def _footprints(scenario):
    """Top-view polygons (x, y) of the obstacles: (polygon, is_inspection, top height)."""
    import numpy as np
    from scipy.spatial import ConvexHull
    shapes = []
    for o in scenario.obstacles:
        if o.kind == "plane":
            continue
        R, c = o.placement.rotation, o.placement.translation
        if o.kind == "box":
            half = np.asarray(o.size) / 2
            pts = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        elif o.kind in ("sphere", "capsule", "mesh"):
            pts = o.surface_triangles()[0]
        else:
            r, L = o.size
            a = np.linspace(0, 2 * np.pi, 33)[:-1]
            ring = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(a)], axis=1)
            pts = np.vstack([ring + [0, 0, -L / 2], ring + [0, 0, L / 2]])
        world = pts @ R.T + c
        hull = ConvexHull(world[:, :2])
        shapes.append((world[hull.vertices, :2], o.inspection, float(world[:, 2].max()), o.name))
    return sorted(shapes, key=lambda shape: shape[2])     # drawn bottom-up


def _draw_top(ax, scenario):
    from matplotlib.patches import Polygon
    for poly, inspection, top, name in _footprints(scenario):
        ax.add_patch(Polygon(poly, closed=True, facecolor="tab:green" if inspection else "0.6",
                             alpha=0.25 if inspection else 0.55, edgecolor="0.3", lw=0.6))
    lim = scenario.limits
    ax.set_xlim(lim.workspace_min[0] - 0.4, lim.workspace_max[0] + 0.4)
    ax.set_ylim(lim.workspace_min[1] - 0.6, lim.workspace_max[1] + 0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _representative(records, method, scenario):
    """The run a figure shows: the first seed with a plan (and a nominal execution), successful or not."""
    rows = sorted((r for r in records if r["method"] == method and r["scenario"] == scenario and r["planned"]
                   and r["trace_nominal"]), key=lambda r: r["seed"])
    return rows[0] if rows else None


def paths_figure(path: Path, scenario, records, methods, goal) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, ax = plt.subplots(figsize=(10, 7))
    _draw_top(ax, scenario)
    for method in methods:
        r = _representative(records, method, scenario.name)
        if r is None:
            continue
        tr = r["trace_nominal"]
        tip, base = np.array(tr["tip"]), np.array(tr["base"])
        ok = "ok" if r["nominal"]["success"] else (r["nominal"]["violation_kind"] or "goal not reached")
        ax.plot(tip[:, 0], tip[:, 1], color=COLORS.get(method, "k"), lw=1.8,
                label=f"{method} tip (seed {r['seed']}, {ok})")
        ax.plot(base[:, 0], base[:, 1], color=COLORS.get(method, "k"), lw=0.8, ls="--", alpha=0.8)
        ax.plot(*tip[-1, :2], "o", color=COLORS.get(method, "k"), ms=5)
    start = np.array(next((r["trace_nominal"]["tip"][0] for r in records if r["scenario"] == scenario.name
                           and r.get("trace_nominal")), [np.nan, np.nan]))
    ax.plot(*start[:2], "ks", ms=8, label="start")
    ax.plot(*goal[:2], "r*", ms=14, label="goal")
    ax.set_title(f"{scenario.name}: executed tip paths (solid) and vehicle paths (dashed), nominal plant, top view")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def tracking_figure(path: Path, scenario_names, records, methods) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, axes = plt.subplots(len(scenario_names), 1, figsize=(10, 3.2 * len(scenario_names)), squeeze=False)
    for ax, name in zip(axes[:, 0], scenario_names):
        for method in methods:
            r = _representative(records, method, name)
            if r is None:
                continue
            for key, style in (("trace_nominal", "-"), ("trace_perturbed", "--")):
                tr = r[key]
                if not tr:
                    continue
                err = np.maximum(np.array(tr["tip_error"]) * 1000.0, 1e-6)
                ax.semilogy(tr["t"], err, style, color=COLORS.get(method, "k"), lw=1.0,
                            label=method if key == "trace_nominal" else None)
        ax.axhline(10.0, color="k", lw=0.8, ls=":")
        ax.set_ylabel("|tip error| [mm]")
        ax.set_title(f"{name}: tip tracking error (solid nominal, dashed model error + disturbance; "
                     f"dotted: the 10 mm bound)", fontsize=9)
        ax.legend(loc="lower right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def nsb_figure(path: Path, scenario, records, goal) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 5.5), gridspec_kw={"width_ratios": [1.6, 1]})
    _draw_top(ax, scenario)
    for method in ("nsb", "control-aware"):
        r = _representative(records, method, scenario.name)
        if r is None:
            continue
        tr = r["trace_nominal"]
        tip, base = np.array(tr["tip"]), np.array(tr["base"])
        c = COLORS[method]
        ax.plot(tip[:, 0], tip[:, 1], color=c, lw=2, label=f"{method}: tip")
        ax.plot(base[:, 0], base[:, 1], color=c, lw=1, ls="--", label=f"{method}: vehicle")
        ax.plot(*tip[-1, :2], "o", color=c)
        ax2.plot(tr["t"], tr["goal_distance"], color=c, label=method)
    ax.plot(*goal[:2], "r*", ms=14, label="goal")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{scenario.name}: reactive NSB versus the control-aware plan (top view)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("tip distance to the goal [m]")
    ax2.grid(alpha=0.3)
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures(out: Path, scenarios: dict, scenario_names: list[str], records: list[dict],
                  methods: list[str]) -> list[tuple[str, str]]:
    """Every figure of the report into `out`: (caption, file name), in the report's order."""
    from aerial_cap_planner.core.baselines.execution import goal_on_surface
    figures = []
    for name, scenario in scenarios.items():
        goal = goal_on_surface(scenario, scenario.goal)
        figures.append((f"{name}: executed paths of every method (the first seed with a plan; a dot marks where "
                        f"each execution ends)", paths_figure(out / f"compare_{name}_paths.png", scenario,
                                                              records, methods, goal).name))
    figures.append(("Tip tracking error over time (representative runs)",
                    tracking_figure(out / "compare_tracking.png", scenario_names, records, methods).name))
    if "u_trap" in scenarios and "nsb" in methods:
        u_trap = scenarios["u_trap"]
        figures.insert(0, ("u_trap: NSB gets trapped in the U; the control-aware plan goes around it",
                           nsb_figure(out / "compare_nsb_u_trap.png", u_trap, records,
                                      goal_on_surface(u_trap, u_trap.goal)).name))
    return figures
