"""Equations as the thesis prints them, encoded once and used only for comparison.

Nothing in the models, laws or firmware uses this module; the audit (``symquad check``)
and the tests compare these forms with symquad's own derivations.  Each function states
its equation number and reproduces the printed expression literally, misprints included.
"""
from __future__ import annotations

from typing import Mapping

from . import attitude as att
from .ops import CASADI


def eq_2_5_product(phi, theta, psi, ops=CASADI):
    """(2.5)/(2.18) as written: ``R = Rx Ry Rz`` (the printed matrix is Rz Ry Rx)."""
    return att.rot_x(phi, ops) @ att.rot_y(theta, ops) @ att.rot_z(psi, ops)


def eq_3_14(omega, ops=CASADI):
    """(3.14) as printed: Ω = Ω1 − Ω2 − Ω3 + Ω4."""
    return omega[0] - omega[1] - omega[2] + omega[3]


def eq_3_11(eta, U1, P: Mapping, ops=CASADI):
    """(3.11) as printed: ζ̈ = [cφ sθ cψ + sφ sψ, cφ sθ sψ − sφ cψ, cφ cθ] U1/m − g ẑ."""
    phi, theta, psi = eta[0], eta[1], eta[2]
    cf, sf, ct, st = ops.cos(phi), ops.sin(phi), ops.cos(theta), ops.sin(theta)
    cp, sp_ = ops.cos(psi), ops.sin(psi)
    m = P["mass"]
    return ops.vector([(cf * st * cp + sf * sp_) * U1 / m, (cf * st * sp_ - sf * cp) * U1 / m,
                       cf * ct * U1 / m - P["g"]])


def eq_3_12(eta_d, tau, omega_res, P: Mapping, ops=CASADI):
    """(3.12) as printed: η̈ with the coupling θ̇ψ̇(Iθ−Iψ)/Iφ …, the gyroscopic terms
    ∓(Jr/I)·rate·Ω and the input matrix diag(l/Iφ, l/Iθ, 1/Iψ) acting on τ.

    ``omega_res`` is the Ω of the thesis (its (3.14) when fed from rotor speeds)."""
    fd, td, pd = eta_d[0], eta_d[1], eta_d[2]
    ixx, iyy, izz, jr, l = P["Ixx"], P["Iyy"], P["Izz"], P["Jr"], P["l"]
    return ops.vector([
        td * pd * (iyy - izz) / ixx - jr / ixx * td * omega_res + l / ixx * tau[0],
        fd * pd * (izz - ixx) / iyy + jr / iyy * fd * omega_res + l / iyy * tau[1],
        fd * td * (ixx - iyy) / izz + tau[2] / izz,
    ])


def eq_4_3_pi4(c_t, rho, r):
    """(4.1)/(4.3) as printed: b = 4 C_T ρ r⁴ / π⁴."""
    import math
    return 4.0 * c_t * rho * r**4 / math.pi**4


def eq_2_5_matrix(phi, theta, psi, ops=CASADI):
    """The matrix printed in (2.5) (and, reordered, in (2.18))."""
    cf, sf, ct, st = ops.cos(phi), ops.sin(phi), ops.cos(theta), ops.sin(theta)
    cp, sp_ = ops.cos(psi), ops.sin(psi)
    return ops.matrix([
        [ct * cp, sf * st * cp - cf * sp_, sf * sp_ + cf * st * cp],
        [ct * sp_, cf * cp + sf * st * sp_, cf * st * sp_ - cp * sf],
        [-st, ct * sf, ct * cf],
    ])


def eq_2_14_expansion(q, p, ops=CASADI):
    """The component form printed in (2.14)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    return ops.vector([
        p0 * q0 - (q1 * p1 + q2 * p2 + q3 * p3),
        p1 * q0 - p2 * q3 + p3 * q2 + q1 * p0,
        p1 * q3 - p3 * q1 + p2 * q0 + p0 * q2,
        p2 * q1 - p1 * q2 + p3 * q0 + p0 * q3,
    ])


def eq_2_16_expansion(q, p, ops=CASADI):
    """The component form printed in (2.16) for Q1⁻¹ ⊙ Q2."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    return ops.vector([
        p0 * q0 + (q1 * p1 + q2 * p2 + q3 * p3),
        p1 * q0 + p2 * q3 - p3 * q2 - q1 * p0,
        p3 * q1 - p1 * q3 + p2 * q0 - p0 * q2,
        p1 * q2 - p2 * q1 + p3 * q0 - p0 * q3,
    ])


def eq_3_16(R, U1, P, ops=CASADI):
    """(3.16) as printed: v̇ = g ẑ − (U1/m) Rᵀ ẑ."""
    e3 = ops.vector([0, 0, 1])
    return P["g"] * e3 - (U1 / P["mass"]) * (R.T @ e3)


def eq_3_13(omega, ops=CASADI):
    """(3.13) as printed, as a scalar: Σ (−1)^(i+1) Ωᵢ = Ω1 − Ω2 + Ω3 − Ω4."""
    return omega[0] - omega[1] + omega[2] - omega[3]


def eq_5_12_tau(eta_d, e_ang, e_rate, omega_res, k, ref_acc, P, ops=CASADI):
    """(5.12) as printed: τφ = Iφ/l [−θ̇ψ̇(Iθ−Iψ)/Iφ + Jr/Iφ θ̇ Ω + φ̈d − k1 e2 − k2 ē2 − e1], …"""
    ixx, iyy, izz, jr, l = P["Ixx"], P["Iyy"], P["Izz"], P["Jr"], P["l"]
    fd, td, pd = eta_d[0], eta_d[1], eta_d[2]
    eb = [e_rate[i] + k[2 * i] * e_ang[i] for i in range(3)]
    v = [ref_acc[i] - k[2 * i] * e_rate[i] - k[2 * i + 1] * eb[i] - e_ang[i] for i in range(3)]
    return ops.vector([
        ixx / l * (-td * pd * (iyy - izz) / ixx + jr / ixx * td * omega_res + v[0]),
        iyy / l * (-fd * pd * (izz - ixx) / iyy - jr / iyy * fd * omega_res + v[1]),
        izz * (-fd * td * (ixx - iyy) / izz + v[2]),
    ])


def eq_5_13_tau(eta_d, e_ang, e_rate, omega_res, k, P, ops=CASADI):
    """(5.13) as printed: (5.12) with (5.4) substituted and φ̈d dropped."""
    return eq_5_12_tau(eta_d, e_ang, e_rate, omega_res, k, (0, 0, 0), P, ops)


def eq_5_132_xi_dot(u_bar, s, lam, rho, xi_hat):
    """(5.132) as printed: ξ̂̇ = +λ⁻¹ ū (ω − ω*) − ϱ ξ̂."""
    return u_bar * s / lam - rho * xi_hat


def eq_4_7_omega_max(voltage, kv):
    """(4.7) as printed: 1065.6 rad/s, which is 11.1 × 800 × 0.12 (not × 2π/60)."""
    return voltage * kv * 0.12


def eq_4_8_thrust(b, omega_max):
    """(4.8) as printed: T = 4 b Ω_max², quoted as 49.96 N = 5.098 kg."""
    return 4.0 * b * omega_max**2
