"""Contact preload: the tip reference pressed into the inspection surface by a fixed depth along its normal.

A plan holds the tip sphere exactly at zero distance from the surface (paper Sec. III: the tip lies on the
surface). A motion controller tracking that reference on a plant with contact (MuJoCo's soft contact, a real
surface) presses with whatever force the tracking error happens to give: on pipe the tip touches, and MuJoCo
reports a normal force, only while the sphere penetrates, 73-81 % of the time, at a few millinewtons
(docs/physics.md). Contact inspection with a position-controlled manipulator commands the tip a small depth
into the surface instead, so that the surface always pushes back; the controller's integral then holds the
force (the contact's stiffness times the penetration it reaches).

`press(rows, dim, surface, depth, pointing)` shifts the tip-position components of packed controller rows
[y, y_dot, y_ddot] (TaskReference.packed, tip_position first) by -depth n(p), n the surface's outward normal
at the tip, with its first and second time derivatives along the reference: taken from the tip_pointing rows
(-n and its derivatives, exactly) when the task has them, else from the surface (a plane's constant normal; a
cylinder's by central differences along the local quadratic p + tau p_dot + tau^2/2 p_ddot, step STEP:
relative error O(STEP^2 |p_dot|^2 / r^2), 1e-10 m on pipe). `depth` 0 is the paper's reference unchanged: the
ablation switch (controller_node's `contact_preload`, `--contact-preload` of simulate and bench-physics). Only
the commanded reference moves: what the benchmarks compare with the prediction is the planned (unpressed) tip.
"""
from __future__ import annotations

import numpy as np

STEP = 1e-3     # s: central-difference step of the normal's time derivatives along the reference


def surface_normal(surface, p: np.ndarray) -> np.ndarray:
    """Outward unit normal of `surface` at the foot of each point p (..., 3): the normal field of its offsets."""
    return surface.normal_at(surface.coordinates(p))


def press(rows: np.ndarray, dim: int, surface, depth: float, pointing: slice | None = None) -> np.ndarray:
    """Packed rows (N x 3 dim or 3 dim) with the tip position, velocity and acceleration pressed `depth` [m]
    into `surface` along its normal (module docstring); a copy, the input is left alone. `pointing`: the slice
    of the tip_pointing component when the task has one; its rows are -n, -n_dot, -n_ddot of the same surface
    in every reference TaskSpace builds (plans and holds), so the press follows the commanded axis exactly and
    costs nothing (the corner's nearest-point search costs milliseconds per point)."""
    out = np.array(rows, dtype=float)
    if depth == 0.0:
        return out
    block = out.reshape(1, -1) if out.ndim == 1 else out
    p, pd, pdd = block[:, 0:3], block[:, dim:dim + 3], block[:, 2 * dim:2 * dim + 3]
    h = STEP
    if pointing is not None:
        a, b = pointing.start, pointing.stop
        n0, nd, ndd = -block[:, a:b], -block[:, dim + a:dim + b], -block[:, 2 * dim + a:2 * dim + b]
    elif surface.kind == "plane":    # constant normal: no derivatives
        n0, nd, ndd = surface_normal(surface, p), 0.0, 0.0
    else:                            # the three points in one evaluation (a control step calls this)
        bend = 0.5 * h * h * pdd
        n0, ahead, behind = surface_normal(surface, np.stack([p, p + h * pd + bend, p - h * pd + bend]))
        nd = (ahead - behind) / (2.0 * h)
        ndd = (ahead - 2.0 * n0 + behind) / (h * h)
    p -= depth * n0     # the pointing rows are not changed: n0... are copies (negated)
    pd -= depth * nd
    pdd -= depth * ndd
    return out


def press_task(rows: np.ndarray, task, surface, depth: float) -> np.ndarray:
    """`press` for the rows of a controller Task (core.control.tasks), its tip_pointing rows used when it has them."""
    return press(rows, task.dim, surface, depth, task.slice("tip_pointing") if "tip_pointing" in task.names else None)
