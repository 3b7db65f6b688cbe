"""Attitude algebra of thesis chapter 2 (and the kinematics of 3.23, 3.24).

Conventions (used everywhere in symquad, see docs/guides/models.md "Frames"):

* inertial frame I: z axis **up**; body frame B: x forward, y left, z up;
* ``R`` maps body coordinates to inertial ones, ``v_I = R v_B``;
* Z-Y-X Euler angles ``eta = (phi, theta, psi)``: ``R(eta) = Rz(psi) Ry(theta) Rx(phi)``;
* quaternions are scalar-first ``Q = [q0, q1, q2, q3]``, Hamilton product, ``R(Q)`` of (2.20).

Every function takes ``ops`` (see :mod:`symquad.ops`); the default is numpy, so the public
functions below work on floats and arrays, while the models and laws pass ``ops=CASADI``
and the audit ``ops=SYMPY``.  Each equation is written once, here.
"""
from __future__ import annotations

from .ops import NUMPY

__all__ = [
    "rot_x", "rot_y", "rot_z", "euler_to_rotation", "skew", "quaternion_multiply",
    "quaternion_inverse", "quaternion_norm", "quaternion_identity", "quaternion_to_rotation",
    "euler_to_quaternion", "quaternion_to_euler", "quaternion_kinematics_matrix",
    "quaternion_derivative", "euler_rate_matrix", "body_rate_matrix", "euler_rates",
    "euler_rates_from_quaternion",
    "quaternion_error", "heading",
]


def rot_x(phi, ops=NUMPY):
    """Rotation about x by ``phi`` (2.4, 2.19)."""
    c, s = ops.cos(phi), ops.sin(phi)
    return ops.matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(theta, ops=NUMPY):
    """Rotation about y by ``theta`` (2.4, 2.19)."""
    c, s = ops.cos(theta), ops.sin(theta)
    return ops.matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(psi, ops=NUMPY):
    """Rotation about z by ``psi`` (2.4, 2.19)."""
    c, s = ops.cos(psi), ops.sin(psi)
    return ops.matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def euler_to_rotation(phi, theta, psi, ops=NUMPY):
    """R(eta), body to inertial, Z-Y-X: the matrix printed in (2.5) and (2.18).

    The thesis writes the product as ``Rx Ry Rz``; the matrix it prints is ``Rz Ry Rx``
    (erratum reported by ``symquad check``).  This is the printed matrix, built from its
    factors."""
    return rot_z(psi, ops) @ rot_y(theta, ops) @ rot_x(phi, ops)


def skew(x, ops=NUMPY):
    """Skew-symmetric matrix S(x) with S(x) y = x × y (2.21)."""
    return ops.matrix([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def quaternion_multiply(q, p, ops=NUMPY):
    """Hamilton product ``Q1 ⊙ Q2`` with Q1 = [q0, q], Q2 = [p0, p] (2.14):
    ``[p0 q0 − qᵀp, q0 p + p0 q + q × p]``."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    return ops.vector([
        p0 * q0 - (q1 * p1 + q2 * p2 + q3 * p3),
        q0 * p1 + p0 * q1 + (q2 * p3 - q3 * p2),
        q0 * p2 + p0 * q2 + (q3 * p1 - q1 * p3),
        q0 * p3 + p0 * q3 + (q1 * p2 - q2 * p1),
    ])


def quaternion_inverse(q, ops=NUMPY):
    """Inverse (conjugate) of a unit quaternion, ``[q0, −q]`` (2.11)."""
    return ops.vector([q[0], -q[1], -q[2], -q[3]])


def quaternion_norm(q, ops=NUMPY):
    """Norm (2.12); a unit quaternion (2.10) has norm 1."""
    return ops.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


def quaternion_identity(ops=NUMPY):
    """Identity quaternion Q_I = [1, 0, 0, 0] (2.17)."""
    return ops.vector([1, 0, 0, 0])


def quaternion_error(q_des, q, ops=NUMPY):
    """Attitude error ``Qe = Qd⁻¹ ⊙ Q`` (2.15–2.16, 5.86–5.87)."""
    return quaternion_multiply(quaternion_inverse(q_des, ops), q, ops)


def quaternion_to_rotation(q, ops=NUMPY):
    """Rodrigues form R(Q) = (q0² − qᵀq) I + 2 q0 S(q) + 2 q qᵀ, expanded (2.20)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return ops.matrix([
        [1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q0 * q2 + q1 * q3)],
        [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2)],
    ])


def euler_to_quaternion(phi, theta, psi, ops=NUMPY):
    """Z-Y-X Euler angles to the unit quaternion (2.27)."""
    return quaternion_from_half_angles(ops.cos(phi / 2), ops.sin(phi / 2), ops.cos(theta / 2),
                                       ops.sin(theta / 2), ops.cos(psi / 2), ops.sin(psi / 2), ops)


