"""`aerial-cap view PLAN.json`: the plan in 3-D as one self-contained HTML page (aerial_cap_planner.viz).

The scene (every obstacle, the inspection surface highlighted), the search tree, the predicted tip and vehicle
paths, and the robot (vehicle, rotors, arm links, tip) animated along the plan with play / pause and a time
slider. The page opens from disk in a browser: no server, no network.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from aerial_cap_planner.commands.options import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", type=Path, metavar="PLAN.json", help="a plan file written by `aerial-cap plan`")
    parser.add_argument("--out", type=Path, default=None, metavar="PAGE.html",
                        help="the page to write (default: the plan's name with .html)")
    parser.add_argument("--frames", type=int, default=150, metavar="N",
                        help="animation frames at most, evenly spread over the plan (default 150; the page grows "
                             "by about 6 KB per frame)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed, x real time (default 1)")


def run(args) -> int:
    from aerial_cap_planner.viz.figure import ViewOptions, view_figure
    from aerial_cap_planner.viz.page import write_page
    from aerial_cap_planner.viz.plan_file import PlanFileError, plan_view, read_plan

    try:
        options = ViewOptions(max_frames=args.frames, speed=args.speed)
    except ValueError as exc:
        fail(f"--frames / --speed: {exc}")
    try:
        view = plan_view(read_plan(args.plan))
    except PlanFileError as exc:
        fail(str(exc))
    figure = view_figure(view.scene, view.motion, view.paths, view.trees, view.markers, options=options)
    out = args.out if args.out is not None else args.plan.with_suffix(".html")
    page = write_page(figure, out, view.title, view.lines)
    for note in view.scene.notes:
        print(f"note: {note}")
    print(f"wrote {page.path} ({page.bytes / 1e6:.2f} MB, {page.frames} animation frames); open it in a browser")
    return 0
