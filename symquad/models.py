"""Dynamic models of thesis chapter 3, as CasADi functions built from one set of equations.

Frame convention (docs/guides/models.md "Frames"): inertial z **up**, ``R`` body → inertial,
``R(η) = Rz Ry Rx``.  Rotor layout of the '+' frame read off the mixing (3.8):

=====  ===============  =================================
rotor  position (x, y)  spin seen from above (thesis 2.1)
=====  ===============  =================================
1      (−l, 0)          clockwise
2      (0, +l)          counter-clockwise
3      (+l, 0)          clockwise
4      (0, −l)          counter-clockwise
=====  ===============  =================================

so that ``τφ = b l (Ω2² − Ω4²)``, ``τθ = b l (Ω1² − Ω3²)`` and the reaction torque of the
clockwise pair yaws the body counter-clockwise, ``τψ = k (Ω1² − Ω2² + Ω3² − Ω4²)`` (3.8).

The rotors' angular momentum along body +z is ``Jr Ωr`` with the *signed* residual speed
``Ωr = Σ sᵢ Ωᵢ = −Ω1 + Ω2 − Ω3 + Ω4`` (``sᵢ`` = +1 for counter-clockwise).  This is (3.13)
with the spin signs of section 2.1; the printed (3.14) ``Ω1 − Ω2 − Ω3 + Ω4`` is not a
signed sum of spins (erratum, see ``symquad check``).  With it the gyroscopic torque keeps
the printed form (3.20) ``Ga = Jr Ωr (ω × ẑ)``.

Every equation is a function of ``ops`` (CasADi, numpy or sympy) and of a parameter mapping
``P`` with the keys ``mass g l b k Ixx Iyy Izz Jr`` (numbers or symbols).  A mapping that also
has ``drag_x drag_y`` (``Params.plant_dict``: the simulated vehicle, not the thesis' model)
adds the linear rotor drag of :func:`rotor_drag_accel` to the translational dynamics; without
those keys (``Params.model_dict``, the audit's symbols) the equations are the thesis' as printed.
"""
from __future__ import annotations

from typing import Mapping

import casadi as ca

from . import attitude as att
from .ops import CASADI

ROTOR_SPIN = (-1, 1, -1, 1)
"""sᵢ: +1 where rotor i spins counter-clockwise seen from above (about body +z)."""

ROTOR_POSITIONS = ((-1, 0), (0, 1), (1, 0), (0, -1))
"""Rotor positions in units of the arm length l, body (x, y)."""

# state layouts -----------------------------------------------------------------------------
NE_QUAT_STATE = ("x", "y", "z", "vx", "vy", "vz", "q0", "q1", "q2", "q3", "p", "q", "r")
"""Newton–Euler quaternion state: inertial position, inertial velocity, Q, body rates ω."""
NE_EULER_STATE = ("phi", "theta", "psi", "p", "q", "r")
"""Euler-rate attitude state of (3.24): η and body rates ω."""
EL_STATE = ("x", "y", "z", "phi", "theta", "psi", "dx", "dy", "dz", "dphi", "dtheta", "dpsi")
"""Euler–Lagrange state: generalized coordinates q = (ζ, η) and their rates."""
WRENCH_INPUT = ("U1", "tau_phi", "tau_theta", "tau_psi", "Omega_r")
"""Direct input: thrust, body torques, and the signed residual rotor speed Ωr."""
ROTOR_INPUT = ("Omega1", "Omega2", "Omega3", "Omega4")
"""Rotor-speed input (rad/s), mapped through (3.8)."""


# (3.8) and (3.13)/(3.20) -----------------------------------------------------------------
def mixing(omega_sq, P: Mapping, ops=CASADI):
    """(U1, τφ, τθ, τψ) from the squared rotor speeds, the '+' mixing (3.8) (with 2.2)."""
    w1, w2, w3, w4 = omega_sq[0], omega_sq[1], omega_sq[2], omega_sq[3]
    b, l, k = P["b"], P["l"], P["k"]
    return ops.vector([b * (w1 + w2 + w3 + w4), b * l * (w2 - w4), b * l * (w1 - w3),
                       k * (w1 - w2 + w3 - w4)])


def residual_rotor_speed(omega, ops=CASADI):
    """Ωr = Σ sᵢ Ωᵢ (3.13 with the spin directions of section 2.1)."""
    return sum(s * omega[i] for i, s in enumerate(ROTOR_SPIN))


