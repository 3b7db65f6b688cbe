"""Structure-aware generation of fuzzy rule bases: sparse evaluation and sparse update.

A law declares its rule bases through ``symquad.laws.fuzzy.estimator`` / ``fuzzy.adapt``
(3×3 rules over sets N, Z, P of two inputs, nine centres in the law's state, the
σ-modification law of the centres).  Built with a :class:`Recorder`, the law's CasADi step
no longer contains the basis: each estimate f̂ is a late input of the kernel, each rule
base's inputs (x1, x2) and update factors (keep = 1 + dt·decay, push = dt·gain, the
explicit Euler step of ``common.StateRate``) are extra outputs, and this module emits the
C between them:

* when N, Z, P are a partition of unity (``fuzzy.partition_of_unity``) at most two sets per
  input are non-zero, so at most 4 of the 9 rules fire.  One comparison per input finds the
  active pair of sets (N, Z) or (Z, P) and its two memberships (the same operations as the
  dense ``fuzzy.memberships``), four products give the rule weights, and f̂ sums the four
  active centres, indexed from the pair, in the dense order;
* the update decays all nine centres (η̂ keep) and adds push·weight to the four active
  ones: the inactive rules' push·0 of the dense form is left out.

The values are those of the dense form bit for bit (zero terms dropped from sums and
products by zero not formed; tests/test_fuzzy_rules.py checks ≥ 100k vectors including the
set boundaries).  Parameter projection of the centres is declared by the law with
``fuzzy.adapt(..., bound=b)``: the dense step clamps |η̂ₖ| <= b after the Euler step
(``common.StateRate``), the generated update clamps the nine centres the same way.  The
centres' next values of the law's own step are dropped from the kernel and replaced by this
module's update, so :func:`law_kernel` first checks, at random points, that they are
exactly that update: a law that changes the centres' update in another way (a projection
not declared through ``fuzzy.adapt``) fails generation instead of being silently lost."""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from symquad import laws as laws_mod
from symquad.laws import fuzzy as fuzzy_mod
from symquad.ops import CASADI

from . import c_printer, graph, mathlib


@dataclasses.dataclass
class RuleBase:
    offset: int                       # first centre in the law's state
    x1: object                        # CasADi expressions of the two inputs
    x2: object
    fuzzy: dict                       # breakpoints of N, Z, P
    f_hat: object                     # the symbol standing for the estimate
    S: list                           # placeholder symbols of the nine basis functions
    decay: object = None
    gain: object = None
    bound: float | None = None        # projection |η̂ₖ| <= bound (fuzzy.adapt)


class Recorder:
    """Passed to a law as ``rules=``: records each rule base the law declares."""

    def __init__(self):
        self.bases: list[RuleBase] = []

    def estimate(self, offset, x1, x2, fuzzy):
        if not fuzzy_mod.partition_of_unity(fuzzy):
            raise ValueError("sparse rule evaluation needs N, Z, P to be a partition of unity")
        b = len(self.bases)
        rb = RuleBase(offset, x1, x2, fuzzy, ca.SX.sym(f"fhat{b}"),
                      [ca.SX.sym(f"S{b}_{k}") for k in range(9)])
        self.bases.append(rb)
        return rb.f_hat, rb.S

    def adapt(self, S, decay, gain, bound=None):
        for rb in self.bases:
            if rb.S is S:
                rb.decay, rb.gain, rb.bound = decay, gain, bound
                return
        raise ValueError("fuzzy.adapt: S is not the basis of a recorded rule base")


def declares_rule_bases(law: str) -> bool:
    return laws_mod.registry.get(law).scaled


