"""simulator_node's plant: the engine that integrates it (native Pinocchio or MuJoCo), the wind acting on it, the
sensor the controller sees it through, and what the engine reports beyond the state (contacts).

`engine: native` is core.simulation.plant.Plant (the planner's own model, semi-implicit Euler or RK4);
`engine: mujoco` is core.physics.mujoco_plant.MujocoPlant (the robot's URDF and the scene compiled by MuJoCo, tip
contact with friction, every other contact a named collision). Disturbances (core.physics.disturbances) act on
either: the wind's force on the vehicle is added to the constant `disturbance` wrench every step, odometry and
joint states carry noise and latency; the tip pose (`end_effector_pose`) and `tip_contact_wrench` are the true ones.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from aerial_cap_planner.core.model.robot import ModelError, RobotModel
from aerial_cap_planner.core.physics import ENGINES
from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig, StateSensor, Wind, generators
from aerial_cap_planner.core.simulation.plant import Plant


class EngineError(ValueError):
    """A parameter combination the engine cannot run (named)."""


@dataclass
class ContactLog:
    """MuJoCo's contacts seen so far: collisions (contacts other than the tip on the inspection surface)."""
    onsets: int = 0                     # a pair starting to touch
    steps: int = 0                      # plant steps with at least one collision
    last: str = ""                      # the latest onset, "robot shape touches obstacle at t=..."
    current: tuple = field(default=())  # pairs touching after the last step


