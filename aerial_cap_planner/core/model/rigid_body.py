"""Compiled (numba) kinematics and dynamics of a free-flyer root with a tree of 1-DoF joints.

What the closed-loop step needs from Pinocchio, written out so that a whole stretch of simulation runs in
one compiled call (compiled_loop.simulate_steps): joint placements, the end-effector frame's pose, Jacobian and
classical acceleration, inverse dynamics (RNEA), forward dynamics (ABA) and the configuration difference.
`ModelArrays.from_pinocchio` extracts the constant model from a `pin.Model`; test/test_rigid_body.py checks
every function against Pinocchio.

Conventions are Pinocchio's (robot.py): spatial vectors are [linear; angular] (Featherstone writes
[angular; linear]), a motion at the origin of the frame it is expressed in, a force [f; n] likewise.
Joint i's frame is its parent's frame moved by the placement X_T(i) (Pinocchio's `jointPlacements`) and
then by the joint transform X_J(q_i); liMi = X_T X_J = (R, p) maps joint-i coordinates to parent
coordinates, oMi to world coordinates. Free-flyer root: q[0:3] position, q[3:7] quaternion (x, y, z, w),
v[0:3] linear velocity of the base origin and v[3:6] angular velocity, both in the body frame; its
generalized force is the body wrench [f; n] at the base origin. The other joints are revolute (about a
unit axis a, S = [0; a]) or prismatic (along a, S = [a; 0]), one coordinate each, numbered so that a
joint's parent precedes it (Pinocchio guarantees it), which is all the recursions below need.

Reference: R. Featherstone, Rigid Body Dynamics Algorithms (RBDA), Springer 2008: spatial algebra Ch. 2,
RNEA Table 5.1, articulated-body algorithm Table 7.1, floating bases Ch. 9.

Layout for numba. A model is two arrays with one row per joint, `ints` (nj x 5: parent, kind, idx_q,
idx_v, on the end-effector's path) and `reals` (nj x 57: S, X_T rotation and translation, 6 x 6 spatial
inertia, axis); row 0, the universe, has no joint data and carries the model-wide constants instead (nq,
nv, the end-effector frame's parent joint; gravity in the S columns, the frame's placement in the X_T
columns). A workspace (`ModelArrays.workspace()`) is one array with a row per joint (liMi, oMi, body
velocity, acceleration, force, articulated inertia, ...) and a scratch row. Small quantities travel as
tuples of floats (registers, no allocation): `rot_mul`, `motion_to_child`, ... take and return tuples; a
3 x 3 rotation is a row-major 9-tuple, a spatial vector a 6-tuple. Nothing here allocates.

Editing this file: compiled_loop.py compiles these functions into its own and numba's cache only watches
each function's own file, so clear the caches or touch compiled_loop.py afterwards (the command, and why the
arguments are few plain arrays: docs/implementation_notes.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

# Joint kinds.
UNIVERSE, FREE_FLYER, REVOLUTE, PRISMATIC = 0, 1, 2, 3

# Columns of `ints`; row 0: NQ, NV, EE_JOINT.
PARENT, KIND, IDX_Q, IDX_V, SUPPORT = range(5)
N_INTS = 5
NQ, NV, EE_JOINT = 0, 1, 2
# Columns of `reals`; row 0: gravity in S, the end-effector frame placement in R_TREE, P_TREE.
S_COL, R_TREE, P_TREE, INERTIA, AXIS = 0, 6, 15, 18, 54
N_REALS = 57
GRAVITY, EE_R, EE_P = S_COL, R_TREE, P_TREE
# Columns of a workspace row (joint i); the last row is scratch.
# (U_COL holds U / D and D_COL 1 / D after ABA's second pass.)
LIR, LIP, OR, OP, VEL, ACC, FRC, IA, U_COL, C_COL, D_COL, UU_COL = 0, 9, 12, 21, 24, 30, 36, 42, 78, 84, 90, 91
N_WORK = 92

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


class UnsupportedModel(ValueError):
    """The Pinocchio model has a joint (or a topology) these kernels do not implement."""


@dataclass(frozen=True)
class ModelArrays:
    """The constant arrays of a pin.Model (+ one end-effector frame) that the compiled functions use."""
    nq: int
    nv: int
    parent: np.ndarray        # (nj,) int64, -1 for the universe
    kind: np.ndarray          # (nj,) UNIVERSE | FREE_FLYER | REVOLUTE | PRISMATIC
    idx_q: np.ndarray         # (nj,) first configuration index (-1 for the universe)
    idx_v: np.ndarray         # (nj,) first velocity index
    axis: np.ndarray          # (nj, 3) joint axis in the joint frame (zero for the root)
    R_tree: np.ndarray        # (nj, 3, 3) placement of the joint in its parent joint frame
    p_tree: np.ndarray        # (nj, 3)
    mass: np.ndarray          # (nj,) body mass (fixed children merged, as Pinocchio does)
    com: np.ndarray           # (nj, 3) centre of mass in the joint frame
    inertia_com: np.ndarray   # (nj, 3, 3) rotational inertia about the CoM, joint-frame axes
    gravity: np.ndarray       # (6,) [linear; angular]
    ee_joint: int             # parent joint of the end-effector frame
    ee_R: np.ndarray          # (3, 3) end-effector frame placement in that joint's frame
    ee_p: np.ndarray          # (3,)
    ints: np.ndarray          # (nj, N_INTS) packed for the compiled functions
    reals: np.ndarray         # (nj, N_REALS)

    @property
    def njoints(self) -> int:
        return self.parent.shape[0]

    @staticmethod
    def from_pinocchio(model, frame_id: int) -> "ModelArrays":
        """Extract a free-flyer model whose other joints are revolute (RX/RY/RZ/RevoluteUnaligned) or
        prismatic (PX/PY/PZ/PrismaticUnaligned); anything else raises UnsupportedModel."""
        nj = model.njoints
        if nj < 2:
            raise UnsupportedModel("the model has no joint; a free-flyer root is required")
        parent = np.full(nj, -1, dtype=np.int64)
        kind = np.zeros(nj, dtype=np.int64)
        idx_q = np.full(nj, -1, dtype=np.int64)
        idx_v = np.full(nj, -1, dtype=np.int64)
        axis = np.zeros((nj, 3))
        R_tree = np.zeros((nj, 3, 3))
        R_tree[0] = np.eye(3)
        p_tree = np.zeros((nj, 3))
        mass = np.zeros(nj)
        com = np.zeros((nj, 3))
        inertia_com = np.zeros((nj, 3, 3))
        for i in range(1, nj):
            joint = model.joints[i]
            name = joint.shortname()
            parent[i] = model.parents[i]
            idx_q[i], idx_v[i] = joint.idx_q, joint.idx_v
            kind[i], axis[i] = _joint_kind(joint, i, int(parent[i]), f"joint {i} ({model.names[i]!r}, {name})")
            placement = model.jointPlacements[i]
            R_tree[i], p_tree[i] = placement.rotation, placement.translation
            inertia = model.inertias[i]
            mass[i], com[i], inertia_com[i] = inertia.mass, inertia.lever, inertia.inertia
        if model.nq != model.nv + 1:
            raise UnsupportedModel(f"nq = {model.nq}, nv = {model.nv}: expected nq = nv + 1")
        frame = model.frames[frame_id]
        ee_joint = int(frame.parentJoint)
        if ee_joint < 1:
            raise UnsupportedModel("the end-effector frame must move with a joint")
        gravity = np.asarray(model.gravity.vector, dtype=float).copy()
        ee_R, ee_p = frame.placement.rotation.copy(), frame.placement.translation.copy()
        ints, reals = _pack(model.nq, model.nv, parent, kind, idx_q, idx_v, axis, R_tree, p_tree, mass, com,
                            inertia_com, gravity, ee_joint, ee_R, ee_p)
        return ModelArrays(model.nq, model.nv, parent, kind, idx_q, idx_v, axis, R_tree, p_tree, mass, com,
                           inertia_com, gravity, ee_joint, ee_R, ee_p, ints, reals)

    def workspace(self) -> np.ndarray:
        """A fresh workspace for this model (one per concurrent user, like pin.Data)."""
        work = np.zeros((self.njoints + 1, N_WORK))
        work[0, OR:OR + 9] = np.eye(3).ravel()     # the universe: world frame, at rest
        work[0, LIR:LIR + 9] = np.eye(3).ravel()
        return work


def _joint_kind(joint, i: int, parent: int, where: str) -> tuple[int, np.ndarray]:
    """(kind, unit axis) of Pinocchio joint i; UnsupportedModel for anything but a free-flyer root and 1-DoF
    revolute or prismatic joints numbered after their parents."""
    name = joint.shortname()
    if i == 1:
        if name != "JointModelFreeFlyer" or parent != 0:
            raise UnsupportedModel(f"{where}: the root joint must be a free flyer attached to the universe")
        return FREE_FLYER, np.zeros(3)
    if parent < 1 or parent >= i:
        raise UnsupportedModel(f"{where}: parent {parent} must be a moving joint numbered before it")
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        kind, axis = REVOLUTE, _AXES[name[-1]]
    elif name == "JointModelRevoluteUnaligned":
        kind, axis = REVOLUTE, joint.extract().axis
    elif name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        kind, axis = PRISMATIC, _AXES[name[-1]]
    elif name == "JointModelPrismaticUnaligned":
        kind, axis = PRISMATIC, joint.extract().axis
    else:
        raise UnsupportedModel(f"{where}: only revolute and prismatic joints are supported after the free-flyer root")
    if joint.nq != 1 or joint.nv != 1 or joint.idx_q != joint.idx_v + 1:
        raise UnsupportedModel(f"{where}: expected one coordinate at q[{joint.idx_v + 1}]")
    return kind, axis


def spatial_inertia(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """6 x 6 spatial inertia at the frame origin, [linear; angular] order (RBDA Ch. 2, reordered):
    [[m 1, -m [c]x], [m [c]x, I_c - m [c]x [c]x]]."""
    C = np.array([[0.0, -com[2], com[1]], [com[2], 0.0, -com[0]], [-com[1], com[0], 0.0]])
    I6 = np.zeros((6, 6))
    I6[:3, :3] = mass * np.eye(3)
    I6[:3, 3:] = -mass * C
    I6[3:, :3] = mass * C
    I6[3:, 3:] = inertia_com - mass * C @ C
    return I6


def _pack(nq, nv, parent, kind, idx_q, idx_v, axis, R_tree, p_tree, mass, com, inertia_com, gravity, ee_joint,
          ee_R, ee_p):
    nj = parent.shape[0]
    ints = np.zeros((nj, N_INTS), dtype=np.int64)
    reals = np.zeros((nj, N_REALS))
    ints[:, PARENT], ints[:, KIND], ints[:, IDX_Q], ints[:, IDX_V] = parent, kind, idx_q, idx_v
    i = ee_joint
    while i > 0:
        ints[i, SUPPORT] = 1
        i = parent[i]
    for i in range(1, nj):
        if kind[i] == REVOLUTE:
            reals[i, S_COL + 3:S_COL + 6] = axis[i]
        elif kind[i] == PRISMATIC:
            reals[i, S_COL:S_COL + 3] = axis[i]
        reals[i, R_TREE:R_TREE + 9] = R_tree[i].ravel()
        reals[i, P_TREE:P_TREE + 3] = p_tree[i]
        reals[i, INERTIA:INERTIA + 36] = spatial_inertia(mass[i], com[i], inertia_com[i]).ravel()
        reals[i, AXIS:AXIS + 3] = axis[i]
    ints[0, :] = 0
    ints[0, NQ], ints[0, NV], ints[0, EE_JOINT] = nq, nv, ee_joint
    reals[0, :] = 0.0
    reals[0, GRAVITY:GRAVITY + 6] = gravity
    reals[0, EE_R:EE_R + 9] = np.asarray(ee_R).ravel()
    reals[0, EE_P:EE_P + 3] = ee_p
    return ints, reals


# ====================================================================== tuples in and out of arrays
@njit(cache=True)
def get3(A, i, o):
    return (A[i, o], A[i, o + 1], A[i, o + 2])


@njit(cache=True)
def get6(A, i, o):
    return (A[i, o], A[i, o + 1], A[i, o + 2], A[i, o + 3], A[i, o + 4], A[i, o + 5])


@njit(cache=True)
def get9(A, i, o):
    return (A[i, o], A[i, o + 1], A[i, o + 2], A[i, o + 3], A[i, o + 4], A[i, o + 5],
            A[i, o + 6], A[i, o + 7], A[i, o + 8])


@njit(cache=True)
def set3(A, i, o, x):
    A[i, o], A[i, o + 1], A[i, o + 2] = x[0], x[1], x[2]


@njit(cache=True)
def set6(A, i, o, x):
    A[i, o], A[i, o + 1], A[i, o + 2] = x[0], x[1], x[2]
    A[i, o + 3], A[i, o + 4], A[i, o + 5] = x[3], x[4], x[5]


@njit(cache=True)
def set9(A, i, o, x):
    A[i, o], A[i, o + 1], A[i, o + 2] = x[0], x[1], x[2]
    A[i, o + 3], A[i, o + 4], A[i, o + 5] = x[3], x[4], x[5]
    A[i, o + 6], A[i, o + 7], A[i, o + 8] = x[6], x[7], x[8]


@njit(cache=True)
def vec6(x, o):
    """A 6-tuple from a 1-D array at offset o."""
    return (x[o], x[o + 1], x[o + 2], x[o + 3], x[o + 4], x[o + 5])


# ====================================================================== spatial algebra (RBDA Ch. 2)
@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def add3(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub3(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def add6(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@njit(cache=True)
def scale6(a, s):
    return (a[0] * s, a[1] * s, a[2] * s, a[3] * s, a[4] * s, a[5] * s)


@njit(cache=True)
def dot6(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


@njit(cache=True)
def rot_apply(R, x):
    """R x for a row-major 9-tuple R."""
    return (R[0] * x[0] + R[1] * x[1] + R[2] * x[2],
            R[3] * x[0] + R[4] * x[1] + R[5] * x[2],
            R[6] * x[0] + R[7] * x[1] + R[8] * x[2])


@njit(cache=True)
def rot_apply_t(R, x):
    """R^T x."""
    return (R[0] * x[0] + R[3] * x[1] + R[6] * x[2],
            R[1] * x[0] + R[4] * x[1] + R[7] * x[2],
            R[2] * x[0] + R[5] * x[1] + R[8] * x[2])


@njit(cache=True)
def rot_mul(A, B):
    """A B for row-major 9-tuples."""
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@njit(cache=True)
def motion_to_child(R, p, m):
    """X^-1 m: a motion given in the parent frame, expressed in the child frame (R, p) = parent_M_child
    (RBDA Ch. 2): w' = R^T w, v' = R^T (v - p x w)."""
    w = (m[3], m[4], m[5])
    v = sub3((m[0], m[1], m[2]), cross(p, w))
    a = rot_apply_t(R, v)
    b = rot_apply_t(R, w)
    return (a[0], a[1], a[2], b[0], b[1], b[2])


@njit(cache=True)
def force_to_parent(R, p, f):
    """X* f: a force given in the child frame, expressed in the parent frame: f' = R f, n' = R n + p x f'."""
    a = rot_apply(R, (f[0], f[1], f[2]))
    b = add3(rot_apply(R, (f[3], f[4], f[5])), cross(p, a))
    return (a[0], a[1], a[2], b[0], b[1], b[2])