def gyroscopic_torque(w, omega_r, P: Mapping, ops=CASADI):
    """Ga = Jr Ωr (ω × ẑ) = Jr Ωr [ω2, −ω1, 0] (3.20)."""
    jr = P["Jr"]
    return ops.vector([jr * omega_r * w[1], -jr * omega_r * w[0], 0])


def inertia_matrix(P: Mapping, ops=CASADI):
    """I_B = diag(Iφ, Iθ, Iψ) (3.18)."""
    return ops.diag([P["Ixx"], P["Iyy"], P["Izz"]])


# Newton–Euler ----------------------------------------------------------------------------
def translational_accel(R, U1, P: Mapping, ops=CASADI):
    """v̇ = −g ẑ + (U1/m) R ẑ: (3.16) in the z-up frame; equals (3.11)."""
    e3 = ops.vector([0, 0, 1])
    return (U1 / P["mass"]) * (R @ e3) - P["g"] * e3


def rotor_drag_accel(R, v, U1, P: Mapping, ops=CASADI):
    """Linear rotor drag per unit mass, inertial frame:
    R diag(−k_x, −k_y, 0) Rᵀ v · √(U1 / (m g)) / m.

    Not in the thesis (its plant has thrust only, so in flight an accelerometer reads
    (0, 0, U1/m) whatever the tilt).  Real rotors in translation tilt their discs (blade
    flapping) and meet the air obliquely (induced drag): a body-horizontal force opposing
    the body-frame velocity, linear in it and in each rotor's speed (Martin & Salaün 2010,
    "The true role of accelerometer feedback in quadrotor control", ICRA; Leishman,
    Macdonald, Beard, McLain 2014, "Quadrotors and accelerometers: state estimation with an
    improved dynamic model", IEEE CSM 34(1)).  It is what makes tilt observable to the
    accelerometer: at the terminal velocity the body-horizontal specific force is −k v_B / m,
    the tilted thrust's horizontal share.  ``P["drag_x"]``, ``P["drag_y"]`` (N·s/m, per
    vehicle) are its values at hover; the rotor speed enters as the RMS speed relative to
    hover, Ω_rms/Ω_h = √(U1/(m g)) (U1 = b Σ Ωᵢ², (3.8)): no thrust, no rotor drag."""
    vb = R.T @ v
    m = P["mass"]
    s = ops.sqrt(U1 / (m * P["g"])) / m
    fb = ops.vector([-P["drag_x"] * s * vb[0], -P["drag_y"] * s * vb[1], 0])
    return R @ fb


def angular_accel(w, tau, omega_r, P: Mapping, ops=CASADI):
    """ω̇ = I_B⁻¹ (−ω × I_B ω − Ga + τ) (3.18, 3.20); expanded as the last rows of (3.24)."""
    ixx, iyy, izz = P["Ixx"], P["Iyy"], P["Izz"]
    ga = gyroscopic_torque(w, omega_r, P, ops)
    return ops.vector([
        ((iyy - izz) * w[1] * w[2] + tau[0] - ga[0]) / ixx,
        ((izz - ixx) * w[0] * w[2] + tau[1] - ga[1]) / iyy,
        ((ixx - iyy) * w[0] * w[1] + tau[2] - ga[2]) / izz,
    ])


def ne_quat_rhs(x, wrench, P: Mapping, ops=CASADI):
    """ẋ of the Newton–Euler quaternion model (3.15)–(3.18), (3.20), (3.23), plus the rotor
    drag of :func:`rotor_drag_accel` when ``P`` has ``drag_x`` (the simulated vehicle).

    ``x`` = NE_QUAT_STATE, ``wrench`` = WRENCH_INPUT."""
    v = ops.vector([x[3], x[4], x[5]])
    q = ops.vector([x[6], x[7], x[8], x[9]])
    w = ops.vector([x[10], x[11], x[12]])
    tau = ops.vector([wrench[1], wrench[2], wrench[3]])
    R = att.quaternion_to_rotation(q, ops)
    acc = translational_accel(R, wrench[0], P, ops)
    if "drag_x" in P:
        acc = acc + rotor_drag_accel(R, v, wrench[0], P, ops)
    qd = att.quaternion_derivative(q, w, ops)
    wd = angular_accel(w, tau, wrench[4], P, ops)
    return ops.vector([v[0], v[1], v[2], acc[0], acc[1], acc[2], qd[0], qd[1], qd[2], qd[3],
                       wd[0], wd[1], wd[2]])


