"""Compiled (numba) closed loop: the controller's small linear algebra and the fused simulation step.

The controller math of Sec. V: the stacked task rows of eqs. (6)-(7), the prioritized inverse kinematics,
the joint-space PID of Gamma_DY, the input allocation, the Lie-group integration of the free-flyer and the
state-bound checks. `simulate_steps` runs whole stretches of the closed loop (controller with the
controller's model, plant with the plant's, both through rigid_body.py) between two collision checks in
one call; simulator.py drives it.

The `*_into` functions write into arrays passed in and allocate nothing; the functions without the suffix
keep allocating signatures for callers outside the compiled loop (the Pinocchio reference loop, the ROS
nodes) and run the same `*_into` code. Why the loop is laid out as one structured record (`loop_dtype`),
written-out 8 x 8 loops and a few `inline="always"` helpers, with the numba-version-specific measurements:
docs/implementation_notes.md.

Vectors follow Pinocchio's conventions (see robot.py).
"""
from __future__ import annotations

import functools
from collections import namedtuple

import numpy as np
from numba import njit

from aerial_cap_planner.core.model import rigid_body
from aerial_cap_planner.core.control import tasks
from aerial_cap_planner.core.model.rigid_body import cross, quaternion_rotation

# The task component codes main_task_rows and main_task_values branch on, from the components' table
# (control/tasks.py); numba reads these module globals as compile-time constants.
TIP_POSITION = tasks.TIP_POSITION.code
TIP_POINTING = tasks.TIP_POINTING.code
BASE_HEIGHT = tasks.BASE_HEIGHT.code
BASE_YAW = tasks.BASE_YAW.code
BASE_PITCH = tasks.BASE_PITCH.code
BASE_ROLL = tasks.BASE_ROLL.code

# Layout of the `params` vector of control_step / ik_acceleration: these gains, then nominal posture, lower and upper
# joint limits (n_arm each).
G_DAMPING, G_TASK_KP, G_TASK_KD, G_ATT_KP, G_ATT_KD, G_ATT_WEIGHT, G_POST_KP, G_POST_KD, G_POST_WEIGHT, \
    G_JL_GAIN, G_JL_ACT, G_VEL_DAMP, G_DAMP_WEIGHT, G_YAW_NOMINAL, G_DY_KP, G_DY_KD, G_DY_KI, \
    G_YAW_COS, G_YAW_SIN = range(19)
N_GAINS = 19

# Layout of the `bounds` vector of advance_and_check: these, then lower, upper joint limits and joint
# velocity limits (n_arm each).
B_MARGIN, B_BASE_LINEAR, B_BASE_ANGULAR = range(3)
N_BOUNDS = 3

# Codes of state-bound violations returned by advance_and_check.
OK, JOINT_LIMIT, JOINT_VELOCITY, BASE_LINEAR_VELOCITY, BASE_ANGULAR_VELOCITY = 0, 1, 2, 3, 4


