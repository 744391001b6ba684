"""Messages of aerial_cap_interfaces: error codes, the planning statistics, execution feedback."""
from __future__ import annotations

import math

from aerial_cap_interfaces.msg import ErrorCode, PlanningStatistics

# val -> name, from the message's own constants (SUCCESS, PLANNING_FAILED, ...)
ERROR_NAMES = {getattr(ErrorCode, name): name for name in dir(ErrorCode)
               if name.isupper() and isinstance(getattr(ErrorCode, name), int)}

# PlanningStatistics field -> key of the planner's statistics (planner_status values)
_STATISTICS = {
    "planning_time": "planning_time_s", "shortcut_time": "shortcut_time_s", "core_time": "core_time_s",
    "iterations": "iterations", "accepted_nodes": "accepted_nodes", "rejected_nodes": "rejected_nodes",
    "partial_extensions": "partial_extensions", "trajectory_time": "trajectory_time_s",
    "path_length": "path_length_m", "time_share_steering": "time_share_steering",
    "time_share_collision": "time_share_collision", "time_share_neighbor": "time_share_neighbor",
    "time_share_path": "time_share_path", "time_share_guide": "time_share_guide",
    "closest_goal_distance": "closest_goal_distance_m",
    "rejections": "rejections", "enlargements": "enlargements", "shortcut_attempts": "shortcut_attempts",
    "shortcut_accepted": "shortcut_accepted", "clearance": "clearance_m", "min_clearance": "min_clearance_m",
    "settle_time": "settle_time_s", "final_speed": "final_speed", "scene_version": "scene_version",
}


def error_name(val: int) -> str:
    return ERROR_NAMES.get(int(val), f"unknown error code {val}")


def error_code_msg(val: int) -> ErrorCode:
    if int(val) not in ERROR_NAMES:
        raise ValueError(f"not an aerial_cap_interfaces/ErrorCode value: {val}")
    return ErrorCode(val=int(val))


def statistics_msg(values: dict) -> PlanningStatistics:
    """PlanningStatistics from the planner's statistics (the keys of planner_status; missing ones stay 0)."""
    msg = PlanningStatistics()
    for field, key in _STATISTICS.items():
        if key not in values:
            continue
        default = getattr(msg, field)
        value = values[key]
        if isinstance(default, str):
            setattr(msg, field, str(value))
        elif isinstance(default, int):
            setattr(msg, field, int(value))
        else:
            setattr(msg, field, float(value) if value is not None else math.nan)
    return msg


def statistics_values(msg: PlanningStatistics) -> dict:
    """The reverse: {planner_status key: value}."""
    return {key: getattr(msg, field) for field, key in _STATISTICS.items()}
