"""Execution in an independent physics engine: the robot's URDF and the scenario compiled by MuJoCo, contacts with
friction, and the disturbances and sensing errors of a real flight (docs/physics.md).

Nothing here is imported by the planner: the modules that need `mujoco` import it themselves.
"""

ENGINES = ("native", "mujoco")     # simulator_node `engine`: the planner's Pinocchio plant, or MuJoCo