@njit(cache=True)
def wrap_angle(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


# ====================================================================== small dense linear algebra
@njit(cache=True)
def cholesky_solve_into(S, m, b, x):
    """x = S^-1 b for the symmetric positive-definite m x m S[:m, :m] (overwritten by its Cholesky factor)."""
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= S[j, k] * S[j, k]
        S[j, j] = np.sqrt(d)
        for i in range(j + 1, m):
            t = S[i, j]
            for k in range(j):
                t -= S[i, k] * S[j, k]
            S[i, j] = t / S[j, j]
    for i in range(m):
        x[i] = b[i]
    for i in range(m):
        t = x[i]
        for k in range(i):
            t -= S[i, k] * x[k]
        x[i] = t / S[i, i]
    for i in range(m - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, m):
            t -= S[k, i] * x[k]
        x[i] = t / S[i, i]


@njit(cache=True)
def damped_least_squares_into(A, m, b, lam, S, y, x):
    """x = A^T (A A^T + lambda^2 I)^-1 b: the damped least-squares solution of A x = b (Nakamura, Chiaverini)
    for the first m rows of A; S (m x m) and y (m) are scratch."""
    n = A.shape[1]
    for i in range(m):
        j = 0
        while j < i:                 # two entries of S at a time (independent sums, each in order)
            t0 = 0.0
            t1 = 0.0
            for k in range(n):
                t0 += A[i, k] * A[j, k]
                t1 += A[i, k] * A[j + 1, k]
            S[i, j] = t0
            S[j, i] = t0
            S[i, j + 1] = t1
            S[j + 1, i] = t1
            j += 2
        if j == i:
            t = 0.0
            for k in range(n):
                t += A[i, k] * A[i, k]
            S[i, i] = t
        S[i, i] += lam * lam
    cholesky_solve_into(S, m, b, y)
    for k in range(n):
        x[k] = 0.0
    for i in range(m):
        for k in range(n):
            x[k] += A[i, k] * y[i]


@njit(cache=True)
def null_space_basis_into(A, m, W, V, Z, beta):
    """Orthonormal basis Z[:, :n - m] of the null space of the first m rows of A (n columns, m <= n), by
    Householder QR of A^T; W (n x m), V (m x n) and beta (m) are scratch.

    Reflector j is P = 1 - beta v v^T with v = x - alpha e_j (x the remaining part of column j of A^T,
    alpha = -sign(x_j) |x|) and beta = 2 / |v|^2 = 1 / (|x|^2 + |x| |x_j|): no second norm, no square root
    of it. A dependent row (a singular task Jacobian) leaves its reflector out, which keeps that direction
    constrained: the basis then spans a subspace of the null space, never more.
    """
    n = A.shape[1]
    for i in range(n):
        for j in range(m):
            W[i, j] = A[j, i]
    for j in range(m):
        for i in range(n):
            V[j, i] = 0.0
    for j in range(m):
        squared = 0.0
        for i in range(j, n):
            squared += W[i, j] * W[i, j]
        norm = np.sqrt(squared)
        beta[j] = 0.0
        if norm < 1e-12:
            continue
        x_j = W[j, j]
        for i in range(j, n):
            V[j, i] = W[i, j]
        V[j, j] += norm if x_j >= 0.0 else -norm         # v = x - alpha e_j
        beta[j] = 1.0 / (squared + norm * abs(x_j))
        _reflect(V, j, beta[j], W, j, m, n)
    k = n - m
    for i in range(n):
        for c in range(k):
            Z[i, c] = 0.0
    for c in range(k):
        Z[m + c, c] = 1.0
    for j in range(m - 1, -1, -1):
        _reflect(V, j, beta[j], Z, 0, k, n)


@njit(cache=True)
def _reflect(V, j, beta, X, c0, c1, n):
    """X[:, c] -= beta v (v . X[:, c]) for the columns c0 <= c < c1, v = V[j] (a Householder vector, zero
    before j), two columns at a time (independent sums). The loops run over all n rows: the leading zeros
    of v add exact zeros, and a loop of constant length unrolls when n is known at compile time."""
    c = c0
    while c + 1 < c1:
        t0 = 0.0
        t1 = 0.0
        for i in range(n):
            t0 += V[j, i] * X[i, c]
            t1 += V[j, i] * X[i, c + 1]
        t0 *= beta
        t1 *= beta
        for i in range(n):
            X[i, c] -= V[j, i] * t0
            X[i, c + 1] -= V[j, i] * t1
        c += 2
    if c < c1:
        t = 0.0
        for i in range(n):
            t += V[j, i] * X[i, c]
        t *= beta
        for i in range(n):
            X[i, c] -= V[j, i] * t


@njit(cache=True)
def _any_axis_normal(ax, ay, az):
    """Two unit vectors (b1, b2) orthogonal to the unit vector a: b1 = a x e / |a x e| with e the world
    axis least aligned with a, b2 = a x b1."""
    if abs(ax) <= abs(ay) and abs(ax) <= abs(az):
        b1 = (0.0, az, -ay)          # a x e_x
    elif abs(ay) <= abs(az):
        b1 = (-az, 0.0, ax)          # a x e_y
    else:
        b1 = (ay, -ax, 0.0)          # a x e_z
    n = np.sqrt(b1[0] ** 2 + b1[1] ** 2 + b1[2] ** 2)
    b1 = (b1[0] / n, b1[1] / n, b1[2] / n)
    b2 = (ay * b1[2] - az * b1[1], az * b1[0] - ax * b1[2], ax * b1[1] - ay * b1[0])
    return (b1, b2)


# ====================================================================== Gamma_IK (eqs. 6-7)
@njit(cache=True)
def main_task_rows(codes, J6, drift6, H, q, v, y_ref, yd_ref, ydd_ref, kp, kd, J_out, r_out, e_out):
    """Rows of the top-priority task: J (eq. 6) and r = y_ddot^r - J_dot v (eq. 7), and the error e_y.

    y_ddot^r = y_ddot^d + K_D (y_dot^d - J v) + K_P (y^d - f_y(q)); H is the tip pose (4 x 4) at q, J6 and
    drift6 the tip Jacobian and drift (world-aligned, linear first). The reference uses the task layout
    (tasks.py); the pointing component has 3 reference entries (the desired unit axis a^d) but 2 rows: the
    angular acceleration of the last link about the two axes normal to its current axis a, with the
    reference angular velocity a^d x a_dot^d and the error a x a^d.
    """
    R = quaternion_rotation(q[3], q[4], q[5], q[6])
    nv = J6.shape[1]
    w_body = (v[3], v[4], v[5])
    v_lin = (v[0], v[1], v[2])
    row = 0
    ref = 0
    for code in codes:
        if code == TIP_POSITION:
            for i in range(3):
                yd = 0.0
                for k in range(nv):
                    yd += J6[i, k] * v[k]
                for k in range(nv):
                    J_out[row + i, k] = J6[i, k]
                e = y_ref[ref + i] - H[i, 3]
                e_out[ref + i] = e
                r_out[row + i] = ydd_ref[ref + i] + kd * (yd_ref[ref + i] - yd) + kp * e - drift6[i]
            row += 3
            ref += 3
        elif code == TIP_POINTING:
            ax, ay, az = H[0, 0], H[1, 0], H[2, 0]
            dx, dy, dz = y_ref[ref], y_ref[ref + 1], y_ref[ref + 2]
            ex, ey, ez = yd_ref[ref], yd_ref[ref + 1], yd_ref[ref + 2]
            fx, fy, fz = ydd_ref[ref], ydd_ref[ref + 1], ydd_ref[ref + 2]
            wx = wy = wz = 0.0
            for k in range(nv):
                wx += J6[3, k] * v[k]
                wy += J6[4, k] * v[k]
                wz += J6[5, k] * v[k]
            # alpha_r = a_d x a_dd_d + K_D (a_d x a_d_dot - w) + K_P (a x a_d) - drift_angular
            alpha = (dy * fz - dz * fy + kd * (dy * ez - dz * ey - wx) + kp * (ay * dz - az * dy) - drift6[3],
                     dz * fx - dx * fz + kd * (dz * ex - dx * ez - wy) + kp * (az * dx - ax * dz) - drift6[4],
                     dx * fy - dy * fx + kd * (dx * ey - dy * ex - wz) + kp * (ax * dy - ay * dx) - drift6[5])
            basis = _any_axis_normal(ax, ay, az)
            for r in range(2):
                bx, by, bz = basis[r]
                for k in range(nv):
                    J_out[row + r, k] = bx * J6[3, k] + by * J6[4, k] + bz * J6[5, k]
                r_out[row + r] = bx * alpha[0] + by * alpha[1] + bz * alpha[2]
            e_out[ref] = dx - ax
            e_out[ref + 1] = dy - ay
            e_out[ref + 2] = dz - az
            row += 2
            ref += 3
        elif code == BASE_HEIGHT:
            for k in range(nv):
                J_out[row, k] = 0.0
            for k in range(3):
                J_out[row, k] = R[6 + k]
            yd = 0.0 + R[6] * v_lin[0] + R[7] * v_lin[1] + R[8] * v_lin[2]
            c = cross(w_body, v_lin)
            drift = 0.0 + R[6] * c[0] + R[7] * c[1] + R[8] * c[2]
            e = y_ref[ref] - q[2]
            e_out[ref] = e
            r_out[row] = ydd_ref[ref] + kd * (yd_ref[ref] - yd) + kp * e - drift
            row += 1
            ref += 1
        else:  # BASE_YAW, BASE_PITCH, BASE_ROLL: Z-Y-X Euler angles, their rates E(phi, theta) omega_body
            roll = np.arctan2(R[7], R[8])
            pitch = -np.arcsin(min(1.0, max(-1.0, R[6])))
            sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
            roll_d = w_body[0] + (sr * w_body[1] + cr * w_body[2]) * sp / cp
            pitch_d = cr * w_body[1] - sr * w_body[2]
            if code == BASE_YAW:
                angle = np.arctan2(R[3], R[0])
                E = (0.0, sr / cp, cr / cp)
                E_dot = (0.0, (cr * roll_d * cp + sr * sp * pitch_d) / (cp * cp),
                         (-sr * roll_d * cp + cr * sp * pitch_d) / (cp * cp))
            elif code == BASE_PITCH:
                angle = pitch
                E = (0.0, cr, -sr)
                E_dot = (0.0, -sr * roll_d, -cr * roll_d)
            else:
                angle = roll
                E = (1.0, sr * sp / cp, cr * sp / cp)
                E_dot = (0.0, (cr * roll_d * sp * cp + sr * pitch_d) / (cp * cp),
                         (-sr * roll_d * sp * cp + cr * pitch_d) / (cp * cp))
            for k in range(nv):
                J_out[row, k] = 0.0
            for k in range(3):
                J_out[row, 3 + k] = E[k]
            e = wrap_angle(y_ref[ref] - angle)
            e_out[ref] = e
            Ew = 0.0 + E[0] * w_body[0] + E[1] * w_body[1] + E[2] * w_body[2]
            Edw = 0.0 + E_dot[0] * w_body[0] + E_dot[1] * w_body[1] + E_dot[2] * w_body[2]
            r_out[row] = ydd_ref[ref] + kd * (yd_ref[ref] - Ew) + kp * e - Edw
            row += 1
            ref += 1


ControlWork = namedtuple("ControlWork", ["J1", "r1", "S", "y", "W", "V", "Z", "beta", "h", "g", "A", "b", "z",
                                         "v_dot_d", "euler_v", "euler_q"])
"""Scratch arrays of control_step_into / ik_acceleration_into: exact sizes (control_work) or nv-sized
buffers of which a task uses the leading rows and columns (the compiled loop's record, loop_dtype)."""


@njit(cache=True)
def control_scratch_size(rows, nv):
    """Length of the scratch vector that control_work divides."""
    k = nv - rows
    return 3 * rows * nv + rows * rows + 3 * rows + nv * k + 2 * nv + k * k + 2 * k + 3 * nv + 1


@njit(cache=True)
def control_work(scratch, rows, nv):
    """ControlWork views of `scratch` (length control_scratch_size(rows, nv)) for a task of `rows` rows."""
    k = nv - rows
    o = 0
    J1 = scratch[o:o + rows * nv].reshape((rows, nv))
    o += rows * nv
    r1 = scratch[o:o + rows]
    o += rows
    S = scratch[o:o + rows * rows].reshape((rows, rows))
    o += rows * rows
    y = scratch[o:o + rows]
    o += rows
    W = scratch[o:o + nv * rows].reshape((nv, rows))
    o += nv * rows
    V = scratch[o:o + rows * nv].reshape((rows, nv))
    o += rows * nv
    Z = scratch[o:o + nv * k].reshape((nv, k))
    o += nv * k
    beta = scratch[o:o + rows]
    o += rows
    h = scratch[o:o + nv]
    g = scratch[o + nv:o + 2 * nv]
    o += 2 * nv
    A = scratch[o:o + k * k].reshape((k, k))
    o += k * k
    b = scratch[o:o + k]
    z = scratch[o + k:o + 2 * k]
    o += 2 * k
    v_dot_d = scratch[o:o + nv]
    o += nv
    euler_v = scratch[o:o + nv]
    euler_q = scratch[o + nv:o + 2 * nv + 1]
    return ControlWork(J1, r1, S, y, W, V, Z, beta, h, g, A, b, z, v_dot_d, euler_v, euler_q)


@njit(cache=True, inline="always")
def ik_acceleration_into(codes, rows, J6, drift6, H, q, v, y_ref, yd_ref, ydd_ref, params, e_out, work, v_dot):
    """Gamma_IK (eq. 7): v_dot^d = J^#(y_ddot^r - J_dot v) + Z z, into v_dot (work: ControlWork).

    The task (the planner's search space) has strict priority: J^# is the damped least-squares inverse and
    Z an orthonormal basis of the null space of J, so nothing below can disturb the task. The secondary
    objectives share that null space by weighted least squares, z = argmin sum_k w_k |S_k (v_dot_1 + Z z)
    - r_k|^2 with S_k selection matrices: level vehicle at the nominal yaw (weight `attitude_weight`), arm
    posture with joint-limit repulsion (`posture_weight`), damping of any remaining self-motion
    (`damping_weight`). Weighting rather than stacking strict levels keeps the solution continuous and
    bounded where the secondary objectives conflict with each other (the pipe task leaves 3 DoFs for 5
    secondary rows); damped strict levels leak there and drift.
    """
    nv = v.shape[0]
    n_arm = nv - 6
    k = nv - rows
    J1, r1, S, y, W, V, Z, beta = work.J1, work.r1, work.S, work.y, work.W, work.V, work.Z, work.beta
    h, g, A, b, z = work.h, work.g, work.A, work.b, work.z

    main_task_rows(codes, J6, drift6, H, q, v, y_ref, yd_ref, ydd_ref, params[G_TASK_KP], params[G_TASK_KD],
                   J1, r1, e_out)
    damped_least_squares_into(J1, rows, r1, params[G_DAMPING], S, y, v_dot)
    null_space_basis_into(J1, rows, W, V, Z, beta)
    if k == 0:
        return

    # Diagonal weights h and weighted residuals g = h (r - v_dot_1) of the secondary objectives.
    for i in range(nv):
        h[i] = params[G_DAMP_WEIGHT]
        g[i] = params[G_DAMP_WEIGHT] * (-params[G_VEL_DAMP] * v[i] - v_dot[i])
    # Attitude: SO(3) error e_R = 1/2 vee(R_d^T R - R^T R_d), R_d = Rz(yaw_nominal), on body rates v[3:6].
    R = quaternion_rotation(q[3], q[4], q[5], q[6])
    cy, sy = params[G_YAW_COS], params[G_YAW_SIN]      # of the nominal yaw
    tilt = False
    for code in codes:
        if code == BASE_YAW:
            # The yaw is the task's (flexible, or following the surface): level the vehicle about its own yaw. Rz of
            # the nominal yaw would fight the task's yaw for nothing, and half a turn from it the roll and pitch
            # errors of e_R vanish (R_d^T R - R^T R_d has no skew part there).
            norm = np.sqrt(R[0] * R[0] + R[3] * R[3])
            if norm > 1e-9:
                cy, sy = R[0] / norm, R[3] / norm
        elif code == BASE_PITCH or code == BASE_ROLL:
            tilt = True
    if tilt:
        # Pitch or roll are the task's: the attitude objective holds the vehicle at its own pitch and roll where the
        # task has them (the task sets them, level otherwise), R_d = Rz(psi_d) Ry(theta_d) Rx(phi_d).
        pitch_d, roll_d = 0.0, 0.0
        for code in codes:
            if code == BASE_PITCH:
                pitch_d = -np.arcsin(min(1.0, max(-1.0, R[6])))
            elif code == BASE_ROLL:
                roll_d = np.arctan2(R[7], R[8])
        e_R = _attitude_error(R, cy, sy, np.cos(pitch_d), np.sin(pitch_d), np.cos(roll_d), np.sin(roll_d))
    else:
        # R_d^T R - R^T R_d is skew; with R_d = Rz(psi) its vee needs only rows 0, 1 of R_d^T R.
        M0 = (cy * R[0] + sy * R[3], cy * R[1] + sy * R[4], cy * R[2] + sy * R[5])
        M1 = (-sy * R[0] + cy * R[3], -sy * R[1] + cy * R[4], -sy * R[2] + cy * R[5])
        M2 = (R[6], R[7], R[8])
        e_R = (0.5 * (M2[1] - M1[2]), 0.5 * (M0[2] - M2[0]), 0.5 * (M1[0] - M0[1]))
    w = params[G_ATT_WEIGHT]
    for i in range(3):
        r = -params[G_ATT_KP] * e_R[i] - params[G_ATT_KD] * v[3 + i]
        h[3 + i] += w
        g[3 + i] += w * (r - v_dot[3 + i])
    # Posture, plus a quadratic repulsion inside `activation` of a joint limit (zero, with zero slope, at
    # the activation boundary), on the arm joints v[6:].
    act = params[G_JL_ACT]
    w = params[G_POST_WEIGHT]
    for j in range(n_arm):
        qa = q[7 + j]
        lower = params[N_GAINS + n_arm + j]
        upper = params[N_GAINS + 2 * n_arm + j]
        r = params[G_POST_KP] * (params[N_GAINS + j] - qa) - params[G_POST_KD] * v[6 + j]
        if qa - lower < act:
            r += params[G_JL_GAIN] * ((act - (qa - lower)) / act) ** 2 / act
        if upper - qa < act:
            r -= params[G_JL_GAIN] * ((act - (upper - qa)) / act) ** 2 / act
        h[6 + j] += w
        g[6 + j] += w * (r - v_dot[6 + j])
    # Normal equations in null-space coordinates: (Z^T diag(h) Z) z = Z^T g.
    for a in range(k):
        b[a] = 0.0
    for a in range(k):
        for c in range(a + 1):
            t = 0.0
            for i in range(nv):
                t += Z[i, a] * h[i] * Z[i, c]
            A[a, c] = t
            A[c, a] = t
        for i in range(nv):
            b[a] += Z[i, a] * g[i]
    cholesky_solve_into(A, k, b, z)
    for i in range(nv):
        for a in range(k):
            v_dot[i] += Z[i, a] * z[a]


@njit(cache=True, inline="always")
def _attitude_error(R, cy, sy, cp, sp, cr, sr):
    """e_R = 1/2 vee(R_d^T R - R^T R_d) for R_d = Rz(psi) Ry(theta) Rx(phi) given by the cosines and sines (R row-major,
    9 entries)."""
    # R_d, row-major
    d = (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
         sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
         -sp, cp * sr, cp * cr)
    # M = R_d^T R: M[i][j] = sum_k d[k][i] R[k][j]
    m01 = d[0] * R[1] + d[3] * R[4] + d[6] * R[7]
    m02 = d[0] * R[2] + d[3] * R[5] + d[6] * R[8]
    m10 = d[1] * R[0] + d[4] * R[3] + d[7] * R[6]
    m12 = d[1] * R[2] + d[4] * R[5] + d[7] * R[8]
    m20 = d[2] * R[0] + d[5] * R[3] + d[8] * R[6]
    m21 = d[2] * R[1] + d[5] * R[4] + d[8] * R[7]
    return (0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01))


