"""What the estimators share: the estimated gravity direction, the accelerometer gate, the
quaternion step and its renormalisation.

**|q| = 1 scheme (both estimators): an explicit step, then a renormalisation by the
second-order Taylor polynomial of 1/√n** (``renormalise``):

    q̃ = q + Δq,   n = |q̃|²,   e = n − 1,   q⁺ = q̃ · (1 + e (3e/8 − 1/2)).

Why: the exact renormalisation q̃/√n costs a square root and a division on the AVR (≈ 480 +
480 cycles, brief "Facts about the target"), the exponential map a sine and a cosine; the
polynomial costs 2 multiplications and 2 additions (Horner in n).  It is exact to (1 + e) f(e)² − 1 =
5e³/8 + O(e⁴), which stays within :data:`NORM_TOLERANCE` for every e in :data:`VALID_E`
(computed below from the polynomial itself, not written down).  Each estimator clamps the
components of its increment so that no valid input leaves that interval: Mahony's increment
q ⊗ (0, u) is orthogonal to q, so e = |u|² ≤ 3 u_max²; Madgwick's adds the gradient step
−s ĝ (|ĝ| = 1, s = β dt ≤ s_max), so e ∈ [−2 s_max √(1 + 3u_max²), 3u_max² + 2 s_max √(1 +
3u_max²) + s_max²] (``e_range``).  The clamps never act at the control rate (Mahony: |u_i| =
dt |w_i| / 2 reaches u_max only above 64 rad/s at 400 Hz, twice the gyro range); they keep a
long or corrupt dt from producing a non-unit quaternion.  The generated update also outputs
n, and the step rejects a stored state whose n lies outside VALID_E (a state the update
cannot have written: it is reset, SYMQUAD_ERR_STATE), so |q⁺|² ∈ 1 ± NORM_TOLERANCE after
every update (plus the float32 rounding of the four products, < 1e-6; ``symquad fuzz``).
"""
from __future__ import annotations

import math

from .. import attitude as att

ACCEL_MAX = 1e6
"""m/s²: an accelerometer component beyond it is no reading (10⁴ times the MPU-6000's largest
full scale, ±16 g): the generated update rejects it (SYMQUAD_ERR_MEAS), so that the updates'
products of the raw sample stay finite; up to it, a norm outside the gate skips the correction."""

NORM_TOLERANCE = 5e-6
"""|q⁺|² − 1 allowed to the renormalisation polynomial (half the fuzzer's 1e-5: the rest is
float32 rounding)."""


def taylor_factor(e, ops=None):
    """1/√(1 + e) to second order: 1 + e (3e/8 − 1/2)."""
    return 1 + e * (0.375 * e - 0.5)


def taylor_factor_of_norm(n):
    """The same polynomial in n = 1 + e, in Horner form: 15/8 + n (3n/8 − 5/4) (two additions
    and two multiplications instead of three and two; its rounding, < 2 ulp of 1, is far inside
    the tolerance)."""
    return 1.875 + n * (0.375 * n - 1.25)


def norm_error(e: float) -> float:
    """|q⁺|² − 1 after the renormalisation of a q̃ with |q̃|² = 1 + e (exact arithmetic)."""
    return (1 + e) * taylor_factor(e) ** 2 - 1


def newton_norm_error(e: float) -> float:
    """|q⁺|² − 1 after one Newton step of 1/√n instead, q⁺ = q̃ (3 − n)/2 (exact arithmetic):
    (1 + e)(1 − e/2)² − 1 = −3e²/4 + e³/4, first order where the Taylor factor is second."""
    return (1 + e) * (1 - 0.5 * e) ** 2 - 1


def _edge(sign: float, error=None) -> float:
    """The e of that sign at which |error(e)| (default: norm_error) reaches NORM_TOLERANCE
    (bisection)."""
    error = norm_error if error is None else error
    lo, hi = 0.0, 0.5
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if abs(error(sign * mid)) <= NORM_TOLERANCE:
            lo = mid
        else:
            hi = mid
    return sign * lo


VALID_E = (_edge(-1.0), _edge(1.0))
"""The e = |q̃|² − 1 for which the renormalised quaternion is unit within NORM_TOLERANCE."""

NEWTON_VALID_E = (_edge(-1.0, newton_norm_error), _edge(1.0, newton_norm_error))
"""The same interval for the Newton step (3 − n)/2, which would save two multiplications and an
addition: about a seventh of VALID_E, and the gyro range alone leaves it at the control rate
(Mahony's e = |dt ω/2|² reaches 3 (dt rate_max/2)², tests/test_estimators.py), so the updates
use the Taylor factor."""


