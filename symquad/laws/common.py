"""Pieces shared by the four laws: measurement conversion and model inversion.

Every law sees the same measurement ``meas = [q0, q1, q2, q3, ω1, ω2, ω3]`` (attitude
estimate and gyro rates, body frame).  The gyroscopic term uses the residual rotor speed
of the *previous* command ``omega_last`` (the thesis puts it on the left of (5.14)/(5.105),
which would make the allocation implicit; one step of delay makes it explicit)."""
from __future__ import annotations

from typing import Mapping

from .. import abi
from .. import attitude as att
from .. import models
from ..ops import CASADI

# the vector layouts, from the ABI description (symquad.abi)
MEAS = abi.MEAS_ELEMENTS
EULER_REF = abi.ref_elements("euler")
QUAT_REF = abi.ref_elements("quat")


class StateRate:
    """ṡ of a law's state in the form the adaptation laws have, element by element
    ṡᵢ = decayᵢ sᵢ + gainᵢ basisᵢ (σ-modification or 0; the gradient term; Sᵢ or 1).

    ``rate`` gives ṡ; ``euler_step`` the explicit Euler step s + dt ṡ, evaluated as
    sᵢ (1 + dt decayᵢ) + (dt gainᵢ) basisᵢ so that the factors shared by the nine rule
    centres of an estimator are formed once."""

    def __init__(self):
        self.decay, self.gain, self.basis, self.bound = [], [], [], []

    @classmethod
    def concat(cls, *parts: "StateRate") -> "StateRate":
        """The parts one after the other (the order of the law's STATE)."""
        out = cls()
        for part in parts:
            out.decay += part.decay
            out.gain += part.gain
            out.basis += part.basis
            out.bound += part.bound
        return out

    def add(self, decay, gain, basis=1.0, bound=None):
        """``bound``: the projection |sᵢ| <= bound applied after each discrete step (None:
        none); the continuous ``rate`` does not see it."""
        self.decay.append(decay)
        self.gain.append(gain)
        self.basis.append(basis)
        self.bound.append(bound)

    def rate(self, state, ops=CASADI):
        return ops.vector([self.decay[i] * state[i] + self.gain[i] * self.basis[i]
                           for i in range(len(self.decay))])

    @staticmethod
    def euler_factors(decay, gain, dt):
        """(keep, push) of sᵢ + dt ṡᵢ = sᵢ keep + push basisᵢ; keep is None for no decay."""
        keep = None if (isinstance(decay, (int, float)) and decay == 0) else 1 + dt * decay
        return keep, dt * gain

    def euler_step(self, state, dt, ops=CASADI):
        out = []
        for i in range(len(self.decay)):
            keep, push = self.euler_factors(self.decay[i], self.gain[i], dt)
            held = state[i] if keep is None else state[i] * keep
            nxt = held + (push if isinstance(self.basis[i], float) and self.basis[i] == 1.0
                          else push * self.basis[i])
            if self.bound[i] is not None:
                nxt = ops.fmin(ops.fmax(nxt, -self.bound[i]), self.bound[i])
            out.append(nxt)
        return ops.vector(out)


def split_meas(meas, ops=CASADI):
    q = ops.vector([meas[0], meas[1], meas[2], meas[3]])
    w = ops.vector([meas[4], meas[5], meas[6]])
    return q, w


def euler_from_meas(meas, ops=CASADI, naive=False):
    """(η, η̇) from the measurement: the inverse of (2.27) and the rows 1–3 of (3.24), the
    latter in its trig-free form (the attitude estimator delivers a unit quaternion), or with
    sin/cos/tan as printed when ``naive``."""
    q, w = split_meas(meas, ops)
    if naive:
        eta = att.quaternion_to_euler(q, ops)
        return eta, att.euler_rates(eta, w, ops)
    return euler_and_rates_from_quaternion(q, w, ops)