def ne_euler_rhs(x, wrench, P: Mapping, ops=CASADI):
    """ẋ of the Euler-rate attitude model (3.24): η̇ = W⁻¹ ω, ω̇ of (3.18)."""
    eta = ops.vector([x[0], x[1], x[2]])
    w = ops.vector([x[3], x[4], x[5]])
    tau = ops.vector([wrench[1], wrench[2], wrench[3]])
    ed = att.euler_rates(eta, w, ops)
    wd = angular_accel(w, tau, wrench[4], P, ops)
    return ops.vector([ed[0], ed[1], ed[2], wd[0], wd[1], wd[2]])


def rotor_wrench(omega, P: Mapping, ops=CASADI):
    """WRENCH_INPUT from rotor speeds: (3.8) plus Ωr (3.13)."""
    sq = ops.vector([omega[i] * omega[i] for i in range(4)])
    m = mixing(sq, P, ops)
    return ops.vector([m[0], m[1], m[2], m[3], residual_rotor_speed(omega, ops)])


def rotor_speed_rhs(omega, tau_m, P: Mapping, ops=CASADI):
    """Jr Ω̇ᵢ = τMᵢ − k Ωᵢ² (3.21, 3.22)."""
    return ops.vector([(tau_m[i] - P["k"] * omega[i] * omega[i]) / P["Jr"] for i in range(4)])


def motor_wrench(omega, tau_m, P: Mapping, ops=CASADI):
    """WRENCH_INPUT with rotor dynamics: thrusts from (3.8); the yaw torque is the reaction
    to the motor torques, τψ = −Σ sᵢ τMᵢ, which equals k(Ω1² − Ω2² + Ω3² − Ω4²) at the
    equilibrium τMᵢ = Qᵢ of (3.21)."""
    sq = ops.vector([omega[i] * omega[i] for i in range(4)])
    m = mixing(sq, P, ops)
    tau_psi = -sum(s * tau_m[i] for i, s in enumerate(ROTOR_SPIN))
    return ops.vector([m[0], m[1], m[2], tau_psi, residual_rotor_speed(omega, ops)])


# Euler–Lagrange --------------------------------------------------------------------------
def lagrangian(q, qd, P: Mapping, form: str, ops=CASADI):
    """L(q, q̇) = T_trans + T_rot − U (3.2)–(3.5).

    ``form="thesis"``: T_rot = ½ η̇ᵀ I η̇ with constant I (3.3) as stated;
    ``form="exact"``: T_rot = ½ ωᵀ I_B ω with ω = W(η) η̇."""
    zeta_d = ops.vector([qd[0], qd[1], qd[2]])
    eta_d = ops.vector([qd[3], qd[4], qd[5]])
    I = inertia_matrix(P, ops)
    t_trans = 0.5 * P["mass"] * ops.dot(zeta_d, zeta_d)
    if form == "thesis":
        w = eta_d
    elif form == "exact":
        w = att.body_rate_matrix(q[3], q[4], ops) @ eta_d
    else:
        raise ValueError(f"form must be 'thesis' or 'exact', got {form!r}")
    t_rot = 0.5 * ops.dot(w, I @ w)
    return t_trans + t_rot - P["mass"] * P["g"] * q[2]


def el_generalized_force(q, qd, wrench, P: Mapping, form: str, ops=CASADI):
    """(F_ζ, τ_η) of (3.6): the thrust R(η) ẑ U1 in the inertial frame; the body torque minus
    the gyroscopic torque mapped to the Euler coordinates by Wᵀ (exact form) or taken as is
    with ω ≈ η̇ (the thesis' form)."""
    R = att.euler_to_rotation(q[3], q[4], q[5], ops)
    f = R @ ops.vector([0, 0, wrench[0]])
    eta_d = ops.vector([qd[3], qd[4], qd[5]])
    if form == "exact":
        W = att.body_rate_matrix(q[3], q[4], ops)
        w = W @ eta_d
    else:
        W = None
        w = eta_d
    ga = gyroscopic_torque(w, wrench[4], P, ops)
    tb = ops.vector([wrench[1] - ga[0], wrench[2] - ga[1], wrench[3] - ga[2]])
    te = W.T @ tb if W is not None else tb
    return ops.vector([f[0], f[1], f[2], te[0], te[1], te[2]])


