"""The root of a replan made while the robot brakes (Algorithm 1 line 1 at a predicted closed-loop state).

A plan canceled at time t_c (a scene change made the rest of it invalid) is braked by the controller along its own
path (core/control/braking.py: its reference slowed down in time to rest within T_b) and then held where it rests.
A new search need not wait for that rest: the closed loop of Sec. V is deterministic, so the state the robot will
have at a chosen instant t_r after the cancel is predicted by simulating it from a measured state along the same
reference (the plan's before t_c, the braked one after, resting after t_c + T_b), as the robot runs it: on a loop
that does not stop at a violation (`prediction_loop`; a short braking may saturate rotors for a few tens of ms,
the plant clips them as the real one does). The tree's root is that state:
the task at rest when t_r >= t_c + T_b, the vehicle and the arm possibly still settling in the null space (the root
carries their velocities). The new plan starts at t_r itself, not shifted in time, so the closed loop executing it
is the one the search simulated. The prediction's one approximation is the controller's internal state at the
measured instant (taken at the measured state, ControllerState.at, as a controller reset does); `start_deviation`
measures the prediction against the state measured at t_r.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.control.braking import BrakingReference
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState, SimulationConfig, SimulationResult


@dataclass(frozen=True)
class BrakedRoot:
    """The predicted closed-loop state at `time` (t_r) and the motion from the measured state to it (its
    `violation` the first check it broke, if any: the root itself is checked by the planner as every start)."""
    state: ClosedLoopState
    time: float
    braking: BrakingReference
    motion: SimulationResult


def prediction_loop(scenario) -> ClosedLoop:
    """The scenario's closed loop with a simulator that records past violations instead of stopping at them."""
    return ClosedLoop.build(scenario, config=SimulationConfig(stop_at_violation=False))


def braked_reference(reference: TaskReference, braking: BrakingReference, cancel_time: float,
                     t: np.ndarray) -> TaskReference:
    """What the controller tracks at the instants t: `reference` before the cancel, the braked one from it."""
    m = reference.y.shape[1]
    y, yd, ydd = np.empty((t.shape[0], m)), np.empty((t.shape[0], m)), np.empty((t.shape[0], m))
    before = t < cancel_time
    if np.any(before):
        y[before], yd[before], ydd[before] = reference.interpolate(t[before])
    for k in np.flatnonzero(~before):
        y[k], yd[k], ydd[k] = braking.interpolate(float(t[k] - cancel_time))
    return TaskReference(t, y, yd, ydd)


def braked_root(loop, reference: TaskReference, cancel_time: float, measured: ClosedLoopState, time: float,
                control_period: float) -> BrakedRoot:
    """The closed loop `loop` (core ClosedLoop, its task space the one `reference` is laid out for) from the
    `measured` state along `reference` canceled at `cancel_time` and braked as the controller brakes it (minimum
    braking time `control_period`), up to `time`, or to the braking's end when that is later (the root then has
    the task at rest, the robot possibly settling). All times on one clock (the plan's or the node's)."""
    task = loop.task_space.controller_task()
    if loop.simulator.config.stop_at_violation:
        raise ValueError("braked_root needs a loop that does not stop at violations (prediction_loop)")
    if reference.y.shape[1] != task.dim:
        raise ValueError(f"the reference has {reference.y.shape[1]} columns, the loop's task {task.names} "
                         f"{task.dim}: a plan that used flexible components is not braked here")
    dt = loop.simulator.config.dt
    braking = BrakingReference.of(reference, cancel_time, task.slice("tip_position"), control_period)
    # Algorithm 1's root is at rest in the task: never inside the braking, where the reference still moves.
    time = max(time, cancel_time + braking.duration)
    steps = int(round((time - measured.t) / dt))
    if steps < 1:
        raise ValueError(f"the root's time {time:.3f} s is not after the measured state's {measured.t:.3f} s")
    t = measured.t + np.arange(steps + 1) * dt
    motion = loop.simulator.run(measured, braked_reference(reference, braking, cancel_time, t))
    return BrakedRoot(motion.final, float(motion.final.t), braking, motion)


def start_deviation(predicted: ClosedLoopState, measured: np.ndarray) -> dict:
    """How far a measured configuration is from the predicted root: the vehicle's position [m] and attitude
    [rad], the arm joints' largest difference [rad]."""
    q, p = np.asarray(measured, dtype=float), predicted.q
    r_measured = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    r_predicted = pin.Quaternion(p[6], p[3], p[4], p[5]).toRotationMatrix()
    angle = float(np.linalg.norm(pin.log3(r_predicted.T @ r_measured)))
    return {"vehicle_m": float(np.linalg.norm(q[:3] - p[:3])), "attitude_rad": angle,
            "joints_rad": float(np.max(np.abs(q[7:] - p[7:]), initial=0.0)),
            "finite": bool(np.all(np.isfinite(q)) and math.isfinite(angle))}