@njit(cache=True)
def motion_cross_motion(a, b):
    """a x b for motions [v; w] (RBDA Ch. 2, reordered): [w_a x v_b + v_a x w_b; w_a x w_b]."""
    wa, va = (a[3], a[4], a[5]), (a[0], a[1], a[2])
    wb, vb = (b[3], b[4], b[5]), (b[0], b[1], b[2])
    lin = add3(cross(wa, vb), cross(va, wb))
    ang = cross(wa, wb)
    return (lin[0], lin[1], lin[2], ang[0], ang[1], ang[2])


@njit(cache=True)
def motion_cross_force(a, f):
    """a x* f for a motion [v; w] and a force [f; n] (RBDA Ch. 2, reordered): [w x f; w x n + v x f]."""
    w, v = (a[3], a[4], a[5]), (a[0], a[1], a[2])
    fl, fn = (f[0], f[1], f[2]), (f[3], f[4], f[5])
    lin = cross(w, fl)
    ang = add3(cross(w, fn), cross(v, fl))
    return (lin[0], lin[1], lin[2], ang[0], ang[1], ang[2])


@njit(cache=True)
def inertia_times(A, i, o, m):
    """I m for the 6 x 6 inertia stored row-major in A[i, o:o + 36] (a motion in, a force out)."""
    return (A[i, o] * m[0] + A[i, o + 1] * m[1] + A[i, o + 2] * m[2] + A[i, o + 3] * m[3]
            + A[i, o + 4] * m[4] + A[i, o + 5] * m[5],
            A[i, o + 6] * m[0] + A[i, o + 7] * m[1] + A[i, o + 8] * m[2] + A[i, o + 9] * m[3]
            + A[i, o + 10] * m[4] + A[i, o + 11] * m[5],
            A[i, o + 12] * m[0] + A[i, o + 13] * m[1] + A[i, o + 14] * m[2] + A[i, o + 15] * m[3]
            + A[i, o + 16] * m[4] + A[i, o + 17] * m[5],
            A[i, o + 18] * m[0] + A[i, o + 19] * m[1] + A[i, o + 20] * m[2] + A[i, o + 21] * m[3]
            + A[i, o + 22] * m[4] + A[i, o + 23] * m[5],
            A[i, o + 24] * m[0] + A[i, o + 25] * m[1] + A[i, o + 26] * m[2] + A[i, o + 27] * m[3]
            + A[i, o + 28] * m[4] + A[i, o + 29] * m[5],
            A[i, o + 30] * m[0] + A[i, o + 31] * m[1] + A[i, o + 32] * m[2] + A[i, o + 33] * m[3]
            + A[i, o + 34] * m[4] + A[i, o + 35] * m[5])


