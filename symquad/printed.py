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