@njit(cache=True)
def ik_acceleration(codes, rows, J6, drift6, H, q, v, y_ref, yd_ref, ydd_ref, params, e_out):
    nv = v.shape[0]
    v_dot = np.empty(nv)
    ik_acceleration_into(codes, rows, J6, drift6, H, q, v, y_ref, yd_ref, ydd_ref, params, e_out,
                         control_work(np.empty(control_scratch_size(rows, nv)), rows, nv), v_dot)
    return v_dot


# ====================================================================== Lie-group integration
@njit(cache=True)
def integrate_configuration_into(q, v_dt, out):
    """q (+) v dt on the free-flyer Lie group (as pin.integrate): M <- M exp6(nu), arm joints q += v dt.

    exp6 of the body twist nu = (v, w): rotation exp3(w), translation V(w) v with
    V = I + (1 - cos t)/t^2 [w]x + (t - sin t)/t^3 [w]x^2, t = |w|. out may not alias q.
    """
    wx, wy, wz = v_dt[3], v_dt[4], v_dt[5]
    theta2 = wx * wx + wy * wy + wz * wz
    theta = np.sqrt(theta2)
    s, c = np.sin(0.5 * theta), np.cos(0.5 * theta)     # 1 - cos t = 2 s^2, sin t = 2 s c
    if theta < 1e-4:
        c1 = 0.5 - theta2 / 24.0
        c2 = 1.0 / 6.0 - theta2 / 120.0
        half_sin = 0.5 - theta2 / 48.0
    else:
        c1 = 2.0 * s * s / theta2
        c2 = (theta - 2.0 * s * c) / (theta2 * theta)
        half_sin = s / theta
    half_cos = c
    vx, vy, vz = v_dt[0], v_dt[1], v_dt[2]
    # w x v and w x (w x v)
    cx, cy, cz = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
    ccx, ccy, ccz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx
    tx, ty, tz = vx + c1 * cx + c2 * ccx, vy + c1 * cy + c2 * ccy, vz + c1 * cz + c2 * ccz
    R = quaternion_rotation(q[3], q[4], q[5], q[6])
    for i in range(3):
        out[i] = q[i] + R[3 * i] * tx + R[3 * i + 1] * ty + R[3 * i + 2] * tz
    # quaternion product q * exp(w / 2), (x, y, z, w) storage
    x1, y1, z1, w1 = q[3], q[4], q[5], q[6]
    x2, y2, z2, w2 = half_sin * wx, half_sin * wy, half_sin * wz, half_cos
    x = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    y = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    z = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    if x * x1 + y * y1 + z * z1 + w * w1 < 0.0:    # Pinocchio keeps the result in q's hemisphere
        norm = -norm
    out[3], out[4], out[5], out[6] = x / norm, y / norm, z / norm, w / norm
    for j in range(v_dt.shape[0] - 6):
        out[7 + j] = q[7 + j] + v_dt[6 + j]


