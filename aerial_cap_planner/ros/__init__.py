"""The ROS 2 side: thin simulator, controller, planner and viz nodes over `core`, their shared runtime and the
message conversions (README.md beside this file lists the modules)."""