@njit(cache=True)
def quaternion_rotation(x, y, z, w):
    """Rotation matrix (row-major 9-tuple) of a unit quaternion (x, y, z, w), as Eigen's toRotationMatrix."""
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return (1.0 - (tyy + tzz), txy - twz, txz + twy,
            txy + twz, 1.0 - (txx + tzz), tyz - twx,
            txz - twy, tyz + twx, 1.0 - (txx + tyy))


@njit(cache=True)
def axis_rotation(a, angle):
    """Rodrigues: R = cos t 1 + sin t [a]x + (1 - cos t) a a^T for a unit axis a."""
    c, s = np.cos(angle), np.sin(angle)
    k = 1.0 - c
    ax, ay, az = a[0], a[1], a[2]
    return (c + k * ax * ax, k * ax * ay - s * az, k * ax * az + s * ay,
            k * ax * ay + s * az, c + k * ay * ay, k * ay * az - s * ax,
            k * ax * az - s * ay, k * ay * az + s * ax, c + k * az * az)


# ====================================================================== kinematics
@njit(cache=True)
def joint_transform(ints, reals, i, q):
    """liMi = X_T(i) X_J(q_i) as (R, p): revolute X_J = (rot(a, q_i), 0), prismatic (1, a q_i), free flyer
    (R(quaternion), position)."""
    Rt = get9(reals, i, R_TREE)
    pt = get3(reals, i, P_TREE)
    k = ints[i, KIND]
    iq = ints[i, IDX_Q]
    if k == PRISMATIC:
        a = get3(reals, i, AXIS)
        d = q[iq]
        return Rt, add3(pt, rot_apply(Rt, (a[0] * d, a[1] * d, a[2] * d)))
    if k == REVOLUTE:
        return rot_mul(Rt, axis_rotation(get3(reals, i, AXIS), q[iq])), pt
    RJ = quaternion_rotation(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6])
    return rot_mul(Rt, RJ), add3(pt, rot_apply(Rt, (q[iq], q[iq + 1], q[iq + 2])))


