"""The mission figure: the scene with every inspection surface, the targets numbered in the visiting order, and the
tip's predicted path coloured by phase (slide, flight, dwell)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aerial_cap_planner.plots import draw_scene  # noqa: E402

# The legs' phases as the figure groups them: in contact moving (the planner's slide and the settle onto the
# target), in free flight (retract, flight, approach) and holding still in contact.
PHASE_GROUPS = {"contact": "slide", "settle": "slide", "retract": "flight", "flight": "flight",
                "approach": "flight", "dwell": "dwell"}
# colour and line width (dwell: the area of its ring marker)
GROUP_STYLE = {"slide": ("tab:blue", 1.8), "flight": ("tab:orange", 1.2), "dwell": ("tab:red", 120.0)}


def mission_figure(path: Path, mission, result, title: str) -> Path:
    """Scene (every inspection surface green), targets numbered in the visiting order (unreached ones grey),
    the start a black square, the tip path coloured by PHASE_GROUPS."""
    scenario = mission.scenario
    names = set(scenario.surface_names)
    shown = replace(scenario, obstacles=tuple(replace(o, inspection=o.name in names) for o in scenario.obstacles))
    fig = plt.figure(figsize=(10, 7.5))
    ax = fig.add_subplot(111, projection="3d")
    lim = scenario.limits
    lo, hi = lim.workspace_min.copy(), lim.workspace_max.copy()
    for segment in result.segments:
        base = segment.motion.q[:, :3]
        lo, hi = np.minimum(lo, base.min(0)), np.maximum(hi, base.max(0))
    extent = [(lo[i], hi[i]) for i in range(3)]
    draw_scene(ax, shown, extent, view=(lo - 0.05, hi + 0.05))
    labelled = set()
    for segment in result.segments:
        group = PHASE_GROUPS[segment.phase]
        color, width = GROUP_STYLE[group]
        tip = segment.motion.tip
        label = group if group not in labelled else None
        labelled.add(group)
        if group == "dwell":            # the tip holds still: a ring where it does
            ax.scatter(*tip.mean(axis=0), s=width, facecolors="none", edgecolors=color, linewidths=1.5, label=label)
        else:
            ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], color=color, lw=width, label=label)
    ax.scatter(*mission.start.tip, color="black", marker="s", s=40, label="start")
    for outcome in result.outcomes:
        point = (mission.return_to.tip if outcome.name not in {t.name for t in mission.targets}
                 else mission.target(outcome.name).point.tip)
        color = "black" if outcome.reached else "0.6"
        ax.scatter(*point, color=color, marker="o" if outcome.reached else "x", s=25)
        ax.text(point[0], point[1], point[2] + 0.06, str(outcome.order + 1), color=color, fontsize=8)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
