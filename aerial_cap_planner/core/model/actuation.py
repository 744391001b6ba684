"""Rotor geometry and the allocation matrix of the multidirectional-thrust vehicle (paper Sec. II).

Rotor i produces a force f_i >= 0 along its unit thrust axis d_i (body frame), applied at p_i, plus a
reaction (drag) torque proportional to the thrust about the same axis. The body wrench at the vehicle
CoM is therefore  w = A f_R,  A = [d_i ; p_i x d_i - s_i c_tau d_i]  (6 x n_R), which is the upper-left
block of the input matrix G(q) of eq. (1): in Pinocchio's convention the free-flyer generalized force is
exactly this body wrench, so G is constant.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.core.config import ConfigError, Section


@dataclass(frozen=True)
class Rotor:
    """One rotor of the vehicle: position, thrust direction and spin in the body frame (paper Sec. II)."""

    position: np.ndarray   # p_i in the body frame [m]
    axis: np.ndarray       # unit thrust direction d_i in the body frame
    spin: int              # +1 counter-clockwise seen from above (drag torque along -d_i), -1 clockwise


@dataclass(frozen=True)
class Actuation:
    """The rotors, their drag coefficient and thrust bounds; the allocation matrix G of (1) maps thrusts to
    the body wrench."""

    rotors: tuple[Rotor, ...]
    drag_coefficient: float   # c_tau [m]: drag torque per newton of thrust
    f_min: float
    f_max: float

    @property
    def count(self) -> int:
        return len(self.rotors)

    def allocation_matrix(self) -> np.ndarray:
        """A (6 x n_R): body wrench [force; torque] at the vehicle CoM per unit rotor thrust."""
        columns = []
        for rotor in self.rotors:
            force = rotor.axis
            torque = np.cross(rotor.position, rotor.axis) - rotor.spin * self.drag_coefficient * rotor.axis
            columns.append(np.concatenate([force, torque]))
        return np.array(columns).T


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula."""
    axis = axis / np.linalg.norm(axis)
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * skew @ skew


def star_rotors(count: int, arm_radius: float, first_azimuth: float, tilt: float, first_spin: int) -> tuple[Rotor, ...]:
    """Rotors evenly spaced on a circle, thrust axes tilted by alternating +/-tilt about their radial arm.

    The alternating tilt is what makes the allocation full rank (Ryll et al., ICRA 2017, the paper's [1]).
    """
    rotors = []
    for i in range(count):
        azimuth = first_azimuth + 2.0 * np.pi * i / count
        radial = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
        sign = 1.0 if i % 2 == 0 else -1.0
        axis = _rotation_about(radial, sign * tilt) @ np.array([0.0, 0.0, 1.0])
        spin = first_spin if i % 2 == 0 else -first_spin
        rotors.append(Rotor(position=arm_radius * radial, axis=axis, spin=spin))
    return tuple(rotors)


def actuation_from_config(section: Section) -> Actuation:
    count = section.integer("count")
    if count < 6:
        raise ConfigError(section.key("count"), f"a fully actuated vehicle needs at least 6 rotors, got {count}")
    rotors = star_rotors(
        count=count,
        arm_radius=section.number("arm_radius", positive=True),
        first_azimuth=np.deg2rad(section.number("first_azimuth_deg", 0.0)),
        tilt=np.deg2rad(section.number("tilt_deg")),
        first_spin=1 if section.integer("first_spin", 1) >= 0 else -1,
    )
    actuation = Actuation(
        rotors=rotors,
        drag_coefficient=section.number("drag_coefficient", nonnegative=True),
        f_min=section.number("f_min", 0.0, nonnegative=True),
        f_max=section.number("f_max", positive=True),
    )
    section.close()
    if actuation.f_max <= actuation.f_min:
        raise ConfigError(section.key("f_max"), "must exceed f_min")
    return actuation
