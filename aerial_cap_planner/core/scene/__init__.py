"""The scene (paper Sec. III): obstacles, the inspection (constraint) surface and collision checking.

* `scenario`: scenario YAML files (obstacles, task limits, initial state);
* `surfaces`: constraint surfaces C_y and their two-coordinate charts;
* `collision`: the robot against the scene with coal.
"""