@dataclasses.dataclass
class LawKernel:
    """The step kernel of a law with its rule bases: IR before and after the rule
    estimates, C blocks, and how the state outputs map to the state vector."""
    kernel: graph.Kernel
    early: list
    late: list
    bases: list[RuleBase]
    kept: list[int]               # state indices written by the IR (the others: rule bases)
    n_state: int
    has_keep: list[bool]
    n_guard: int = 0              # the first n_guard instructions of ``early`` compute the guard
    contracting: list[bool] = dataclasses.field(default_factory=list)
    """per base: its decay keeps every centre inside the projection box (:func:`contracts`),
    so only the four updated centres are clamped"""
    scale: int | None = None      # state index of the centres' common scale (registry Law.scaled)
    lazy: bool = False            # the centres decay through the scale (:func:`decays_lazily`)
    push_factor: int | None = None
    """the IR slot of the pushes' common factor T (push_b = T·fz_push[b], :func:`_fold_push_factor`)"""

    @property
    def centres(self) -> list[int]:
        return [rb.offset + k for rb in self.bases for k in range(9)]

    @property
    def name(self) -> str:
        return self.kernel.name

    @property
    def body(self) -> list:
        """The IR instructions in print order (the rule bases' C sits between the parts)."""
        return self.early + self.late

    def op_counts(self) -> dict[str, int]:
        """Operation counts of the IR plus the rule bases' worst case (4 active rules)."""
        c = dict(self.kernel.op_counts())
        distinct = rule_inputs(self)[0]
        n_inputs = len(distinct)
        # per distinct input (rule_inputs): 1 add 1 mul (membership) + 1 add (1 − µ), its
        # clamps and the interval compare
        c["add"] += 2 * n_inputs
        c["mul"] += n_inputs
        c["other"] += sum(1 + _membership_clamps(dict(key)) for _, key in distinct)
        for i, rb in enumerate(self.bases):
            # 4 weight products; estimate 4 mul 3 add; update 9 decay mul (if any) + 4 mul
            # 4 add; lazily: no decay mul, the estimate times the scale and push over the scale
            c["add"] += 3 + 4
            c["mul"] += 4 + 4 + (2 if self.lazy else 9 if self.has_keep[i] else 0) + 4
        if self.lazy:   # the scale times keep, its reciprocal, the bound and the pushes' factor over it
            c["mul"] += 1 + (1 if self.bases[0].bound is not None else 0) + (self.push_factor is not None)
            c["div"] += 1
        return c

    def estimated_cycles(self, costs: dict[str, int]) -> int:
        """Operation count × a target's cost table (cycles per cost class)."""
        return graph.cycles_of(self.op_counts(), costs)


STEP_INPUTS = laws_mod.STEP_INPUTS
KERNEL_OUTPUTS = ("omega", "x_next", "n_sat")
GUARD = "pitch"


def contracts(rb: RuleBase, dt_max: float | None) -> bool:
    """True when the centres' decay cannot take a centre out of its projection box: the
    decay is a constant d <= 0 with 1 + dt_max·d >= 0, so for every step h in [0, dt_max]
    (update_step: dt or 0, and the step rejects dt > dt_max before the kernel runs) keep =
    fl(1 + fl(h·d)) lies in [0, 1] and |fl(η·keep)| <= |η| (rounding is monotone): a centre of a
    valid state (state_ok: |η| <= bound) that no rule of the step pushes stays within the box,
    and only the four active ones need the clamp, bit for bit the dense form's value."""
    d = _constant_decay(rb)
    if dt_max is None or rb.bound is None or d is None:
        return False
    return d <= 0.0 and 1.0 + dt_max * d >= 0.0


def _constant_decay(rb: RuleBase) -> float | None:
    """The base's decay when it is a number (not a symbol, not a bool), else None."""
    d = rb.decay
    return None if isinstance(d, bool) or not isinstance(d, (int, float)) else float(d)


LAZY_KEEP_MIN = 0.5
"""The smallest keep of one step the lazy decay admits: the scale then stays >= 1/4 before it is
renormalised by one doubling (back into [1/2, 1])."""


def decays_lazily(bases: list[RuleBase], scale: int | None, dt_max: float | None) -> bool:
    """True when the rule bases' centres can decay through one common scale s (η̂ = s·x in the
    state, x the stored centres): every base decays with the same constant d < 0, has the same
    bound, and keep = 1 + h·d >= LAZY_KEEP_MIN for every step h in [0, dt_max].  The step then
    multiplies s by keep once instead of all 27 centres, and adds push·w/s' to the four active
    ones (clamped to the bound over s'); s is doubled back, with every centre halved
    exactly, when it falls below 1/2 (never below 1/4 first)."""
    if scale is None or dt_max is None or not bases:
        return False
    d = _constant_decay(bases[0])
    if d is None or any(_constant_decay(rb) != d or rb.bound != bases[0].bound for rb in bases):
        return False
    return d < 0.0 and 1.0 + dt_max * d >= LAZY_KEEP_MIN


def bound_prime(bound: float) -> float:
    """The clamp bound of the stored centres times their scale: three float32 steps below the
    bound, so fl(s · fl(B'·fl(1/s))) <= bound for every s (two roundings of at most 2^-24 each
    cannot climb the three steps): a stored centre within B'/s decodes within the bound."""
    b = np.float32(bound)
    for _ in range(3):
        b = np.nextafter(b, np.float32(0))
    return float(b)


