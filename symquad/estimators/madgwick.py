"""Madgwick's gradient-descent orientation filter, IMU form, with gyro-drift compensation.

S. O. H. Madgwick, "An efficient orientation filter for inertial and inertial/magnetic sensor
arrays", report, University of Bristol, 2010 (and Madgwick, Harrison, Vaidyanathan, ICORR
2011), section 3: the objective of the gravity direction (25) and its Jacobian (26),

    f_g(q, a) = [2(q1q3 − q0q2) − ax,  2(q0q1 + q2q3) − ay,  2(½ − q1² − q2²) − az]      (25)
    J_g(q)    = [[−2q2, 2q3, −2q0, 2q1], [2q1, 2q0, 2q3, 2q2], [0, −4q1, −4q2, 0]]       (26)

(a normalised, scalar-first q as in symquad, whose R(q)ᵀ ẑ is the first term), the step
direction ∇f = J_gᵀ f_g (34) normalised, q̂̇_ε = ∇f/|∇f| (44), the gyro-drift compensation

    ω_ε = 2 q̂* ⊗ q̂̇_ε (vector part)   (47),   ω_b = ζ Σ ω_ε Δt   (48),   ω_c = ω − ω_b   (49)

and the fusion q̂̇ = ½ q̂ ⊗ (0, ω_c) − β q̂̇_ε (42)–(43), integrated over Δt.

Discretisation (the report's and the ahrs package's ``Madgwick.updateIMU``): the bias first
(b⁺ = clamp(b + ζ dt ω_ε, ±bias_max), the Σ of (48)), then
q̃ = q + q ⊗ (0, clamp(dt ω_c / 2, ±U_MAX)) − min(β dt, S_MAX) ĝ and the renormalisation of
common.py.  |∇f| is floored at GRAD_FLOOR before the division (at the exact optimum ∇f = 0:
no 0/0; the step is then 0).  With the accelerometer outside the gate: ĝ = 0, gyro only.
The published closed form of J_gᵀ f_g is written out below (``gradient``); the update computes
the same step through ``decomposition`` (its parts along q and tangent to the unit sphere,
cheaper), and ``symquad check`` derives both from f_g with sympy and compares.
"""
from __future__ import annotations

from .. import attitude as att
from ..laws.registry import Gain
from . import common
from .registry import STATE, Estimator

U_MAX = 0.06
S_MAX = 0.004
"""|dt ω_c,i / 2| and β dt bounds of the increment (common.py: e within VALID_E)."""
common.check_increment_bounds("madgwick", U_MAX, S_MAX)
GRAD_FLOOR = 1e-10


def objective(q, a, ops):
    """f_g of (25) for a normalised a."""
    q0, q1, q2, q3 = q
    return [2 * (q1 * q3 - q0 * q2) - a[0], 2 * (q0 * q1 + q2 * q3) - a[1],
            2 * (0.5 - q1 * q1 - q2 * q2) - a[2]]


def jacobian(q):
    """J_g of (26) as published."""
    q0, q1, q2, q3 = q
    return [[-2 * q2, 2 * q3, -2 * q0, 2 * q1],
            [2 * q1, 2 * q0, 2 * q3, 2 * q2],
            [0, -4 * q1, -4 * q2, 0]]


def gradient(q, a):
    """J_gᵀ f_g in the published closed form (Madgwick 2010, (26) times (25), as in the report's
    appendix code): the form the firmware computes."""
    q0, q1, q2, q3 = q
    f0, f1, f2 = objective(q, a, None)
    return [-2 * q2 * f0 + 2 * q1 * f1,
            2 * q3 * f0 + 2 * q0 * f1 - 4 * q1 * f2,
            -2 * q0 * f0 + 2 * q3 * f1 - 4 * q2 * f2,
            2 * q1 * f0 + 2 * q2 * f1]