def quaternion_from_half_angles(cf, sf, ct, st, cp, sp_, ops=NUMPY):
    """(2.27) from the cosines and sines of the half angles phi/2, theta/2, psi/2 (the RC
    reference's form, whose half-angle values come from tables: codegen.generate.rc_tables)."""
    return ops.vector([
        cf * ct * cp + sf * st * sp_,
        -cf * st * sp_ + ct * cp * sf,
        cf * cp * st + sf * ct * sp_,
        cf * ct * sp_ - sf * cp * st,
    ])


def quaternion_to_euler(q, ops=NUMPY):
    """Unit quaternion to Z-Y-X Euler angles (the unnumbered inverse of 2.27).

    The asin argument is clamped to [−1, 1] so rounding near ±90° pitch cannot give NaN."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    s = ops.fmin(ops.fmax(2 * (q0 * q2 - q3 * q1), -1), 1)
    return ops.vector([
        ops.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2)),
        ops.asin(s),
        ops.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 * q2 + q3 * q3)),
    ])


def heading(q, ops=NUMPY):
    """The angle a of the rotation about the inertial vertical in the swing–twist decomposition
    Q = (cos a/2, 0, 0, sin a/2) ⊙ S, S with no vertical part (s3 = 0, a tilt only): the
    heading that an estimate started from the accelerometer's tilt (yaw unobservable) leaves
    out.  a = 2 atan2(q3, q0), written as atan2(2 q0 q3, q0² − q3²) so that a ∈ (−π, π] for
    either sign of Q.  The Z-Y-X yaw of (cos a/2, 0, 0, −sin a/2) ⊙ Q is ψ − a, its roll and
    pitch those of Q (R_z(−a) R_z(ψ) = R_z(ψ − a))."""
    return ops.atan2(2 * q[0] * q[3], q[0] * q[0] - q[3] * q[3])


def quaternion_kinematics_matrix(q, ops=NUMPY):
    """A(q0, q) = [−qᵀ; q0 I + S(q)] of (3.23), 4×3."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return ops.matrix([
        [-q1, -q2, -q3],
        [q0, -q3, q2],
        [q3, q0, -q1],
        [-q2, q1, q0],
    ])


def quaternion_derivative(q, omega, ops=NUMPY):
    """Q̇ = ½ Q ⊙ [0, ω] = ½ A(q0, q) ω with ω in the body frame (3.23, 5.84)."""
    return 0.5 * (quaternion_kinematics_matrix(q, ops) @ omega)


def body_rate_matrix(phi, theta, ops=NUMPY):
    """W(η) with ω = W(η) η̇ for Z-Y-X angles (the inverse of the first rows of 3.24)."""
    cf, sf = ops.cos(phi), ops.sin(phi)
    ct, st = ops.cos(theta), ops.sin(theta)
    return ops.matrix([[1, 0, -st], [0, cf, sf * ct], [0, -sf, cf * ct]])


def euler_rate_matrix(phi, theta, ops=NUMPY):
    """W(η)⁻¹ with η̇ = W⁻¹ ω: the first three rows of (3.24)."""
    cf, sf = ops.cos(phi), ops.sin(phi)
    ct, tt = ops.cos(theta), ops.tan(theta)
    return ops.matrix([[1, sf * tt, cf * tt], [0, cf, -sf], [0, sf / ct, cf / ct]])


def euler_rates(eta, omega, ops=NUMPY):
    """η̇ = W(η)⁻¹ ω (3.24, rows 1–3)."""
    return euler_rate_matrix(eta[0], eta[1], ops) @ omega


def euler_rates_from_quaternion(q, omega, ops=NUMPY):
    """η̇ = W(η)⁻¹ ω of (3.24) with the sines and cosines of φ, θ read off R(Q) (2.20)
    instead of computed: sθ = −R31, cθ² = R32² + R33², sφ = R32/cθ, cφ = R33/cθ.  No
    trigonometry (one division, one square root); equal to ``euler_rates`` at
    ``quaternion_to_euler(q)`` for a unit quaternion with |θ| < 90°."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    r31 = 2 * (q1 * q3 - q0 * q2)
    r32 = 2 * (q0 * q1 + q2 * q3)
    r33 = 1 - 2 * (q1 * q1 + q2 * q2)
    ic2 = 1.0 / (r32 * r32 + r33 * r33)          # 1 / cos²θ
    ic = ops.sqrt(ic2)                            # 1 / cos θ
    st = -r31
    wy, wz = omega[1], omega[2]
    a = r32 * wy + r33 * wz                        # cθ (sφ ω2 + cφ ω3)
    return ops.vector([omega[0] + st * ic2 * a,
                       (r33 * wy - r32 * wz) * ic,
                       a * ic2])