@njit(cache=True)
def integrate_configuration(q, v_dt):
    out = np.empty_like(q)
    integrate_configuration_into(q, v_dt, out)
    return out


@njit(cache=True)
def semi_implicit_euler_into(q, v, v_dot, dt, v_dt, q_next):
    """In place: v <- v + v_dot dt, q <- q (+) v dt (v_dt, q_next: scratch of the sizes of v, q)."""
    nv = v.shape[0]
    for i in range(nv):
        v[i] = v[i] + v_dot[i] * dt
        v_dt[i] = v[i] * dt
    integrate_configuration_into(q, v_dt, q_next)
    for i in range(q.shape[0]):
        q[i] = q_next[i]


@njit(cache=True)
def semi_implicit_euler(q, v, v_dot, dt):
    """v+ = v + v_dot dt, q+ = q (+) v+ dt."""
    q_next, v_next = q.copy(), v.copy()
    semi_implicit_euler_into(q_next, v_next, v_dot, dt, np.empty(v.shape[0]), np.empty(q.shape[0]))
    return q_next, v_next


# ====================================================================== Gamma_DY, allocation, plant input
@njit(cache=True, inline="always")
def control_step_into(codes, rows, J6, drift6, H, q_d, v_d, xi, e_q, v, y_ref, yd_ref, ydd_ref, params, dt, e_out,
                      work, v_dot_star):
    """Gamma_IK then the reference acceleration of Gamma_DY; advances the controller state (q^d, v^d, xi) in
    place.

    (q^d, v^d, xi) at time t, reference (y^d, y_dot^d, y_ddot^d)(t), e_q = q^d (-) q.
    v_dot_star = v_dot^d + K_D (v^d - v) + K_P e_q + K_I xi (Sec. V-A; K_I = 0 is the paper's PD), with
    xi_dot = e_q; then (q^d, v^d) move to t + dt by semi-implicit Euler. work: ControlWork.
    """
    nv = v.shape[0]
    v_dot_d = work.v_dot_d
    ik_acceleration_into(codes, rows, J6, drift6, H, q_d, v_d, y_ref, yd_ref, ydd_ref, params, e_out, work, v_dot_d)
    kp, kd, ki = params[G_DY_KP], params[G_DY_KD], params[G_DY_KI]
    for i in range(nv):
        xi[i] += e_q[i] * dt
        v_dot_star[i] = v_dot_d[i] + kd * (v_d[i] - v[i]) + kp * e_q[i] + ki * xi[i]
    semi_implicit_euler_into(q_d, v_d, v_dot_d, dt, work.euler_v, work.euler_q)


