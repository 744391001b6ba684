"""The ROS 2 side: thin simulator, controller and planner nodes over `core`, their shared runtime and the
message conversions."""