def pitch_guard(meas, cos2_min: float):
    """1 where the measured attitude is within the Euler laws' singular band: cos²θ below
    ``cos2_min`` (``common.cos2_pitch``, the expression the laws' Euler rates use, so the
    kernel's CSE shares it)."""
    return laws_mod.common.cos2_pitch(meas) < cos2_min


def law_kernel(law: str, P, G, sparse: bool | None = None,
               share_reciprocals: bool = True, pitch_cos2_min: float | None = None,
               dt_max: float | None = None, lazy: bool | None = None,
               reassociate: bool = True) -> LawKernel:
    """The kernel of ``law``'s step: outputs Ω, the next state and the number of clipped
    rotors (an integer); the torque τ of the step, read by nobody in the firmware, is not
    computed.  Rule bases are evaluated sparsely when the law declares them and the sets
    are a partition of unity (``sparse=None``: whenever possible); ``share_reciprocals``
    as graph.to_ir (False: the reference the tests compare with).  ``pitch_cos2_min``: the
    kernel also outputs GUARD = :func:`pitch_guard`, computed first, and returns before it
    writes any output when it is 1 (the step then rejects the input and the state is
    untouched).  ``dt_max``: the largest dt the step accepts; with it, a rule base whose decay
    :func:`contracts` clamps only its four updated centres, and the centres decay lazily
    through the state's scale (:func:`decays_lazily`; ``lazy=False``: every centre decays each
    step, the form bit for bit equal to the dense one; None: lazily whenever possible).
    ``reassociate``: stage 2's rewrites that round in another order (graph.collapse_linear,
    graph.share_factors; False: the sparse and the dense forms are then the same operations,
    which tests/test_fuzzy_rules.py compares bit for bit)."""
    Pd, Gd, state, meas, ref = laws_mod._symbols(law, P, G)
    U1, omega_last, dt = ca.SX.sym("U1"), ca.SX.sym("omega_last", 4), ca.SX.sym("dt")
    n = laws_mod.MODULES[law].N_STATE
    if sparse is None:
        sparse = declares_rule_bases(law) and fuzzy_mod.partition_of_unity(Gd["fuzzy"])
    rec = Recorder() if sparse else None
    opts = {"rules": rec} if rec is not None else {}
    omega, state_next, _tau, n_sat = laws_mod.step_expressions(
        law, Pd, Gd, state, meas, ref, U1, omega_last, dt, **opts)
    bases = rec.bases if rec else []
    h = laws_mod.update_step(law, Gd, dt, n_sat, CASADI)     # the step the centres advance by
    centres = {rb.offset + k for rb in bases for k in range(9)}
    kept = [i for i in range(n) if i not in centres]
    ins = [state, meas, ref, U1, omega_last, dt]
    names_in = list(STEP_INPUTS)
    outs = [omega, ca.vertcat(*[state_next[i] for i in kept]) if kept else ca.SX(0, 1), n_sat]
    names_out = list(KERNEL_OUTPUTS)
    has_keep = []
    if bases:
        for rb in bases:
            if rb.decay is None:
                raise ValueError(f"{law}: rule base at state {rb.offset} has no update (fuzzy.adapt)")
        ins.append(ca.vertcat(*[rb.f_hat for rb in bases]))
        names_in.append("fz_fhat")
        fx, fk, fp = [], [], []
        for rb in bases:
            keep, push = laws_mod.common.StateRate.euler_factors(rb.decay, rb.gain, h)
            fx += [rb.x1, rb.x2]
            has_keep.append(keep is not None)
            fk.append(keep if keep is not None else ca.SX(1.0))
            fp.append(push)
        outs += [ca.vertcat(*fx), ca.vertcat(*fk), ca.vertcat(*fp)]
        names_out += ["fz_x", "fz_keep", "fz_push"]
    if pitch_cos2_min is not None:
        outs.append(pitch_guard(meas, pitch_cos2_min))
        names_out.append(GUARD)
    if bases:
        if h is not dt:
            # the step the centres advance by is 0 while a rotor clips (freeze_on_saturation),
            # which most random points do: check the same law with the step dt instead, or a
            # wrong update would pass where push = 0
            Gc = dict(Gd, freeze_on_saturation=False)
            rc = Recorder()
            _, sn, _, _ = laws_mod.step_expressions(law, Pd, Gc, state, meas, ref, U1, omega_last, dt,
                                                    rules=rc)
            _check_update_form(law, rc.bases, state, dt, sn, ins[:6])
        _check_update_form(law, bases, state, h, state_next, ins[:6])
    fn = ca.Function(f"symquad_{law}_kernel", ins, outs, names_in, names_out)
    k = graph.standard_passes(graph.ssa(graph.optimise(fn, f"symquad_{law}_kernel",
                                                       share_reciprocals=share_reciprocals)), reassociate)
    graph.finite_constants(k)
    spec = laws_mod.registry.get(law)
    scale = n if spec.scaled and bases else None
    can = decays_lazily(bases, scale, dt_max)
    if lazy and not can:
        raise ValueError(f"{law}: the rule centres cannot decay lazily (decays_lazily)")
    lazy = can if lazy is None else lazy
    push_factor = _fold_push_factor(k) if lazy else None
    if bases:
        early, late = graph.schedule(k, {len(STEP_INPUTS)})
        for ins_ in late:
            if ins_.op == "output" and k.outputs[ins_.out[0]][0] == "fz_x":
                raise ValueError(f"{law}: a rule base input depends on a rule estimate")
    else:
        early, late = k.body, []
    n_guard = 0
    if pitch_cos2_min is not None:
        gi = names_out.index(GUARD)
        closure = graph.closure(early, lambda i: i.op == "output" and i.out[0] == gi)
        if not any(i.op == "output" and i.out[0] == gi for i in closure):
            raise ValueError(f"{law}: the pitch guard depends on a rule estimate")
        ids = {id(i) for i in closure}
        early = closure + [i for i in early if id(i) not in ids]
        n_guard = len(closure)
    return LawKernel(k, early, late, bases, kept, n, has_keep, n_guard,
                     [contracts(rb, dt_max) for rb in bases], scale, lazy, push_factor)


