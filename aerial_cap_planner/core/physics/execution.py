"""The closed loop of paper Sec. V executed on the MuJoCo plant without ROS: the controller (nominal model, its
rate, zero-order hold) against MuJoCo's robot and scene, with the wind and the sensing errors of disturbances.py.

What `aerial-cap simulate --engine mujoco` runs. The recorded series are those of the native simulator's result
(simulator.py: every `record_every` plant steps) plus the tip's contact force and the collisions MuJoCo reports.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig, StateSensor, Wind, generators
from aerial_cap_planner.core.physics.mujoco_plant import MujocoPlant
from aerial_cap_planner.core.physics.preload import press_task


@dataclass
class PhysicsRun:
    """Recorded every `record_every` steps: time, state, inputs, executed and desired tip, contact forces."""
    t: np.ndarray
    q: np.ndarray
    u: np.ndarray              # applied (saturated)
    u_required: np.ndarray     # what the controller asked for
    tip: np.ndarray
    tip_desired: np.ndarray
    normal_force: np.ndarray   # the inspection surface on the tip [N]
    tangential_force: np.ndarray
    in_contact: np.ndarray     # bool: MuJoCo reports the tip-surface contact
    collisions: list = field(default_factory=list)   # (t, Collision) at each onset
    collision_steps: int = 0
    steps: int = 0
    wall_time: float = 0.0

    @property
    def tip_error(self) -> np.ndarray:
        return np.linalg.norm(self.tip - self.tip_desired, axis=1)

    @property
    def us_per_step(self) -> float:
        return self.wall_time / max(self.steps, 1) * 1e6


def execute_on_mujoco(loop, plant: MujocoPlant, start, reference: TaskReference, dt: float = 1e-3,
                      disturbances: DisturbanceConfig = DisturbanceConfig(), record_every: int = 10,
                      contact_preload: float = 0.0) -> PhysicsRun:
    """Track `reference` (sampled every dt) from `start` with loop.controller on `plant`; the controller sees the
    measured state (latency, noise) and the wind acts on the vehicle. `contact_preload` [m]: the controller is
    given the reference pressed this deep into the surface (preload.py); `tip_desired` stays the reference's."""
    ctrl = loop.controller
    ctrl.state = start.controller.copy()
    robot, data = ctrl.robot, ctrl.robot.create_data()
    control_every = loop.simulator.control_every
    wind_rng, sensor_rng = generators(disturbances)
    wind = Wind(disturbances, dt, wind_rng) if disturbances.wind else None
    sensor = StateSensor(disturbances, dt, sensor_rng, robot.n_arm) if disturbances.sensing else None
    packed, tip_slice = reference.packed(), ctrl.task.slice("tip_position")
    commanded = press_task(packed, ctrl.task, loop.task_space.surface, contact_preload)
    n = packed.shape[0]
    rows = []
    collisions, collision_steps, touching = [], 0, set()
    q, v = start.q.copy(), start.v.copy()
    u = u_applied = np.zeros(robot.nu)
    began = time.perf_counter()
    for k in range(n):
        if k % control_every == 0:
            q_m, v_m = (q, v) if sensor is None else sensor.measure(q, v)
            u, _ = ctrl.step(q_m, v_m, commanded[k], dt * control_every)
        if wind is not None:
            plant.external_wrench = np.concatenate([wind.force(robot.base_rotation(q) @ v[:3]), np.zeros(3)])
        q_next, v_next, _, u_applied = plant.step(q, v, u, dt)
        if plant.data.ncon:
            found = plant.collisions()
            pairs = {c.pair for c in found}
            collision_steps += bool(found)
            collisions += [(k * dt, c) for c in found if c.pair not in touching]
            touching = pairs
        else:
            touching = set()
        if k % record_every == 0 or k == n - 1:
            contact = plant.tip_contact()
            rows.append((k * dt, q, u_applied, u, robot.end_effector(data, q).position, packed[k, tip_slice],
                         contact.normal_force, contact.tangential_force, contact.touching))
        q, v = q_next, v_next
        if sensor is not None:
            sensor.record(q, v)
    wall = time.perf_counter() - began
    columns = list(zip(*rows))
    return PhysicsRun(t=start.t + np.array(columns[0]), q=np.array(columns[1]), u=np.array(columns[2]),
                      u_required=np.array(columns[3]), tip=np.array(columns[4]), tip_desired=np.array(columns[5]),
                      normal_force=np.array(columns[6]), tangential_force=np.array(columns[7]),
                      in_contact=np.array(columns[8]), collisions=collisions, collision_steps=collision_steps,
                      steps=n, wall_time=wall)
