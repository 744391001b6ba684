"""`aerial-cap view`: the 3-D page of a plan, built from a real plan and checked in a real headless browser.

The plan comes from a short planning run on a scene with every obstacle type (`pipe_mesh_valve`, which has a plane,
a cylinder, boxes and an STL mesh, plus a sphere and a capsule under the pipe, away from the robot). The browser
is Debian's chromium (test/browser.py finds it or, as root, installs it; in CI a missing browser fails the test,
it is never skipped there).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from browser import Browser, find_chromium

PAGE_LIMIT = 5_000_000         # bytes: the bound for the demo plan's page (docs/viewing.md)
ANIMATED_FRAMES = 30           # the browser plays a page with this many frames (software WebGL is slow)


def aerial_cap(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "aerial_cap_planner.cli", *args], capture_output=True, text=True,
                            timeout=600)
    if check and result.returncode != 0:
        raise AssertionError(f"exit {result.returncode}\n{result.stdout}\n{result.stderr}")
    return result


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """plan.json of a short planning run on a scene with every obstacle type."""
    from aerial_cap_planner.core.config import package_config_dir
    folder = tmp_path_factory.mktemp("view")
    config = package_config_dir()
    scene = yaml.safe_load((config / "scenarios" / "pipe_mesh_valve.yaml").read_text())
    for obstacle in scene["obstacles"]:
        if obstacle["type"] == "mesh":
            obstacle["file"] = str(config / "meshes" / "valve_actuator.stl")
    scene["name"] = "every_obstacle_type"
    scene["obstacles"] += [
        {"name": "ball", "type": "sphere", "radius": 0.3, "position": [-0.8, 0.3, 0.35]},
        {"name": "rod", "type": "capsule", "radius": 0.08, "length": 0.8, "position": [0.8, 0.3, 0.3],
         "rpy": [0.0, 1.5707963267948966, 0.0]},
    ]
    path = folder / "every_obstacle_type.yaml"
    path.write_text(yaml.safe_dump(scene))
    aerial_cap("plan", "--scenario-file", str(path), "--seed", "3", "--time-limit", "120", "--out", str(folder))
    plan = folder / "plan.json"
    assert json.loads(plan.read_text())["success"]
    return plan


@pytest.fixture(scope="module")
def chromium(tmp_path_factory):
    path, how = find_chromium(tmp_path_factory.mktemp("chromium") / "apt.log")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the browser test, and chromium is missing: {how}")
        pytest.skip(how)
    return path


def test_the_figure_draws_every_obstacle_type_and_poses_the_robot_with_its_model(plan_file):
    from aerial_cap_planner.core.model.robot import RobotModel
    from aerial_cap_planner.viz.figure import ViewOptions, frame_indices, view_figure
    from aerial_cap_planner.viz.plan_file import plan_view, read_plan
    from aerial_cap_planner.viz.robot_geometry import RobotGeometry
    data = read_plan(plan_file)
    view = plan_view(data)
    assert {o.kind for o in view.scene.obstacles} == {"plane", "cylinder", "box", "mesh", "sphere", "capsule"}
    figure = view_figure(view.scene, view.motion, view.paths, view.trees, view.markers,
                         options=ViewOptions(max_frames=30))
    names = [trace.name for trace in figure.data]
    # All 8 bounded obstacles but the pipe are in the view box (the wall and the supports grow it), in one trace.
    assert "obstacles (7)" in names and "planes: floor" in names and "inspection surface: pipe" in names
    solid = figure.data[names.index("obstacles (7)")]
    mesh_vertices = len(next(o for o in view.scene.obstacles if o.kind == "mesh").mesh.vertices)
    assert len(solid.x) > mesh_vertices + 4 * 8            # the STL's vertices, the boxes' and the round shapes'
    assert {"tip, predicted", "vehicle, predicted", "goal", "start"} <= set(names)
    assert "search tree: %d vertices" % len(data["tree"]["vertices"]) in names

    t = np.asarray(data["robot_trajectory"]["t"])
    assert len(t) > 30 and len(figure.frames) == 30
    assert list(frame_indices(t, 30)[[0, -1]]) == [0, len(t) - 1]
    # The last frame is the plan's last configuration: its tool tip (a sphere about the end-effector frame) is
    # where the plan's predicted tip ends.
    tip_trace = [trace.name for trace in figure.data].index("robot: tool tip")
    last = figure.frames[-1].data[tip_trace]
    centre = np.array([np.mean(last.x), np.mean(last.y), np.mean(last.z)])
    assert np.linalg.norm(centre - data["robot_trajectory"]["tip"][-1]) < 1e-3
    pose = RobotGeometry(RobotModel.from_yaml()).pose(np.asarray(data["robot_trajectory"]["q"][-1]))
    assert np.linalg.norm(pose.tip - data["robot_trajectory"]["tip"][-1]) < 1e-9


def test_view_refuses_a_missing_file_and_a_file_that_is_not_a_plan(tmp_path):
    result = aerial_cap("view", str(tmp_path / "nothing.json"), check=False)
    assert result.returncode == 2 and "no such file" in result.stderr
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something else"}))
    result = aerial_cap("view", str(other), check=False)
    assert result.returncode == 2 and "not a plan file" in result.stderr
    result = aerial_cap("view", str(other), "--frames", "1", check=False)
    assert result.returncode == 2 and "max_frames" in result.stderr


def test_the_page_of_a_demo_sized_plan_is_self_contained_and_below_5_mb(plan_file, tmp_path):
    page = tmp_path / "page.html"
    result = aerial_cap("view", str(plan_file), "--out", str(page))
    assert "150 animation frames" in result.stdout
    assert page.stat().st_size <= PAGE_LIMIT
    text = page.read_text()
    # Nothing loaded from elsewhere: no external script, style sheet or image.
    assert "<script src" not in text and "<link" not in text and "<img" not in text
    assert text.count("<script") == 3          # plotly.js (packed), the figure (JSON), the page's own code


def _green_pixels(image, box) -> int:
    """Pixels of the inspection surface's green in the box (x0, y0, x1, y1) of an RGB screenshot."""
    x0, y0, x1, y1 = (int(v) for v in box)
    rgb = np.asarray(image.convert("RGB"), dtype=int)[y0:y1, x0:x1]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(np.count_nonzero((g > r + 50) & (g > b + 15)))