@njit(cache=True)
def control_step(codes, rows, J6, drift6, H, state, e_q, v, reference, params, dt, e_out):
    """control_step_into on the packed controller state [q^d, v^d, xi] (ControllerState.vector)."""
    nv = v.shape[0]
    nq = nv + 1
    m = reference.shape[0] // 3
    v_dot_star = np.empty(nv)
    control_step_into(codes, rows, J6, drift6, H, state[0:nq], state[nq:nq + nv], state[nq + nv:], e_q, v,
                      reference[0:m], reference[m:2 * m], reference[2 * m:3 * m], params, dt, e_out,
                      control_work(np.empty(control_scratch_size(rows, nv)), rows, nv), v_dot_star)
    return v_dot_star


@njit(cache=True)
def allocate_into(G_inv, tau, u_min, u_max, tol, u):
    """u = G^-1 tau (feedback linearization); returns the index of its most violated bound (-1: feasible)."""
    n = G_inv.shape[0]
    for i in range(n):
        u[i] = 0.0
        for k in range(tau.shape[0]):
            u[i] += G_inv[i, k] * tau[k]
    worst = -1
    worst_excess = tol
    for i in range(n):
        excess = max(u_min[i] - u[i], u[i] - u_max[i])
        if excess > worst_excess:
            worst = i
            worst_excess = excess
    return worst


@njit(cache=True)
def allocate(G_inv, tau, u_min, u_max, tol):
    """u = G^-1 tau (feedback linearization) and the index of its most violated bound (-1: feasible)."""
    u = np.empty(G_inv.shape[0])
    worst = allocate_into(G_inv, tau, u_min, u_max, tol, u)
    return u, worst


@njit(cache=True)
def plant_generalized_force_into(G, u, u_min, u_max, q, wrench_world, u_applied, tau):
    """The plant saturates u to its bounds; tau = G u_sat + [R^T f; R^T t; 0] with a world wrench [f; t]."""
    for k in range(u.shape[0]):
        u_applied[k] = min(max(u[k], u_min[k]), u_max[k])
    nv = G.shape[0]
    for i in range(nv):
        tau[i] = 0.0
        for k in range(u.shape[0]):
            tau[i] += G[i, k] * u_applied[k]
    R = quaternion_rotation(q[3], q[4], q[5], q[6])
    for i in range(3):
        for k in range(3):
            tau[i] += R[3 * k + i] * wrench_world[k]
            tau[3 + i] += R[3 * k + i] * wrench_world[3 + k]


@njit(cache=True)
def plant_generalized_force(G, u, u_min, u_max, q, wrench_world):
    u_applied = np.empty(u.shape[0])
    tau = np.empty(G.shape[0])
    plant_generalized_force_into(G, u, u_min, u_max, q, wrench_world, u_applied, tau)
    return u_applied, tau


@njit(cache=True)
def actuate(G_inv, tau, G_plant, u_min, u_max, q, wrench_world, tol):
    """Allocation by the controller, then saturation by the plant: (u required, most violated bound or -1,
    u applied, plant generalized force), fused because it runs every step of the simulation."""
    u, worst = allocate(G_inv, tau, u_min, u_max, tol)
    u_applied, tau_plant = plant_generalized_force(G_plant, u, u_min, u_max, q, wrench_world)
    return u, worst, u_applied, tau_plant