@njit(cache=True)
def joint_placements(ints, reals, work, q):
    """Forward kinematics of positions: liMi and oMi = oM_parent liMi for every joint (into the workspace)."""
    for i in range(1, ints.shape[0]):
        R, p = joint_transform(ints, reals, i, q)
        set9(work, i, LIR, R)
        set3(work, i, LIP, p)
        par = ints[i, PARENT]
        Rp = get9(work, par, OR)
        set9(work, i, OR, rot_mul(Rp, R))
        set3(work, i, OP, add3(get3(work, par, OP), rot_apply(Rp, p)))


@njit(cache=True)
def joint_velocity(ints, reals, i, v):
    """S_i q_dot_i in joint i's frame (v may be any tangent vector: velocity or acceleration)."""
    iv = ints[i, IDX_V]
    if ints[i, KIND] == FREE_FLYER:
        return vec6(v, iv)
    return scale6(get6(reals, i, S_COL), v[iv])


@njit(cache=True, inline="always")
def joint_velocities(ints, reals, work, q, v):
    """Placements, then in joint frames the body velocities v_i = X^-1 v_parent + S q_dot_i and the
    velocity-product accelerations c_i = v_i x S q_dot_i (zero for the 6-DoF root, v x v = 0): the part of
    RNEA's and ABA's first pass that depends on the kinematics only (RBDA Tables 5.1, 7.1)."""
    joint_placements(ints, reals, work, q)
    set6(work, 0, VEL, (0.0,) * 6)
    for i in range(1, ints.shape[0]):
        vj = joint_velocity(ints, reals, i, v)
        vi = add6(motion_to_child(get9(work, i, LIR), get3(work, i, LIP), get6(work, ints[i, PARENT], VEL)), vj)
        set6(work, i, VEL, vi)
        if ints[i, KIND] == FREE_FLYER:
            set6(work, i, C_COL, (0.0,) * 6)
        else:
            set6(work, i, C_COL, motion_cross_motion(vi, vj))


