"""symquad's own consistency checks: its models, algebra and laws against each other and first
principles.  A failing check makes every equation whose symquad-side form relies on it ``fail``
(the status reserved for symquad's bugs).  Each returns ``(ok, detail)``; they call the toolkit
at run time, so a perturbed model or law (the mutation tests) makes them fail."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import sympy as sp

from .. import attitude as att
from .. import laws as laws_mod
from .. import models
from .. import params as params_mod
from ..laws import allocation, common, fuzzy
from ..ops import CASADI, NUMPY, SYMPY

N = 100
SEED = 5
CHECKS: dict = {}
CLAIMS: dict = {}


def check(cid: str, claim: str):
    def deco(fn):
        CHECKS[cid] = fn
        CLAIMS[cid] = claim
        return fn
    return deco


def _rng(cid):
    return np.random.default_rng(SEED + sum(map(ord, cid)))


def small(x, floor=1e-12):
    return f"< {floor:g}" if abs(x) < floor else f"{x:.3g}"


def _quat(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@check("rotations", "Rx, Ry, Rz and R(η) = Rz Ry Rx are proper rotations; R(Q) composes like ⊙; R(Q(η)) = R(η)")
def _rotations():
    a = sp.Symbol("a", real=True)
    for f in (att.rot_x, att.rot_y, att.rot_z):
        R = f(a, SYMPY)
        if sp.simplify(R.T * R - sp.eye(3)) != sp.zeros(3) or sp.simplify(R.det()) != 1:
            return False, f"{f.__name__} is not a proper rotation (sympy)"
    rng = _rng("rotations")
    e1 = e2 = e3 = 0.0
    for qa, qb in zip(_quat(rng, N), _quat(rng, N)):
        e1 = max(e1, np.abs(att.quaternion_to_rotation(att.quaternion_multiply(qa, qb))
                            - att.quaternion_to_rotation(qa) @ att.quaternion_to_rotation(qb)).max())
    for eta in np.c_[rng.uniform(-1.5, 1.5, (N, 2)), rng.uniform(-3, 3, N)]:
        R = att.euler_to_rotation(*eta)
        e2 = max(e2, np.abs(R - att.rot_z(eta[2]) @ att.rot_y(eta[1]) @ att.rot_x(eta[0])).max())
        q = att.euler_to_quaternion(*eta)
        e3 = max(e3, np.abs(att.quaternion_to_rotation(q) - R).max(),
                 np.abs(att.quaternion_to_euler(q) - eta).max() * 1e-4)
    ok = max(e1, e2, e3) < 1e-10
    return ok, (f"exact for Rx, Ry, Rz (sympy); at {N} random pairs/attitudes: R(Q1 ⊙ Q2) − R(Q1)R(Q2) "
                f"{small(e1)}, R(η) − Rz Ry Rx {small(e2)}, R(Q(η)) − R(η) {small(e3)}")


@check("kinematics", "Q̇ = ½ A(Q) ω and η̇ = W⁻¹ω both give Ṙ = R S(ω); W W⁻¹ = I")
def _kinematics():
    rng = _rng("kinematics")
    h = 1e-6
    w1 = w2 = w3 = 0.0
    for q in _quat(rng, N):
        w = rng.normal(size=3)
        qd = att.quaternion_derivative(q, w)
        Rd = (att.quaternion_to_rotation(q + h * qd) - att.quaternion_to_rotation(q - h * qd)) / (2 * h)
        w1 = max(w1, np.abs(Rd - att.quaternion_to_rotation(q) @ att.skew(w)).max())
        eta = att.quaternion_to_euler(q)
        if abs(eta[1]) < 1.4:
            ed = att.euler_rates(eta, w)
            Rd2 = (att.euler_to_rotation(*(eta + h * ed)) - att.euler_to_rotation(*(eta - h * ed))) / (2 * h)
            w2 = max(w2, np.abs(Rd2 - att.euler_to_rotation(*eta) @ att.skew(w)).max())
            w3 = max(w3, np.abs(att.body_rate_matrix(eta[0], eta[1]) @ att.euler_rate_matrix(eta[0], eta[1])
                                - np.eye(3)).max())
            ed2 = att.euler_rates_from_quaternion(q, w)
            w3 = max(w3, np.abs(ed2 - ed).max())
    ok = max(w1, w2) < 1e-6 and w3 < 1e-9
    return ok, (f"at {N} random states (central differences): {small(w1, 1e-8)}, {small(w2, 1e-8)}; "
                f"W W⁻¹ − I and the trig-free η̇ {small(w3)}")


@check("el-exact-vs-ne", "Euler–Lagrange with T_rot = ½ ωᵀ I_B ω (ω = W η̇) equals Newton–Euler; "
       "models.lagrangian = ½ m ζ̇ᵀζ̇ + ½ ωᵀ I_B ω − m g z")
def _el_ne():
    P = params_mod.load().model_dict()
    el = models.euler_lagrange(P, "exact")
    ne = models.newton_euler_euler(P)
    rng = _rng("el")
    h = 1e-6
    worst = wl = 0.0
    I = np.diag([P["Ixx"], P["Iyy"], P["Izz"]])
    for _ in range(N):
        eta = np.r_[rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3)]
        etad = rng.normal(size=3)
        u = np.r_[rng.uniform(5, 25), rng.normal(scale=0.3, size=3), rng.normal(scale=300)]
        xd = np.array(el(np.r_[0, 0, 0, eta, 0, 0, 0, etad], u)).ravel()
        W = att.body_rate_matrix(eta[0], eta[1])
        Wd = (att.body_rate_matrix(*(eta[:2] + h * etad[:2])) - att.body_rate_matrix(*(eta[:2] - h * etad[:2]))) / (2 * h)
        ref = np.array(ne(np.r_[eta, W @ etad], u)).ravel()[3:6]
        worst = max(worst, np.abs(W @ xd[9:12] + Wd @ etad - ref).max() / (1 + np.abs(ref).max()))
        zeta, zd = rng.normal(size=3), rng.normal(size=3)
        L = float(models.lagrangian(np.r_[zeta, eta], np.r_[zd, etad], P, "exact", NUMPY))
        w = W @ etad
        Lr = 0.5 * P["mass"] * zd @ zd + 0.5 * w @ I @ w - P["mass"] * P["g"] * zeta[2]
        wl = max(wl, abs(L - Lr) / (1 + abs(Lr)))
    return worst < 1e-6 and wl < 1e-12, (f"W η̈ + Ẇ η̇ of the Lagrangian model − ω̇ of (3.18): {small(worst, 1e-8)} "
                                          f"(relative, {N} states); the Lagrangian {small(wl)}")


@check("gyroscopic-momentum", "with Ωr = Σ sᵢΩᵢ and Ga = Jr Ωr (ω × ẑ) the body + rotor angular momentum "
       "of a drag-free vehicle is conserved")
def _gyro():
    from .. import sim
    w = sp.Matrix(sp.symbols("w0:3", real=True))
    Om, Jr = sp.symbols("Om Jr", real=True)
    ga = models.gyroscopic_torque(w, Om, {"Jr": Jr}, SYMPY)
    if sp.expand(ga - Jr * Om * w.cross(sp.Matrix([0, 0, 1]))) != sp.zeros(3, 1):
        return False, "Ga ≠ Jr Ωr (ω × ẑ)"
    pd = dict(params_mod.load().model_dict(), k=0.0, g=0.0)
    om = np.array([0.0, 600.0, 0.0, 600.0])
    x0 = sim.initial_state((0.1, -0.2, 0.3), (2.0, -1.0, 0.5))
    tr = sim.simulate(pd, x0, lambda t, x: om, 2.0, dt=1e-3)
    I = np.diag([pd["Ixx"], pd["Iyy"], pd["Izz"]])
    hr = pd["Jr"] * models.residual_rotor_speed(om, NUMPY) * np.array([0, 0, 1.0])
    H = np.array([att.quaternion_to_rotation(x[6:10]) @ (I @ x[10:13] + hr) for x in tr.x])
    drift = np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0])
    return drift < 1e-9, f"R(I ω + Jr Ωr ẑ) constant to {small(drift, 1e-10)} (relative) over 2 s (RK4, 1 ms)"


@check("mixing", "(3.8) as coded equals Σ rᵢ × Tᵢ ẑ plus the rotor drag reactions of the '+' layout")
def _mixing():
    P = params_mod.load().model_dict()
    rng = _rng("mixing")
    worst = 0.0
    for _ in range(N):
        om = rng.uniform(0, 900, 4)
        thrust = P["b"] * om**2
        tq = np.zeros(3)
        for (x, y), t, s, w in zip(models.ROTOR_POSITIONS, thrust, models.ROTOR_SPIN, om):
            tq += np.cross(np.array([x, y, 0.0]) * P["l"], [0, 0, t]) - s * P["k"] * w**2 * np.array([0, 0, 1.0])
        u = np.asarray(models.mixing(om**2, P, NUMPY))
        worst = max(worst, abs(u[0] - thrust.sum()), np.abs(u[1:] - tq).max())
    return worst < 1e-9, f"at {N} random rotor speeds, max {small(worst, 1e-9)}"


@check("rotor-dynamics", "at τMᵢ = k Ωᵢ² the rotor model keeps Ωᵢ constant and moves the vehicle as the "
       "speed-input model")
def _rotor():
    from .. import sim
    P = params_mod.load().model_dict()
    f = models.newton_euler_quat(P, rotor_dynamics=True)
    g = models.newton_euler_quat(P, inputs="rotor")
    x = sim.initial_state((0.1, 0.2, 0.3), (0.3, -0.1, 0.2))
    om = np.array([500.0, 520.0, 480.0, 510.0])
    xd = np.array(f(np.r_[x, om], P["k"] * om**2)).ravel()
    err = max(np.abs(xd[13:]).max(), np.abs(xd[:13] - np.array(g(x, om)).ravel()).max())
    return err < 1e-9, f"max {small(err, 1e-9)}"


@check("allocation", "the closed-form allocation inverts (3.8)")
def _alloc():
    b, l, k, U1, tp, tt, ts = sp.symbols("b l k U1 tp tt ts", positive=True)
    sq = allocation.rotor_speeds_squared(U1, [tp, tt, ts], {"b": b, "l": l, "k": k}, SYMPY)
    back = models.mixing(sq, {"b": b, "l": l, "k": k}, SYMPY)
    ok = sp.simplify(back - sp.Matrix([U1, tp, tt, ts])) == sp.zeros(4, 1)
    return ok, "mixing(allocation(U1, τ)) = (U1, τ) (sympy, exact)" if ok else "allocation does not invert (3.8)"


@check("propeller-factors", "b = T/Ω² of T = C_T ρ n² D⁴ and k = Q/Ω² of P = C_P ρ n³ D⁵ (n = Ω/2π, D = 2r)")
def _prop():
    p = params_mod.load()
    ct, cp, rho, r = (p.get("propeller", k) for k in ("thrust_coefficient", "power_coefficient", "air_density", "radius"))
    om = 700.0
    n, D = om / (2 * math.pi), 2 * r
    eb = abs(params_mod.thrust_factor(ct, rho, r) - ct * rho * n**2 * D**4 / om**2) / (ct * rho * D**4 / om**2 * n**2)
    ek = abs(params_mod.drag_factor(cp, rho, r) - cp * rho * n**3 * D**5 / om / om**2) / (cp * rho * n**3 * D**5 / om**3)
    return max(eb, ek) < 1e-12, f"relative {small(eb)}, {small(ek)}"


@check("fuzzy-basis", "trapezoids (5.18), product inference and centre-average defuzzification give S = Πµ/ΣΠµ; "
       "the branch-free forms equal the printed ones")
def _fuzzy():
    fz = laws_mod.load_gains().fuzzy
    rng = _rng("fuzzy")
    worst = 0.0
    for x1, x2 in rng.uniform(-fuzzy.RATE_DOMAIN, fuzzy.RATE_DOMAIN, (N, 2)):
        S = np.asarray(fuzzy.basis(x1, x2, fz, NUMPY))
        S0 = np.asarray(fuzzy.basis(x1, x2, fz, NUMPY, shortcut=False))
        m1 = [float(fuzzy.trapezoid(x1, fz[s], NUMPY)) for s in fuzzy.SETS]
        m2 = [float(fuzzy.trapezoid(x2, fz[s], NUMPY)) for s in fuzzy.SETS]
        w = np.outer(m1, m2).ravel()
        worst = max(worst, np.abs(S - w / w.sum()).max(), np.abs(S0 - w / w.sum()).max())
    tr = [float(fuzzy.trapezoid(x, (0.0, 1.0, 2.0, 4.0), NUMPY)) for x in (-1, 0.5, 1.5, 3, 5)]
    return worst < 1e-12 and tr == [0.0, 0.5, 1.0, 0.5, 0.0], f"at {N} random rate pairs, max {small(worst)}"


@check("quaternion-error-kinematics", "Q̇e = ½ Qe ⊙ [0, ω − R(Qe)ᵀωd] for Qe = Qd⁻¹ ⊙ Q; (5.90) is its vector part at ωd = 0")
def _qek():
    rng = _rng("qek")
    h = 1e-6
    we = wv = 0.0
    for _ in range(N):
        q, qd = _quat(rng, 1)[0], _quat(rng, 1)[0]
        w, wd = rng.normal(size=3), rng.normal(size=3)
        num = (att.quaternion_error(qd + h * att.quaternion_derivative(qd, wd), q + h * att.quaternion_derivative(q, w))
               - att.quaternion_error(qd - h * att.quaternion_derivative(qd, wd), q - h * att.quaternion_derivative(q, w))) / (2 * h)
        qe = att.quaternion_error(qd, q)
        we = max(we, np.abs(num - att.quaternion_derivative(qe, w - att.quaternion_to_rotation(qe).T @ wd)).max())
        num0 = (att.quaternion_error(qd, q + h * att.quaternion_derivative(q, w))
                - att.quaternion_error(qd, q - h * att.quaternion_derivative(q, w))) / (2 * h)
        wv = max(wv, np.abs(num0[1:] - np.asarray(common.quaternion_error_kinematics(qe[0], qe[1:], w, NUMPY))).max())
    return max(we, wv) < 1e-6, f"at {N} random pairs (central differences): {small(we, 1e-8)}, {small(wv, 1e-8)}"


# ---- closed loops: each law's own Lyapunov derivative ------------------------------------
def _lyap(V, xdot, claim, x, extra, pts):
    vdot = ca.jtimes(V, x, xdot)
    f = ca.Function("f", [x, extra], [vdot - claim, claim])
    worst = 0.0
    for xv, ev in pts:
        d, c = f(xv, ev)
        worst = max(worst, abs(float(d)) / (1 + abs(float(c))))
    return worst


def _euler_meas(eta, etad):
    q = att.euler_to_quaternion(eta[0], eta[1], eta[2], CASADI)
    return ca.vertcat(q, att.body_rate_matrix(eta[0], eta[1], CASADI) @ etad)


@check("bs_euler-loop", "along symquad's bs_euler on its design model V̇2 = −Σ(k_odd e² + k_even ē²)")
def _bs_euler():
    P, G = params_mod.load().model_dict(), laws_mod.law_gains("bs_euler", laws_mod.load_gains())
    k = G["k"]
    x, extra = ca.SX.sym("x", 6), ca.SX.sym("e", 4)
    eta, etad = x[0:3], x[3:6]
    tau, _ = laws_mod.MODULES["bs_euler"].control([], _euler_meas(eta, etad), ca.vertcat(extra[0:3], ca.DM.zeros(6)),
                                                  extra[3], P, G, CASADI)
    xdot = ca.vertcat(etad, models.angular_accel(etad, tau, extra[3], P, CASADI))
    e = eta - extra[0:3]
    eb = ca.vertcat(*[etad[i] + k[2 * i] * e[i] for i in range(3)])
    V = 0.5 * ca.sumsqr(e) + 0.5 * ca.sumsqr(eb)
    claim = -sum(k[2 * i] * e[i] ** 2 + k[2 * i + 1] * eb[i] ** 2 for i in range(3))
    rng = _rng("bs_euler")
    pts = [(np.r_[rng.uniform(-1, 1, 2), rng.uniform(-3, 3), rng.normal(size=3)],
            np.r_[rng.uniform(-0.5, 0.5, 3), rng.normal(scale=300)]) for _ in range(N)]
    worst = _lyap(V, xdot, claim, x, extra, pts)
    return worst < 1e-9, f"max relative residual {small(worst)} at {N} states"


@check("bs_quat-loop", "along symquad's bs_quat on (3.23)–(3.24) V̇2 = −qeᵀγ1qe − sᵀγ2s, s = ω − ω*")
def _bs_quat():
    P, G = params_mod.load().model_dict(), laws_mod.law_gains("bs_quat", laws_mod.load_gains())
    k = G["k"]
    x, extra = ca.SX.sym("x", 7), ca.SX.sym("e", 5)
    q, w = x[0:4], x[4:7]
    tau, _ = laws_mod.MODULES["bs_quat"].control([], x, ca.vertcat(extra[0:4], ca.DM.zeros(3)), extra[4], P, G, CASADI)
    xdot = ca.vertcat(att.quaternion_derivative(q, w, CASADI), models.angular_accel(w, tau, extra[4], P, CASADI))
    Qe = att.quaternion_error(extra[0:4], q, CASADI)
    qe = Qe[1:4]
    s = w - ca.vertcat(*[-k[i] * qe[i] for i in range(3)])
    V = ca.sumsqr(qe) + (Qe[0] - 1) ** 2 + 0.5 * ca.sumsqr(s)
    claim = -sum(k[i] * qe[i] ** 2 + k[3 + i] * s[i] ** 2 for i in range(3))
    rng = _rng("bs_quat")
    pts = [(np.r_[_quat(rng, 1)[0], rng.normal(size=3)], np.r_[_quat(rng, 1)[0], rng.normal(scale=300)])
           for _ in range(N)]
    worst = _lyap(V, xdot, claim, x, extra, pts)
    return worst < 1e-9, f"max relative residual {small(worst)} at {N} states"


def _adaptive_loop(law):
    P, G = params_mod.load().model_dict(), laws_mod.law_gains(law, laws_mod.load_gains())
    mod = laws_mod.MODULES[law]
    xi = [P["Ixx"], P["Iyy"], P["Izz"]]
    rng = _rng(law)
    euler = law == "afibs_euler"
    nx = (6 + 33) if euler else (7 + 30)
    x = ca.SX.sym("x", nx)
    extra = ca.SX.sym("e", (3 if euler else 4) + 27 + 1)
    nr = 3 if euler else 4
    eta_true, omr = extra[nr:nr + 27], extra[nr + 27]
    if euler:
        eta, rate, s_ = x[0:3], x[3:6], x[6:]
        tau, sr = mod.control(s_, _euler_meas(eta, rate), ca.vertcat(extra[0:3], ca.DM.zeros(6)), omr, P, G, CASADI)
        xdot = ca.vertcat(rate, models.angular_accel(rate, tau, omr, P, CASADI), sr.rate(s_, CASADI))
        off = 3
    else:
        q, rate, s_ = x[0:4], x[4:7], x[7:]
        tau, sr = mod.control(s_, x[0:7], ca.vertcat(extra[0:4], ca.DM.zeros(3)), omr, P, G, CASADI)
        xdot = ca.vertcat(att.quaternion_derivative(q, rate, CASADI), models.angular_accel(rate, tau, omr, P, CASADI),
                          sr.rate(s_, CASADI))
        Qe = att.quaternion_error(extra[0:4], q, CASADI)
        qe = Qe[1:4]
        off = 0
    coupling = common.drift(rate, 0, P, CASADI)
    k = G["k"]
    V, claim = 0, 0
    if not euler:
        V = ca.sumsqr(qe) + (Qe[0] - 1) ** 2
        claim = -sum(k[i] * qe[i] ** 2 for i in range(3))
    for i in range(3):
        if euler:
            ka, k1, k2 = G["ka"][i], k[2 * i], k[2 * i + 1]
            ea, e1 = s_[i], eta[i] - extra[i]
            eb1 = e1 + ka * ea
            e_last = rate[i] + (ka + k1) * e1 + (k1 * ka + 1) * ea
            V += 0.5 * (ea**2 + eb1**2 + e_last**2)
            claim += -ka * ea**2 - k1 * eb1**2 - (k2 + 0.5) * e_last**2
        else:
            e_last = rate[i] + k[i] * qe[i]
            V += 0.5 * e_last**2
            claim += -(k[3 + i] + 0.5) * e_last**2
        eh, et, xih = s_[off + 9 * i: off + 9 * i + 9], eta_true[9 * i: 9 * i + 9], s_[off + 27 + i]
        a, b = mod.PAIRS[i]
        S = fuzzy.basis(rate[a], rate[b], G["fuzzy"], CASADI)
        delta = coupling[i] - ca.dot(et, S)
        gam, lam, sig, rho = G["gamma"][i], G["lambda"][i], G["sigma"][i], G["rho"][i]
        beta = 1.0 / xi[i]
        V += 0.5 * gam * ca.sumsqr(et - eh) + 0.5 * lam * beta * (xi[i] - xih) ** 2
        claim += e_last * delta + sig * gam * ca.dot(et - eh, eh) + rho * lam * beta * (xi[i] - xih) * xih
    pts = []
    for _ in range(N):
        st = np.r_[rng.normal(scale=0.05, size=off), rng.normal(scale=0.5, size=27), np.array(xi) * rng.uniform(0.5, 2, 3)]
        if euler:
            pts.append((np.r_[rng.uniform(-1, 1, 2), rng.uniform(-3, 3), rng.normal(size=3), st],
                        np.r_[rng.uniform(-0.3, 0.3, 3), rng.normal(scale=0.5, size=27), rng.normal(scale=300)]))
        else:
            pts.append((np.r_[_quat(rng, 1)[0], rng.normal(size=3), st],
                        np.r_[_quat(rng, 1)[0], rng.normal(scale=0.5, size=27), rng.normal(scale=300)]))
    worst = _lyap(V, xdot, claim, x, extra, pts)
    return worst < 1e-8, f"max relative residual {small(worst, 1e-10)} at {N} states (true inertias and rule centres, δ the fuzzy residual)"


@check("afibs_euler-loop", "along symquad's afibs_euler V̇3 = Σ[−ka ea² − k1ē1² − (k2 + ½)ē2² + ē2δ + σ(η−η̂)ᵀΓη̂ + ϱλβ(ξ−ξ̂)ξ̂]")
def _afibs():
    return _adaptive_loop("afibs_euler")


@check("afbs_quat-loop", "along symquad's afbs_quat V̇2 = −Σkᵢqeᵢ² − Σ(k₃₊ᵢ + ½)sᵢ² + Σsᵢδᵢ + σ(η−η̂)ᵀΓη̂ + ϱλβ(ξ−ξ̂)ξ̂")
def _afbs():
    return _adaptive_loop("afbs_quat")