# ====================================================================== checks
@njit(cache=True)
def arm_manipulability(J6, rank):
    """Yoshikawa's measure of the arm: the product of the `rank` largest singular values of the arm columns
    J_A of the tip's linear Jacobian (sqrt(det(J_A^T J_A)) for a non-redundant arm; `rank` is the arm's
    generic rank, 2 for a planar arm of any length).

    The eigenvalues of S = J_A J_A^T beyond the generic rank are zero at every configuration, so the product
    of the `rank` largest is the elementary symmetric function e_rank of S's eigenvalues: the trace, the
    sum of the principal 2 x 2 minors, or the determinant (no eigen-decomposition needed).
    """
    n_arm = J6.shape[1] - 6
    s00 = s01 = s02 = s11 = s12 = s22 = 0.0
    for k in range(n_arm):
        a, b, c = J6[0, 6 + k], J6[1, 6 + k], J6[2, 6 + k]
        s00 += a * a
        s01 += a * b
        s02 += a * c
        s11 += b * b
        s12 += b * c
        s22 += c * c
    if rank <= 1:
        e = s00 + s11 + s22
    elif rank == 2:
        e = (s00 * s11 - s01 * s01) + (s00 * s22 - s02 * s02) + (s11 * s22 - s12 * s12)
    else:
        e = (s00 * (s11 * s22 - s12 * s12) - s01 * (s01 * s22 - s12 * s02) + s02 * (s01 * s12 - s11 * s02))
    return np.sqrt(max(e, 0.0))


@njit(cache=True)
def check_state_bounds(q, v, bounds):
    """First violated bound of (q, v) as (code, index, value); code OK when all hold."""
    n_arm = v.shape[0] - 6
    margin = bounds[B_MARGIN]
    for j in range(n_arm):
        qa = q[7 + j]
        if qa < bounds[N_BOUNDS + j] + margin or qa > bounds[N_BOUNDS + n_arm + j] - margin:
            return JOINT_LIMIT, j, qa
    for j in range(n_arm):
        if abs(v[6 + j]) > bounds[N_BOUNDS + 2 * n_arm + j]:
            return JOINT_VELOCITY, j, v[6 + j]
    speed = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if speed > bounds[B_BASE_LINEAR]:
        return BASE_LINEAR_VELOCITY, -1, speed
    rate = np.sqrt(v[3] ** 2 + v[4] ** 2 + v[5] ** 2)
    if rate > bounds[B_BASE_ANGULAR]:
        return BASE_ANGULAR_VELOCITY, -1, rate
    return OK, -1, 0.0


@njit(cache=True)
def advance_and_check(q, v, v_dot, dt, bounds):
    """Semi-implicit Euler step of the plant, then the state bounds at the new state."""
    q_next, v_next = semi_implicit_euler(q, v, v_dot, dt)
    code, index, value = check_state_bounds(q_next, v_next, bounds)
    return q_next, v_next, code, index, value


@njit(cache=True)
def main_task_values_into(codes, H, q, y):
    """f_y(q) of the stacked task (for measuring the executed task error); H the tip pose at q."""
    row = 0
    for code in codes:
        if code == TIP_POSITION:
            y[row], y[row + 1], y[row + 2] = H[0, 3], H[1, 3], H[2, 3]
            row += 3
        elif code == TIP_POINTING:
            y[row], y[row + 1], y[row + 2] = H[0, 0], H[1, 0], H[2, 0]
            row += 3
        elif code == BASE_HEIGHT:
            y[row] = q[2]
            row += 1
        else:
            R = quaternion_rotation(q[3], q[4], q[5], q[6])
            if code == BASE_YAW:
                y[row] = np.arctan2(R[3], R[0])
            elif code == BASE_PITCH:
                y[row] = -np.arcsin(min(1.0, max(-1.0, R[6])))
            else:
                y[row] = np.arctan2(R[7], R[8])
            row += 1


@njit(cache=True)
def main_task_values(codes, m, p_E, R_E, q):
    """f_y(q) of the stacked task (for measuring the executed task error)."""
    H = np.zeros((4, 4))
    H[0:3, 0:3] = R_E
    H[0:3, 3] = p_E
    y = np.zeros(m)
    main_task_values_into(codes, H, q, y)
    return y


# ====================================================================== the fused closed loop
# Verdict kinds, in the order of the checks at one instant.
V_NONE, V_SATURATION, V_STATE_BOUND, V_TRACKING, V_MANIPULABILITY, V_COLLISION = range(6)
# Events returned by simulate_steps: the end, or a collision check to do (at the last instant or not).
EVENT_DONE, EVENT_COLLISION_CHECK, EVENT_LAST_COLLISION_CHECK = 0, 1, 2
MAX_CODES = 8


@functools.lru_cache(maxsize=None)
def loop_dtype(nq: int, nv: int, nu: int, nj: int, n_params: int, max_task_dim: int) -> np.dtype:
    """The record of simulate_steps: everything one closed-loop step reads and writes, as fields of fixed
    shape. numba types a record's array fields with their shapes, so the compiled step knows nv (and the
    number of joints) at compile time and unrolls its small loops; the task's size stays a run-time value
    (the IK buffers are nv-sized and the task uses their leading rows). One compilation per robot size,
    whatever the task.

    One dtype object per size (cached): numba's dispatcher interns structured dtypes by equality, and a
    second, equal dtype object costs a field-by-field comparison (about 5 us) at every call."""
    n_arm = nv - 6
    f8, i8 = np.float64, np.int64
    fields = [
        # models (rigid_body.ModelArrays packed) and their workspaces: controller, plant
        ("controller_ints", i8, (nj, rigid_body.N_INTS)), ("controller_reals", f8, (nj, rigid_body.N_REALS)),
        ("controller_work", f8, (nj + 1, rigid_body.N_WORK)),
        ("plant_ints", i8, (nj, rigid_body.N_INTS)), ("plant_reals", f8, (nj, rigid_body.N_REALS)),
        ("plant_work", f8, (nj + 1, rigid_body.N_WORK)),
        # constants of the run
        ("G_inv", f8, (nu, nv)), ("G", f8, (nv, nu)), ("u_min", f8, (nu,)), ("u_max", f8, (nu,)),
        ("wrench", f8, (6,)), ("bounds", f8, (N_BOUNDS + 3 * n_arm,)), ("params", f8, (n_params,)),
        ("codes", i8, (MAX_CODES,)),
        ("n_codes", i8), ("rows", i8), ("m", i8), ("tip", i8), ("every", i8), ("n_steps", i8), ("stop", i8),
        ("collisions", i8), ("rank", i8), ("shared", i8), ("control_every", i8),
        ("dt", f8), ("t0", f8), ("tol", f8), ("tracking", f8), ("manipulability", f8),
        # progress and verdict
        ("k", i8), ("n_rec", i8), ("pending", i8), ("checks", i8),
        ("kind", i8), ("code", i8), ("index", i8), ("step", i8), ("value", f8), ("time", f8),
        ("verdict_u", f8, (nu,)),
        # state: plant (q, v), controller (q^d, v^d, xi), the last step's v_dot, u required, u applied
        ("q", f8, (nq,)), ("v", f8, (nv,)), ("q_d", f8, (nq,)), ("v_d", f8, (nv,)), ("xi", f8, (nv,)),
        ("a", f8, (nv,)), ("u", f8, (nu,)), ("u_applied", f8, (nu,)), ("task_error", f8, (max_task_dim,)),
        ("q_check", f8, (nq,)),
        # workspace of one step
        ("tau", f8, (nv,)), ("tau_plant", f8, (nv,)), ("v_dot_star", f8, (nv,)), ("e_q", f8, (nv,)),
        ("zero", f8, (nv,)), ("H", f8, (4, 4)), ("J6", f8, (6, nv)), ("drift6", f8, (6,)),
        ("task_y", f8, (max_task_dim,)), ("euler_v", f8, (nv,)), ("euler_q", f8, (nq,)),
        # ControlWork buffers
        ("J1", f8, (nv, nv)), ("r1", f8, (nv,)), ("S", f8, (nv, nv)), ("y", f8, (nv,)), ("W", f8, (nv, nv)),
        ("V", f8, (nv, nv)), ("Z", f8, (nv, nv)), ("beta", f8, (nv,)), ("h", f8, (nv,)), ("g", f8, (nv,)),
        ("A", f8, (nv, nv)),
        ("b", f8, (nv,)), ("z", f8, (nv,)), ("v_dot_d", f8, (nv,)),
        ("ik_euler_v", f8, (nv,)), ("ik_euler_q", f8, (nq,)),
    ]
    return np.dtype(fields, align=True)


