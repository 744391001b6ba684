"""Frame names and time stamps shared by every message conversion."""
from __future__ import annotations


from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Vector3
from rosgraph_msgs.msg import Clock


WORLD_FRAME = "world"
BASE_FRAME = "base_link"
END_EFFECTOR_FRAME = "end_effector"
TIP_JOINT = "end_effector"       # joint_names entry of the tip in a reference trajectory
BASE_JOINT = "base_link"         # optional entry carrying base height / yaw


def time_msg(t: float) -> Time:
    """builtin_interfaces/Time of t seconds (t >= 0)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_msg(t: float) -> Duration:
    ns = int(round(t * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(stamp) -> float:
    """Seconds of a builtin_interfaces Time or Duration."""
    return stamp.sec + 1e-9 * stamp.nanosec


def stamp_nanoseconds(stamp) -> int:
    """Integer nanoseconds of a builtin_interfaces Time: exact, for matching stamps."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def clock_msg(t: float) -> Clock:
    return Clock(clock=time_msg(t))


def vector3_msg(x) -> Vector3:
    return Vector3(x=float(x[0]), y=float(x[1]), z=float(x[2]))