@njit(cache=True)
def _accelerations(ints, reals, work, a, a0):
    """a_i = X^-1 a_parent + S q_ddot_i + c_i from a_0 = a0 (after joint_velocities)."""
    set6(work, 0, ACC, a0)
    for i in range(1, ints.shape[0]):
        ai = add6(motion_to_child(get9(work, i, LIR), get3(work, i, LIP), get6(work, ints[i, PARENT], ACC)),
                  joint_velocity(ints, reals, i, a))
        set6(work, i, ACC, add6(ai, get6(work, i, C_COL)))


@njit(cache=True)
def joint_motions(ints, reals, work, q, v, a):
    """Forward kinematics to second order, as Pinocchio's forwardKinematics(q, v, a): placements, body
    velocities and accelerations a_i = X^-1 a_parent + S q_ddot_i + v_i x S q_dot_i (RBDA Table 5.1, first
    loop, without gravity)."""
    joint_velocities(ints, reals, work, q, v)
    _accelerations(ints, reals, work, a, (0.0,) * 6)


@njit(cache=True)
def frame_placement(ints, reals, work):
    """(R, p) of the end-effector frame in the world, from the joint placements."""
    j = ints[0, EE_JOINT]
    Rj = get9(work, j, OR)
    return rot_mul(Rj, get9(reals, 0, EE_R)), add3(get3(work, j, OP), rot_apply(Rj, get3(reals, 0, EE_P)))


@njit(cache=True)
def frame_jacobian(ints, reals, work, p, J):
    """J (6 x nv) of the end-effector frame in LOCAL_WORLD_ALIGNED ([p_dot; omega] in world axes at the
    frame origin p): the column of a joint on the path to the root, with world axes w_j = R_j S_ang through
    o_j, is [R_j S_lin + (o_j - p) x w_j; w_j]; zero for the other joints."""
    for r in range(6):
        for c in range(J.shape[1]):
            J[r, c] = 0.0
    i = ints[0, EE_JOINT]
    while i > 0:
        R = get9(work, i, OR)
        d = sub3(get3(work, i, OP), p)
        iv = ints[i, IDX_V]
        if ints[i, KIND] == FREE_FLYER:
            for k in range(3):
                w = (R[k], R[3 + k], R[6 + k])           # column k of R
                lin = cross(d, w)
                J[0, iv + k], J[1, iv + k], J[2, iv + k] = w[0], w[1], w[2]
                J[0, iv + 3 + k], J[1, iv + 3 + k], J[2, iv + 3 + k] = lin[0], lin[1], lin[2]
                J[3, iv + 3 + k], J[4, iv + 3 + k], J[5, iv + 3 + k] = w[0], w[1], w[2]
        else:
            S = get6(reals, i, S_COL)
            w = rot_apply(R, (S[3], S[4], S[5]))
            lin = add3(rot_apply(R, (S[0], S[1], S[2])), cross(d, w))
            J[0, iv], J[1, iv], J[2, iv] = lin[0], lin[1], lin[2]
            J[3, iv], J[4, iv], J[5, iv] = w[0], w[1], w[2]
        i = ints[i, PARENT]


@njit(cache=True)
def frame_classical_acceleration(ints, reals, work):
    """Classical acceleration [p_ddot; omega_dot] of the end-effector frame in LOCAL_WORLD_ALIGNED, from the
    body velocity and acceleration of its joint (after joint_motions). At the frame point e (joint axes):
    v_e = v + w x e, a_e = a + w_dot x e (spatial), p_ddot = a_e + w x v_e; then rotated to world axes."""
    j = ints[0, EE_JOINT]
    v = get6(work, j, VEL)
    a = get6(work, j, ACC)
    e = get3(reals, 0, EE_P)
    w = (v[3], v[4], v[5])
    dw = (a[3], a[4], a[5])
    v_e = add3((v[0], v[1], v[2]), cross(w, e))
    acc = add3(add3((a[0], a[1], a[2]), cross(dw, e)), cross(w, v_e))
    R = get9(work, j, OR)
    lin = rot_apply(R, acc)
    ang = rot_apply(R, dw)
    return (lin[0], lin[1], lin[2], ang[0], ang[1], ang[2])


# ====================================================================== dynamics
@njit(cache=True)
def rnea_into(ints, reals, work, q, v, a, tau):
    """tau = M(q) a + nle(q, v), as pin.rnea (gravity included): RBDA Table 5.1 with a_0 = -g.

    Forward: v_i = X^-1 v_p + S q_dot, a_i = X^-1 a_p + S q_ddot + v_i x S q_dot, f_i = I_i a_i + v_i x* I_i v_i.
    Backward: tau_i = S_i^T f_i, f_p += X* f_i. The root's six entries are its body wrench.
    """
    joint_velocities(ints, reals, work, q, v)
    rnea_after_velocities(ints, reals, work, a, tau)