def record_layout(nq: int, nv: int, nu: int, m: int) -> dict[str, slice]:
    """Columns of a row of simulate_steps' `rec` (the time series of SimulationResult)."""
    sizes = (("t", 1), ("q", nq), ("v", nv), ("v_dot", nv), ("u", nu), ("u_required", nu), ("tip", 3),
             ("tip_desired", 3), ("task_error", m), ("controller", nq + 2 * nv))
    layout, o = {}, 0
    for name, size in sizes:
        layout[name] = slice(o, o + size)
        o += size
    return layout


@njit(cache=True, inline="always")
def _record_controller(rec, n, q_d, v_d, xi):
    """The controller state [q^d, v^d, xi] in the last columns of record n."""
    o = rec.shape[1] - q_d.shape[0] - v_d.shape[0] - xi.shape[0]
    for i in range(q_d.shape[0]):
        rec[n, o + i] = q_d[i]
    o += q_d.shape[0]
    for i in range(v_d.shape[0]):
        rec[n, o + i] = v_d[i]
        rec[n, o + v_d.shape[0] + i] = xi[i]


@njit(cache=True, inline="always")
def _record(rec, n, t, q, v, a, u_applied, u, H, y_row, tip, m, task_y, codes):
    """Record n: the columns of record_layout but the controller's (written before the step)."""
    nq, nv, nu = q.shape[0], v.shape[0], u.shape[0]
    o = 0
    rec[n, o] = t
    o += 1
    for i in range(nq):
        rec[n, o + i] = q[i]
    o += nq
    for i in range(nv):
        rec[n, o + i] = v[i]
        rec[n, o + nv + i] = a[i]
    o += 2 * nv
    for i in range(nu):
        rec[n, o + i] = u_applied[i]
        rec[n, o + nu + i] = u[i]
    o += 2 * nu
    for i in range(3):
        rec[n, o + i] = H[i, 3]
        rec[n, o + 3 + i] = y_row[tip + i]
    o += 6
    main_task_values_into(codes, H, q, task_y)
    for i in range(m):
        rec[n, o + i] = y_row[i] - task_y[i]


