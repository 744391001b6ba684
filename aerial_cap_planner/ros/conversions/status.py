"""Diagnostic status and tracking-error messages."""
from __future__ import annotations


import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped


from aerial_cap_planner.ros.conversions.frames import WORLD_FRAME, time_msg, vector3_msg


def vector3_stamped_msg(x: np.ndarray, t: float, frame: str = WORLD_FRAME) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = frame
    msg.vector = vector3_msg(x)
    return msg


LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


def diagnostic_status(name: str, message: str, values: dict, level: str = "ok",
                      hardware_id: str = "") -> DiagnosticStatus:
    """DiagnosticStatus with `values` as KeyValue pairs (floats with 6 significant digits)."""
    def text(value):
        if isinstance(value, float):
            return f"{value:.6g}"
        return str(value)
    return DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=text(v)) for k, v in values.items()])


def status_values(msg: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.values}