@njit(cache=True, inline="always")
def rnea_after_velocities(ints, reals, work, a, tau):
    """rnea_into after joint_velocities(q, v) (in `work`, possibly by another model with the same
    kinematics: only this model's inertias and gravity are used here)."""
    g = get6(reals, 0, GRAVITY)
    _accelerations(ints, reals, work, a, (-g[0], -g[1], -g[2], -g[3], -g[4], -g[5]))
    nj = ints.shape[0]
    for i in range(1, nj):
        vi = get6(work, i, VEL)
        f = add6(inertia_times(reals, i, INERTIA, get6(work, i, ACC)),
                 motion_cross_force(vi, inertia_times(reals, i, INERTIA, vi)))
        set6(work, i, FRC, f)
    for i in range(nj - 1, 0, -1):
        f = get6(work, i, FRC)
        iv = ints[i, IDX_V]
        if ints[i, KIND] == FREE_FLYER:
            for k in range(6):
                tau[iv + k] = f[k]
        else:
            tau[iv] = dot6(get6(reals, i, S_COL), f)
        par = ints[i, PARENT]
        if par > 0:
            set6(work, par, FRC, add6(get6(work, par, FRC),
                                      force_to_parent(get9(work, i, LIR), get3(work, i, LIP), f)))


@njit(cache=True)
def add_inertia_to_parent(work, i, par):
    """I^A_par += X* I^a_i X^-1 (RBDA Ch. 2): the articulated inertia of joint i (6 x 6 in its frame, in
    work[i, IA]) expressed in its parent's frame, with liMi = (R, p).

    With I^a = [[A, B], [B^T, C]] rotated to A' = R A R^T, B' = R B R^T, C' = R C R^T and P = [p]x:
    [[A', E], [E^T, C' + P E + (P E)^T + P A' P]], E = B' - A' P. Row k of M P is m_k x p (m_k the k-th row
    of M) and column k of P M is p x m_k (the k-th column).
    """
    R = get9(work, i, LIR)
    p = get3(work, i, LIP)
    o = IA
    blocks = ((0, 0), (0, 3), (3, 3))
    out = work.shape[0] - 1          # scratch row: A', B', C' at 0, 9, 18, then E, F at 27, 36
    for b in range(3):
        r0, c0 = blocks[b]
        X = (work[i, o + 6 * r0 + c0], work[i, o + 6 * r0 + c0 + 1], work[i, o + 6 * r0 + c0 + 2],
             work[i, o + 6 * (r0 + 1) + c0], work[i, o + 6 * (r0 + 1) + c0 + 1], work[i, o + 6 * (r0 + 1) + c0 + 2],
             work[i, o + 6 * (r0 + 2) + c0], work[i, o + 6 * (r0 + 2) + c0 + 1], work[i, o + 6 * (r0 + 2) + c0 + 2])
        RX = rot_mul(R, X)
        Rt = (R[0], R[3], R[6], R[1], R[4], R[7], R[2], R[5], R[8])
        set9(work, out, 9 * b, rot_mul(RX, Rt))
    for k in range(3):               # rows of F = A' P and E = B' - A' P
        f = cross(get3(work, out, 3 * k), p)
        set3(work, out, 36 + 3 * k, f)
        set3(work, out, 27 + 3 * k, sub3(get3(work, out, 9 + 3 * k), f))
    q = work[par]
    for r in range(3):
        for c in range(3):
            e = work[out, 27 + 3 * r + c]
            q[o + 6 * r + c] += work[out, 3 * r + c]
            q[o + 6 * r + 3 + c] += e
            q[o + 6 * (3 + c) + r] += e
    for c in range(3):               # columns of P E and P F
        e_col = (work[out, 27 + c], work[out, 30 + c], work[out, 33 + c])
        f_col = (work[out, 36 + c], work[out, 39 + c], work[out, 42 + c])
        pe = cross(p, e_col)
        pf = cross(p, f_col)
        for r in range(3):
            q[o + 6 * (3 + r) + 3 + c] += work[out, 18 + 3 * r + c] + pe[r] + pf[r]
            q[o + 6 * (3 + c) + 3 + r] += pe[r]


@njit(cache=True)
def cholesky6_solve(A, i, o, b, L, lo):
    """x = A^-1 b for the symmetric positive-definite 6 x 6 A in A[i, o:o + 36] by Cholesky; L[lo:lo + 48] is
    scratch (the factor, then the reciprocals of its diagonal and x)."""
    d_inv = lo + 36
    x = lo + 42
    for j in range(6):
        d = A[i, o + 7 * j]
        for k in range(j):
            d -= L[lo + 6 * j + k] * L[lo + 6 * j + k]
        r = 1.0 / np.sqrt(d)
        L[d_inv + j] = r
        for row in range(j + 1, 6):
            t = A[i, o + 6 * row + j]
            for k in range(j):
                t -= L[lo + 6 * row + k] * L[lo + 6 * j + k]
            L[lo + 6 * row + j] = t * r
    for row in range(6):
        t = b[row]
        for k in range(row):
            t -= L[lo + 6 * row + k] * L[x + k]
        L[x + row] = t * L[d_inv + row]
    for row in range(5, -1, -1):
        t = L[x + row]
        for k in range(row + 1, 6):
            t -= L[lo + 6 * k + row] * L[x + k]
        L[x + row] = t * L[d_inv + row]
    return vec6(L, x)


@njit(cache=True)
def aba_into(ints, reals, work, q, v, tau, ddq):
    """v_dot = M(q)^-1 (tau - nle(q, v)), as pin.aba: the articulated-body algorithm (RBDA Table 7.1) with
    the 6-DoF floating base of Ch. 9, whose articulated inertia is never reduced (it solves
    I^A_1 a_1 = tau_1 - p^A_1 instead).

    Pass 1 (root to leaves): v_i, c_i = v_i x S q_dot_i, I^A_i = I_i, p^A_i = v_i x* I_i v_i.
    Pass 2 (leaves to root), 1-DoF joint i: U = I^A S, D = S^T U, u = tau_i - S^T p^A,
      I^a = I^A - U U^T / D, p^a = p^A + I^a c + U u / D; I^A_p += X* I^a X^-1, p^A_p += X* p^a.
    Pass 3 (root to leaves), a_0 = -g: a'_i = X^-1 a_p + c_i; root: a_1 = (I^A_1)^-1 (tau_1 - p^A_1),
      v_dot_1 = a_1 - a'_1; joints: q_ddot = (u - U^T a') / D, a_i = a' + S q_ddot.
    """
    joint_velocities(ints, reals, work, q, v)
    aba_after_velocities(ints, reals, work, tau, ddq)