def _fold_push_factor(k: graph.Kernel) -> int | None:
    """With the lazy decay every push is divided by the scale (times its reciprocal): when the
    pushes are products T·z_b with one common factor T (graph.share_factors makes dt·γ one),
    each push output becomes z_b and the update multiplies T by the reciprocal once (two
    multiplications fewer for three bases).  Returns T's slot, else None (the kernel
    unchanged).  Runs last on the IR: T is read by the C of the update, which the IR's dead-
    code removal does not see."""
    po = [name for name, _ in k.outputs].index("fz_push")
    defs, uses, _ = graph.readers(k.body)
    outs = [ins for ins in k.body if ins.op == "output" and ins.out[0] == po]
    prods = []
    for o in outs:
        a = o.args[0]
        d = defs.get(a.value) if a.kind == "w" else None
        if d is None or d.op != "mul" or uses[a.value] != 1:
            return None
        prods.append(d)
    common = set(prods[0].args)
    for d in prods[1:]:
        common &= set(d.args)
    common = {a for a in common if a.kind == "w"}
    if len(prods) < 2 or len(common) != 1:
        return None
    (t,) = common
    drop = {id(d) for d in prods}
    body = []
    for ins in k.body:
        if id(ins) in drop:
            continue
        if ins.op == "output" and ins.out[0] == po:
            d = defs[ins.args[0].value]
            z = d.args[1] if d.args[0] == t else d.args[0]
            ins = graph.Instr("output", ins.out, (z,))
        body.append(ins)
    k.body[:] = body
    return t.value


def _check_update_form(law, bases, state, dt, state_next, step_ins, n_points: int = 5):
    """The law's centres' next values must be keep·η̂ₖ + push·Sₖ (clamped to ±bound): the
    form the sparse update computes.  Checked at random points of every input."""
    import numpy as np
    rng = np.random.default_rng(0)
    syms = step_ins + [rb.f_hat for rb in bases] + [s for rb in bases for s in rb.S]
    got, want = [], []
    for rb in bases:
        keep, push = laws_mod.common.StateRate.euler_factors(rb.decay, rb.gain, dt)
        for k in range(9):
            i = rb.offset + k
            m = (state[i] if keep is None else state[i] * keep) + push * rb.S[k]
            if rb.bound is not None:
                m = ca.fmin(ca.fmax(m, -rb.bound), rb.bound)
            got.append(state_next[i])
            want.append(m)
    f = ca.Function("check", [ca.vertcat(*[ca.vec(s) for s in syms])],
                    [ca.vertcat(*got) - ca.vertcat(*want)])
    n = f.sparsity_in(0).nnz()
    for _ in range(n_points):
        x = rng.uniform(-2.0, 2.0, n)
        d = np.abs(np.array(f(x)).ravel()).max()
        if not d <= 1e-12:
            raise ValueError(f"{law}: the rule centres' update is not keep·η + push·S "
                             "(declare a projection through fuzzy.adapt(bound=...))")


