"""The estimators' section of ``symquad check``: properties of the registry's symbolic updates
(symquad/estimators/), each verdict computed from the update itself, with its worst case.

Not thesis equations: the papers' claims and symquad's discretisation of them.

* ``stationary``: at rest with the true attitude (gyro = 0, bias 0, accel = R(q)ᵀ g ẑ) one
  update leaves the state where it is — worst |x⁺ − x| over a grid of attitudes;
* ``madgwick_gradient``: the Jacobian (26) and the step J_gᵀ f_g (34) of Madgwick's objective
  (25), derived by sympy, equal the published closed forms the firmware computes;
* ``tilt_convergence``: from a 30° tilt error at rest the error falls below 0.5° — the time it
  takes with the default gains, computed by running the update, worst over tilt axes;
* ``bias_estimation``: a constant gyro bias of 0.02 rad/s (x or y, the observable axes at
  level) is estimated by Mahony's filter within 1e-3 rad/s — the settling time computed;
* ``yaw_unobservable``: the update commutes with a rotation about the inertial z axis
  (update(q_ψ ⊗ q) = q_ψ ⊗ update(q) for the same IMU sample: two estimates that differ in
  yaw see the same measurements forever) and the linearised (yaw, b3) block has both
  eigenvalues 1: without a magnetometer yaw and its bias are unobservable;
* ``bias_loop`` (Mahony): the discrete tilt/bias loop linearised at rest is stable at the
  control rate (spectral radius < 1), and the k_I at which it loses stability (Madgwick's
  normalised gradient step has no linearisation at the optimum).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import sympy as sp

from .. import attitude as att
from .. import estimators as est_mod
from .. import params as params_mod
from ..laws import gains as gains_mod

TILT_START_DEG = 30.0
TILT_DONE_DEG = 0.5
BIAS_TRUE = 0.02
BIAS_TOL = 1e-3
HORIZON_S = 1800.0
"""The convergence checks' run length: the default gains are slow by design (default_gains.toml:
in flight the accelerometer sees the tilt only through the rotor drag, at m/k = 3.3 s, so the
correction must stay below the laws' transient; Madgwick's 30 deg at 2 beta takes ~1,000 s)."""


def _runner(name, P, G, rate, n_steps):
    """x0, gyro, accel -> the states of n_steps updates at dt = 1/rate (CasADi mapaccum)."""
    fn = est_mod.build_update(name, P, G)
    x = ca.SX.sym("x", len(est_mod.STATE))
    gy, ac = ca.SX.sym("g", 3), ca.SX.sym("a", 3)
    step = ca.Function("s", [x, gy, ac], [fn(x, gy, ac, 1.0 / rate)[0]])
    acc = step.mapaccum("acc", n_steps, [0], [0])

    def run(x0, gyro, accel):
        return np.array(acc(x0, ca.repmat(ca.DM(gyro), 1, n_steps),
                            ca.repmat(ca.DM(accel), 1, n_steps))).T
    return run


def _quat(axis, deg):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    h = math.radians(deg) / 2
    return np.r_[math.cos(h), math.sin(h) * a]


def _tilt_deg(q_est, q_true):
    """Angle between the gravity directions the two attitudes predict (yaw ignored)."""
    v = np.array([att.quaternion_to_rotation(q)[2] for q in np.atleast_2d(q_est)])
    w = att.quaternion_to_rotation(q_true)[2]
    c = np.clip(v @ w / np.linalg.norm(v, axis=1), -1, 1)
    return np.degrees(np.arccos(c))


def _settle(t, err, tol):
    """First time after which err stays below tol (None: never within the run)."""
    above = np.nonzero(err >= tol)[0]
    if not len(above):
        return float(t[0])
    k = above[-1] + 1
    return float(t[k]) if k < len(t) else None


def _attitudes(n=400, seed=11):
    rng = np.random.default_rng(seed)
    qs = [np.r_[1.0, 0, 0, 0], _quat([1, 0, 0], 90), _quat([0, 1, 0], 90), _quat([1, 0, 0], 179),
          _quat([1, 1, 0], 60), _quat([0, 0, 1], 120)]
    for _ in range(n):
        v = rng.normal(size=4)
        qs.append(v / np.linalg.norm(v))
    return qs


STATIONARY_DRIFT_MAX = 1e-6   # rad/s: the stationarity check's bound on the drift at rest


def check_stationary(name, P, G, rate):
    fn = est_mod.build_update(name, P, G)
    g = float(P.g)
    worst, at = 0.0, None
    for q in _attitudes():
        acc = att.quaternion_to_rotation(q)[2] * g
        x0 = np.r_[q, 0, 0, 0]
        x1 = np.array(fn(x0, [0, 0, 0], acc, 1.0 / rate)[0]).ravel()
        d = float(np.abs(x1 - x0).max())
        if d > worst:
            worst, at = d, q
    # stationary = the drift a step leaves at rest is below 1e-6 rad/s (0.2 deg per hour, far
    # under the gyro's own bias stability): a per-step threshold would depend on the rate
    drift = worst * rate
    ok = drift < STATIONARY_DRIFT_MAX
    return ok, (f"worst |x+ - x| = {worst:.2g} per step at {rate:g} Hz ({drift:.2g} /s) over "
                f"{len(_attitudes())} attitudes at rest (at q = {np.round(at, 4).tolist()})"
                if at is not None else "exactly stationary"), worst


def check_madgwick_gradient():
    """The Jacobian (26) and J_gᵀ f_g (34) from the objective (25) by sympy, against the
    published closed forms (madgwick.jacobian, madgwick.gradient); and the form the update
    computes (madgwick.decomposition: J_gᵀ f_g = 4 (α q + q ⊗ (0, w))) equal to it on the unit
    sphere (the difference reduced modulo |q|² − 1), with the raw sample's scaling
    (α, w)(q, λ â, λ) = λ (α, w)(q, â, 1)."""
    from ..estimators import madgwick
    from ..ops import SYMPY
    q = sp.symbols("q0:4", real=True)
    a = sp.symbols("ax ay az", real=True)
    lam = sp.Symbol("lam", positive=True)
    f = sp.Matrix(madgwick.objective(list(q), list(a), None))
    J = f.jacobian(sp.Matrix(q))
    dJ = (J - sp.Matrix(madgwick.jacobian(list(q)))).applyfunc(sp.expand)
    g = (J.T * f).applyfunc(sp.expand)
    dg = (g - sp.Matrix(madgwick.gradient(list(q), list(a)))).applyfunc(sp.expand)
    alpha, w = madgwick.decomposition(list(q), list(a), SYMPY)
    split = sp.Matrix([4 * (alpha * q[i] + x) for i, x in
                       enumerate(att.quaternion_multiply(list(q), [0, *w], SYMPY))])
    sphere = q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2 - 1
    rem = [sp.reduced(sp.expand(g[i] - split[i]), [sphere], *q)[1] for i in range(4)]
    al2, w2 = madgwick.decomposition(list(q), [lam * x for x in a], SYMPY, lam)
    scale = [sp.expand(al2 - lam * alpha)] + [sp.expand(w2[i] - lam * w[i]) for i in range(3)]
    ok = (dJ == sp.zeros(3, 4) and dg == sp.zeros(4, 1) and all(r == 0 for r in rem)
          and all(x == 0 for x in scale))
    return ok, ("J_g (26) = d f_g/dq and J_g^T f_g = the closed form of madgwick.gradient, exactly; "
                "the update's 4 (alpha q + q (x) (0, w)) = J_g^T f_g on |q| = 1 (remainder 0 modulo "
                "|q|^2 - 1), scaled by |a| for the raw sample (sympy)" if ok else
                f"differences: J {dJ.tolist()}, grad {dg.tolist()}, on the sphere {rem}, scaling {scale}"), 0.0


def check_tilt(name, P, G, rate):
    n = int(HORIZON_S * rate)
    run = _runner(name, P, G, rate, n)
    g = float(P.g)
    t = np.arange(1, n + 1) / rate
    worst, worst_axis = 0.0, None
    for axis in ([1, 0, 0], [0, 1, 0], [1, 1, 0], [1, -1, 0]):
        q_true = np.r_[1.0, 0, 0, 0]
        q0 = _quat(axis, TILT_START_DEG)
        xs = run(np.r_[q0, 0, 0, 0], [0, 0, 0], att.quaternion_to_rotation(q_true)[2] * g)
        ts = _settle(t, _tilt_deg(xs[:, :4], q_true), TILT_DONE_DEG)
        if ts is None:
            return False, f"tilt about {axis} still above {TILT_DONE_DEG} deg after {HORIZON_S:g} s", math.inf
        if ts > worst:
            worst, worst_axis = ts, axis
    return True, (f"{TILT_START_DEG:g} deg -> below {TILT_DONE_DEG} deg within {worst:.2f} s "
                  f"(worst axis {worst_axis}, default gains, {rate:g} Hz)"), worst


def check_bias(name, P, G, rate):
    n = int(HORIZON_S * rate)
    run = _runner(name, P, G, rate, n)
    g = float(P.g)
    t = np.arange(1, n + 1) / rate
    worst, worst_dir = 0.0, None
    for d in ([1, 0, 0], [0, 1, 0], [1, 1, 0], [1, -1, 0]):
        b = BIAS_TRUE * np.asarray(d, float) / np.linalg.norm(d)
        xs = run(np.r_[1.0, 0, 0, 0, 0, 0, 0], b, [0, 0, g])
        err = np.abs(xs[:, 4:7] - b).max(axis=1)
        ts = _settle(t, err, BIAS_TOL)
        if ts is None:
            return False, (f"bias {b.tolist()} not within {BIAS_TOL} after {HORIZON_S:g} s "
                           f"(error {err[-1]:.3g})"), math.inf
        if ts > worst:
            worst, worst_dir = ts, d
    return True, (f"|b_hat - b| < {BIAS_TOL:g} rad/s from {worst:.1f} s on for a constant bias of "
                  f"{BIAS_TRUE} rad/s (worst direction {worst_dir}; body x, y: the axes the "
                  "accelerometer observes at level)"), worst


def check_yaw(name, P, G, rate):
    from ..codegen import estimator_c
    fn = est_mod.build_update(name, P, G)
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        psi = rng.uniform(-math.pi, math.pi)
        qz = np.array([math.cos(psi / 2), 0, 0, math.sin(psi / 2)])
        b = rng.uniform(-0.05, 0.05, 3)
        gyro = rng.normal(size=3)
        acc = rng.normal(size=3) + np.array([0, 0, 9.81])
        x1 = np.array(fn(np.r_[q, b], gyro, acc, 1.0 / rate)[0]).ravel()
        x2 = np.array(fn(np.r_[att.quaternion_multiply(qz, q), b], gyro, acc, 1.0 / rate)[0]).ravel()
        d = max(np.abs(att.quaternion_multiply(qz, x1[:4]) - x2[:4]).max(), np.abs(x1[4:] - x2[4:]).max())
        worst = max(worst, float(d))
    loop = estimator_c.discrete_bias_loop(name, P, G, rate)
    eig = loop["yaw_eigenvalues"]
    ok = worst < 1e-12 and all(abs(e - 1.0) < 1e-12 for e in eig)
    return ok, (f"update(q_psi q) = q_psi update(q) within {worst:.2g} over 200 random states, yaw "
                f"angles and IMU samples; linearised (yaw, b3) eigenvalues {[round(e, 12) for e in eig]}: "
                "yaw and its bias unobservable without a magnetometer"), worst


def check_bias_loop(name, P, G, rate):
    from ..codegen import estimator_c
    loop = estimator_c.discrete_bias_loop(name, P, G, rate)
    detail = f"spectral radius {loop['spectral_radius']:.9f} of the tilt loop at {rate:g} Hz"
    if name == "mahony":
        lo, hi = 0.0, 1e9
        for _ in range(80):
            m = 0.5 * (lo + hi)
            st = estimator_c.discrete_bias_loop(name, P, G.replace(name, k_I=m), rate)["stable"]
            lo, hi = (m, hi) if st else (lo, m)
        detail += f"; stable for k_I < {lo:.6g} (bisection on the linearised update)"
    return loop["stable"], detail, loop["spectral_radius"]


def run(params=None, gains=None) -> list[dict]:
    """Every estimator check: id, estimator, claim, status (pass/fail), worst, detail."""
    P = params if isinstance(params, params_mod.Params) else params_mod.load(params)
    G = gains if isinstance(gains, gains_mod.Gains) else gains_mod.load(gains)
    rate = float(G.rate_hz)
    out = []

    def add(cid, name, claim, res):
        ok, detail, worst = res
        out.append({"id": cid, "estimator": name, "claim": claim,
                    "status": "pass" if ok else "fail",
                    "worst": worst if math.isfinite(worst) else None, "detail": detail})
    for name in est_mod.names():
        add("stationary", name, "at rest with the true attitude the update is stationary",
            check_stationary(name, P, G, rate))
        if name == "madgwick":
            add("madgwick_gradient", name, "the step is J_g^T f_g of the objective (25), as published",
                check_madgwick_gradient())
        add("tilt_convergence", name, f"a {TILT_START_DEG:g} deg tilt error at rest falls below "
            f"{TILT_DONE_DEG} deg", check_tilt(name, P, G, rate))
        if name == "mahony":
            add("bias_estimation", name, f"a constant gyro bias of {BIAS_TRUE} rad/s is estimated "
                f"within {BIAS_TOL:g} rad/s", check_bias(name, P, G, rate))
        add("yaw_unobservable", name, "yaw and its bias are unobservable without a magnetometer",
            check_yaw(name, P, G, rate))
        if name == "mahony":
            # Madgwick's step is the normalised gradient: not differentiable at the optimum,
            # so it has no linearisation there (its size is beta dt, bounded by generate)
            add("bias_loop", name, "the discrete tilt/bias loop is stable at the control rate",
                check_bias_loop(name, P, G, rate))
    return out