@njit(cache=True, inline="always")
def aba_after_velocities(ints, reals, work, tau, ddq):
    """aba_into after joint_velocities(q, v) (in `work`, possibly by another model with the same kinematics:
    only this model's inertias and gravity are used here)."""
    nj = ints.shape[0]
    for i in range(1, nj):
        for k in range(36):
            work[i, IA + k] = reals[i, INERTIA + k]
        set6(work, i, FRC, motion_cross_force(get6(work, i, VEL), inertia_times(reals, i, INERTIA, get6(work, i, VEL))))
    for i in range(nj - 1, 1, -1):      # the root (joint 1) is solved in pass 3
        S = get6(reals, i, S_COL)
        U = inertia_times(work, i, IA, S)
        D_inv = 1.0 / dot6(S, U)
        UD = scale6(U, D_inv)
        pA = get6(work, i, FRC)
        ui = tau[ints[i, IDX_V]] - dot6(S, pA)
        set6(work, i, U_COL, UD)       # U / D
        work[i, D_COL] = D_inv
        work[i, UU_COL] = ui
        for r in range(6):              # I^a = I^A - U U^T / D, in place
            for k in range(6):
                work[i, IA + 6 * r + k] -= UD[r] * U[k]
        pa = add6(add6(pA, inertia_times(work, i, IA, get6(work, i, C_COL))), scale6(UD, ui))
        par = ints[i, PARENT]
        add_inertia_to_parent(work, i, par)
        set6(work, par, FRC, add6(get6(work, par, FRC), force_to_parent(get9(work, i, LIR), get3(work, i, LIP), pa)))
    g = get6(reals, 0, GRAVITY)
    set6(work, 0, ACC, (-g[0], -g[1], -g[2], -g[3], -g[4], -g[5]))
    scratch = work[nj]
    for i in range(1, nj):
        par = ints[i, PARENT]
        a_prime = motion_to_child(get9(work, i, LIR), get3(work, i, LIP), get6(work, par, ACC))
        iv = ints[i, IDX_V]
        if ints[i, KIND] == FREE_FLYER:
            pA = get6(work, i, FRC)
            rhs = (tau[iv] - pA[0], tau[iv + 1] - pA[1], tau[iv + 2] - pA[2],
                   tau[iv + 3] - pA[3], tau[iv + 4] - pA[4], tau[iv + 5] - pA[5])
            ai = cholesky6_solve(work, i, IA, rhs, scratch, 0)
            for k in range(6):
                ddq[iv + k] = ai[k] - a_prime[k]
        else:
            a_prime = add6(a_prime, get6(work, i, C_COL))
            qdd = work[i, UU_COL] * work[i, D_COL] - dot6(get6(work, i, U_COL), a_prime)
            ddq[iv] = qdd
            ai = add6(a_prime, scale6(get6(reals, i, S_COL), qdd))
        set6(work, i, ACC, ai)


def same_kinematics(a: "ModelArrays", b: "ModelArrays") -> bool:
    """True when two models differ at most in their inertias (and gravity): joint_velocities of one serves
    rnea_after_velocities / aba_after_velocities of the other."""
    return (a.ints.shape == b.ints.shape and np.array_equal(a.ints, b.ints)
            and np.array_equal(a.reals[1:, :INERTIA], b.reals[1:, :INERTIA])
            and np.array_equal(a.reals[1:, AXIS:], b.reals[1:, AXIS:])
            and np.array_equal(a.reals[0, EE_R:EE_P + 3], b.reals[0, EE_R:EE_P + 3]))


# ====================================================================== configuration space
_EPS = float(np.finfo(float).eps)
_TAYLOR_2 = _EPS ** (1.0 / 3.0)     # Pinocchio's TaylorSeriesExpansion<double>::precision<2>()
_TAYLOR_3 = _EPS ** (1.0 / 4.0)     # precision<3>()