@pytest.mark.slow
def test_the_page_loads_draws_and_plays_to_the_last_frame_in_chromium(plan_file, chromium, tmp_path):
    from PIL import Image
    page = tmp_path / "page.html"
    aerial_cap("view", str(plan_file), "--out", str(page), "--frames", str(ANIMATED_FRAMES))

    browser = Browser(chromium, 1000, 660)
    try:
        browser.open(page.as_uri())
        state = json.loads(browser.wait_for("window.aerialCapView && (aerialCapView.ready || aerialCapView.error) "
                                            "&& JSON.stringify(aerialCapView)", 120))
        assert state == {"ready": True, "frames": ANIMATED_FRAMES, "frame": 0, "playing": False, "error": None}
        box = browser.evaluate("(() => { const r = document.querySelector('#view canvas').getBoundingClientRect();"
                               " return [r.left, r.top, r.right, r.bottom]; })()")
        assert box[2] - box[0] > 600 and box[3] - box[1] > 300
        before = Image.open(browser.screenshot(tmp_path / "first_frame.png"))
        # The WebGL canvas shows the scene: the inspection surface covers thousands of pixels (its legend swatch
        # is the only other green, a few dozen).
        assert _green_pixels(before, box) > 3000

        # Play, as a user would: a click on the play button; the animation ends on the plan's last frame.
        play = browser.evaluate("(() => { const r = document.querySelector('.updatemenu-button')"
                                ".getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        browser.click(*play)
        seen = set()

        def finished():
            frame, playing = browser.evaluate("[aerialCapView.frame, aerialCapView.playing]")
            seen.add(frame)
            return frame == ANIMATED_FRAMES - 1 and not playing

        deadline = 240.0
        began = time.monotonic()
        while not finished():
            assert time.monotonic() - began < deadline, f"the animation did not end; frames seen {sorted(seen)}"
            time.sleep(0.25)
        assert len(seen) > 5                      # it moved through the frames, it did not jump to the end
        assert browser.evaluate("document.body.dataset.frame") == str(ANIMATED_FRAMES - 1)
        after = Image.open(browser.screenshot(tmp_path / "last_frame.png"))
        # The robot moved: the pictures of the first and the last frame differ in the scene.
        x0, y0, x1, y1 = (int(v) for v in box)
        difference = np.abs(np.asarray(before.convert("RGB"), dtype=int)[y0:y1, x0:x1]
                            - np.asarray(after.convert("RGB"), dtype=int)[y0:y1, x0:x1]).sum(axis=-1)
        assert np.count_nonzero(difference > 60) > 500
        assert browser.errors == []
    finally:
        browser.close()


def test_the_run_page_of_the_demo_animates_the_executed_motion(plan_file, tmp_path):
    # An executed run as the demo has it (arrays from odometry and joint states): here the plan's own motion with
    # its quaternions scaled, as interpolated odometry leaves them (not quite unit).
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.viz.run_view import RunRecord, write_run_page
    data = json.loads(plan_file.read_text())
    motion = data["robot_trajectory"]
    q = np.asarray(motion["q"])
    q[:, 3:7] *= 0.999
    run = RunRecord(np.asarray(motion["t"]), q, np.asarray(motion["tip"]), predicted_tip=np.asarray(motion["tip"]),
                    predicted_vehicle=q[:, :3], goal=np.asarray(data["goal"]))
    page = write_run_page(tmp_path / "run.html", load_scenario("pipe"), run, "pipe: a run")
    assert page.frames == 150 and page.bytes <= PAGE_LIMIT
    assert '"name":"tip, executed"' in page.path.read_text()
