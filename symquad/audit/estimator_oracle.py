"""The estimators against an independent implementation: the ahrs package's Mahony and
Madgwick filters (Garcia, ahrs 0.4: scalar-first quaternions, R(q) = q.to_DCM() equal to
symquad's R(Q) of (2.20), gravity reference (0, 0, 1), the accelerometer (0, 0, +g) at rest —
symquad's frames, no conversion needed) on 10,000-step IMU sequences recorded from symquad's
plant, and the generated float32 C against the double update on the same sequences
(tests/test_estimators_oracle.py asserts on these figures; ``python -m dev.report --only
estimator_figures`` prints them).

Where the discretisations differ, and the bound that follows:

* renormalisation: ahrs divides by |q̃|, symquad multiplies by the Taylor polynomial
  f(e) = 1 − e/2 + 3e²/8 (e = |q̃|² − 1, symquad/estimators/common.py); the two unit
  quaternions differ per step by |f(e)√(1+e) − 1| ≤ (5/16)|e|³ (the next term of the series);
  both updates are non-expansive in the state (a rotation by the same increment, then a
  contraction towards the measured gravity direction), so after K steps the difference is at
  most Σ_k (5/16)|e_k|³ + K · 1e-15 (float64 rounding of ~100 operations per step);
* Madgwick's drift compensation ζ is not in ahrs: the comparison is at ζ = 0;
* symquad's gate, bias bound and increment clamps do not act on these sequences (|a| within
  the gate, |b| < bias_max, |dt ω/2| far below U_MAX), which :func:`agreement` checks.
"""
from __future__ import annotations

import math

import numpy as np

RATE = 400.0
N = 10_000
SEQUENCES = ("flight", "gimbal")
C_BOUND = 1e-4
"""|q_C − q| allowed to the float32 C against the double update over N steps (the argument is
in tests/test_estimators_oracle.py)."""


def flight(P, n: int = N):
    """The plant (symquad.sim, RK4 at the control rate) flown by rotor speeds around hover
    with differential terms that roll, pitch and yaw it: gyro = the body rates + a bias +
    white noise; accel = the specific force R(q)ᵀ(v̇ + g ẑ) = (0, 0, U1/m), + noise."""
    from .. import sim
    rng = np.random.default_rng(21)
    w0 = P.omega_hover

    def speeds(t, x):
        d = 0.15 * np.array([math.sin(1.3 * t), math.sin(0.7 * t + 1), math.sin(0.4 * t + 2)])
        return w0 + np.array([-d[1] + d[2], d[0] - d[2], d[1] + d[2], -d[0] - d[2]])
    tr = sim.simulate(P, sim.initial_state(eta=(0.1, -0.05, 0.2)), speeds, n / RATE, dt=1 / RATE)
    u1 = P.b * (tr.u ** 2).sum(axis=1)
    gyro = tr.x[1:, 10:13] + np.array([0.01, -0.02, 0.005]) + rng.normal(scale=0.003, size=(n, 3))
    acc = np.c_[np.zeros(n), np.zeros(n), u1 / P.mass] + rng.normal(scale=0.05, size=(n, 3))
    return gyro, acc


def gimbal(P, n: int = N):
    """The plant's kinematics (3.23) on a gimbal: a smooth body rate integrated, the vehicle at
    rest translationally, so the accelerometer sees gravity, R(q)ᵀ g ẑ, + noise (the sequence
    in which the correction does the work)."""
    from .. import attitude as att
    rng = np.random.default_rng(22)
    q = np.array([1.0, 0, 0, 0])
    gyro, acc = np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(n):
        t = k / RATE
        w = np.array([0.8 * math.sin(0.9 * t), 0.6 * math.cos(0.5 * t), 0.3])
        q = q + att.quaternion_derivative(q, w) / RATE
        q /= np.linalg.norm(q)
        gyro[k] = w + np.array([0.02, 0.0, -0.01]) + rng.normal(scale=0.003, size=3)
        acc[k] = att.quaternion_to_rotation(q)[2] * P.g + rng.normal(scale=0.05, size=3)
    return gyro, acc


def sequence(kind: str, P, n: int = N):
    if kind not in SEQUENCES:
        raise ValueError(f"unknown sequence {kind!r}; expected one of {', '.join(SEQUENCES)}")
    return (flight if kind == "flight" else gimbal)(P, n)


def bound(es) -> float:
    """Σ (5/16)|e_k|³ + K · 1e-15 (the module docstring)."""
    return (5 / 16) * float(np.sum(np.abs(es) ** 3)) + len(es) * 1e-15


def ours(name, G, gyro, acc, q0=(1.0, 0.0, 0.0, 0.0)):
    """symquad's double update over the sequence: (q (K, 4), e (K,)), checking that the gate,
    bias bound and clamps do not act."""
    from .. import estimators as est
    ne = est.NumericEstimator(name, gains=G)
    ne.state[:4] = q0
    qs, es = [], []
    for g, a in zip(gyro, acc):
        st = ne.state.copy()
        q, w, gate = ne.step(g, a, 1 / RATE)
        if gate != 1.0 or not np.all(np.abs(ne.state[4:]) < 0.5):
            raise AssertionError(f"{name}: the gate or the bias bound acted on the oracle sequence")
        # e of this step, recomputed from the update's increment (n = |q~|^2)
        x, _, nn, _ = est.update_expressions(name, ne.G, st, g, a, 1 / RATE, est.common_ops())
        es.append(float(nn) - 1.0)
        qs.append(q)
    return np.array(qs), np.array(es)


def reference_filter(name):
    """The ahrs filter of ``name`` with symquad's default gains (Madgwick: ζ = 0, which ahrs
    does not have), and the gains symquad runs with."""
    import ahrs
    from ..laws import gains as gains_mod
    G = gains_mod.load()
    if name == "mahony":
        return ahrs.filters.Mahony(frequency=RATE, k_P=G["mahony"]["k_P"], k_I=G["mahony"]["k_I"]), G
    G = G.replace("madgwick", zeta=0.0)
    return ahrs.filters.Madgwick(frequency=RATE, gain=G["madgwick"]["beta"]), G


def agreement(name: str, kind: str, P, n: int = N) -> dict:
    """max |q_symquad − q_ahrs| over the sequence, its bound, and max |e|."""
    gyro, acc = sequence(kind, P, n)
    ref, G = reference_filter(name)
    q = np.array([1.0, 0, 0, 0])
    theirs = []
    for g, a in zip(gyro, acc):
        q = ref.updateIMU(q, gyr=g, acc=a)
        theirs.append(q)
    mine, es = ours(name, G, gyro, acc)
    return {"max_diff": float(np.abs(mine - np.array(theirs)).max()), "bound": bound(es),
            "max_e": float(np.abs(es).max()), "steps": len(gyro)}


def c_agreement(name: str, kind: str, P, n: int = N) -> dict:
    """The generated float32 C (host build) against the double update over the sequence:
    max |q_C − q| and the statuses the C returned."""
    from .. import compiled
    from .. import estimators as est
    gyro, acc = sequence(kind, P, n)
    c, ne = compiled.load_estimator(name), est.NumericEstimator(name)
    worst, statuses = 0.0, set()
    for g, a in zip(gyro, acc):
        q, w, s = c.update(g, a, 1 / RATE)
        q2, w2, _ = ne.step(g, a, 1 / RATE)
        statuses.add(int(s))
        worst = max(worst, float(np.abs(q - q2).max()))
    return {"max_diff": worst, "bound": C_BOUND, "statuses": sorted(statuses), "steps": len(gyro)}
