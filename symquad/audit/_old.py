"""``symquad check``: the thesis verified equation by equation.

Every check compares a claim of the thesis (its printed form, :mod:`symquad.printed`) with
symquad's own derivation or with first principles, and returns one of

* ``holds`` — the claim is right as printed;
* ``erratum`` — the printed form differs from a correct derivation (the corrected form and
  the size of the effect are given, and where symquad uses the corrected form);
* ``approximation`` — right only under an assumption (named, with the error quantified);
* ``fail`` — symquad's own models or laws disagree with each other: a bug in symquad.

Methods: sympy simplification where it ends quickly, otherwise identity testing at seeded
random points (count and tolerance in each detail), and Lyapunov derivatives formed by the
chain rule (CasADi ``jtimes``) along the closed-loop vector field of symquad's own laws.
Checks call the toolkit's functions at run time, so a perturbed model or law (the mutation
tests) makes the matching check report ``fail``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import casadi as ca
import numpy as np
import sympy as sp

from . import attitude as att
from . import laws as laws_mod
from . import models, printed
from . import params as params_mod
from .laws import allocation, common, fuzzy
from .ops import CASADI, NUMPY, SYMPY

N_POINTS = 200
SEED = 5
STATUSES = ("holds", "erratum", "approximation", "fail")


@dataclasses.dataclass
class Result:
    id: str
    equations: list[str]
    claim: str
    status: str
    detail: str
    corrected: str | None = None

    def as_dict(self):
        return dataclasses.asdict(self)


CHECKS: list[tuple[str, list[str], str, Callable]] = []


def check(cid: str, equations: list[str], claim: str):
    def deco(fn):
        CHECKS.append((cid, equations, claim, fn))
        return fn
    return deco


def g3(x: float) -> str:
    """Three significant digits, stable across machines."""
    return f"{x:.3g}"


def small(x: float, floor: float = 1e-12) -> str:
    """A residual: its value, or '< floor' at rounding level (so the report is reproducible)."""
    return f"< {floor:g}" if abs(x) < floor else g3(x)


class Ctx:
    def __init__(self, P=None, G=None):
        self.params = P or params_mod.load()
        self.P = self.params.model_dict()
        self.G = G or laws_mod.load_gains()
        self.rng = np.random.default_rng(SEED)

    def eta(self, n=N_POINTS, tilt=1.2):
        r = self.rng
        return np.c_[r.uniform(-tilt, tilt, (n, 2)), r.uniform(-np.pi, np.pi, n)]

    def quat(self, n=N_POINTS):
        q = self.rng.normal(size=(n, 4))
        return q / np.linalg.norm(q, axis=1, keepdims=True)


def _numeric_identity(f: ca.Function, points: np.ndarray, tol: float = 1e-9):
    """max |f(x)| / (1 + scale) over the points: f returns the difference and a scale."""
    worst = 0.0
    for x in points:
        d, s = f(x)
        worst = max(worst, float(np.max(np.abs(np.array(d)))) / (1.0 + float(np.max(np.abs(np.array(s))))))
    return worst, worst <= tol


# ---------------------------------------------------------------------------------------
# chapter 2
# ---------------------------------------------------------------------------------------
@check("rotations-2.4", ["2.4", "2.19"], "Rx, Ry, Rz are proper rotations")
def _c_rot(ctx):
    a = sp.Symbol("a", real=True)
    for f in (att.rot_x, att.rot_y, att.rot_z):
        R = f(a, SYMPY)
        if sp.simplify(R.T * R - sp.eye(3)) != sp.zeros(3) or sp.simplify(R.det()) != 1:
            return "fail", f"{f.__name__}: RᵀR ≠ I or det ≠ 1 (sympy)", None
    return "holds", "RᵀR = I and det R = 1 for each (sympy, exact)", None


@check("euler-matrix-2.5", ["2.5", "2.18"], "R = Rx Ry Rz equals the printed matrix")
def _c_25(ctx):
    f, t, p = sp.symbols("phi theta psi", real=True)
    M = printed.eq_2_5_matrix(f, t, p, SYMPY)
    ours = att.euler_to_rotation(f, t, p, SYMPY)
    if sp.simplify(ours - M) != sp.zeros(3):
        return "fail", "symquad's R(η) differs from the printed matrix", None
    prod = printed.eq_2_5_product(f, t, p, SYMPY)
    if sp.simplify(prod - M) == sp.zeros(3):
        return "holds", "Rx Ry Rz equals the printed matrix", None
    pts = ctx.eta(50)
    diff = max(np.abs(np.array(prod.subs({f: a, t: b, p: c}).evalf(), float) -
                      np.array(M.subs({f: a, t: b, p: c}).evalf(), float)).max() for a, b, c in pts)
    return ("erratum", "the printed matrix is Rz(ψ) Ry(θ) Rx(φ) (sympy, exact); the product as "
            f"written, Rx Ry Rz, differs from it by up to {g3(diff)} per element at 50 random "
            "attitudes. symquad uses Rz Ry Rx (attitude.euler_to_rotation)",
            "R = Rz(ψ) Ry(θ) Rx(φ)")


@check("orthogonality-2.6-2.7", ["2.6", "2.7"], "RᵀR = RRᵀ = I, det R = ±1")
def _c_26(ctx):
    f, t, p = sp.symbols("phi theta psi", real=True)
    R = att.euler_to_rotation(f, t, p, SYMPY)
    ok = sp.simplify(R.T * R - sp.eye(3)) == sp.zeros(3) and sp.simplify(R * R.T - sp.eye(3)) == sp.zeros(3)
    det = sp.simplify(R.det())
    if not ok:
        return "fail", "R(η) is not orthogonal", None
    return ("holds", f"RᵀR = RRᵀ = I (sympy); det R(η) = {det}: the proper rotations of SO(3) "
            "have det = +1, the ±1 of (2.7) is O(3)", None)


@check("quaternion-product-2.14", ["2.8", "2.13", "2.14"],
       "the component form of Q1 ⊙ Q2 equals [p0q0 − qᵀp, q0p + p0q + q × p]")
def _c_214(ctx):
    q = sp.Matrix(sp.symbols("q0:4", real=True))
    p = sp.Matrix(sp.symbols("p0:4", real=True))
    ours = att.quaternion_multiply(q, p, SYMPY)
    vec = sp.Matrix([p[0] * q[0] - (q[1:, 0].T * p[1:, 0])[0]]).col_join(
        q[0] * p[1:, 0] + p[0] * q[1:, 0] + q[1:, 0].cross(p[1:, 0]))
    if sp.expand(ours - vec) != sp.zeros(4, 1):
        return "fail", "symquad's quaternion product differs from the vector form", None
    if sp.expand(printed.eq_2_14_expansion(q, p, SYMPY) - vec) != sp.zeros(4, 1):
        return "erratum", "the printed components differ from the vector form", None
    # the product composes rotations: R(Q1 ⊙ Q2) = R(Q1) R(Q2)
    Q1, Q2 = ctx.quat(), ctx.quat()
    err = max(np.abs(att.quaternion_to_rotation(att.quaternion_multiply(a, b)) -
                     att.quaternion_to_rotation(a) @ att.quaternion_to_rotation(b)).max()
              for a, b in zip(Q1, Q2))
    if err > 1e-12:
        return "fail", f"R(Q1 ⊙ Q2) ≠ R(Q1) R(Q2): {g3(err)}", None
    return ("holds", "both forms equal symquad's product (sympy, exact); R(Q1 ⊙ Q2) = "
            f"R(Q1) R(Q2) at {N_POINTS} random pairs (max {small(err)})", None)


@check("quaternion-error-2.15-2.16", ["2.11", "2.15", "2.16", "5.86", "5.87"],
       "the component form of Q1⁻¹ ⊙ Q2")
def _c_216(ctx):
    q = sp.Matrix(sp.symbols("q0:4", real=True))
    p = sp.Matrix(sp.symbols("p0:4", real=True))
    ours = att.quaternion_error(q, p, SYMPY)
    if sp.expand(ours - printed.eq_2_16_expansion(q, p, SYMPY)) != sp.zeros(4, 1):
        return "erratum", "the printed components differ from Q1⁻¹ ⊙ Q2", None
    return "holds", "equals Q1⁻¹ ⊙ Q2 formed with (2.11) and (2.14) (sympy, exact); (5.87) is the same with Q1 = Qd", None


@check("quaternion-identity-2.17", ["2.10", "2.12", "2.17"], "Q ⊙ Q⁻¹ = Q⁻¹ ⊙ Q = Q_I")
def _c_217(ctx):
    q = sp.Matrix(sp.symbols("q0:4", real=True))
    lhs = sp.expand(att.quaternion_multiply(q, att.quaternion_inverse(q, SYMPY), SYMPY))
    n2 = sum(x**2 for x in q)
    if sp.expand(lhs - sp.Matrix([n2, 0, 0, 0])) != sp.zeros(4, 1):
        return "fail", "Q ⊙ Q⁻¹ ≠ |Q|² Q_I", None
    return ("approximation", "Q ⊙ Q⁻¹ = |Q|² Q_I exactly (sympy): with the inverse (2.11) = the "
            "conjugate it holds only for unit quaternions (2.10); for |Q| = 1.01 the scalar part is "
            "1.0201. symquad's firmware rejects |Q|² outside [0.81, 1.21]",
            "Q ⊙ Q* = |Q|² Q_I, Q⁻¹ = Q*/|Q|²")


@check("axis-angle-2.9", ["2.9"], "Q = [cos α/2, k̂ sin α/2] is the rotation by α about k̂")
def _c_29(ctx):
    worst = 0.0
    for _ in range(N_POINTS):
        k = ctx.rng.normal(size=3)
        k /= np.linalg.norm(k)
        a = ctx.rng.uniform(-np.pi, np.pi)
        R = att.quaternion_to_rotation(np.r_[math.cos(a / 2), k * math.sin(a / 2)])
        rod = np.eye(3) + math.sin(a) * att.skew(k) + (1 - math.cos(a)) * att.skew(k) @ att.skew(k)
        worst = max(worst, np.abs(R - rod).max())
    return ("holds", f"R(Q) of (2.20) equals Rodrigues' rotation I + sin α S(k̂) + (1 − cos α) S(k̂)² at "
            f"{N_POINTS} random axes and angles (max {small(worst)})", None) if worst < 1e-12 else \
        ("fail", f"axis-angle mismatch {g3(worst)}", None)


@check("rotation-quaternion-2.20", ["2.18", "2.20", "2.26"], "Rodrigues form equals the expanded R(Q); R(Q) = R(−Q)")
def _c_220(ctx):
    q = sp.Matrix(sp.symbols("q0:4", real=True))
    qv = q[1:, 0]
    rod = (q[0]**2 - (qv.T * qv)[0]) * sp.eye(3) + 2 * q[0] * att.skew(qv, SYMPY) + 2 * qv * qv.T
    exp = att.quaternion_to_rotation(q, SYMPY)
    d = sp.expand(rod - exp)
    unit = sp.expand(d.subs(q[0]**2, 1 - q[1]**2 - q[2]**2 - q[3]**2))
    if unit != sp.zeros(3):
        return "fail", "the expanded R(Q) does not equal the Rodrigues form", None
    neg = sp.expand(att.quaternion_to_rotation(-q, SYMPY) - exp)
    if neg != sp.zeros(3):
        return "fail", "R(−Q) ≠ R(Q)", None
    return ("holds", "equal on |Q| = 1 (sympy; the diagonal 1 − 2(q2² + q3²) uses (2.10)); "
            "R(−Q) = R(Q) exactly", None)


@check("skew-2.21", ["2.21"], "S(q) ∈ SO(3), the group of skew-symmetric matrices")
def _c_221(ctx):
    x = sp.Matrix(sp.symbols("x0:3", real=True))
    S = att.skew(x, SYMPY)
    if S.T != -S:
        return "fail", "S(x) is not skew-symmetric", None
    return ("erratum", "S(q) is skew-symmetric (Sᵀ = −S) but not a rotation: det S = "
            f"{sp.simplify(S.det())} and SᵀS = |q|²I − qqᵀ ≠ I. Skew-symmetric matrices form the "
            "Lie algebra so(3), not the group SO(3); no formula of symquad depends on it",
            "S(q) ∈ so(3) = {S ∈ R³ˣ³ | Sᵀ = −S}")


@check("skew-identities-2.22-2.25", ["2.22", "2.23", "2.24", "2.25"],
       "S(x)y = −S(y)x = x × y, S(x)x = 0, S(S(x)y) = S(x)S(y) − S(y)S(x) = yxᵀ − xyᵀ, S(Ry) = R S(y) Rᵀ")
def _c_222(ctx):
    x = sp.Matrix(sp.symbols("x0:3", real=True))
    y = sp.Matrix(sp.symbols("y0:3", real=True))
    S = lambda v: att.skew(v, SYMPY)  # noqa: E731
    ok = (sp.expand(S(x) * y - x.cross(y)) == sp.zeros(3, 1) and sp.expand(S(y) * x + x.cross(y)) == sp.zeros(3, 1)
          and sp.expand(S(x) * x) == sp.zeros(3, 1)
          and sp.expand(S(S(x) * y) - (S(x) * S(y) - S(y) * S(x))) == sp.zeros(3)
          and sp.expand(S(S(x) * y) - (y * x.T - x * y.T)) == sp.zeros(3))
    if not ok:
        return "fail", "a skew identity does not hold for symquad's S", None
    err = 0.0
    for q in ctx.quat(100):
        R = att.quaternion_to_rotation(q)
        v = ctx.rng.normal(size=3)
        err = max(err, np.abs(att.skew(R @ v) - R @ att.skew(v) @ R.T).max())
    return ("holds", f"(2.22)–(2.24) exact (sympy); (2.25) at 100 random rotations, max {small(err)}",
            None) if err < 1e-12 else ("fail", f"(2.25) off by {g3(err)}", None)


@check("euler-quaternion-2.27", ["2.27"], "Q(η) of (2.27) and its inverse represent R(η)")
def _c_227(ctx):
    e1, e2 = 0.0, 0.0
    for eta in ctx.eta(tilt=1.5):
        q = att.euler_to_quaternion(*eta)
        e1 = max(e1, np.abs(att.quaternion_to_rotation(q) - att.euler_to_rotation(*eta)).max())
        e2 = max(e2, np.abs(att.quaternion_to_euler(q) - eta).max())
    if e1 > 1e-12 or e2 > 1e-7:
        return "fail", f"R(Q(η)) − R(η) = {g3(e1)}, round trip {g3(e2)}", None
    return ("holds", f"R(Q(η)) = R(η) and η(Q(η)) = η at {N_POINTS} attitudes with |φ|, |θ| < 1.5 "
            f"(max {small(e1)}, {small(e2, 1e-10)} rad)", None)


# ---------------------------------------------------------------------------------------
# chapter 3
# ---------------------------------------------------------------------------------------
def _el_ne_functions(P):
    q = ca.SX.sym("q", 6)
    qd = ca.SX.sym("qd", 6)
    u = ca.SX.sym("u", 5)
    return q, qd, u


@check("lagrangian-thesis-3.2-3.12", ["3.2", "3.3", "3.4", "3.5", "3.6", "3.10", "3.12"],
       "(3.12) follows from the Lagrangian (3.5) with T_rot = ½ η̇ᵀ I η̇")
def _c_312_thesis(ctx):
    P = ctx.P
    sym = {k: sp.Symbol(k, positive=True) for k in ("mass", "g", "l", "b", "k", "Ixx", "Iyy", "Izz", "Jr")}
    q = sp.Matrix(sp.symbols("x y z phi theta psi", real=True))
    qd = sp.Matrix(sp.symbols("dx dy dz dphi dtheta dpsi", real=True))
    u = sp.Matrix(sp.symbols("U1 tphi ttheta tpsi Om", real=True))
    acc = models.euler_lagrange_accel(q, qd, u, sym, "thesis", SYMPY)
    ga = models.gyroscopic_torque(qd[3:, 0], u[4], sym, SYMPY)
    expect = [(u[1 + i] - ga[i]) / sym[n] for i, n in enumerate(("Ixx", "Iyy", "Izz"))]
    if any(sp.simplify(acc[3 + i] - expect[i]) != 0 for i in range(3)):
        return "fail", "symquad's Lagrangian with constant I does not give I η̈ = τ − Ga", None
    # the coupling term of (3.12) is absent from the Lagrangian's result
    coupling = float(abs(0.5 * 0.5 * (P["Iyy"] - P["Izz"]) / P["Ixx"]))
    return ("erratum", "with constant I the Euler–Lagrange equations (3.6) give I η̈ = τ (− Ga): "
            "d/dt ∂L/∂η̇ = I η̈, ∂L/∂η = 0 (sympy, exact). The coupling terms θ̇ψ̇(Iθ − Iψ)/Iφ … of "
            "(3.12) do not follow from (3.3); they are the Newton–Euler terms of (3.24) with ω ≈ η̇ "
            f"(at θ̇ = ψ̇ = 0.5 rad/s the roll term is {g3(coupling)} rad/s² on the thesis platform). "
            "The exact rotational energy ½ ωᵀ I_B ω, ω = W(η) η̇, gives a model equal to "
            "Newton–Euler (check el-exact-vs-ne)",
            "T_rot = ½ η̇ᵀ W(η)ᵀ I_B W(η) η̇ (symquad.models.euler_lagrange(form='exact'))")


@check("el-exact-vs-ne", ["3.6", "3.9", "3.18", "3.24"],
       "Euler–Lagrange with the exact rotational energy equals Newton–Euler")
def _c_el_ne(ctx):
    el = models.euler_lagrange(ctx.P, "exact")
    ne = models.newton_euler_euler(ctx.P)
    h = 1e-6
    worst = 0.0
    for eta in ctx.eta(tilt=1.2):
        etad = ctx.rng.normal(size=3)
        u = np.r_[ctx.rng.uniform(5, 25), ctx.rng.normal(scale=0.3, size=3), ctx.rng.normal(scale=300)]
        xd = np.array(el(np.r_[0, 0, 0, eta, 0, 0, 0, etad], u)).ravel()
        W = att.body_rate_matrix(eta[0], eta[1])
        Wd = (att.body_rate_matrix(*(eta[:2] + h * etad[:2])) - att.body_rate_matrix(*(eta[:2] - h * etad[:2]))) / (2 * h)
        wdot = W @ xd[9:12] + Wd @ etad
        ref = np.array(ne(np.r_[eta, W @ etad], u)).ravel()[3:6]
        worst = max(worst, np.abs(wdot - ref).max() / (1 + np.abs(ref).max()))
    if worst > 1e-6:
        return "fail", f"exact EL and NE differ by {g3(worst)} (relative) at random states", None
    return ("holds", f"W η̈ + Ẇ η̇ of the Lagrangian model equals ω̇ of (3.18)/(3.24) at {N_POINTS} "
            f"random states with |φ|, |θ| < 1.2 (max relative difference {small(worst, 1e-8)}, tolerance 1e-6, "
            "central differences for Ẇ); the translational parts are identical (3.10)–(3.11)", None)


@check("model-3.12-small-angle", ["3.12", "3.24"],
       "(3.12) with η̇ in place of ω describes the rotational dynamics")
def _c_312_approx(ctx):
    el = models.euler_lagrange(ctx.P, "exact")
    P1 = dict(ctx.P, l=1.0)
    worst, ref_mag = 0.0, 0.0
    tilt = math.radians(20)
    for k in range(N_POINTS):
        eta = np.array([tilt * math.cos(k), tilt * math.sin(k), ctx.rng.uniform(-3, 3)])
        etad = ctx.rng.normal(size=3)
        etad /= np.linalg.norm(etad)
        u = np.r_[15.0, ctx.rng.normal(scale=0.1, size=3), 0.0]
        exact = np.array(el(np.r_[0, 0, 0, eta, 0, 0, 0, etad], u)).ravel()[9:12]
        approx = np.asarray(printed.eq_3_12(etad, u[1:4], 0.0, P1, NUMPY))
        worst = max(worst, np.abs(exact - approx).max())
        ref_mag = max(ref_mag, np.abs(exact).max())
    return ("approximation", "exact at η = 0 (W = I); assumes ω ≈ η̇, i.e. small roll and pitch. At "
            f"20° tilt and |η̇| = 1 rad/s the angular accelerations differ by up to {g3(worst)} rad/s² "
            f"(largest |η̈| {g3(ref_mag)} rad/s², {N_POINTS} points, torques of 0.1 N m). symquad's "
            "plant is Newton–Euler; the Euler laws use (3.12) as their design model, as the thesis does",
            None)


@check("input-scaling-3.12", ["3.8", "3.12"], "η̈ contains (l/Iφ) τφ and (l/Iθ) τθ")
def _c_312_l(ctx):
    P = ctx.P
    ne = models.newton_euler_euler(P)
    w = np.array([0.3, -0.2, 0.1])
    u = np.array([15.0, 0.05, -0.04, 0.01, 0.0])
    ours = np.array(ne(np.r_[0, 0, 0, w], u)).ravel()[3:6]
    pr = np.asarray(printed.eq_3_12(w, u[1:4], 0.0, P, NUMPY))
    pr1 = np.asarray(printed.eq_3_12(w, u[1:4], 0.0, dict(P, l=1.0), NUMPY))
    if not np.allclose(pr1, ours, rtol=1e-12):
        return "fail", "(3.12) with l = 1 does not equal symquad's (3.24) at η = 0", None
    return ("erratum", "τφ = b l (Ω2² − Ω4²) and τθ = b l (Ω1² − Ω3²) of (3.8) already contain the "
            f"arm l; (3.12) multiplies them by l again, scaling roll and pitch authority by l = {P['l']} "
            f"(e.g. φ̈ {g3(pr[0])} instead of {g3(ours[0])} rad/s² for τφ = 0.05 N m). The same l "
            "carries into (5.7)–(5.8), (5.12)–(5.14), (5.30)–(5.31), (5.79)–(5.81); symquad uses "
            "1/Iφ, 1/Iθ in the model and drops the 1/l of the Euler laws' torques",
            "φ̈ = … + τφ/Iφ, θ̈ = … + τθ/Iθ, ψ̈ = … + τψ/Iψ")


@check("translation-3.11-3.16", ["3.11", "3.15", "3.16"],
       "(3.16) v̇ = g ẑ − (U1/m) Rᵀ ẑ and (3.11) describe the same translational dynamics")
def _c_316(ctx):
    P = ctx.P
    worst16, worst_flip = 0.0, 0.0
    for eta in ctx.eta(tilt=0.6):
        R = att.euler_to_rotation(*eta)
        ours = np.asarray(models.translational_accel(R, 15.0, P, NUMPY))
        p311 = np.asarray(printed.eq_3_11(eta, 15.0, P, NUMPY))
        if np.abs(ours - p311).max() > 1e-12:
            return "fail", "symquad's translational model differs from (3.11)", None
        F = np.diag([1.0, -1.0, -1.0])        # z-up → z-down (a half turn about x)
        Rd = F @ R @ F                         # the same attitude in the z-down frame
        p316 = F @ np.asarray(printed.eq_3_16(Rd, 15.0, P, NUMPY))          # as printed, with Rᵀ
        pfix = F @ (P["g"] * np.array([0, 0, 1.0]) - 15.0 / P["mass"] * Rd @ np.array([0, 0, 1.0]))
        worst16 = max(worst16, np.abs(p316 - ours).max())
        worst_flip = max(worst_flip, np.abs(pfix - ours).max())
    return ("erratum", "(3.11) is the z-up form m ζ̈ = R ẑ U1 − m g ẑ (symquad's, identical at "
            f"{N_POINTS} attitudes). (3.16) is written for a z-down frame (v̇ = g ẑ …) and uses Rᵀ: "
            "expressed in the z-down frame and mapped back it differs from (3.11) by up to "
            f"{g3(worst16)} m/s² (|φ|, |θ| < 0.6 rad, U1 = 15 N) — the thrust is rotated the wrong way "
            f"— while the z-down form with R in place of Rᵀ agrees to {small(worst_flip)}. symquad uses "
            "the z-up form everywhere (README 'Frames')",
            "v̇ = −g ẑ + (U1/m) R ẑ (z up, R body → inertial)")


@check("residual-speed-3.13-3.14", ["3.13", "3.14"], "Ω = Σ(−1)^(i+1) Ωᵢ = Ω1 − Ω2 − Ω3 + Ω4")
def _c_314(ctx):
    om = ctx.rng.uniform(0, 900, 4)
    a, b = printed.eq_3_13(om), printed.eq_3_14(om)
    ours = models.residual_rotor_speed(om, NUMPY)
    if abs(ours + a) > 1e-9:
        return "fail", "symquad's residual speed is not the spin-signed sum", None
    return ("erratum", "(3.14) is not (3.13): Σ(−1)^(i+1)Ωᵢ = Ω1 − Ω2 + Ω3 − Ω4, the sum signed by "
            "spin direction (rotors 1, 3 one way, 2, 4 the other, section 2.1); (3.14)'s "
            f"Ω1 − Ω2 − Ω3 + Ω4 is no such sum (e.g. {g3(b)} instead of {g3(a)} rad/s at "
            f"Ω = {[round(x) for x in om]}); (3.13) also carries a stray (ω × ẑ). With 1, 3 clockwise "
            "seen from above and z up the rotors' momentum along +z is Jr(−Ω1 + Ω2 − Ω3 + Ω4); symquad "
            "uses that Ωr in (3.20), (3.24) and every law (check gyroscopic-3.18-3.20)",
            "Ωr = −Ω1 + Ω2 − Ω3 + Ω4 (z up), so that Ga = Jr Ωr (ω × ẑ)")


@check("gyroscopic-3.18-3.20", ["3.17", "3.18", "3.20"],
       "I_B ω̇ = −ω × I_B ω − Ga + τ with Ga = Jr Ωr (ω × ẑ) = Jr Ωr [ω2, −ω1, 0]")
def _c_320(ctx):
    from . import sim
    w = sp.Matrix(sp.symbols("w0:3", real=True))
    Om, Jr = sp.symbols("Om Jr", real=True)
    ga = models.gyroscopic_torque(w, Om, {"Jr": Jr}, SYMPY)
    if sp.expand(ga - Jr * Om * w.cross(sp.Matrix([0, 0, 1]))) != sp.zeros(3, 1):
        return "fail", "Ga ≠ Jr Ωr (ω × ẑ)", None
    # first principles: body + rotor momentum R (I ω + Jr Ωr ẑ) is conserved without torques
    pd = dict(ctx.P, k=0.0, g=0.0)
    om = np.array([0.0, 600.0, 0.0, 600.0])
    x0 = sim.initial_state((0.1, -0.2, 0.3), (2.0, -1.0, 0.5))
    tr = sim.simulate(pd, x0, lambda t, x: om, 2.0, dt=1e-3)
    I = np.diag([pd["Ixx"], pd["Iyy"], pd["Izz"]])
    hr = pd["Jr"] * models.residual_rotor_speed(om, NUMPY) * np.array([0, 0, 1.0])
    H = np.array([att.quaternion_to_rotation(x[6:10]) @ (I @ x[10:13] + hr) for x in tr.x])
    drift = np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0])
    if drift > 1e-9:
        return "fail", f"body + rotor angular momentum drifts by {g3(drift)} (relative) in 2 s", None
    return ("holds", "Ga expands as printed (sympy); with symquad's Ωr the total angular momentum "
            f"R(I ω + Jr Ωr ẑ) of a drag-free vehicle stays constant to {small(drift, 1e-10)} over 2 s "
            "(RK4, 1 ms): the sign of (3.18) is physical", None)


@check("mixing-3.8", ["2.1", "2.2", "3.7", "3.8"], "(U1, τφ, τθ, τψ) of the '+' rotor layout")
def _c_38(ctx):
    P = ctx.P
    worst = 0.0
    for _ in range(N_POINTS):
        om = ctx.rng.uniform(0, 900, 4)
        thrust = P["b"] * om**2
        tq = np.zeros(3)
        for (x, y), t, s, w in zip(models.ROTOR_POSITIONS, thrust, models.ROTOR_SPIN, om):
            tq += np.cross(np.array([x, y, 0.0]) * P["l"], [0, 0, t]) - s * P["k"] * w**2 * np.array([0, 0, 1.0])
        u = np.asarray(models.mixing(om**2, P, NUMPY))
        worst = max(worst, abs(u[0] - thrust.sum()), np.abs(u[1:] - tq).max())
    if worst > 1e-9:
        return "fail", f"(3.8) differs from Σ r × T + reaction torques by {g3(worst)}", None
    return ("holds", "equals Σ rᵢ × Tᵢ ẑ plus the drag reactions with rotor 1 at (−l, 0), 2 at (0, l), "
            "3 at (l, 0), 4 at (0, −l), 1 and 3 clockwise seen from above (z up), at "
            f"{N_POINTS} random speeds (max {small(worst, 1e-9)})", None)


@check("rotor-3.21-3.22", ["3.21", "3.22"], "Jr Ω̇ᵢ = τMᵢ − k Ωᵢ², equilibrium τMᵢ = Qᵢ")
def _c_321(ctx):
    f = models.newton_euler_quat(ctx.P, rotor_dynamics=True)
    g = models.newton_euler_quat(ctx.P, inputs="rotor")
    from . import sim
    x = sim.initial_state((0.1, 0.2, 0.3), (0.3, -0.1, 0.2))
    om = np.array([500.0, 520.0, 480.0, 510.0])
    xd = np.array(f(np.r_[x, om], ctx.P["k"] * om**2)).ravel()
    ok = np.allclose(xd[13:], 0, atol=1e-9) and np.allclose(xd[:13], np.array(g(x, om)).ravel(), atol=1e-12)
    return ("holds", "at τMᵢ = k Ωᵢ² the rotor speeds stay constant and the vehicle moves as with "
            "speed inputs (yaw torque = reaction −Σ sᵢ τMᵢ = (3.8))", None) if ok else \
        ("fail", "rotor-dynamics model inconsistent with the speed-input model", None)


@check("kinematics-3.23-3.24", ["3.17", "3.19", "3.23", "3.24"],
       "Q̇ = ½ A(q0, q) ω reproduces Ṙ = R S(ω); η̇ = W⁻¹ ω (first rows of 3.24)")
def _c_323(ctx):
    h = 1e-6
    w1 = w2 = 0.0
    for q in ctx.quat():
        w = ctx.rng.normal(size=3)
        qd = att.quaternion_derivative(q, w)
        Rd = (att.quaternion_to_rotation(q + h * qd) - att.quaternion_to_rotation(q - h * qd)) / (2 * h)
        w1 = max(w1, np.abs(Rd - att.quaternion_to_rotation(q) @ att.skew(w)).max())
        eta = att.quaternion_to_euler(q)
        if abs(eta[1]) < 1.4:
            ed = att.euler_rates(eta, w)
            Rd2 = (att.euler_to_rotation(*(eta + h * ed)) - att.euler_to_rotation(*(eta - h * ed))) / (2 * h)
            w2 = max(w2, np.abs(Rd2 - att.euler_to_rotation(*eta) @ att.skew(w)).max())
    if max(w1, w2) > 1e-6:
        return "fail", f"kinematics inconsistent: {g3(w1)}, {g3(w2)}", None
    return ("holds", f"both reproduce Ṙ = R S(ω) (3.17) at {N_POINTS} random states (central "
            f"differences, max {small(w1, 1e-8)} and {small(w2, 1e-8)}, tolerance 1e-6); the ω̇ rows of (3.24) are "
            "(3.18) expanded", None)


# ---------------------------------------------------------------------------------------
# chapter 4
# ---------------------------------------------------------------------------------------
def _printed(ctx, key):
    return ctx.params.raw["thesis_printed"][key].value


@check("thrust-factor-4.1-4.3", ["4.1", "4.3"], "b = 4 C_T ρ r⁴ / π⁴ = 1.347323e-5")
def _c_43(ctx):
    p = ctx.params
    ct, rho, r = (p.get("propeller", k) for k in ("thrust_coefficient", "air_density", "radius"))
    b = params_mod.thrust_factor(ct, rho, r)
    n, D = 700 / (2 * math.pi), 2 * r
    if abs(b - ct * rho * n**2 * D**4 / 700**2) > 1e-15:
        return "fail", "symquad's b is not T/Ω² of T = C_T ρ n² D⁴", None
    b4 = printed.eq_4_3_pi4(ct, rho, r)
    bp = _printed(ctx, "b")
    return ("erratum", f"with T = C_T ρ n² D⁴ (n = Ω/2π, D = 2r) b = 4 C_T ρ r⁴/π² = {b:.6g}; the "
            f"printed formula (π⁴) gives {b4:.6g} and the printed value {bp:.6g} matches neither "
            f"({100 * (bp / b - 1):+.1f} % against the correct one). symquad derives b from Table 4.3",
            f"b = 4 C_T ρ r⁴ / π² = {b:.6g} N s²")


@check("drag-factor-4.2-4.4", ["4.2", "4.4"], "k = 4 C_P ρ r⁵ / π³ = 2.1783e-7")
def _c_44(ctx):
    p = ctx.params
    cp, rho, r = (p.get("propeller", k) for k in ("power_coefficient", "air_density", "radius"))
    k = params_mod.drag_factor(cp, rho, r)
    kp = _printed(ctx, "k")
    return ("erratum", f"the formula follows from P = C_P ρ n³ D⁵ and Q = P/Ω: k = {k:.6g}; the "
            f"printed value {kp:.6g} is {100 * (kp / k - 1):+.1f} % off. symquad uses the formula",
            f"k = {k:.6g} N m s²")


@check("battery-4.5-4.6", ["4.5", "4.6"], "MaxSource = 30 C × 3300 mAh = 99 A")
def _c_45(ctx):
    i = params_mod.battery_max_current(ctx.params.get("battery", "discharge_rate"),
                                       ctx.params.get("battery", "capacity"))
    return ("holds", f"30 × 3.3 Ah = {i:.4g} A", None) if abs(i - 99) < 1e-9 else \
        ("erratum", f"{i} A", None)


@check("max-speed-4.7", ["4.7"], "Ω_max = 11.1 V × 800 KV × 2π/60 = 1065.6 rad/s")
def _c_47(ctx):
    w = params_mod.max_rotor_speed(11.1, 800)
    wp = _printed(ctx, "omega_max")
    return ("erratum", f"11.1 × 800 × 2π/60 = {w:.5g} rad/s; the printed {wp} is 11.1 × 800 × 0.12 "
            f"({printed.eq_4_7_omega_max(11.1, 800):.5g}), {100 * (wp / w - 1):+.1f} %. symquad computes "
            "Ω_max (params.max_rotor_speed) and saturates every allocation and ESC pulse at it",
            f"Ω_max = {w:.5g} rad/s")


@check("max-thrust-4.8", ["4.8"], "T_total = 4 b Ω_max² = 49.96 N = 5.098 kg")
def _c_48(ctx):
    P = ctx.params
    t_pr = printed.eq_4_8_thrust(_printed(ctx, "b"), _printed(ctx, "omega_max"))
    t = params_mod.max_total_thrust(P.b, P.omega_max)
    return ("erratum", f"with the printed b and Ω_max the formula gives {t_pr:.4g} N, not 49.96 N; "
            f"with the corrected b and Ω_max it gives {t:.4g} N; 49.96 N / 5.098 kg implies g = 9.8. "
            f"The conclusion holds: {t / P.g:.3g} kg > 1.535 kg (thrust/weight {t / (P.mass * P.g):.2f}). "
            "symquad's value (params.max_total_thrust) is the firmware's thrust limit",
            f"T_total = 4 b Ω_max² = {t:.4g} N")


# ---------------------------------------------------------------------------------------
# chapter 5: Lyapunov derivatives along symquad's own closed loops
# ---------------------------------------------------------------------------------------
def _euler_meas(eta, etad):
    q = att.euler_to_quaternion(eta[0], eta[1], eta[2], CASADI)
    w = att.body_rate_matrix(eta[0], eta[1], CASADI) @ etad
    return ca.vertcat(q, w)


def _lyapunov_check(V, xdot, claim, x, extra, points_fn, n=N_POINTS):
    """max |V̇ − claim| / (1 + |claim|) over random points; V̇ by the chain rule."""
    vdot = ca.jtimes(V, x, xdot)
    f = ca.Function("f", [x, extra], [vdot - claim, claim])
    worst = 0.0
    for xv, ev in points_fn(n):
        d, c = f(xv, ev)
        worst = max(worst, abs(float(d)) / (1 + abs(float(c))))
    return worst


@check("bs_euler-lyapunov-5.1-5.11", ["5.1", "5.2", "5.3", "5.4", "5.5", "5.6", "5.7", "5.8", "5.9", "5.10",
                                       "5.11", "5.12"],
       "with (5.12), V̇2 = −k1e1² − k2ē2² − k3e3² − k4ē4² − k5e5² − k6ē6² (printed: … − k2ē6²)")
def _c_bs_euler(ctx):
    P, G = ctx.P, laws_mod.law_gains("bs_euler", ctx.G)
    k = G["k"]
    x = ca.SX.sym("x", 6)
    extra = ca.SX.sym("e", 4)    # reference angles, Ωr
    eta, etad = x[0:3], x[3:6]
    ref = ca.vertcat(extra[0:3], ca.DM.zeros(6))
    tau, _ = laws_mod.MODULES["bs_euler"].control([], _euler_meas(eta, etad), ref, extra[3], P, G, CASADI)
    acc = models.angular_accel(etad, tau, extra[3], P, CASADI)   # the design model (3.12) corrected
    xdot = ca.vertcat(etad, acc)
    e = eta - extra[0:3]
    eb = ca.vertcat(*[etad[i] + k[2 * i] * e[i] for i in range(3)])
    V = 0.5 * ca.sumsqr(e) + 0.5 * ca.sumsqr(eb)
    claim = -sum(k[2 * i] * e[i] ** 2 + k[2 * i + 1] * eb[i] ** 2 for i in range(3))

    def pts(n):
        for _ in range(n):
            yield (np.r_[ctx.rng.uniform(-1, 1, 2), ctx.rng.uniform(-3, 3), ctx.rng.normal(size=3)],
                   np.r_[ctx.rng.uniform(-0.5, 0.5, 3), ctx.rng.normal(scale=300)])
    worst = _lyapunov_check(V, xdot, claim, x, extra, pts)
    if worst > 1e-9:
        return "fail", f"V̇2 along symquad's bs_euler differs from (5.11) by {g3(worst)} (relative)", None
    return ("erratum", f"V̇2 formed by the chain rule along symquad's bs_euler on the design model equals "
            f"−Σ (k_odd e² + k_even ē²) at {N_POINTS} random states (max relative residual {small(worst)}, "
            "tolerance 1e-9): the law is right. (5.6), (5.10) and (5.11) print k2 on ē6² where k6 is "
            "meant (no effect with the thesis' k2 = k6; symquad/laws/bs_euler.py uses k6); (5.7)–(5.8) "
            "and (5.12) carry the l of (3.12)",
            "V̇2 = −k1e1² − k2ē2² − k3e3² − k4ē4² − k5e5² − k6ē6²")


@check("bs_euler-control-5.12-5.13", ["5.12", "5.13"], "(5.13) is (5.12) with (5.4) substituted")
def _c_513(ctx):
    P, G = ctx.P, laws_mod.law_gains("bs_euler", ctx.G)
    k = G["k"]
    d = 0.0
    for _ in range(50):
        etad = ctx.rng.normal(size=3)
        ea, er = ctx.rng.normal(scale=0.2, size=3), ctx.rng.normal(size=3)
        acc = ctx.rng.normal(size=3)
        a = np.asarray(printed.eq_5_12_tau(etad, ea, er, 100.0, k, acc, P, NUMPY))
        b = np.asarray(printed.eq_5_13_tau(etad, ea, er, 100.0, k, P, NUMPY))
        d = max(d, np.abs(a - b).max())
    return ("approximation", "holds for φ̈d = θ̈d = ψ̈d = 0 only: (5.13) drops the reference "
            f"accelerations of (5.12) (torque difference up to {g3(d)} N m for |η̈d| ~ 1 rad/s²); "
            "symquad keeps η̈d (its sine scenario needs it)", "(5.13) + Iφ/l·φ̈d … (and without the l)")


@check("allocation-5.14", ["3.8", "5.14", "5.81", "5.105", "5.147"],
       "the rotor speeds follow from (3.8) and the law's torques")
def _c_alloc(ctx):
    P = ctx.P
    b, l, k, U1, tp, tt, ts = sp.symbols("b l k U1 tp tt ts", positive=True)
    sq = allocation.rotor_speeds_squared(U1, [tp, tt, ts], {"b": b, "l": l, "k": k}, SYMPY)
    back = models.mixing(sq, {"b": b, "l": l, "k": k}, SYMPY)
    if sp.simplify(back - sp.Matrix([U1, tp, tt, ts])) != sp.zeros(4, 1):
        return "fail", "symquad's closed-form allocation does not invert (3.8)", None
    return ("erratum", "symquad's closed form inverts (3.8) exactly (sympy). As printed: (5.14) "
            "divides the gyroscopic term by l on one side and the torque by l on the other (the l of "
            "(3.12)); the last row of (5.105) reads k ΣΩᵢ² = U1 where (3.8) has b (k/b = "
            f"{g3(P['k'] / P['b'])} m: the collective thrust would be {g3(P['b'] / P['k'])} times too "
            "large). symquad solves (3.8) as printed in chapter 3, the gyroscopic Ω from the previous "
            "command", "b ΣΩᵢ² = U1; b l (Ω2² − Ω4²) = τφ; b l (Ω1² − Ω3²) = τθ; k (Ω1² − Ω2² + Ω3² − Ω4²) = τψ")


@check("fuzzy-5.16-5.25", ["5.16", "5.17", "5.18", "5.19", "5.23", "5.24", "5.25"],
       "trapezoids, product inference and centre-average defuzzification give f = ηᵀ S")
def _c_fuzzy(ctx):
    fz = ctx.G.fuzzy
    worst = 0.0
    for x1, x2 in ctx.rng.uniform(-fuzzy.RATE_DOMAIN, fuzzy.RATE_DOMAIN, (N_POINTS, 2)):
        S = np.asarray(fuzzy.basis(x1, x2, fz, NUMPY))
        S0 = np.asarray(fuzzy.basis(x1, x2, fz, NUMPY, shortcut=False))
        m1 = [float(fuzzy.trapezoid(x1, fz[s], NUMPY)) for s in fuzzy.SETS]
        m2 = [float(fuzzy.trapezoid(x2, fz[s], NUMPY)) for s in fuzzy.SETS]
        w = np.outer(m1, m2).ravel()
        worst = max(worst, np.abs(S - w / w.sum()).max(), np.abs(S0 - w / w.sum()).max())
    tr = [(x, float(fuzzy.trapezoid(x, (0.0, 1.0, 2.0, 4.0), NUMPY))) for x in (-1, 0.5, 1.5, 3, 5)]
    if worst > 1e-12 or [v for _, v in tr] != [0.0, 0.5, 1.0, 0.5, 0.0]:
        return "fail", f"fuzzy basis differs from (5.17) with (5.18): {g3(worst)}", None
    return ("holds", f"S_k = Πµ / Σ Πµ in the rule order of (5.24) (first rate's set major), the "
            f"branch-free trapezoid equals (5.18), at {N_POINTS} random rate pairs (max {small(worst)}); "
            "with symquad's sets (figures 5.5–5.7 lost) D ≡ 1 on |rate| ≤ 34.9 rad/s", None)


def _adaptive_setup(ctx, law):
    G = laws_mod.law_gains(law, ctx.G)
    P = ctx.P
    mod = laws_mod.MODULES[law]
    return P, G, mod


@check("afibs-lyapunov-5.36-5.72", ["5.33", "5.34", "5.35", "5.36", "5.37", "5.38", "5.40", "5.41",
                                      "5.42", "5.43", "5.44", "5.46", "5.48", "5.49", "5.50", "5.51",
                                      "5.52", "5.53", "5.54", "5.55", "5.56", "5.57", "5.58", "5.59",
                                      "5.60", "5.61", "5.62", "5.70", "5.71", "5.79", "5.80"],
       "along the closed loop with (5.60), (5.61), (5.71): V̇3 = Σ[−ka ea² − k1ē1² − (k2 + ½)ē2² + ē2δ1 "
       "+ σ(η−η̂)ᵀΓη̂ + ϱλβ(ξ−ξ̂)ξ̂] (5.62 with 5.70)")
def _c_afibs(ctx):
    P, G, mod = _adaptive_setup(ctx, "afibs_euler")
    x = ca.SX.sym("x", 6 + 33)
    extra = ca.SX.sym("e", 3 + 27 + 1)   # reference angles, true rule centres η, Ωr
    eta, etad, s = x[0:3], x[3:6], x[6:]
    ref = ca.vertcat(extra[0:3], ca.DM.zeros(6))
    eta_true, omr = extra[3:30], extra[30]
    tau, rate = mod.control(s, _euler_meas(eta, etad), ref, omr, P, G, CASADI)
    acc = models.angular_accel(etad, tau, omr, P, CASADI)      # true inertia = P's
    xdot = ca.vertcat(etad, acc, rate.rate(s, CASADI))
    coupling = common.drift(etad, 0, P, CASADI)
    V, claim = 0, 0
    xi = [P["Ixx"], P["Iyy"], P["Izz"]]
    for i in range(3):
        ka, k1, k2 = G["ka"][i], G["k"][2 * i], G["k"][2 * i + 1]
        ea = s[i]
        e1, e2 = eta[i] - extra[i], etad[i]
        eb1 = e1 + ka * ea
        eb2 = e2 + (ka + k1) * e1 + (k1 * ka + 1) * ea
        eh = s[3 + 9 * i: 12 + 9 * i]
        et = eta_true[9 * i: 9 * i + 9]
        xih = s[30 + i]
        a, b = mod.PAIRS[i]
        S = fuzzy.basis(etad[a], etad[b], G["fuzzy"], CASADI)
        delta = coupling[i] - ca.dot(et, S)
        gam, lam, sig, rho = G["gamma"][i], G["lambda"][i], G["sigma"][i], G["rho"][i]
        beta = 1.0 / xi[i]
        V += 0.5 * (ea**2 + eb1**2 + eb2**2) + 0.5 * gam * ca.sumsqr(et - eh) + 0.5 * lam * beta * (xi[i] - xih) ** 2
        claim += (-ka * ea**2 - k1 * eb1**2 - (k2 + 0.5) * eb2**2 + eb2 * delta
                  + sig * gam * ca.dot(et - eh, eh) + rho * lam * beta * (xi[i] - xih) * xih)

    def pts(n):
        for _ in range(n):
            st = np.r_[ctx.rng.normal(scale=0.05, size=3), ctx.rng.normal(scale=0.5, size=27),
                       np.array(xi) * ctx.rng.uniform(0.5, 2, 3)]
            yield (np.r_[ctx.rng.uniform(-1, 1, 2), ctx.rng.uniform(-3, 3), ctx.rng.normal(size=3), st],
                   np.r_[ctx.rng.uniform(-0.3, 0.3, 3), ctx.rng.normal(scale=0.5, size=27), ctx.rng.normal(scale=300)])
    worst = _lyapunov_check(V, xdot, claim, x, extra, pts)
    if worst > 1e-8:
        return "fail", f"V̇3 along symquad's afibs_euler differs from the claimed form by {g3(worst)}", None
    return ("erratum", f"V̇3 by the chain rule along symquad's afibs_euler (its (5.60), (5.61), (5.71), "
            "(5.80)) on the design model, with true inertias ξ, true rule centres η and δ the fuzzy "
            f"residual, equals the claimed form at {N_POINTS} random states (max relative residual "
            f"{small(worst, 1e-10)}, tolerance 1e-8): the adaptation signs cancel the estimation cross terms. The "
            "derivation holds with u1 = −Jr θ̇ Ω + τφ; (5.30)–(5.31) and (5.79)–(5.81) carry the l of "
            "(3.12); (5.71) sets φ̈d = 0 (symquad keeps it). The corrected forms are those of "
            "symquad/laws/afibs_euler.py and the firmware generated from it",
            "u1 = −Jr θ̇ Ω + τφ, τφ = ξ̂1 ū1 + Jr θ̇ Ω (no 1/l)")


@check("afibs-virtual-5.82-5.83", ["5.39", "5.45", "5.47", "5.82", "5.83"],
       "α̇2 = −ka e2 − k1(e2 + ka e1) − e1; ē2 = e2 + (ka + k1) e1 + (k1 ka + 1) ea")
def _c_583(ctx):
    ka, k1, ea, e1, e2 = sp.symbols("ka k1 ea e1 e2", real=True)
    eb1 = e1 + ka * ea
    alpha2 = -k1 * eb1 - ea - ka * e1
    d_alpha2 = sp.diff(alpha2, ea) * e1 + sp.diff(alpha2, e1) * e2     # ėa = e1, ė1 = e2
    ok1 = sp.expand(d_alpha2 - (-ka * e2 - k1 * (e2 + ka * e1) - e1)) == 0
    ok2 = sp.expand((e2 - alpha2) - (e2 + (ka + k1) * e1 + (k1 * ka + 1) * ea)) == 0
    return ("holds", "both by differentiation and substitution (sympy, exact)", None) if ok1 and ok2 \
        else ("erratum", "expansion differs", None)


@check("young-5.64-5.69", ["5.63", "5.64", "5.65", "5.66", "5.67", "5.68", "5.69", "5.135", "5.136",
                           "5.137", "5.138"],
       "Young's inequalities bound the cross terms; (5.68)–(5.69) rearrange (5.67)")
def _c_young(ctx):
    worst = -np.inf
    for _ in range(1000):
        x, y = ctx.rng.normal(scale=3, size=2)
        worst = max(worst, x * y - 0.5 * (x * x + y * y))
        X, Y = ctx.rng.normal(size=9), ctx.rng.normal(size=9)
        gam = ctx.rng.uniform(0.01, 100)
        worst = max(worst, gam * X @ Y - 0.5 * gam * (X @ X + Y @ Y))
    s, xe, eh = sp.symbols("sigma xe et", real=True)
    ok = sp.expand(0.5 * s * (xe**2 + eh**2) - s * xe**2 - (-0.5 * s * xe**2 + 0.5 * s * eh**2)) == 0
    return ("holds", "xy ≤ ½(x² + y²) and xᵀΓy ≤ ½xᵀΓx + ½yᵀΓy (Γ = γI) at 1000 random points "
            "(largest slack below 0); the ½σ and ½ϱ coefficients of (5.68) follow (sympy); "
            "βξ² = ξ in (5.69) by (5.51)", None) if worst <= 1e-12 and ok else ("fail", "Young", None)


@check("bound-5.72-5.78", ["5.72", "5.73", "5.74", "5.75", "5.76", "5.77", "5.78"],
       "V̇3 ≤ −aV3 + b gives V3(t) ≤ b/a + e^(−at)(V3(0) − b/a); 'V3 is bounded by V3(0)'")
def _c_578(ctx):
    a, b, v0 = 2.0, 0.5, 3.0
    t = np.linspace(0, 5, 5001)
    v = b / a + np.exp(-a * t) * (v0 - b / a)
    dv = np.gradient(v, t)
    if np.abs(dv - (-a * v + b))[1:-1].max() > 1e-4:
        return "fail", "the solution of (5.78) does not satisfy V̇ = −aV + b", None
    return ("erratum",
            "the comparison lemma (5.74)–(5.78) is right (checked against the ODE V̇ = −aV + b); the "
            "coefficient a = 2 min{k…, ½σ, ½ϱ} matches V3's ½-weights. The closing claim is not: the "
            "solution tends to b/a, so V3(t) ≤ max(V3(0), b/a), not ≤ V3(0) (e.g. V3(0) = 0 gives V3 up "
            "to b/a > 0): the errors are uniformly ultimately bounded, not bounded by their start. "
            "A statement about the proof only: no code depends on it",
            "V3(t) ≤ max{V3(0), b/a}")


@check("quaternion-error-kinematics-5.88-5.90", ["5.84", "5.85", "5.88", "5.89", "5.90"],
       "Q̇e = ½ Qe ⊙ [0, ω̃], ω̃ = ω − R(Qe)ᵀ ωd; with ωd ≈ 0 Q̇e = ½[−qeᵀω; qe0 ω + S(qe) ω]")
def _c_590(ctx):
    h = 1e-6
    w_exact = w_approx = 0.0
    for _ in range(N_POINTS):
        q, qd = ctx.quat(1)[0], ctx.quat(1)[0]
        w, wd = ctx.rng.normal(size=3), ctx.rng.normal(size=3)
        qdd = att.quaternion_derivative(qd, wd)
        qdt = att.quaternion_derivative(q, w)
        num = (att.quaternion_error(qd + h * qdd, q + h * qdt) - att.quaternion_error(qd - h * qdd, q - h * qdt)) / (2 * h)
        qe = att.quaternion_error(qd, q)
        wt = w - att.quaternion_to_rotation(qe).T @ wd
        exact = att.quaternion_derivative(qe, wt)
        w_exact = max(w_exact, np.abs(num - exact).max())
        vec = np.asarray(common.quaternion_error_kinematics(qe[0], qe[1:], w - wd, NUMPY))
        w_approx = max(w_approx, np.abs(num[1:] - vec).max())
    if w_exact > 1e-6:
        return "fail", f"Q̇e ≠ ½ Qe ⊙ ω̃: {g3(w_exact)}", None
    return ("approximation", f"Q̇e = ½ Qe ⊙ [0, ω − R(Qe)ᵀωd] holds (numerical derivative, {N_POINTS} "
            f"points, max {small(w_exact, 1e-8)}). (5.89)–(5.90) assume ωd ≈ 0: with |ωd| ~ 1 rad/s the error "
            f"of using ω − ωd instead reaches {g3(w_approx)} (per unit q̇e). Exact for the regulation "
            "of a constant attitude; symquad follows the thesis (ωe = ω − ωd)", None)


@check("bs_quat-lyapunov-5.91-5.104", ["5.91", "5.92", "5.93", "5.94", "5.95", "5.96", "5.97", "5.98",
                                        "5.99", "5.100", "5.101", "5.102", "5.103", "5.104"],
       "with (5.104), V̇2 = −qeᵀγ1qe − (ω − ω*)ᵀγ2(ω − ω*)")
def _c_bs_quat(ctx):
    P, G = ctx.P, laws_mod.law_gains("bs_quat", ctx.G)
    k = G["k"]
    x = ca.SX.sym("x", 7)
    extra = ca.SX.sym("e", 5)   # Qd, Ωr
    q, w = x[0:4], x[4:7]
    ref = ca.vertcat(extra[0:4], ca.DM.zeros(3))
    tau, _ = laws_mod.MODULES["bs_quat"].control([], x, ref, extra[4], P, G, CASADI)
    xdot = ca.vertcat(att.quaternion_derivative(q, w, CASADI), models.angular_accel(w, tau, extra[4], P, CASADI))
    Qe = att.quaternion_error(extra[0:4], q, CASADI)
    qe = Qe[1:4]
    ws = ca.vertcat(*[-k[i] * qe[i] for i in range(3)])
    s = w - ws
    V = ca.sumsqr(qe) + (Qe[0] - 1) ** 2 + 0.5 * ca.sumsqr(s)
    claim = -sum(k[i] * qe[i] ** 2 + k[3 + i] * s[i] ** 2 for i in range(3))

    def pts(n):
        for _ in range(n):
            yield np.r_[ctx.quat(1)[0], ctx.rng.normal(size=3)], np.r_[ctx.quat(1)[0], ctx.rng.normal(scale=300)]
    worst = _lyapunov_check(V, xdot, claim, x, extra, pts)
    if worst > 1e-9:
        return "fail", f"V̇2 along symquad's bs_quat differs from (5.101) by {g3(worst)}", None
    return ("holds", f"chain rule along symquad's bs_quat on (3.23)–(3.24): V̇2 equals (5.101) at "
            f"{N_POINTS} random states (max relative residual {small(worst)}, tolerance 1e-9). (5.93): "
            "V̇1 = qeᵀω since qeᵀS(ω)qe = 0", None)


@check("afbs_quat-model-5.116-5.121", ["5.113", "5.114", "5.115", "5.116", "5.117", "5.118", "5.119",
                                        "5.120", "5.121", "5.123", "5.125", "5.126", "5.127", "5.128"],
       "ω̇ᵢ = ηᵢᵀSᵢ + δᵢ + βᵢuᵢ with u1 = −Jr ω2 Ω + τφ, u2 = Jr ω1 Ω + τθ, u3 = τψ")
def _c_5119(ctx):
    P = ctx.P
    worst = 0.0
    for _ in range(N_POINTS):
        w, tau, om = ctx.rng.normal(size=3), ctx.rng.normal(scale=0.2, size=3), ctx.rng.normal(scale=300)
        ga = np.asarray(models.gyroscopic_torque(w, om, P, NUMPY))
        u = tau - ga
        pred = np.asarray(common.drift(w, 0.0, P, NUMPY)) + u / [P["Ixx"], P["Iyy"], P["Izz"]]
        worst = max(worst, np.abs(pred - np.asarray(models.angular_accel(w, tau, om, P, NUMPY))).max())
    return ("holds", f"equals (3.24) at {N_POINTS} random points (max {small(worst)}; no l here, "
            "unlike (5.30)–(5.31))", None) if worst < 1e-9 else ("fail", "model rewrite", None)


def _afbs_vdot(ctx, printed_xi_law: bool):
    P, G, mod = _adaptive_setup(ctx, "afbs_quat")
    k = G["k"]
    x = ca.SX.sym("x", 7 + 30)
    extra = ca.SX.sym("e", 4 + 27 + 1)   # Qd, true rule centres, Ωr
    q, w, s_ = x[0:4], x[4:7], x[7:]
    ref = ca.vertcat(extra[0:4], ca.DM.zeros(3))
    eta_true, omr = extra[4:31], extra[31]
    tau, rate = mod.control(s_, x[0:7], ref, omr, P, G, CASADI)
    sdot = rate.rate(s_, CASADI)
    Qe = att.quaternion_error(extra[0:4], q, CASADI)
    qe = Qe[1:4]
    ws = ca.vertcat(*[-k[i] * qe[i] for i in range(3)])
    s = w - ws
    ga = models.gyroscopic_torque(w, omr, P, CASADI)
    if printed_xi_law:
        ub = [(tau[i] - ga[i]) / s_[27 + i] for i in range(3)]
        sdot = ca.vertcat(sdot[0:27], *[printed.eq_5_132_xi_dot(ub[i], s[i], G["lambda"][i], G["rho"][i], s_[27 + i])
                                       for i in range(3)])
    xdot = ca.vertcat(att.quaternion_derivative(q, w, CASADI), models.angular_accel(w, tau, omr, P, CASADI), sdot)
    coupling = common.drift(w, 0, P, CASADI)
    xi = [P["Ixx"], P["Iyy"], P["Izz"]]
    V = ca.sumsqr(qe) + (Qe[0] - 1) ** 2 + 0.5 * ca.sumsqr(s)
    claim = -sum(k[i] * qe[i] ** 2 for i in range(3))
    for i in range(3):
        eh, et, xih = s_[9 * i: 9 * i + 9], eta_true[9 * i: 9 * i + 9], s_[27 + i]
        a, b = mod.PAIRS[i]
        S = fuzzy.basis(w[a], w[b], G["fuzzy"], CASADI)
        delta = coupling[i] - ca.dot(et, S)
        gam, lam, sig, rho = G["gamma"][i], G["lambda"][i], G["sigma"][i], G["rho"][i]
        beta = 1.0 / xi[i]
        V += 0.5 * gam * ca.sumsqr(et - eh) + 0.5 * lam * beta * (xi[i] - xih) ** 2
        claim += (-(k[3 + i] + 0.5) * s[i] ** 2 + s[i] * delta + sig * gam * ca.dot(et - eh, eh)
                  + rho * lam * beta * (xi[i] - xih) * xih)

    def pts(n):
        for _ in range(n):
            st = np.r_[ctx.rng.normal(scale=0.5, size=27), np.array(xi) * ctx.rng.uniform(0.5, 2, 3)]
            yield (np.r_[ctx.quat(1)[0], ctx.rng.normal(size=3), st],
                   np.r_[ctx.quat(1)[0], ctx.rng.normal(scale=0.5, size=27), ctx.rng.normal(scale=300)])
    return _lyapunov_check(V, xdot, claim, x, extra, pts)


@check("afbs_quat-lyapunov-5.122-5.147", ["5.106", "5.107", "5.108", "5.109", "5.110", "5.111", "5.122",
                                           "5.124", "5.129", "5.130", "5.131", "5.133", "5.134", "5.139",
                                           "5.140", "5.141", "5.142", "5.143", "5.144", "5.145", "5.146"],
       "rebuilt (5.143)/(5.146) with (5.131) and the ξ̂ law: V̇2 = −Σkᵢqeᵢ² − Σ(k₃₊ᵢ + ½)sᵢ² + Σsᵢδᵢ "
       "+ σ(η−η̂)ᵀΓη̂ + ϱλβ(ξ−ξ̂)ξ̂")
def _c_afbs(ctx):
    worst = _afbs_vdot(ctx, printed_xi_law=False)
    if worst > 1e-8:
        return "fail", f"V̇2 along symquad's afbs_quat differs from the rebuilt form by {g3(worst)}", None
    return ("holds", "the rebuilt (5.139)–(5.147) (docs/afbs_quat_derivation.md): V̇2 by the chain rule "
            "along symquad's afbs_quat on (3.23)–(3.24) with true inertias, true rule centres and the "
            f"fuzzy residual δ equals the claimed form at {N_POINTS} random states (max relative "
            f"residual {small(worst, 1e-10)}, tolerance 1e-8). The bound V̇2 ≤ −aV2 + b needs qe0 ≥ 0, where "
            "(1 − qe0)² ≤ qeᵀqe", None)


@check("afbs_quat-xi-law-5.132", ["5.130", "5.132", "5.133"],
       "ξ̂̇ᵢ = +λᵢ⁻¹ ūᵢ (ωᵢ − ω*ᵢ) − ϱᵢ ξ̂ᵢ cancels the ξ-error terms of (5.130)")
def _c_5132(ctx):
    worst = _afbs_vdot(ctx, printed_xi_law=True)
    if worst < 1e-6:
        return "holds", "the printed sign cancels the cross term", None
    return ("erratum", "with the printed + sign the term λβ(ξ − ξ̂)(−λ⁻¹ū s − ξ̂̇) of (5.130) does not "
            "cancel: V̇2 keeps −2β(ξ − ξ̂)ū s, which has no sign (chain rule along the closed loop: "
            f"relative residual up to {g3(worst)} against (5.133)). (5.61) of section 5.2 has the "
            "minus sign; symquad's afbs_quat uses it",
            "ξ̂̇ᵢ = −λᵢ⁻¹ ūᵢ (ωᵢ − ω*ᵢ) − ϱᵢ ξ̂ᵢ")


@check("afbs_quat-allocation-5.105", ["5.103", "5.104", "5.105"],
       "(5.105) from (5.104) and (3.8): last row k ΣΩᵢ² = U1")
def _c_5105(ctx):
    P = ctx.P
    om = np.array([500.0, 480.0, 520.0, 510.0])
    u = np.asarray(models.mixing(om**2, P, NUMPY))
    printed_u1 = P["k"] * np.sum(om**2)
    return ("erratum", f"(3.8) gives U1 = b ΣΩᵢ² ({g3(u[0])} N at these speeds); the printed k ΣΩᵢ² "
            f"gives {g3(printed_u1)} N. symquad allocates with b", "b (Ω1² + Ω2² + Ω3² + Ω4²) = U1")


# ---------------------------------------------------------------------------------------
def run(P=None, G=None, only=None) -> list[Result]:
    ctx = Ctx(P, G)
    out = []
    for cid, eqs, claim, fn in CHECKS:
        if only and cid not in only:
            continue
        ctx.rng = np.random.default_rng(SEED + sum(map(ord, cid)))
        try:
            r = fn(ctx)
        except Exception as exc:  # a check that crashes is a failure of symquad
            r = ("fail", f"check raised {type(exc).__name__}: {exc}", None)
        status, detail, corrected = r
        out.append(Result(cid, eqs, claim, status, detail, corrected))
    return out


def summary(results: list[Result]) -> dict:
    return {s: sum(r.status == s for r in results) for s in STATUSES}


def as_json(results: list[Result]) -> dict:
    return {"checks": [r.as_dict() for r in results], "summary": summary(results)}


def report_markdown(results: list[Result]) -> str:
    s = summary(results)
    lines = ["# Derivation audit of the thesis", "",
             "Generated by `symquad check --report docs/derivation_audit.md`; do not edit.", "",
             "Source: `../shared/seed/000_be0a3f8cf5b254de.txt` (chapters 2–5).  Every check compares a "
             "claim as printed (`symquad/printed.py`) with symquad's own derivation or with first "
             "principles.  Statuses: **holds**; **erratum** — the printed form differs from a correct "
             "derivation (corrected form given); **approximation** — right under a named assumption; "
             "**fail** — symquad's own models or laws disagree with each other (a bug).  Methods: sympy "
             "(exact) where quick, otherwise identity tests at seeded random points (counts and "
             "tolerances in each entry), and Lyapunov derivatives by the chain rule along symquad's "
             "closed loops.", "",
             f"Summary: {s['holds']} hold, {s['erratum']} errata, {s['approximation']} approximations, "
             f"{s['fail']} failures.", "",
             "| check | equations | status |", "|---|---|---|"]
    for r in results:
        lines.append(f"| [{r.id}](#{r.id.lower().replace('.', '')}) | {', '.join(r.equations)} | {r.status} |")
    lines.append("")
    for r in results:
        lines += [f"## {r.id}", "", f"*Equations:* {', '.join('(' + e + ')' for e in r.equations)}  ",
                  f"*Claim:* {r.claim}  ", f"*Status:* **{r.status}**", "", r.detail, ""]
        if r.corrected:
            lines += [f"*Corrected form (used by symquad):* {r.corrected}", ""]
    return "\n".join(lines)