@njit(cache=True, inline="always")
def difference_into(q0, q1, out):
    """q1 (-) q0 in the tangent space at q0, as pin.difference for a free-flyer root followed by 1-DoF joints:
    log6(M0^-1 M1) with Pinocchio's quaternion formulas (log3 of quat0^* quat1; the translation
    R0^T (p1 - p0) mapped by V^-1 = 1 - [w]x / 2 + beta [w]x^2), then q1 - q0 for the other joints."""
    x0, y0, z0, w0 = q0[3], q0[4], q0[5], q0[6]
    x1, y1, z1, w1 = q1[3], q1[4], q1[5], q1[6]
    # quat = conj(quat0) * quat1
    qw = w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1
    qx = w0 * x1 - x0 * w1 - (y0 * z1 - z0 * y1)
    qy = w0 * y1 - y0 * w1 - (z0 * x1 - x0 * z1)
    qz = w0 * z1 - z0 * w1 - (x0 * y1 - y0 * x1)
    # vec = R0^T (p1 - p0), rotating by conj(quat0) as Eigen does: v + w t + u x t, t = 2 u x v, u = -xyz0
    d = (q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2])
    u = (-x0, -y0, -z0)
    t = cross(u, d)
    t = (2.0 * t[0], 2.0 * t[1], 2.0 * t[2])
    s = cross(u, t)
    vec = (d[0] + w0 * t[0] + s[0], d[1] + w0 * t[1] + s[1], d[2] + w0 * t[2] + s[2])
    # log3 of the quaternion (Pinocchio's quaternion::log3)
    eps = _EPS
    prec2 = _TAYLOR_2
    prec3 = _TAYLOR_3
    norm_sq = qx * qx + qy * qy + qz * qz
    norm = np.sqrt(norm_sq + eps * eps)
    sign = 1.0 if qw >= 0.0 else -1.0
    pw = sign * qw
    if norm_sq < prec2:
        theta = 2.0 * (1.0 - norm_sq / (pw * pw) / 3.0) * (norm / pw)
        th2_2 = theta * theta / 4.0
        inv_sinc = 2.0 * (1.0 + th2_2 / 6.0 + 7.0 / 360.0 * th2_2 * th2_2)
    else:
        theta_2 = np.arctan2(norm, pw)
        theta = 2.0 * theta_2
        inv_sinc = theta / np.sin(theta_2)
    w = (inv_sinc * sign * qx, inv_sinc * sign * qy, inv_sinc * sign * qz)
    # log6, linear part: vec - 1/2 w x vec + beta w x (w x vec)
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if theta <= prec3:
        beta = (1.0 / 3.0 - t2 / 4.0 / 45.0) / 4.0
    else:
        beta = 1.0 / t2 - (pw / norm) * 0.5 / theta
    a = cross(w, vec)
    b = cross(w, a)
    out[0] = vec[0] - 0.5 * a[0] + beta * b[0]
    out[1] = vec[1] - 0.5 * a[1] + beta * b[1]
    out[2] = vec[2] - 0.5 * a[2] + beta * b[2]
    out[3], out[4], out[5] = w[0], w[1], w[2]
    for j in range(7, q0.shape[0]):
        out[j - 1] = q1[j] - q0[j]


# ====================================================================== composite entry points
@njit(cache=True, inline="always")
def frame_kinematics(ints, reals, work, q, v, a, H, J, acc):
    """Forward kinematics at (q, v, a); the end-effector pose H (4 x 4), Jacobian J and classical
    acceleration acc (LOCAL_WORLD_ALIGNED; with a = 0, acc is the drift J_dot v)."""
    joint_motions(ints, reals, work, q, v, a)
    R, p = frame_placement(ints, reals, work)
    for r in range(3):
        H[r, 0], H[r, 1], H[r, 2], H[r, 3] = R[3 * r], R[3 * r + 1], R[3 * r + 2], p[r]
        H[3, r] = 0.0
    H[3, 3] = 1.0
    frame_jacobian(ints, reals, work, p, J)
    x = frame_classical_acceleration(ints, reals, work)
    for k in range(6):
        acc[k] = x[k]


@njit(cache=True)
def rnea(ints, reals, work, q, v, a, tau):
    rnea_into(ints, reals, work, q, v, a, tau)


@njit(cache=True)
def aba(ints, reals, work, q, v, tau, ddq):
    aba_into(ints, reals, work, q, v, tau, ddq)


@njit(cache=True)
def placements(ints, reals, work, q, R, p):
    """World placements of all joints (R: (nj, 3, 3), p: (nj, 3))."""
    joint_placements(ints, reals, work, q)
    for i in range(ints.shape[0]):
        for r in range(3):
            for c in range(3):
                R[i, r, c] = work[i, OR + 3 * r + c]
            p[i, r] = work[i, OP + r]


class RigidBody:
    """ModelArrays with a workspace of its own: the compiled functions with numpy results, for tests and for
    callers outside the compiled loop. Not thread-safe (one workspace), like a pin.Data."""

    def __init__(self, arrays: ModelArrays):
        self.arrays = arrays
        self.work = arrays.workspace()
        self._zero = np.zeros(arrays.nv)

    @staticmethod
    def of(model, frame_id: int) -> "RigidBody":
        return RigidBody(ModelArrays.from_pinocchio(model, frame_id))

    def rnea(self, q, v, a) -> np.ndarray:
        tau = np.empty(self.arrays.nv)
        rnea(self.arrays.ints, self.arrays.reals, self.work, q, v, a, tau)
        return tau

    def aba(self, q, v, tau) -> np.ndarray:
        ddq = np.empty(self.arrays.nv)
        aba(self.arrays.ints, self.arrays.reals, self.work, q, v, tau, ddq)
        return ddq

    def frame(self, q, v=None, a=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H, J, classical acceleration) of the end-effector frame, LOCAL_WORLD_ALIGNED."""
        H = np.empty((4, 4))
        J = np.empty((6, self.arrays.nv))
        acc = np.empty(6)
        frame_kinematics(self.arrays.ints, self.arrays.reals, self.work, q,
                         self._zero if v is None else v, self._zero if a is None else a, H, J, acc)
        return H, J, acc

    def placements(self, q) -> tuple[np.ndarray, np.ndarray]:
        nj = self.arrays.njoints
        R, p = np.empty((nj, 3, 3)), np.empty((nj, 3))
        placements(self.arrays.ints, self.arrays.reals, self.work, q, R, p)
        return R, p


def difference(q0, q1) -> np.ndarray:
    out = np.empty(q0.shape[0] - 1)
    difference_into(q0, q1, out)
    return out
