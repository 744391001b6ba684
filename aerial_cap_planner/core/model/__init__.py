"""The aerial manipulator's model (paper Sec. II): rigid-body dynamics (1), end-effector kinematics (2) and the
rotor allocation.

* `robot`: `RobotModel` (constant, like Pinocchio's `Model`) with its workspace `RobotData`;
* `actuation`: rotor geometry and the allocation matrix of the multidirectional-thrust vehicle;
* `rigid_body`: the compiled (numba) recursions the closed loop runs on, checked against Pinocchio.
"""