# --- C of the rule bases ----------------------------------------------------------------

def _lit(x: float) -> str:
    return c_printer.operand(graph.Operand("c", x))


def _membership_clamps(fz: dict) -> int:
    """min/max operations of a membership's costlier branch (:func:`_membership_c`)."""
    za, zb, zc, zd = fz["Z"]
    return 1 if zc <= zb else 2


def _membership_c(x: str, j: int, fz: dict) -> list[str]:
    """Active pair and memberships of input ``x`` (fuzzy.memberships' formulas and operation
    order: µN = clamp((Zb − x)/(Zb − Za)), µP = clamp((x − Zc)/(Zd − Zc)), µZ = 1 − µN − µP
    with the other one 0) into i{j}, lo{j}, hi{j}.  The clamp's lower end is left out where
    the branch makes the difference non-negative: x <= Zb gives Zb − x >= 0, and x > Zb >= Zc
    (a triangular Z) gives x − Zc > 0 — the same value, as the difference of two floats
    never rounds below zero and a NaN passes either way."""
    za, zb, zc, zd = fz["Z"]
    kn = 1.0 / (zb - za)
    kp = 1.0 / (zd - zc)
    rn = f"-{x}" if zb == 0.0 else f"{_lit(zb)} - {x}"
    rp = x if zc == 0.0 else f"{x} - {_lit(zc)}"
    lo, hi, i = f"lo{j}", f"hi{j}", f"i{j}"

    def clamp(v: str, k: float, nonneg: bool) -> str:
        prod = f"{v} * {c_printer.float_literal(k)}"
        return f"symquad_min_c({prod if nonneg else f'symquad_max_c({prod}, 0.0f)'}, 1.0f)"
    return [f"if ({c_printer._cmp_const(x, '>', zb)}) {{   /* (Z, P) */",
            f"  {i} = 1;",
            f"  {hi} = {rp};",
            f"  {hi} = {clamp(hi, kp, zc <= zb)};",
            f"  {lo} = 1.0f - {hi};",
            "} else {              /* (N, Z) */",
            f"  {i} = 0;",
            f"  {lo} = {rn};",
            f"  {lo} = {clamp(lo, kn, True)};",
            f"  {hi} = 1.0f - {lo};",
            "}"]


RULE_OFFSETS = (0, 1, 3, 4)
"""The active rules' offsets from the first one (3·i0 + i1): r + (r >> 1) for r = 0..3."""
assert all(r + (r >> 1) == d for r, d in enumerate(RULE_OFFSETS))


def _sets_key(fz: dict) -> tuple:
    return tuple(sorted((k, tuple(v)) for k, v in fz.items()))


def rule_inputs(lk: LawKernel) -> tuple[list[tuple[int, tuple]], list[tuple[int, int]]]:
    """The rule bases' distinct inputs and, per base, which two of them it reads.  Two inputs
    are one when they are the same expression (CasADi node) over the same fuzzy sets: their
    memberships are then the same values, computed once (the laws' three bases read three
    inputs, each twice).  Distinct inputs as (slot in fz_x of its first use, sets key)."""
    distinct: list[tuple[int, tuple]] = []
    exprs: list = []
    per_base: list[tuple[int, int]] = []
    for b, rb in enumerate(lk.bases):
        key = _sets_key(rb.fuzzy)
        pair = []
        for j, x in ((2 * b, rb.x1), (2 * b + 1, rb.x2)):
            for u, ((_, k), e) in enumerate(zip(distinct, exprs)):
                if k == key and ca.is_equal(e, x, 0):
                    break
            else:
                u = len(distinct)
                distinct.append((j, key))
                exprs.append(x)
            pair.append(u)
        per_base.append((pair[0], pair[1]))
    return distinct, per_base


def _member_functions(lk: LawKernel) -> dict[tuple, str]:
    """One membership function per distinct set of fuzzy sets among the law's rule bases, by key."""
    names: dict[tuple, str] = {}
    for rb in lk.bases:
        names.setdefault(_sets_key(rb.fuzzy), f"{lk.name}_member{len(names)}")
    return names


