"""ROS-free mathematics of the paper, one subpackage per concept (model, control, simulation, scene, planning,
plan, baselines); nothing here imports rclpy."""
