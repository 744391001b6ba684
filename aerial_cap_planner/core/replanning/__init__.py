"""Replanning while the robot still brakes: the predicted closed-loop state a new search starts from."""
from aerial_cap_planner.core.replanning.braked_root import BrakedRoot, braked_root, prediction_loop, start_deviation

__all__ = ["BrakedRoot", "braked_root", "prediction_loop", "start_deviation"]