def member_functions_c(lk: LawKernel) -> str:
    """The memberships of one input over N, Z, P: the active pair (the return value, 0 for
    (N, Z), 1 for (Z, P)) and its two memberships mu[0], mu[1]."""
    out = []
    for key, name in _member_functions(lk).items():
        fz = {k: list(v) for k, v in key}
        out += ["/* one input x0 over N, Z, P (a partition of unity): mu[0], mu[1] = the memberships of "
                "the active pair, returned (0: (N, Z), 1: (Z, P)) */",
                *c_printer.opt_head(),
                f"static uint8_t {name}(float x0, float mu[2])",
                "{",
                "  float lo0, hi0;",
                "  uint8_t i0;"]
        out += ["  " + ln for ln in _membership_c("x0", 0, fz)]
        out += ["  mu[0] = lo0;",
                "  mu[1] = hi0;",
                "  return i0;",
                "}", ""]
    return "\n".join(out)


def rule_function_c(lk: LawKernel) -> str:
    """One rule base's weights and estimate from its inputs' memberships: the four active
    rules' weights (products of the memberships) and f̂ (the four active centres summed in the
    dense order)."""
    return "\n".join(
        ["/* one rule base: centres c[0..8], a = the first active rule (3 i0 + i1), m0, m1 = its inputs' "
         "memberships; w = the 4 active rules' weights; returns the estimate */",
         *c_printer.opt_head(),
         "#if defined(__GNUC__)",
         "__attribute__((always_inline))   /* once per base: the call's argument traffic cost more than its code */",
         "#endif",
         f"static inline float {lk.name}_rules(const float *c, uint8_t a, const float *m0, const float *m1, float w[4])",
         "{",
         "  float f;",
         "  w[0] = m0[0] * m1[0];",
         "  w[1] = m0[0] * m1[1];",
         "  w[2] = m0[1] * m1[0];",
         "  w[3] = m0[1] * m1[1];",
         "  c += a;",
         f"  f = symquad_ftz(c[{RULE_OFFSETS[0]}]) * w[0];",
         *[f"  f = f + symquad_ftz(c[{d}]) * w[{r}];" for r, d in enumerate(RULE_OFFSETS) if r],
         "  return f;",
         "}", ""])


def rules_functions_c(lk: LawKernel, halve_opt=None) -> str:
    """The C functions the rule bases share: the memberships of one input (per set of fuzzy
    sets) and the weights and estimate of one base (``halve_opt``: :func:`halve_function_c`'s)."""
    return member_functions_c(lk) + rule_function_c(lk) + (halve_function_c(lk, halve_opt) if lk.lazy else "")


HALVE_COUNTED = c_printer.KERNEL_OPT + ("no-ivopts",)
"""Options of the halving loop that keep its counter (no pointer end from the centres'
address): the fixed-point backend's, whose kernel passes that address from its stack frame,
where codegen/wcet.py does not follow it (noclone: n stays the call's constant)."""


def halve_function_c(lk: LawKernel, opt=None) -> str:
    """The renormalisation's loop (every stored centre halved exactly) as a function of its
    own: inlined into the kernel its pointer and counter live in the kernel's stack frame,
    here in registers (the bench's renormalising vectors measure it).  ``opt``: the function's
    options (default c_printer.KERNEL_OPT; :data:`HALVE_COUNTED`)."""
    counted = opt == HALVE_COUNTED
    return "\n".join(
        ["/* x[0..n-1] halved in place (symquad_halve: exact for normal halves) */",
         *c_printer.opt_head(opt),
         "#if defined(__GNUC__)",
         "__attribute__((noinline))   /* called once: inlined, it would share the kernel's registers */"
         if not counted else "__attribute__((noinline, noclone))   /* n the call's constant: a counted loop */",
         "#endif",
         f"static void {lk.name}_halve(float *x, uint8_t n)",
         "{",
         "  for (; n != 0; --n, ++x) symquad_halve(x);",
         "}", ""])


def estimate_block(lk: LawKernel) -> str:
    """C computing fz_fhat[b] and the active rules (fz_a[b], fz_w[b][0..3]) of every base:
    first the memberships of each distinct input (:func:`rule_inputs`), then per base its
    first active rule and the weights and estimate."""
    names = _member_functions(lk)
    distinct, per_base = rule_inputs(lk)
    out = [f"/* the rule bases' {len(distinct)} distinct inputs (of {2 * len(lk.bases)}): "
           "each one's memberships computed once */"]
    out += [f"fz_i[{u}] = {names[key]}(fz_x[{j}], fz_mu[{u}]);" for u, (j, key) in enumerate(distinct)]
    # lazy decay: the stored centres times their scale (η̂ = s·x)
    scale = f"state[{lk.scale}] * " if lk.lazy else ""
    for b, rb in enumerate(lk.bases):
        off = rb.offset
        u0, u1 = per_base[b]
        out += [f"/* rule base {b + 1}: centres state[{off}..{off + 8}], inputs fz_x[{distinct[u0][0]}], "
                f"fz_x[{distinct[u1][0]}]; at most 4 of 9 rules fire */",
                f"fz_a[{b}] = (uint8_t)(3 * fz_i[{u0}] + fz_i[{u1}]);",
                f"fz_fhat[{b}] = {scale}{lk.name}_rules(state + {off}, fz_a[{b}], fz_mu[{u0}], "
                f"fz_mu[{u1}], fz_w[{b}]);"]
    return "\n".join(out) + "\n"