def e_range(u_max: float, s_max: float = 0.0) -> tuple[float, float]:
    """The e = |q̃|² − 1 an increment q ⊗ (0, u) − s ĝ can give from a unit q, with every
    |u_i| <= u_max and 0 <= s <= s_max, |ĝ| = 1 (see the module docstring)."""
    u2 = 3 * u_max ** 2
    r = 2 * s_max * math.sqrt(1 + u2)
    return (-r, u2 + r + s_max ** 2)


def check_increment_bounds(name: str, u_max: float, s_max: float = 0.0) -> None:
    lo, hi = e_range(u_max, s_max)
    if not (VALID_E[0] < lo and hi < VALID_E[1]):
        raise ValueError(f"{name}: increments up to u_max = {u_max}, s_max = {s_max} give "
                         f"e in [{lo:.4g}, {hi:.4g}], outside the renormalisation's "
                         f"{VALID_E[0]:.4g}..{VALID_E[1]:.4g}")


def gravity_direction(q, ops):
    """v̂ = R(q)ᵀ ẑ: the direction of the specific force at rest, in the body frame, that the
    estimate q predicts (the third row of R(Q), (2.20))."""
    R = att.quaternion_to_rotation(q, ops)
    return [R[2, 0], R[2, 1], R[2, 2]]


def half_gravity_direction(q, ops):
    """v̂/2, the gravity direction halved: (q1q3 − q0q2, q0q1 + q2q3, ½ − (q1² + q2²)), the
    third row of R(Q) (2.20) without its factors 2 (tests/test_estimators.py compares it with
    :func:`gravity_direction`).  Both updates use it with the 2 folded into their gains: a
    scaling by an exact power of two, so every product and sum they form from it is exactly
    half of the one formed from v̂ (bit for bit in float32 away from overflow and subnormals),
    and the three multiplications by 2 of v̂ are gone."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return [q1 * q3 - q0 * q2, q0 * q1 + q2 * q3, 0.5 - (q1 * q1 + q2 * q2)]


def accel_gate(accel, G, ops):
    """(|a|², gate): gate = 1 when |a| lies within ``[estimation] accel_gate`` × g, else 0
    (free fall, 0, or beyond the range: the correction is skipped)."""
    a2 = accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * accel[2]
    lo, hi = G["accel_gate"]
    g = G["g"]
    return a2, ops.logic_and(a2 > (lo * g) ** 2, a2 < (hi * g) ** 2)


def inverse_norm(a2, gate, G, ops, scale=1.0):
    """scale/|a| where the gate is open, else 0 (|a|² floored at the gate's lower bound first,
    so that a skipped sample of norm 0 gives no infinity); a constant ``scale`` is divided
    directly (one division, no multiplication after it)."""
    lo = G["accel_gate"][0] * G["g"]
    return ops.if_else_zero(gate, scale / ops.sqrt(ops.fmax(a2, lo * lo)))


def clamp(x, bound, ops):
    return ops.fmin(ops.fmax(x, -bound), bound)


def rotate_increment(q, u, ops):
    """q ⊗ (0, u) (Hamilton product (2.14) with a pure quaternion)."""
    return att.quaternion_multiply(q, ops.vector([0, u[0], u[1], u[2]]), ops)


def attitude_step(q, rate, dt, u_max, ops, u_extra=None, q_scale=None):
    """The attitude part of both updates: u = clamp(dt rate / 2, ±u_max) (minus ``u_extra``),
    q̃ = q (times ``q_scale``) + q ⊗ (0, u), renormalised: (q⁺, n)."""
    half = 0.5 * dt
    u = [clamp(half * rate[i], u_max, ops) for i in range(3)]
    if u_extra is not None:
        u = [u[i] - u_extra[i] for i in range(3)]
    dq = rotate_increment(q, u, ops)
    qs = q if q_scale is None else [q_scale * q[i] for i in range(4)]
    return renormalise([qs[i] + dq[i] for i in range(4)], ops)


def renormalise(qt, ops):
    """(q⁺, n): q̃ times the Taylor factor of its squared norm n (module docstring)."""
    n = qt[0] * qt[0] + qt[1] * qt[1] + qt[2] * qt[2] + qt[3] * qt[3]
    f = taylor_factor_of_norm(n)
    return [qt[i] * f for i in range(4)], n