def euler_lagrange_accel(q, qd, wrench, P: Mapping, form: str, ops=CASADI):
    """q̈ from d/dt ∂L/∂q̇ − ∂L/∂q = Q (3.6), formed symbolically:
    M(q) q̈ = Q + ∂L/∂q − (∂²L/∂q̇∂q) q̇ with M = ∂²L/∂q̇²."""
    L = lagrangian(q, qd, P, form, ops)
    dL_dqd = ops.jacobian(L, qd).T
    M = ops.jacobian(dL_dqd, qd)
    C = ops.jacobian(dL_dqd, q) @ qd
    dL_dq = ops.jacobian(L, q).T
    rhs = el_generalized_force(q, qd, wrench, P, form, ops) + dL_dq - C
    return ops.solve(M, rhs)


# CasADi function builders ------------------------------------------------------------------
def _param_dict(params) -> dict[str, float]:
    return params.model_dict() if hasattr(params, "model_dict") else dict(params)


def _input(inputs: str):
    if inputs == "rotor":
        return ca.SX.sym("Omega", 4), ROTOR_INPUT
    if inputs == "wrench":
        return ca.SX.sym("u", 5), WRENCH_INPUT
    raise ValueError(f"inputs must be 'rotor' or 'wrench', got {inputs!r}")


def newton_euler_quat(params, inputs: str = "rotor", rotor_dynamics: bool = False) -> ca.Function:
    """CasADi ``f(x, u) -> xdot`` of (3.15)–(3.18), (3.20), (3.23).

    x = NE_QUAT_STATE (13); with ``rotor_dynamics`` the four rotor speeds Ω1..Ω4 are
    appended (17) and u is the motor torques τM1..τM4 (3.21–3.22).  Otherwise u is
    ROTOR_INPUT (``inputs="rotor"``) or WRENCH_INPUT (``inputs="wrench"``)."""
    P = _param_dict(params)
    if rotor_dynamics:
        x = ca.SX.sym("x", 17)
        tau_m = ca.SX.sym("tau_m", 4)
        omega = x[13:17]
        body = ne_quat_rhs(x[0:13], motor_wrench(omega, tau_m, P), P)
        xdot = ca.vertcat(body, rotor_speed_rhs(omega, tau_m, P))
        return ca.Function("ne_quat_rotor", [x, tau_m], [xdot], ["x", "tau_m"], ["xdot"])
    x = ca.SX.sym("x", 13)
    u, _ = _input(inputs)
    wrench = rotor_wrench(u, P) if inputs == "rotor" else u
    return ca.Function("ne_quat", [x, u], [ne_quat_rhs(x, wrench, P)], ["x", "u"], ["xdot"])


def newton_euler_euler(params, inputs: str = "wrench") -> ca.Function:
    """CasADi ``f(x, u) -> xdot`` of the Euler-rate model (3.24), x = NE_EULER_STATE."""
    P = _param_dict(params)
    x = ca.SX.sym("x", 6)
    u, _ = _input(inputs)
    wrench = rotor_wrench(u, P) if inputs == "rotor" else u
    return ca.Function("ne_euler", [x, u], [ne_euler_rhs(x, wrench, P)], ["x", "u"], ["xdot"])


def euler_lagrange(params, form: str = "exact", inputs: str = "wrench") -> ca.Function:
    """CasADi ``f(x, u) -> xdot`` derived from the Lagrangian, x = EL_STATE (12).

    ``form="thesis"`` uses the kinetic energy as stated in (3.2)–(3.3), ``"exact"`` the
    rotational energy ½ ωᵀ I_B ω with ω = W(η) η̇."""
    P = _param_dict(params)
    x = ca.SX.sym("x", 12)
    u, _ = _input(inputs)
    wrench = rotor_wrench(u, P) if inputs == "rotor" else u
    qdd = euler_lagrange_accel(x[0:6], x[6:12], wrench, P, form)
    return ca.Function(f"el_{form}", [x, u], [ca.vertcat(x[6:12], qdd)], ["x", "u"], ["xdot"])