def decomposition(q, a, ops, a_norm=1):
    """(α, w) with J_gᵀ f_g = 4 (α q + q ⊗ (0, w)) on |q| = 1: the step split into its part
    along q and its part tangent to the unit sphere (the orthonormal basis q, q ⊗ e_i), both
    halved (from v̂/2, common.half_gravity_direction: the factors 2 of v̂ left out, exact).  With
    v̂ = R(q)ᵀ ẑ (the first term of f_g, common.gravity_direction): w = (v̂ × â)/2
    (J_g (q ⊗ e_i) = 2 v̂ × e_i, the derivative of v̂ along a body rotation), and
    α = q · J_gᵀ f_g / 4 = (J_g q) · f_g / 4 = (q1² + q2²) + (â_z − v̂ · â)/2 (J_g q = 2 v̂ − 2 ẑ:
    rows 1, 2 of degree 2, row 3 = 1 − 2 (q1² + q2²); |v̂| = 1), computed as
    (q1² + q2²)(1 + â_z) − (v̂_x â_x + v̂_y â_y)/2 (v̂_z = 1 − 2 (q1² + q2²) identically: one
    multiplication and one addition fewer, and no cancellation of â_z − v̂_z â_z near level).
    ``symquad check`` derives it from (25)
    with sympy (madgwick_gradient).  ``a_norm``: |a| when ``a`` is the raw sample (α and w are
    then |a| times those of â).  Then ∇f/|∇f| = (α q + q ⊗ (0, w))/√(α² + |w|²) and
    ω_ε = 2 vec(q* ⊗ ∇f)/|∇f| = 2 w/√(α² + |w|²): fewer operations than J_gᵀ f_g and q* ⊗ ∇f
    (the README gives the counts)."""
    vh = common.half_gravity_direction(q, ops)          # v̂/2
    w = [vh[1] * a[2] - vh[2] * a[1], vh[2] * a[0] - vh[0] * a[2], vh[0] * a[1] - vh[1] * a[0]]
    alpha = (q[1] * q[1] + q[2] * q[2]) * (a_norm + a[2]) - (vh[0] * a[0] + vh[1] * a[1])
    return alpha, w


def update(state, gyro, accel, dt, G, ops):
    q = [state[0], state[1], state[2], state[3]]
    b = [state[4], state[5], state[6]]
    a2, gate = common.accel_gate(accel, G, ops)
    # the step direction and ω_ε are invariant to the scale of (α, w): with the raw sample,
    # α |a| = (q1² + q2²)(|a| + a_z) − (v̂_x a_x + v̂_y a_y)/2 and w |a| = (v̂ × a)/2, so â = a/|a| is never formed (no
    # division; |a| enters once).  Outside the gate ginv = 0 takes the correction out; α and w
    # stay finite there because the step rejects |a_i| > ACCEL_MAX (SYMQUAD_ERR_MEAS)
    alpha, w = decomposition(q, accel, ops, ops.sqrt(a2))
    g2 = alpha * alpha + (w[0] * w[0] + w[1] * w[1] + w[2] * w[2])     # (|a| |∇f| / 4)²
    lo = G["accel_gate"][0] * G["g"]
    ginv = ops.if_else_zero(gate, 1 / ops.sqrt(ops.fmax(g2, (lo * GRAD_FLOOR / 4) ** 2)))
    # q + dt (½ q ⊗ (0, ω_c) − β ∇f/|∇f|) = (1 − ks α) q + q ⊗ (0, dt ω_c/2 − ks w), ks = β dt/√g2
    ks = ops.fmin(G["beta"] * dt, S_MAX) * ginv
    kw = [ks * w[i] for i in range(3)]
    # ω_ε = 2 w / √g2 (47), times ζ dt for the Σ of (48): r · ks w with r = 2 ζ dt / min(β dt,
    # S_MAX) = max(2 ζ/β, 2 ζ dt/S_MAX) (β > 0), one multiplication instead of ζ dt/√g2's two
    r = ops.fmax(2 * G["zeta"] / G["beta"], (2 * G["zeta"] / S_MAX) * dt)
    bn = [common.clamp(b[i] + r * kw[i], G["bias_max"], ops) for i in range(3)]
    omega = [gyro[i] - bn[i] for i in range(3)]
    qn, n = common.attitude_step(q, omega, dt, U_MAX, ops, kw, 1 - ks * alpha)
    return qn, omega, qn + bn, n, gate


ESTIMATOR = Estimator(
    name="madgwick",
    title="Madgwick gradient-descent filter (IMU) with gyro-drift compensation",
    references="Madgwick 2010, (25)–(26), (34), (42)–(44), (47)–(49)",
    state=STATE,
    gains=(
        Gain("beta", 0, 0.1, "gradient-step gain (rad/s); default: β = √(3/4) ω̃_β (Madgwick 2010, "
             "(50)) with ω̃_β = 6.6 °/s of gyro error (assumption: the MPU-6000's ±5 % sensitivity "
             "tolerance at 2 rad/s of flight rate; the report's own IMU experiment used 0.033 at "
             "rest); generate refuses β dt above the step bound S_MAX", lo=0.0, hi=1.6),
        Gain("zeta", 0, 0.015, "gyro-drift gain (rad/s^2); default: ζ = √(3/4) ω̃_ζ (Madgwick 2010, "
             "(51)) with ω̃_ζ = 1 °/s per s (assumption: the MPU-6000's zero-rate offset of ±20 °/s "
             "over temperature, settled within ~20 s)", lo=0.0, lo_open=False, hi=10.0),
    ),
    update=update,
    notes="ζ = 0 is the report's filter without drift compensation; yaw and its bias unobservable without a magnetometer",
    bias_gain="zeta",
    attitude_gain="beta",
)
