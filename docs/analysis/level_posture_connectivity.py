"""Is there a path of level rest postures from a scenario's start to its goal? (docs/planner.md, vertical_wall)

For a pointing task on a vertical plane the last link must be normal to the plane; with the vehicle level
(the controller's attitude objective, roll = pitch = 0, nominal yaw) the only freedom left at a given tip position
is the first arm joint q1 (q2 = -q1 keeps the last link horizontal). This script grids (e2, e1, q1) -- the
surface coordinates and q1 -- checks every cell with the planner's own rest-state test (joint limits, collisions
with the scenario's clearance, manipulability: ClosedLoop.state_problem), and searches the free cells for a
6-connected path from the free cells at the start's tip to any free cell at the goal. A grid answer, not a
proof: passages narrower than a cell can be missed, and a path of cells is not yet a dynamically feasible motion.

`--pitch P` holds the vehicle pitched by P rad instead (positive nose down; q2 = -q1 - P keeps the last link
horizontal), an attitude the controller does not take by itself: what a vehicle-pitch task would allow.

    python docs/analysis/level_posture_connectivity.py --scenario vertical_wall [--clearance 0.05] [--step 0.02]
        [--pitch 0.0]
"""
from __future__ import annotations

import argparse
import time
from collections import deque

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.commands.plan import apply_clearance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="vertical_wall")
    parser.add_argument("--clearance", type=float, default=None)
    parser.add_argument("--step", type=float, default=0.02, help="cell size in m (surface) and rad (q1)")
    parser.add_argument("--pitch", type=float, default=0.0, help="vehicle pitch held [rad], positive nose down")
    args = parser.parse_args()
    scenario = apply_clearance(load_scenario(args.scenario), args.clearance)
    if not scenario.pointing or scenario.surface.kind != "plane":
        raise SystemExit("this analysis is for pointing tasks on a plane")
    loop = ClosedLoop.build(scenario)
    robot = scenario.robot
    data = robot.create_data()
    surface = scenario.tip_surface
    start = loop.start_state().q
    lim = scenario.limits
    axes = [np.arange(lim.region_min[k], lim.region_max[k] + 1e-9, args.step) for k in range(2)]
    q1s = np.arange(robot.arm.lower[0], robot.arm.upper[0] + 1e-9, args.step)
    # One configuration per q1 at the start's yaw pitched by --pitch, the last link at the start's angle to the
    # wall (q2 = -q1 - pitch + the start's q1 + q2), with the base at the origin, and its tip offset: a cell only
    # moves the base.
    attitude = pin.Quaternion(robot.base_rotation(start) @ pin.rpy.rpyToMatrix(0.0, args.pitch, 0.0)).coeffs()
    postures = []
    for q1 in q1s:
        q = start.copy()
        q[:3] = 0.0
        q[3:7] = attitude
        q[7], q[8] = q1, -q1 - args.pitch + (start[7] + start[8])
        postures.append((q, robot.end_effector(data, q).position))
    began = time.perf_counter()
    free = np.zeros((len(axes[0]), len(axes[1]), len(q1s)), dtype=bool)
    for i, a in enumerate(axes[0]):
        for j, b in enumerate(axes[1]):
            tip = surface.point(np.array([a, b]))
            for k, (posture, offset) in enumerate(postures):
                q = posture.copy()
                q[:3] = tip - offset
                free[i, j, k] = loop.state_problem(q) is None
    print(f"{free.size} cells checked in {time.perf_counter() - began:.0f} s, {free.mean() * 100:.1f} % free")
    s_start = surface.coordinates(robot.end_effector(data, start).position)
    s_goal = surface.coordinates(scenario.goal)
    cell = tuple(int(np.argmin(abs(axes[k] - s_start[k]))) for k in range(2)) + (int(np.argmin(abs(q1s - start[7]))),)
    goal_cell = tuple(int(np.argmin(abs(axes[k] - s_goal[k]))) for k in range(2))
    print(f"free q1 at the start's tip: {np.round(q1s[free[cell[:2]]], 2).tolist()} (the start's q1 "
          f"{start[7]:.2f}); free q1 at the goal: {np.round(q1s[free[goal_cell]], 2).tolist()}")
    seen = np.zeros_like(free)
    seen[cell[:2]] = free[cell[:2]]
    queue = deque(cell[:2] + (int(k),) for k in np.flatnonzero(free[cell[:2]]))
    while queue:
        c = queue.popleft()
        for axis in range(3):
            for step in (-1, 1):
                n = list(c)
                n[axis] += step
                n = tuple(n)
                if 0 <= n[axis] < free.shape[axis] and free[n] and not seen[n]:
                    seen[n] = True
                    queue.append(n)
    reached = seen[goal_cell].any()
    reach_e1 = axes[0][seen.any(axis=(1, 2))]
    span = f"{reach_e1.min():.2f}..{reach_e1.max():.2f}" if reach_e1.size else "none"
    print(f"cells reachable from the start: {int(seen.sum())}; surface coordinate 1 reached {span}; "
          f"goal reached: {'YES' if reached else 'NO'}")


if __name__ == "__main__":
    main()