def tilt_entries(q):
    """R32, R33 of R(Q) (2.20), the last row's entries that give φ and cos θ."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return 2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2)


def cos2_pitch(q):
    """cos²θ = R32² + R33² (2.20): what the Euler rates (3.24) divide by (its root), and the
    generated steps' pitch test (``symquad_check_pitch`` and the Euler kernels' guard)."""
    r32, r33 = tilt_entries(q)
    return r32 * r32 + r33 * r33


def euler_and_rates_from_quaternion(q, w, ops=CASADI):
    """(η, η̇) with the entries of R(Q) (2.20) and one square root shared: cθ = √(R32² + R33²),
    φ = atan2(R32, R33), θ = atan2(−R31, cθ) (= asin(−R31) of the inverse of (2.27) for a unit
    quaternion, |θ| < 90°, without the asin), ψ = atan2(R21, R11); η̇ = W(η)⁻¹ ω (3.24, rows
    1–3) with sφ = R32/cθ, cφ = R33/cθ, tan θ = sθ/cθ (the form of
    ``attitude.euler_rates_from_quaternion``, with 1/cθ from the same root)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    r31 = 2 * (q1 * q3 - q0 * q2)
    r32, r33 = tilt_entries(q)
    r21 = 2 * (q1 * q2 + q0 * q3)
    r11 = 1 - 2 * (q2 * q2 + q3 * q3)
    ct = ops.sqrt(cos2_pitch(q))                  # cos θ
    st = -r31
    eta = ops.vector([ops.atan2(r32, r33), ops.atan2(st, ct), ops.atan2(r21, r11)])
    ic = 1.0 / ct
    ic2 = ic * ic
    wy, wz = w[1], w[2]
    a = r32 * wy + r33 * wz                        # cθ (sφ ω2 + cφ ω3)
    rates = ops.vector([w[0] + st * ic2 * a, (r33 * wy - r32 * wz) * ic, a * ic2])
    return eta, rates


def drift(rate, omega_r, P: Mapping, ops=CASADI):
    """The torque-free part of ω̇ in (3.24) (coupling and gyroscopic terms), evaluated at
    ``rate``; the Euler laws use it with rate = η̇, i.e. the design model (3.12) corrected."""
    return models.angular_accel(rate, ops.vector([0, 0, 0]), omega_r, P, ops)


def inverse_dynamics(rate, v, omega_r, P: Mapping, ops=CASADI, naive=False):
    """τ with ṙate = v under ṙate = drift + I⁻¹ τ: τᵢ = Iᵢ (vᵢ − driftᵢ) (5.12, 5.104).

    Evaluated as (3.18, 3.20) solved for τ, τ = I v + ω × I ω + Ga, factored per axis:
    τφ = Iφ v1 + ω2 (Jr Ωr − (Iθ − Iψ) ω3), τθ = Iθ v2 − ω1 ((Iψ − Iφ) ω3 + Jr Ωr),
    τψ = Iψ v3 − (Iφ − Iθ) ω1 ω2 (10 mul 5 add instead of 15 mul 8 add); ``naive`` keeps
    Iᵢ (vᵢ − driftᵢ) with the drift of ``models.angular_accel``."""
    I = (P["Ixx"], P["Iyy"], P["Izz"])
    if naive:
        d = drift(rate, omega_r, P, ops)
        return ops.vector([I[i] * (v[i] - d[i]) for i in range(3)])
    w = rate
    jo = P["Jr"] * omega_r
    return ops.vector([I[0] * v[0] + w[1] * (jo - (I[1] - I[2]) * w[2]),
                       I[1] * v[1] - w[0] * ((I[2] - I[0]) * w[2] + jo),
                       I[2] * v[2] - ((I[0] - I[1]) * w[0]) * w[1]])


def quaternion_error_kinematics(qe0, qe, we, ops=CASADI):
    """q̇e = ½ (qe0 ωe − S(ωe) qe) (5.90), the vector part of Q̇e (5.89)."""
    s = att.skew(we, ops) @ qe
    return ops.vector([0.5 * (qe0 * we[i] - s[i]) for i in range(3)])


def euler_reference(eta_d, eta_d_dot, eta_d_ddot):
    """The Euler laws' reference vector (EULER_REF) from angles and their derivatives."""
    return [*eta_d, *eta_d_dot, *eta_d_ddot]


def quaternion_reference(eta_d, eta_d_dot, ops=None):
    """The quaternion laws' reference (QUAT_REF): Qd by (2.27), ωd = W(ηd) η̇d."""
    from ..ops import NUMPY
    ops = ops or NUMPY
    qd = att.euler_to_quaternion(eta_d[0], eta_d[1], eta_d[2], ops)
    wd = att.body_rate_matrix(eta_d[0], eta_d[1], ops) @ ops.vector(list(eta_d_dot))
    return [qd[0], qd[1], qd[2], qd[3], wd[0], wd[1], wd[2]]
