"""The valid rest postures of a wall scene over (pitch, height above the tip, tip position), and their connectivity.

With the tip on the wall, the last link normal to it, the vehicle's pitch and its height held by the controller's
task (the flexible components the planner takes on a wall, core/planning/wall_posture.py), the rest configuration
is one per (pitch, dh); on a plane it moves rigidly with the tip. This script solves it once per (pitch, dh) at the
start's tip (`ClosedLoop.rest_state`, the arm's joint limits and manipulability checked there) and checks it moved
to every tip point of a grid of the task region (`CollisionChecker.free_translated`: collisions and the margin), then

* labels the 4-D set of valid (pitch, dh, e2, e1) cells (face neighbours) and says whether the start's and the
  goal's cells are joined, and prints the shortest such path;
* prints, per (pitch, dh), whether that one posture alone joins the start's tip to the goal's (the start and the
  goal cells counted free, as the lead does);
* with `--band E2 E1`, the slack of the rest at that tip point: min(clearance - margin [mm], manipulability -
  limit [1e-4 m^2]) per (pitch, dh) in 2.5 mm steps of dh.

A grid answer: passages narrower than a cell can be missed, and a path of rest postures is not yet a motion.

    python docs/analysis/wall_rest_postures.py [--scenario vertical_wall] [--clearance 0.05] [--band 0.3 1.294]
"""
from __future__ import annotations

import argparse
import time
from collections import deque

import numpy as np
from scipy import ndimage

from aerial_cap_planner.commands.plan import apply_clearance
from aerial_cap_planner.core.planning.guide import _Posture
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError

NAMES = ("base_pitch", "base_height")