class SimulationEngine:
    """The node's plant and its side effects; one per node, used by the integration thread only (status values are
    read by the executor: plain numbers and strings)."""

    def __init__(self, name: str, plant, robot: RobotModel, disturbances: DisturbanceConfig, dt: float):
        self.name = name
        self.plant = plant
        self.robot = robot
        self.disturbances = disturbances
        self.dt = dt
        self.base_wrench = np.array(plant.wrench, dtype=float)
        wind_rng, sensor_rng = generators(disturbances)
        self.wind = Wind(disturbances, dt, wind_rng) if disturbances.wind else None
        self.sensor = StateSensor(disturbances, dt, sensor_rng, robot.n_arm) if disturbances.sensing else None
        self.contacts = ContactLog()
        self.wind_force = np.zeros(3)
        self.last_tip = None
        self._pending = None                # a MuJoCo model of a changed scene, swapped in at the next step
        self.scene_version = 0              # the live scene's version the plant integrates

    def use_scene(self, obstacles, version: int) -> str:
        """The live scene's obstacles for the plant (MuJoCo: compiled here, on the caller's thread, and taken at
        the next step; native: its collision check follows the node's loop already). A note for the log."""
        if self.name != "mujoco":
            self.scene_version = version
            return ""
        compiled = self.plant.compiled(tuple(obstacles))
        self._pending = (compiled, version)
        skipped = compiled[2]
        return (f"MuJoCo plant: scene version {version} compiled ({compiled[0].model.ngeom} geoms)"
                + (f"; without the point-cloud OcTree(s) {', '.join(skipped)}, which have no MuJoCo geom"
                   if skipped else ""))

    @staticmethod
    def build(name: str, scenario, plant_model: RobotModel, disturbance, integrator: str, model_error: ModelError,
              disturbances: DisturbanceConfig, dt: float, friction: float = -1.0) -> "SimulationEngine":
        """The engine `name` for the scenario; `plant_model` is the native plant's (model error applied);
        `friction` >= 0 replaces the robot YAML's contact friction (mujoco)."""
        if name not in ENGINES:
            raise EngineError(f"engine must be one of {ENGINES}, got {name!r}")
        if name == "native":
            return SimulationEngine(name, Plant(plant_model, disturbance, integrator), plant_model, disturbances, dt)
        if integrator != "euler":
            raise EngineError(f"engine mujoco integrates with MuJoCo's semi-implicit Euler; integrator {integrator!r} "
                              f"is the native engine's")
        try:
            from aerial_cap_planner.core.physics.mujoco_plant import MujocoPlant
        except ImportError as exc:       # the optional extra .[mujoco]; make install installs it
            raise EngineError(f"engine mujoco needs the mujoco package (pip install '.[mujoco]'): {exc}") from exc
        contact = scenario.robot.contact
        if friction >= 0.0:
            contact = dataclasses.replace(contact, friction=float(friction))
        # scenario.surface: the surface the tip is planned on (an inside corner's rounding, a fillet in MuJoCo)
        plant = MujocoPlant(scenario.robot, scenario.obstacles, disturbance, dt=dt, model_error=model_error,
                            contact_properties=contact, surface=scenario.surface)
        return SimulationEngine(name, plant, plant_model, disturbances, dt)

    # ------------------------------------------------------------------ every plant step
    def step(self, q: np.ndarray, v: np.ndarray, u: np.ndarray, t: float):
        """One plant step from (q, v) at time t with u: (q+, v+, u applied)."""
        pending = self._pending                 # one read: the executor may set a newer one meanwhile
        if pending is not None and pending[1] != self.scene_version:
            self.plant.adopt(pending[0])
            self.scene_version = pending[1]
        if self.wind is not None:
            velocity = self.robot.base_rotation(q) @ v[:3]
            self.wind_force = self.wind.force(velocity)
            self._set_wrench(self.base_wrench + np.concatenate([self.wind_force, np.zeros(3)]))
        q, v, _, u_applied = self.plant.step(q, v, u, self.dt)
        if self.sensor is not None:
            self.sensor.record(q, v)
        if self.name == "mujoco" and self.plant.data.ncon:
            self._log_collisions(t)
        elif self.contacts.current:
            self.contacts.current = ()
        return q, v, u_applied

    def _set_wrench(self, wrench: np.ndarray) -> None:
        if self.name == "mujoco":
            self.plant.external_wrench = wrench - self.base_wrench
        else:
            self.plant.wrench = wrench

    def _log_collisions(self, t: float) -> None:
        found = self.plant.collisions()
        pairs = tuple(c.pair for c in found)
        log = self.contacts
        if pairs:
            log.steps += 1
            new = [c for c in found if c.pair not in log.current]
            if new:
                log.onsets += len(new)
                log.last = f"{new[0]} at t={t:.3f} s"
        log.current = pairs

    def reset(self) -> None:
        """Back to the initial state: the sensor forgets the old states."""
        if self.sensor is not None:
            self.sensor.reset()

    # ------------------------------------------------------------------ what the node publishes
    def measured(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The state odom and joint_states carry (the true one without sensing errors)."""
        return (q, v) if self.sensor is None else self.sensor.measure(q, v)

    def collision_text(self, q: np.ndarray, t: float, checker) -> str:
        """The collision at the state just integrated: MuJoCo's contacts, or the planner's checker (native)."""
        if self.name == "mujoco":
            pairs = self.contacts.current
            return f"collision at t={t:.3f} s: {pairs[0][0]} touches {pairs[0][1]}" if pairs else ""
        pair = checker.first_collision(q)
        return f"collision at t={t:.3f} s: {pair[0]} touches {pair[1]}" if pair else ""

    def tip_contact(self):
        """MuJoCo's TipContact of the last step (kept for the status); None for the native engine (no contact
        model). Integration thread only: MjData is not read while another thread steps it."""
        if self.name != "mujoco":
            return None
        self.last_tip = self.plant.tip_contact()
        return self.last_tip

    def status_values(self) -> dict:
        values = dict(engine=self.name, plant_scene_version=self.scene_version)
        if self.name == "mujoco":
            log = self.contacts
            tip = self.last_tip
            values.update(collisions=log.onsets, collision_time=log.steps * self.dt, last_collision=log.last or "none",
                          touching="; ".join(f"{a} touches {b}" for a, b in log.current) or "none",
                          tip_in_contact=str(tip is not None and tip.touching).lower(),
                          tip_normal_force=tip.normal_force if tip is not None else 0.0,
                          tip_tangential_force=tip.tangential_force if tip is not None else 0.0)
        if self.wind is not None:
            values.update(wind_speed=float(np.linalg.norm(self.wind.air_velocity())),
                          wind_force=float(np.linalg.norm(self.wind_force)))
        return values