def update_block(lk: LawKernel) -> str:
    """C of the centres' explicit Euler step (common.StateRate.euler_step) of every base: the
    nine centres times keep (if the law decays them), + push·w for the four active rules, then
    the projection hook |η̂| <= bound if any (NaN kept: the finite checks see it); a contracting
    decay (:func:`contracts`) leaves the five centres no rule pushes inside the box, so only the
    four are clamped."""
    if lk.lazy:
        return _lazy_update_block(lk)
    # the centres' scale (registry Law.scaled) stays 1: carried over when x_next is not the state
    out = [f"x_next[{lk.scale}] = state[{lk.scale}];"] if lk.scale is not None else []
    for b, rb in enumerate(lk.bases):
        off = rb.offset
        four = rb.bound is not None and bool(lk.contracting) and lk.contracting[b]
        out.append(f"/* rule base {b + 1}: centres' update (common.StateRate.euler_step) */")
        keep = f" * fz_keep[{b}]" if lk.has_keep[b] else ""
        out.append(f"for (fz_k = {off}; fz_k < {off + 9}; ++fz_k) x_next[fz_k] = state[fz_k]{keep};")
        upd = f"x_next[fz_k] + fz_push[{b}] * fz_w[{b}][fz_r]"
        if rb.bound is not None:
            clamp = (f"symquad_clamp_abs(%s, {c_printer.f32_bits(rb.bound)}L, "
                     f"{c_printer.float_literal(rb.bound)})")
        out += ["for (fz_r = 0; fz_r < 4; ++fz_r) {   /* the active rules a, a + 1, a + 3, a + 4 */",
                f"  fz_k = (uint8_t)({off} + fz_a[{b}] + fz_r + (fz_r >> 1));",
                f"  x_next[fz_k] = {clamp % upd if four else upd};",
                "}"]
        if rb.bound is not None and not four:
            out.append(f"for (fz_k = {off}; fz_k < {off + 9}; ++fz_k) x_next[fz_k] = {clamp % 'x_next[fz_k]'};")
    return "\n".join(out) + "\n"


def ranges(idx: list[int]) -> list[tuple[int, int]]:
    """The indices as half-open runs [a, b) of consecutive ones, in order."""
    out: list[list[int]] = []
    for i in sorted(idx):
        if out and out[-1][1] == i:
            out[-1][1] += 1
        else:
            out.append([i, i + 1])
    return [(a, b) for a, b in out]


