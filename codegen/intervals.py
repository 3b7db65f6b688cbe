"""Interval analysis of a stage-2 kernel (codegen/graph.py IR) over a declared input domain.

Every value of the straight-line program gets an interval that contains it for every input of
the domain: the box the generated step's input checks accept (README "Bad input":
``generate.LIMITS``, the thrust and ``omega_last`` limits of the parameters, the adaptive
states' projection boxes of the gains file).  The arithmetic rounds outward (``math.nextafter``
after every float operation), so the intervals are sound for the real-number values, not
only for the float64 evaluation.  Used by the fixed-point backend (codegen/fixedpoint.py) to
choose formats and to bound rounding errors; any other analysis (timing, range reports) can
call :func:`analyse` on the same domain.
"""
from __future__ import annotations

import dataclasses
import math

from . import graph

INF = math.inf


def _dn(x: float) -> float:
    return math.nextafter(x, -INF)


def _up(x: float) -> float:
    return math.nextafter(x, INF)


@dataclasses.dataclass(frozen=True)
class Interval:
    lo: float
    hi: float

    def __post_init__(self):
        if not self.lo <= self.hi:
            raise ValueError(f"empty interval [{self.lo}, {self.hi}]")

    @staticmethod
    def point(x: float) -> "Interval":
        return Interval(x, x)

    @property
    def mag(self) -> float:
        """max |x| over the interval."""
        return max(abs(self.lo), abs(self.hi))

    def __add__(self, o: "Interval") -> "Interval":
        return Interval(_dn(self.lo + o.lo), _up(self.hi + o.hi))

    def __neg__(self) -> "Interval":
        return Interval(-self.hi, -self.lo)

    def __sub__(self, o: "Interval") -> "Interval":
        return self + (-o)

    def __mul__(self, o: "Interval") -> "Interval":
        ps = [self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi]
        return Interval(_dn(min(ps)), _up(max(ps)))

    def scale(self, c: float) -> "Interval":
        return self * Interval.point(c)

    def hull(self, o: "Interval") -> "Interval":
        return Interval(min(self.lo, o.lo), max(self.hi, o.hi))

    def sqrt(self) -> "Interval":
        lo = max(self.lo, 0.0)
        return Interval(max(_dn(math.sqrt(lo)), 0.0), _up(math.sqrt(max(self.hi, 0.0))))

    def square(self) -> "Interval":
        m = self.mag
        lo = 0.0 if self.lo <= 0.0 <= self.hi else min(self.lo * self.lo, self.hi * self.hi)
        return Interval(max(_dn(lo), 0.0), _up(m * m))

    def inv(self) -> "Interval":
        if self.lo <= 0.0 <= self.hi:
            return Interval(-INF, INF)
        return Interval(_dn(1.0 / self.hi), _up(1.0 / self.lo))


BOOL = Interval(0.0, 1.0)


def analyse(body: list, domain: dict[tuple[int, int], Interval],
            bilinear: tuple | None = None) -> dict[int, Interval]:
    """Interval of every work slot of ``body`` (graph.Instr, SSA or not: a slot's interval is
    the one of its last write before each read, the program being straight-line), given the
    interval of every read input element ``domain[(input, element)]``.  An operation the
    analysis does not know raises ValueError (never a silent unbounded value).

    ``bilinear = (a, b, na, nb)``: two input vectors (input index a and b, elements 0..3, e.g.
    the measured and the reference quaternion) whose norms are at most na and nb.  A value that
    is a bilinear form xᵀ M y of them (sums and constant multiples of products x_i y_j) is then
    also bounded by ‖M‖₂ na nb (Cauchy–Schwarz), which per-element intervals miss: the
    quaternion error's components and dot products lie within |q| |q_d|, not within 4 × 1.1²."""
    import numpy as np
    iv: dict[int, Interval] = {}
    elem: dict[int, tuple[int, int]] = {}         # slot -> (input, element) of a read input
    form: dict[int, "np.ndarray"] = {}            # slot -> M of a bilinear form xᵀ M y

    def val(a) -> Interval:
        if isinstance(a, graph.Operand):
            return Interval.point(float(a.value)) if a.is_const() else iv[a.value]
        raise TypeError(a)

    for ins in body:
        op = ins.op
        if op == "input":
            key = tuple(ins.args)
            if key not in domain:
                raise ValueError(f"input {key} has no declared range")
            iv[ins.out] = domain[key]
            elem[ins.out] = key
            form.pop(ins.out, None)
            continue
        if op == "output":
            continue
        a = [val(x) for x in ins.args]
        if op in ("add",):
            r = a[0] + a[1]
        elif op == "sub":
            r = a[0] - a[1]
        elif op in ("mul", "mulpow2"):
            r = a[0] * a[1]
        elif op == "neg":
            r = -a[0]
        elif op == "assign":
            r = a[0]
        elif op == "twice":
            r = a[0] + a[0]
        elif op == "sq":
            r = a[0].square()
        elif op == "sqrt":
            r = a[0].sqrt()
        elif op == "fmin":
            r = Interval(min(a[0].lo, a[1].lo), min(a[0].hi, a[1].hi))
        elif op == "fmax":
            r = Interval(max(a[0].lo, a[1].lo), max(a[0].hi, a[1].hi))
        elif op == "fabs":
            r = Interval(0.0 if a[0].lo <= 0 <= a[0].hi else min(abs(a[0].lo), abs(a[0].hi)), a[0].mag)
        elif op in ("lt", "le", "eq", "ne", "not", "and", "or"):
            r = BOOL
        elif op == "zero_unless":          # x while the count is 0, else 0
            r = a[0].hull(Interval.point(0.0))
        elif op == "if_else_zero":
            r = a[1].hull(Interval.point(0.0))
        elif op == "inv":
            r = a[0].inv()
        elif op == "div":
            r = a[0] * a[1].inv()
        elif op in ("sin", "cos"):
            r = Interval(-1.0, 1.0)
        elif op in ("atan2",):
            r = Interval(-_up(math.pi), _up(math.pi))
        else:
            raise ValueError(f"interval analysis: operation {op!r} is not supported")
        elem.pop(ins.out, None)
        form.pop(ins.out, None)
        if bilinear is not None:
            M = _bilinear_form(op, ins.args, elem, form, bilinear)
            if M is not None:
                form[ins.out] = M
                m = _up(float(np.linalg.norm(M, 2)) * (1 + 1e-12) * bilinear[2] * bilinear[3])
                r = Interval(max(r.lo, -m), min(r.hi, m))
        iv[ins.out] = r
    return iv