@njit(cache=True)
def simulate_steps(L, y, yd, ydd, rec):
    """Run the closed loop in the record L[0] (loop_dtype) along the reference y, y_dot, y_ddot (rows: the
    samples, dt apart) from step k until the next instant that needs a collision check (returns
    EVENT_COLLISION_CHECK, or EVENT_LAST_COLLISION_CHECK at the last instant, with that instant's record
    written and q in q_check) or the end (EVENT_DONE).

    Per 1 ms step k at t = t0 + k dt, exactly as the reference loop of simulator.py: at a record instant
    (every `every` steps and the last) the controller state is recorded before the step; every
    `control_every` steps (the controller's period, t0 on its grid; zero-order hold of u in between, as
    controller_node on simulator_node) the controller (model controller_ints/controller_reals, workspace
    controller_work) computes the tip kinematics at
    (q^d, v^d), e_q = q^d (-) q, Gamma_IK and v_dot* (control_step_into), tau = RNEA(q, v, v_dot*);
    u = G^-1 tau with its most violated bound (input_saturation at t); the plant (plant_ints/plant_reals,
    plant_work) saturates u, adds the disturbance and integrates v_dot = ABA(q, v, tau_plant). When `shared`
    (the models differ only in their inertias, e.g. RobotModel.with_model_error) RNEA and ABA share one
    forward pass at (q, v). At a record instant the tip tracking error and the arm manipulability are checked
    with the plant's kinematics at q and the record written; the collision check is the caller's (coal), so
    the loop returns there when one is needed. Then, unless the motion stops at a violation, semi-implicit
    Euler and the state bounds at t + dt. Only the first violation is kept.
    """
    x = L[0]
    controller_ints, controller_reals, controller_work = x.controller_ints, x.controller_reals, x.controller_work
    plant_ints, plant_reals, plant_work = x.plant_ints, x.plant_reals, x.plant_work
    G_inv, G, u_min, u_max, wrench, bounds, params = x.G_inv, x.G, x.u_min, x.u_max, x.wrench, x.bounds, x.params
    q, v, q_d, v_d, xi, a, u, u_applied = x.q, x.v, x.q_d, x.v_d, x.xi, x.a, x.u, x.u_applied
    tau, tau_plant, v_dot_star, e_q, zero = x.tau, x.tau_plant, x.v_dot_star, x.e_q, x.zero
    H, J6, drift6, task_y, e_out, euler_v, euler_q = x.H, x.J6, x.drift6, x.task_y, x.task_error, x.euler_v, x.euler_q
    work = ControlWork(x.J1, x.r1, x.S, x.y, x.W, x.V, x.Z, x.beta, x.h, x.g, x.A, x.b, x.z, x.v_dot_d,
                       x.ik_euler_v, x.ik_euler_q)
    codes = x.codes[:x.n_codes]
    rows, m, tip, every, n_steps = x.rows, x.m, x.tip, x.every, x.n_steps
    stop, collisions, shared = x.stop != 0, x.collisions != 0, x.shared != 0
    dt, t0, tol = x.dt, x.t0, x.tol
    control_every = x.control_every
    dt_control = dt * control_every
    nu = u.shape[0]

    k = x.k
    if x.pending != 0:
        # resume after the caller's collision check at step k: finish that step
        x.pending = 0
        _advance(x, q, v, a, dt, bounds, euler_v, euler_q, t0 + k * dt)
        k += 1
    while True:
        t = t0 + k * dt
        last = k == n_steps
        record = last or k % every == 0
        n = x.n_rec
        if record:
            _record_controller(rec, n, q_d, v_d, xi)
        if not last:
            if shared:         # one forward pass at (q, v) for RNEA and ABA
                rigid_body.joint_velocities(plant_ints, plant_reals, plant_work, q, v)
            if k % control_every == 0:     # the controller's period; u is held in between
                rigid_body.frame_kinematics(controller_ints, controller_reals, controller_work, q_d, v_d, zero, H,
                                            J6, drift6)
                rigid_body.difference_into(q, q_d, e_q)
                control_step_into(codes, rows, J6, drift6, H, q_d, v_d, xi, e_q, v, y[k], yd[k], ydd[k], params,
                                  dt_control, e_out, work, v_dot_star)
                if shared:
                    rigid_body.rnea_after_velocities(controller_ints, controller_reals, plant_work, v_dot_star, tau)
                else:
                    rigid_body.rnea_into(controller_ints, controller_reals, controller_work, q, v, v_dot_star, tau)
                worst = allocate_into(G_inv, tau, u_min, u_max, tol, u)
                if worst >= 0 and x.kind == V_NONE:
                    x.kind = V_SATURATION
                    x.index = worst
                    x.step = k
                    x.value = u[worst]
                    x.time = t
                    for i in range(nu):
                        x.verdict_u[i] = u[i]
            plant_generalized_force_into(G, u, u_min, u_max, q, wrench, u_applied, tau_plant)
            if shared:
                rigid_body.aba_after_velocities(plant_ints, plant_reals, plant_work, tau_plant, a)
            else:
                rigid_body.aba_into(plant_ints, plant_reals, plant_work, q, v, tau_plant, a)
        if record:
            y_row = y[k]
            if last:           # otherwise ABA left the plant's placements at q in plant_work
                rigid_body.joint_placements(plant_ints, plant_reals, plant_work, q)
            R_E, p_E = rigid_body.frame_placement(plant_ints, plant_reals, plant_work)
            for r in range(3):
                H[r, 0], H[r, 1], H[r, 2], H[r, 3] = R_E[3 * r], R_E[3 * r + 1], R_E[3 * r + 2], p_E[r]
            rigid_body.frame_jacobian(plant_ints, plant_reals, plant_work, p_E, J6)
            dx, dy, dz = p_E[0] - y_row[tip], p_E[1] - y_row[tip + 1], p_E[2] - y_row[tip + 2]
            error = np.sqrt(dx * dx + dy * dy + dz * dz)
            found = V_NONE
            value = 0.0
            if error > x.tracking:
                found, value = V_TRACKING, error
            else:
                w = arm_manipulability(J6, x.rank)
                if w < x.manipulability:
                    found, value = V_MANIPULABILITY, w
            if found != V_NONE and x.kind == V_NONE:
                x.kind = found
                x.step = k
                x.value = value
                x.time = t
            _record(rec, n, t, q, v, a, u_applied, u, H, y_row, tip, m, task_y, codes)
            x.n_rec = n + 1
            if found == V_NONE and collisions and x.kind == V_NONE:
                for i in range(q.shape[0]):
                    x.q_check[i] = q[i]
                x.k = k
                x.checks += 1
                if last:
                    return EVENT_LAST_COLLISION_CHECK
                x.pending = 1
                return EVENT_COLLISION_CHECK
        if last or (stop and x.kind != V_NONE):
            x.k = k
            return EVENT_DONE
        _advance(x, q, v, a, dt, bounds, euler_v, euler_q, t)
        k += 1


@njit(cache=True)
def settle_steps(L, reference, n_max, every, speed_tolerance, error_tolerance):
    """Gamma_IK alone (the closed loop with a perfect inner loop) on the controller state (q^d, v^d, xi) of
    the record L[0] (loop_dtype: its controller model, parameters and task) for the constant `reference`
    [y, 0, 0]. Every `every` steps (the first included) it stops when max|v^d| < speed_tolerance and the task
    error max|y - f_y(q^d)| < error_tolerance; returns the number of steps, or -1 after n_max."""
    x = L[0]
    controller_ints, controller_reals, controller_work = x.controller_ints, x.controller_reals, x.controller_work
    q_d, v_d, xi = x.q_d, x.v_d, x.xi
    H, J6, drift6, zero, v, v_dot_star, e_out = x.H, x.J6, x.drift6, x.zero, x.v, x.v_dot_star, x.task_error
    work = ControlWork(x.J1, x.r1, x.S, x.y, x.W, x.V, x.Z, x.beta, x.h, x.g, x.A, x.b, x.z, x.v_dot_d,
                       x.ik_euler_v, x.ik_euler_q)
    codes = x.codes[:x.n_codes]
    rows, m, dt, params = x.rows, x.m, x.dt, x.params
    y_ref, yd_ref, ydd_ref = reference[0:m], reference[m:2 * m], reference[2 * m:3 * m]
    nv = v.shape[0]
    for k in range(n_max):
        rigid_body.frame_kinematics(controller_ints, controller_reals, controller_work, q_d, v_d, zero, H, J6,
                                    drift6)
        for i in range(nv):
            v[i] = v_d[i]
        control_step_into(codes, rows, J6, drift6, H, q_d, v_d, xi, zero, v, y_ref, yd_ref, ydd_ref, params, dt,
                          e_out, work, v_dot_star)
        if k % every == 0:
            speed = 0.0
            for i in range(nv):
                speed = max(speed, abs(v_d[i]))
            error = 0.0
            for i in range(m):
                error = max(error, abs(e_out[i]))
            if speed < speed_tolerance and error < error_tolerance:
                return k + 1
    return -1


@njit(cache=True, inline="always")
def _advance(x, q, v, a, dt, bounds, euler_v, euler_q, t):
    """Semi-implicit Euler step of the plant, then the state bounds at t + dt (first violation kept)."""
    semi_implicit_euler_into(q, v, a, dt, euler_v, euler_q)
    code, index, value = check_state_bounds(q, v, bounds)
    if code != OK and x.kind == V_NONE:
        x.kind = V_STATE_BOUND
        x.code = code
        x.index = index
        x.value = value
        x.time = t + dt