def rest(loop, tip, pitch, height, guess):
    try:
        return loop.rest_state(tip, guess=guess, speed_tolerance=1e-4, extras=np.array([pitch, height])).q
    except StartStateError:
        return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="vertical_wall")
    parser.add_argument("--clearance", type=float, default=None)
    parser.add_argument("--band", type=float, nargs=2, metavar=("E2", "E1"), default=None,
                        help="print the rest's slack per (pitch, dh) at this tip point (surface coordinates)")
    args = parser.parse_args()
    scenario = apply_clearance(load_scenario(args.scenario), args.clearance)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    robot = loop.plant_model
    tip0 = robot.end_effector(robot.create_data(), start.q).position
    space = loop.task_space
    loop.set_task_space(space.with_extra(NAMES[0]).with_extra(NAMES[1]))
    pitches = np.round(np.arange(-0.30, 0.3001, 0.02), 3)
    dhs = np.round(np.arange(0.04, 0.42, 0.01), 3)
    lim = scenario.limits
    e1 = np.round(np.arange(lim.region_min[0], lim.region_max[0] + 1e-9, 0.025), 3)
    e2 = np.round(np.arange(lim.region_min[1], lim.region_max[1] + 1e-9, 0.05), 3)
    s = np.stack(np.meshgrid(e1, e2, indexing="ij"), axis=-1).reshape(-1, 2)
    offsets = scenario.tip_surface.point(s) - scenario.tip_surface.point(space.coordinates(tip0))
    valid = np.zeros((len(pitches), len(dhs), len(e1), len(e2)), dtype=bool)
    t0 = time.perf_counter()
    for i, pitch in enumerate(pitches):
        guess = None
        for j, dh in enumerate(dhs):
            height = tip0[2] + dh
            g = guess if guess is not None else _Posture(NAMES, np.array([pitch, height])).guess(start.q)
            q = rest(loop, tip0, pitch, height, g)
            if q is None:
                continue
            guess = q
            if abs(q[2] - height) > 1e-3 or loop.arm_problem(q) is not None:
                continue
            valid[i, j] = loop.checker.free_translated(q, offsets).reshape(len(e1), len(e2))
    print(f"{args.scenario}, margin {loop.checker.margin} m: {valid.sum()} valid cells of {valid.size} "
          f"(pitch {pitches[0]}..{pitches[-1]} step 0.02 rad, dh {dhs[0]}..{dhs[-1]} step 0.01 m, "
          f"e1 step 0.025 m, e2 step 0.05 m), {time.perf_counter() - t0:.1f} s")

    def cell(s_, pitch, dh):
        return (int(np.argmin(abs(pitches - pitch))), int(np.argmin(abs(dhs - dh))),
                int(np.argmin(abs(e1 - s_[0]))), int(np.argmin(abs(e2 - s_[1]))))

    s_start = space.coordinates(tip0)
    s_goal = space.coordinates(scenario.goal)
    pitch0 = float(-np.arcsin(np.clip(robot.base_rotation(start.q)[2, 0], -1, 1)))
    c0 = cell(s_start, pitch0, start.q[2] - tip0[2])
    labels, count = ndimage.label(valid)
    gi, gj = cell(s_goal, 0, 0)[2:]
    joined = labels[c0] > 0 and np.any(labels[:, :, gi, gj] == labels[c0])
    print(f"start cell valid: {bool(valid[c0])}; {count} components; start and goal joined: {bool(joined)}")
    if joined:
        parent, queue, end = {c0: None}, deque([c0]), None
        moves = [tuple(np.eye(4, dtype=int)[a] * sign) for a in range(4) for sign in (1, -1)]
        while queue:
            c = queue.popleft()
            if c[2:] == (gi, gj):
                end = c
                break
            for m in moves:
                n = tuple(np.add(c, m))
                if all(0 <= n[a] < valid.shape[a] for a in range(4)) and valid[n] and n not in parent:
                    parent[n] = c
                    queue.append(n)
        path = []
        while end is not None:
            path.append(end)
            end = parent[end]
        print("shortest path (every 4th cell): e1, e2, pitch, dh")
        for c in path[::-1][::4]:
            print(f"  {e1[c[2]]:6.3f} {e2[c[3]]:6.2f} {pitches[c[0]]:6.2f} {dhs[c[1]]:5.2f}")
    si, sj = c0[2:]
    print(f"one posture alone joins the start's tip to the goal's ('#'; '.': valid somewhere), dh {dhs[0]}..")
    for i, pitch in enumerate(pitches):
        row = []
        for j in range(len(dhs)):
            v = valid[i, j].copy()
            v[si, sj] = v[gi, gj] = True
            lab, _ = ndimage.label(v, structure=np.ones((3, 3)))
            row.append("#" if lab[si, sj] == lab[gi, gj] else ("." if valid[i, j].any() else " "))
        print(f"  {pitch:6.2f} " + "".join(row))
    if args.band is not None:
        tip = scenario.tip_surface.point(np.array([args.band[1], args.band[0]]))
        tip = tip0 + (tip - scenario.tip_surface.point(space.coordinates(tip0)))
        data = robot.create_data()
        fine = np.arange(0.115, 0.1701, 0.0025)
        print(f"slack at tip {np.round(tip, 3).tolist()}: min(clearance - margin [mm], manipulability - limit "
              f"[1e-4 m^2]), 'jl' a joint limit; dh {fine[0]:.4f}..{fine[-1]:.4f} step 0.0025")
        for pitch in np.arange(-0.24, -0.135, 0.02):
            row = []
            for dh in fine:
                guess = _Posture(NAMES, np.array([pitch, tip[2] + dh])).guess(start.q)
                guess[:3] += tip - tip0
                q = rest(loop, tip, pitch, tip[2] + dh, guess)
                if q is None or loop.plant_model.arm.lower[0] > q[7]:
                    row.append("  jl")
                    continue
                distance = loop.checker.clearance_at(q)[0]
                w = robot.arm_manipulability(data, q)
                slack = min((distance - loop.checker.margin) * 1e3, (w - robot.limits.manipulability) * 1e4)
                row.append(f"{slack:4.0f}")
            print(f"  {pitch:6.2f} " + " ".join(row))


if __name__ == "__main__":
    main()