def _bilinear_form(op, args, elem, form, bilinear):
    """M of xᵀ M y for the result of ``op`` when its operands have forms (or are x_i, y_j)."""
    import numpy as np
    a_in, b_in = bilinear[0], bilinear[1]

    def f(x):
        if x.is_const():
            return None
        return form.get(x.value)

    if op == "mul":
        x, y = args
        if x.is_const() or y.is_const():
            c, v = (x, y) if x.is_const() else (y, x)
            F = f(v)
            return None if F is None else F * float(c.value)
        ex, ey = elem.get(x.value), elem.get(y.value)
        if ex is None or ey is None:
            return None
        if ex[0] == b_in and ey[0] == a_in:
            ex, ey = ey, ex
        if ex[0] == a_in and ey[0] == b_in and ex[1] < 4 and ey[1] < 4:
            M = np.zeros((4, 4))
            M[ex[1], ey[1]] = 1.0
            return M
        return None
    if op == "mulpow2":
        x, c = args
        F = f(x)
        return None if F is None or not c.is_const() else F * float(c.value)
    if op in ("add", "sub"):
        Fx, Fy = f(args[0]), f(args[1])
        if Fx is None or Fy is None:
            return None
        return Fx + Fy if op == "add" else Fx - Fy
    if op == "neg":
        F = f(args[0])
        return None if F is None else -F
    if op == "assign":
        return f(args[0])
    return None


def step_domain(law: str, P, G, limits: dict, n_meas: int, ref_kind: str) -> dict[tuple[int, int], Interval]:
    """The box of a law step's kernel inputs (fuzzy_rules.STEP_INPUTS: state, meas, ref, U1,
    omega_last, dt) that the generated step accepts: the input checks' limits (``limits`` =
    generate.LIMITS), thrust within [0, 4 b Ω_max²], omega_last within [0, Ω_max], the
    adaptive state within its projection box (laws.state_bounds).  Quaternion components are
    bounded by √(quat_norm2_max) each."""
    from symquad import laws as laws_mod
    from symquad import abi
    qm = math.sqrt(limits["quat_norm2_max"]) * (1 + 1e-12)
    d: dict[tuple[int, int], Interval] = {}
    sym = lambda m: Interval(-m, m)   # noqa: E731
    for i in range(4):
        d[(1, i)] = sym(qm)
    for i in range(4, n_meas):
        d[(1, i)] = sym(limits["rate_max"])
    ranges = {"q": sym(qm), "omega": sym(limits["ref_rate_max"]), "euler_rate": sym(limits["ref_rate_max"]),
              "euler_acc": sym(limits["ref_acc_max"])}
    j = 0
    for f in abi.REF_KINDS[ref_kind]:
        n = abi.REF.field(f).length
        for e in range(n):
            if f == "euler":
                m = limits["yaw_max"] if e == 2 else limits["tilt_max"]
                d[(2, j)] = sym(m)
            else:
                d[(2, j)] = ranges[f]
            j += 1
    d[(3, 0)] = Interval(0.0, float(P.thrust_total) * (1 + 1e-9))
    for i in range(4):
        d[(4, i)] = Interval(0.0, float(P.omega_max) * (1 + 1e-9))
    d[(5, 0)] = Interval(0.0, limits["dt_max"])
    groups = laws_mod.state_bounds(law, P, G) if laws_mod.MODULES[law].N_STATE else []
    for off, n, lo, hi in groups:
        for i in range(off, off + n):
            d[(0, i)] = Interval(float(lo), float(hi))
    return d


def step_bilinear(ref_kind: str, limits: dict) -> tuple | None:
    """The :func:`analyse` ``bilinear`` argument of a law step: the measured quaternion (input 1,
    elements 0..3) and the reference quaternion (input 2, elements 0..3 of the quat kind), each
    of norm at most √(quat_norm2_max) (the input checks)."""
    if ref_kind != "quat":
        return None
    qm = _up(math.sqrt(limits["quat_norm2_max"]))
    return (1, 2, qm, qm)