def _lazy_update_block(lk: LawKernel) -> str:
    """The centres' update with the decay carried by the scale s (η̂ = s·x): s' = s·keep (one
    multiplication for all 27), renormalised by an exact doubling (every stored centre halved)
    when below 1/2; the four active centres of each base x += (push/s')·w, clamped to B'/s'
    (:func:`bound_prime`), so s'·x' = keep·η̂ + push·w (common.StateRate.euler_step) up to
    rounding and |s'·x'| <= bound; the pushes' common factor (:func:`_fold_push_factor`) over s'
    once.  The halving is a function of its own (:func:`halve_function_c`), the updates are
    unrolled on a pointer to the first active centre, and a non-finite updated centre makes the
    scale NaN: the step's finite check reads the scale, not the centres (generate.scale_meta)."""
    S = lk.scale
    rb0 = lk.bases[0]
    runs = ranges(lk.centres)
    out = ["/* the centres decay lazily: eta = scale * x, the scale carries keep (one multiplication) */",
           f"fz_s = state[{S}] * fz_keep[0];",
           "if (x_next != state) {"]
    out += [f"  for (fz_k = {a}; fz_k < {b}; ++fz_k) x_next[fz_k] = state[fz_k];" for a, b in runs]
    out += ["}",
            "if (symquad_bits(fz_s) < symquad_bits(0.5f)) {   /* renormalise: scale times 2, centres halved (exact) */",
            "  fz_s = symquad_mul_2k(fz_s, 2.0f, 1);"]
    out += [f"  {lk.name}_halve(x_next + {a}, {b - a});" for a, b in runs]
    out += ["}",
            "fz_rs = 1.0f / fz_s;",
            f"x_next[{S}] = fz_s;"]
    if lk.push_factor is not None:
        out += [f"fz_t = w{lk.push_factor} * fz_rs;   /* the pushes' common factor over the scale */"]
    if rb0.bound is not None:
        out += [f"fz_m = {c_printer.float_literal(bound_prime(rb0.bound))} * fz_rs;   "
                f"/* |x| <= fz_m keeps |scale x| <= {c_printer.float_literal(rb0.bound)} */",
                "fz_mb = symquad_bits(fz_m);"]
    for b, rb in enumerate(lk.bases):
        out += [f"/* rule base {b + 1}: the four active centres a, a + 1, a + 3, a + 4 "
                "(common.StateRate.euler_step), unrolled on a pointer to the first */",
                f"fz_p = fz_push[{b}] * {'fz_t' if lk.push_factor is not None else 'fz_rs'};",
                f"fz_c = x_next + {rb.offset} + fz_a[{b}];"]
        for r, d in enumerate(RULE_OFFSETS):
            upd = f"symquad_ftz(fz_c[{d}]) + fz_p * fz_w[{b}][{r}]"   # a subnormal centre read as 0
            if rb.bound is not None:
                upd = f"symquad_clamp_abs({upd}, fz_mb, fz_m)"
            out += [f"fz_c[{d}] = {upd};",
                    f"fz_nf |= symquad_nonfinite(fz_c + {d});"]
    out += ["/* a non-finite centre makes the scale NaN: the step's finite check reads the scale, not the",
            " * centres (the others are the state's, finite, or their exact halves) */",
            f"if (fz_nf) x_next[{S}] = symquad_float(0x7FC00000UL);"]
    return "\n".join(out) + "\n"


def kernel_c(lk: LawKernel, with_library: bool = True) -> str:
    """The kernel function (plus the math library functions it calls)."""
    k = lk.kernel
    used = {ins.op for ins in lk.early + lk.late}
    lib = mathlib.source_for(used) if with_library else ""
    out_map = {"x_next": lk.kept}
    out_types = {"n_sat": "uint8_t"}
    head = []
    if lk.n_guard:
        out_types[GUARD] = "uint8_t"
        head = [lk.early[:lk.n_guard],
                f"if ({GUARD}[0] != 0) return;   /* rejected: nothing written */\n"]
    early = lk.early[lk.n_guard:]
    if not lk.bases:
        return lib + c_printer.kernel_function(k, out_map=out_map, out_types=out_types,
                                               sections=head + [early], flush_inputs=True)
    local, declare = block_declarations(lk)
    distinct = rule_inputs(lk)[0]
    # an input read by a second base is the first's value: its fz_x slot is not written
    xo = [name for name, _ in k.outputs].index("fz_x")
    read = {j for j, _ in distinct}
    early, late = ([i for i in sec if not (i.op == "output" and i.out[0] == xo and i.out[1] not in read)]
                   for sec in (early, lk.late))
    return lib + rules_functions_c(lk) + c_printer.kernel_function(
        k, sections=head + [early, estimate_block(lk), late, update_block(lk)],
        local_arrays=local, out_map=out_map, out_types=out_types, declare=declare,
        flush_inputs=True)


def block_declarations(lk: LawKernel) -> tuple[dict[str, int], list[str]]:
    """The kernel's local float arrays between its IR and the rule bases' C (name -> length)
    and the declarations :func:`estimate_block` and :func:`update_block` need (the float and
    the fixed-point backends' kernels both)."""
    nb = len(lk.bases)
    local = {"fz_fhat": nb, "fz_x": 2 * nb, "fz_keep": nb, "fz_push": nb}
    nu = len(rule_inputs(lk)[0])
    declare = [f"float fz_w[{nb}][4];",
               f"float fz_mu[{nu}][2];",
               f"uint8_t fz_a[{nb}], fz_i[{nu}], fz_k" + ("" if lk.lazy else ", fz_r") + ";"]
    if lk.lazy:
        declare += ["float fz_s, fz_rs, fz_p" + (", fz_m" if lk.bases[0].bound is not None else "")
                    + (", fz_t;" if lk.push_factor is not None else ";"),
                    "float *fz_c;",
                    "uint8_t fz_nf = 0;"]
        if lk.bases[0].bound is not None:
            declare.append("int32_t fz_mb;")
    return local, declare
