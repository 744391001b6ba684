"""How far from a vertical inspected wall can each robot shape stay, at any attitude the vehicle can hold?

For a pointing task on a vertical plane the last link is normal to the wall. The vehicle is then still free to
pitch (about its arm's joint axis, the arm's q1 + q2 compensating: the last link's world angle is pitch + q1 + q2)
and to roll about the wall's normal, not only to hover level as the controller's attitude objective asks. This
script grids every such rest posture (pitch, roll, q1) and keeps those a rest state allows: the arm within its
joint limits and above the manipulability threshold, and the hover inputs (u = G^-1 g(q), eq. (1) at rest) within
the rotors' [f_min, f_max].

Over the kept postures it reports, for every robot shape, its largest *standoff*: the distance from the wall's
plane to the shape when the tip touches the wall (the tip centre on the plane offset by the tip radius), in the
posture that keeps the shape farthest from it. A shape that must cross the height band of a ledge protruding P
from the wall while facing it (the ledge runs on beside it) needs a posture with standoff >= P + clearance: the
ledge's face is the obstacle surface in front of the shape for the whole crossing.

With `--tip X Y Z` it also reports, at that tip position, the best clearance over the kept postures (the
scenario's collision checker, the tip's contact with the wall excepted), split by whether the vehicle's centre
is below or above `--split` (m), which tells on which side of a ledge the vehicle can be with the tip there.

A grid answer (a finer posture between two grid values can be missed; `--step` refines it) over rest postures
only: a motion can pass through attitudes the rotors cannot hold at rest, but only briefly, and the whole body
must stay clear for the whole crossing.

    python docs/analysis/wall_standoff.py --scenario vertical_wall [--clearance C] [--step 0.01]
        [--tip 1.985 0.3 1.30 --split 1.45]   (the tip centre is one tip radius, 0.015 m, off the wall)
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from aerial_cap_planner.commands.plan import apply_clearance
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop


def support(kind: str, dims: tuple[float, ...], rotation: np.ndarray, u: np.ndarray) -> float:
    """max over the shape of u . (x - centre), for a unit u: how far the shape reaches along u."""
    local = rotation.T @ u
    if kind == "sphere":
        return dims[0]
    if kind == "box":
        return float(0.5 * np.abs(local) @ np.asarray(dims))
    radius, half = dims[0], 0.5 * dims[1]
    along = abs(local[2])
    if kind == "capsule":
        return radius + half * along
    return radius * np.sqrt(max(0.0, 1.0 - along * along)) + half * along


def wall_postures(loop: ClosedLoop, yaw: float, step: float):
    """Rest postures (q with the base at the origin, tip position) with the last link along the wall's inward
    normal, over pitch x roll x q1 in steps of `step` rad (roll 2.5 x coarser), that a rest state allows."""
    robot = loop.plant_model
    data = robot.create_data()
    lower, upper = robot.arm.lower, robot.arm.upper
    f_min, f_max = robot.actuation.f_min, robot.actuation.f_max
    n_rotors = robot.actuation.count
    heading = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
    along = heading[:, 0]                            # the wall's inward normal: the arm's heading
    kept = []
    for pitch in np.arange(-0.8, 0.8 + 1e-9, step):
        for roll in np.arange(-0.6, 0.6 + 1e-9, 2.5 * step):
            rotation = pin.AngleAxis(roll, along).matrix() @ heading @ pin.rpy.rpyToMatrix(0.0, pitch, 0.0)
            quaternion = pin.Quaternion(rotation).coeffs()
            for q1 in np.arange(lower[0], upper[0] + 1e-9, step):
                q2 = -pitch - q1
                if not lower[1] <= q2 <= upper[1]:
                    continue
                q = np.concatenate([np.zeros(3), quaternion, [q1, q2]])
                if robot.arm_manipulability(data, q) < robot.limits.manipulability:
                    continue
                u = robot.hover_inputs(data, q)[:n_rotors]
                if u.min() < f_min or u.max() > f_max:
                    continue
                kept.append((q, robot.end_effector(data, q).position, pitch, roll, q1))
    return kept


def standoffs(loop: ClosedLoop, postures, wall_normal: np.ndarray) -> dict[str, tuple[float, tuple]]:
    """For every robot shape its largest distance to the wall over the postures, with the tip centre one tip
    radius from the wall, and the (pitch, roll, q1) attaining it."""
    robot = loop.plant_model
    model = robot.model
    data = model.createData()
    tip_radius = max((s.dims[0] for s in robot.collision_shapes if s.tool_tip), default=0.0)
    best: dict[str, tuple[float, tuple]] = {}
    for q, tip, pitch, roll, q1 in postures:
        pin.framesForwardKinematics(model, data, q)
        for shape in robot.collision_shapes:
            if shape.tool_tip:
                continue
            placement = data.oMf[model.getFrameId(shape.link)] * shape.placement
            # wall_normal points out of the wall, into free space.
            distance = float(wall_normal @ (placement.translation - tip)) + tip_radius - \
                support(shape.kind, shape.dims, placement.rotation, -wall_normal)
            if shape.name not in best or distance > best[shape.name][0]:
                best[shape.name] = (distance, (round(float(pitch), 3), round(float(roll), 3), round(float(q1), 3)))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="vertical_wall")
    parser.add_argument("--clearance", type=float, default=None)
    parser.add_argument("--step", type=float, default=0.01, help="grid step of pitch and q1 [rad] (roll: 2.5 x)")
    parser.add_argument("--tip", type=float, nargs=3, metavar=("X", "Y", "Z"), action="append", default=[],
                        help="a tip position on the wall at which to report the best clearance (repeatable)")
    parser.add_argument("--split", type=float, default=None,
                        help="with --tip: report below/above this height of the vehicle's centre separately")
    args = parser.parse_args()
    scenario = apply_clearance(load_scenario(args.scenario), args.clearance)
    surface = scenario.surface
    if not scenario.pointing or surface.kind != "plane" or abs(float(surface.normal[2])) > 1e-9:
        raise SystemExit("this analysis is for pointing tasks on a vertical plane")
    loop = ClosedLoop.build(scenario)
    normal = np.asarray(surface.normal, dtype=float)
    yaw = float(np.arctan2(-normal[1], -normal[0]))
    began = time.perf_counter()
    postures = wall_postures(loop, yaw, args.step)
    if not postures:
        raise SystemExit("no rest posture keeps the last link normal to the wall")
    pitches = np.array([p[2] for p in postures])
    rolls = np.array([p[3] for p in postures])
    print(f"{len(postures)} rest postures with the last link normal to the wall ({time.perf_counter() - began:.0f} s):"
          f" pitch {pitches.min():+.2f}..{pitches.max():+.2f} rad, roll {rolls.min():+.2f}..{rolls.max():+.2f} rad"
          f" (level: pitch = roll = 0)")
    print(f"largest standoff from the wall, tip touching it (clearance {scenario.clearance:.3f} m):")
    for name, (distance, at) in standoffs(loop, postures, normal).items():
        print(f"  {name:8s} {distance:.4f} m at (pitch, roll, q1) = {at}: can cross a ledge protruding up to "
              f"{distance - scenario.clearance:.4f} m")
    for tip in args.tip:
        target = np.asarray(tip)
        best: dict[str, tuple[float, tuple]] = {}
        for q, offset, pitch, roll, q1 in postures:
            placed = q.copy()
            placed[:3] = target - offset
            distance, pair = loop.checker.clearance_at(placed)
            side = "all" if args.split is None else ("below" if placed[2] < args.split else "above")
            if side not in best or distance > best[side][0]:
                best[side] = (distance, (round(float(pitch), 3), round(float(roll), 3), round(float(q1), 3),
                                         round(float(placed[2]), 3), pair))
        for side, (distance, at) in sorted(best.items()):
            where = "" if side == "all" else f", vehicle centre {side} {args.split} m"
            print(f"tip at {tip}{where}: best clearance {distance:.4f} m at (pitch, roll, q1, z, pair) = {at}")


if __name__ == "__main__":
    main()
