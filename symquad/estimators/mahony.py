"""Mahony's explicit complementary filter with gyro-bias integral.

R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear complementary filters on the special
orthogonal group", IEEE Trans. Automatic Control 53(5), 2008: the explicit complementary
filter (32) in its quaternion form (47)–(48), with one measured direction, the specific force
at rest (z up: a = R(q)ᵀ g ẑ):

    ω_mes = v × v̂,   v = a/|a|,   v̂ = R(q̂)ᵀ ẑ                                      (32c), (48a)
    q̂̇ = ½ q̂ ⊗ (0, ω_y − b̂ + k_P ω_mes)                                             (48b)
    b̂̇ = −k_I ω_mes                                                                   (48c)

(the issue's "v̂ × v" is the same correction written with the opposite cross-product order
for the error vector; with v̂ predicted and v measured, v × v̂ is the direction that turns v̂
towards v under q̂̇ = ½ q̂ ⊗ ω, which ``symquad check`` shows by the tilt convergence).

Discretisation at the control period dt: the bias first, then the attitude with the new bias
(the order of the ahrs package's ``Mahony.updateIMU``, the test oracle):

    b⁺ = clamp(b̂ − dt k_I ω_mes, ±bias_max),   w = ω_y − b⁺ + k_P ω_mes,
    q̃ = q̂ + q̂ ⊗ (0, clamp(dt w / 2, ±U_MAX)),   q⁺ = renormalise(q̃)   (common.py),

computed as c = k_P ω_mes = (k a) × (v̂/2) with k = 2 k_P/|a|, b⁺ = clamp(b̂ − (dt k_I/k_P) c),
w = ω_y − b⁺ + c (the same in exact arithmetic; ``update``).

When the accelerometer norm is outside the gate, ω_mes = 0: gyro integration with the bias
held.  The output rate is ω_y − b⁺.
"""
from __future__ import annotations

from ..laws.registry import Gain
from . import common
from .registry import STATE, Estimator

U_MAX = 0.08
"""|dt w_i / 2| bound of the attitude increment (common.py: e <= 3 U_MAX² within VALID_E)."""
common.check_increment_bounds("mahony", U_MAX)


def update(state, gyro, accel, dt, G, ops):
    q = [state[0], state[1], state[2], state[3]]
    b = [state[4], state[5], state[6]]
    vh = common.half_gravity_direction(q, ops)          # v̂/2
    a2, gate = common.accel_gate(accel, G, ops)
    # k_P ω_mes = k_P (v × v̂) with v = a/|a|, formed as c = (k a) × (v̂/2) with k = 2 k_P/|a|:
    # the 2 of v̂ in the gain (exact), the constant divided by |a| directly (no product after the
    # division); the bias step dt k_I ω_mes = (dt k_I/k_P) c (k_P > 0).  47 multiplications
    # instead of 49 (1/|a| times 2 k_P and times 2 dt k_I, and both times the cross product of the
    # raw sample).  dt stays out of c, as it was out of 1/|a|: the fixed-point backend keeps its
    # formats' resolution at the control rate (codegen/fixed_estimator.py; a form with dt/2 in k
    # loses a factor 8 of its bound there)
    k = common.inverse_norm(a2, gate, G, ops, 2 * G["k_P"])
    ka = [k * accel[i] for i in range(3)]
    c = [ka[1] * vh[2] - ka[2] * vh[1],
         ka[2] * vh[0] - ka[0] * vh[2],
         ka[0] * vh[1] - ka[1] * vh[0]]
    r = dt * (G["k_I"] / G["k_P"])
    bn = [common.clamp(b[i] - r * c[i], G["bias_max"], ops) for i in range(3)]
    omega = [gyro[i] - bn[i] for i in range(3)]
    qn, n = common.attitude_step(q, [omega[i] + c[i] for i in range(3)], dt, U_MAX, ops)
    return qn, omega, qn + bn, n, gate


ESTIMATOR = Estimator(
    name="mahony",
    title="Mahony explicit complementary filter with gyro-bias integral",
    references="Mahony, Hamel, Pflimlin 2008, (32), (47)–(48)",
    state=STATE,
    gains=(
        Gain("k_P", 0, 1.0, "proportional gain of the attitude correction (rad/s); default: the ahrs "
             "package's Mahony (k_P = 1), a crossover of 1 rad/s as in Mahony et al. 2008",
             lo=0.0, hi=20.0),
        Gain("k_I", 0, 0.3, "integral gain of the bias estimate (rad/s^2); default: the ahrs package's "
             "Mahony (k_I = 0.3, k_I < k_P^2/4: a well-damped bias loop); generate refuses a k_I "
             "that makes the discrete bias loop unstable at the control rate",
             lo=0.0, lo_open=False),
    ),
    update=update,
    notes="ω_mes = v × v̂ (the error vector of (32c)); yaw and its bias unobservable without a magnetometer",
    bias_gain="k_I",
    attitude_gain="k_P",
)
