"""The sparse rule bases' bookkeeping (issue 15: the mutants
codegen/fuzzy_rules.py::LawKernel.op_counts::num0 and ::_check_update_form::arith1 survived):

* op_counts adds, per rule base, exactly the additions and multiplications of the emitted
  rule-base C in its worst case (4 active rules; one branch of each membership; the keep loop
  nine times), with and without decay;
* the generation-time check of the centres' update accepts keep·η̂ + push·S (clamped when
  projected) and refuses any other form.  On small hand-made rule bases: no law is built."""
import re

import casadi as ca
import pytest

from symquad.codegen import fuzzy_rules, graph

# a partition of unity with Z.b, Z.c != 0: every subtraction of the membership is printed
FUZZY = {"N": (-1000.0, -999.0, -2.0, -0.5), "Z": (-2.0, -0.5, 0.5, 2.0), "P": (0.5, 2.0, 999.0, 1000.0)}


def _base(offset, bound=None, decay=-0.5):
    return fuzzy_rules.RuleBase(offset, ca.SX.sym("a"), ca.SX.sym("b"), FUZZY, ca.SX.sym(f"fhat{offset}"),
                                [ca.SX.sym(f"S{offset}_{k}") for k in range(9)], decay=decay, gain=3.0,
                                bound=bound)


def _worst_case_ops(c_text):
    """(add, mul) of the rule-base C executed with 4 active rules: the first branch of each
    membership `if`, `for (fz_k ...)` bodies nine times, the `for (fz_r ...)` block four times,
    integer index and pointer arithmetic excluded."""
    add = mul = 0
    skip = active = False
    for line in c_text.splitlines():
        s = line.strip()
        if s.startswith("} else {"):
            skip = True            # the (N, Z) branch: the same operations as (Z, P)
            continue
        if s == "}":
            skip = active = False
            continue
        if s.startswith("for (fz_r"):
            active = True          # the loop over the four active rules
            continue
        if skip or s.startswith("/*") or "(uint8_t)" in s or s.startswith("fz_c = x_next") or "_halve(" in s \
                or s.startswith("fz_nf |="):
            continue               # comments and pointer / index arithmetic
        reps = 4 if active else 1
        if s.startswith("for (fz_k"):
            reps, s = 9, s.split(")", 1)[1]
        s = re.sub(r"state \+ \d+", "@", s)        # the centres' pointer passed to the rule function
        while "[" in s:                            # index expressions, innermost first
            s = re.sub(r"\[[^\[\]]*\]", "@", s)
        add += reps * len(re.findall(r" [+-] ", s))
        mul += reps * s.count(" * ")
    return add, mul


@pytest.mark.parametrize("keep", [True, False])
def test_op_counts_are_the_emitted_rule_base_operations(keep):
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    k = graph.to_ir(ca.Function("k", [x, y], [x * y + x]))
    assert (k.op_counts()["add"], k.op_counts()["mul"]) == (1, 1)
    bases = [_base(0, bound=50.0), _base(9)]
    lk = fuzzy_rules.LawKernel(k, k.body, [], bases, [], 18, [keep, keep])
    # the membership function (one per set of fuzzy sets, here one) runs once per distinct
    # input (four here), the weights-and-estimate function once per base
    assert len(fuzzy_rules.rule_inputs(lk)[0]) == 4
    c = (fuzzy_rules.member_functions_c(lk) * 4 + fuzzy_rules.rule_function_c(lk) * len(bases)
         + fuzzy_rules.estimate_block(lk) + fuzzy_rules.update_block(lk))
    assert fuzzy_rules.member_functions_c(lk).count("static uint8_t ") == 1
    add, mul = _worst_case_ops(c)
    assert (add, mul) == ((2 * 2 + 3 + 4) * 2, (2 + 4 + 4 + (9 if keep else 0) + 4) * 2)   # as printed
    got = lk.op_counts()
    assert (got["add"] - 1, got["mul"] - 1) == (add, mul)
    assert got["div"] == 0 and got["trig"] == 0


def _update_check(bound, decay, sign):
    state, dt, other = ca.SX.sym("x", 9), ca.SX.sym("dt"), ca.SX.sym("u")
    rb = _base(0, bound=bound, decay=decay)
    keep = None if decay == 0 else 1 + dt * decay
    push = dt * rb.gain
    nxt = []
    for k in range(9):
        m = (state[k] if keep is None else state[k] * keep) + sign * push * rb.S[k]
        if bound is not None:
            m = ca.fmin(ca.fmax(m, -bound), bound)
        nxt.append(m)
    fuzzy_rules._check_update_form("t", [rb], state, dt, ca.vertcat(*nxt), [state, dt, other])


@pytest.mark.parametrize("bound, decay", [(None, -0.5), (0.8, -0.5), (None, 0)])
def test_update_form_check_accepts_exactly_the_euler_step(bound, decay):
    _update_check(bound, decay, +1)                        # keep·η̂ + push·S: accepted
    with pytest.raises(ValueError, match=r"t: the rule centres' update is not keep·η \+ push·S"):
        _update_check(bound, decay, -1)                    # − push·S: refused


def test_op_counts_are_the_emitted_lazy_update():
    """With the lazy decay (one scale for all centres, the law's state index 18 here): per base
    the estimate times the scale and push over the scale, no decay; once, the scale times
    keep, its reciprocal (the division) and the bound over it."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    k = graph.to_ir(ca.Function("k", [x, y], [x * y + x]))
    bases = [_base(0, bound=50.0), _base(9, bound=50.0)]
    for factor in (None, 0):      # the pushes as they are / with a common factor (w0 of the IR)
        lk = fuzzy_rules.LawKernel(k, k.body, [], bases, [], 18, [True, True], 0, [True, True], 18, True,
                                   factor)
        c = (fuzzy_rules.member_functions_c(lk) * 4 + fuzzy_rules.rule_function_c(lk) * len(bases)
             + fuzzy_rules.estimate_block(lk) + fuzzy_rules.update_block(lk))
        add, mul = _worst_case_ops(c)
        assert (add, mul) == ((2 * 2 + 3 + 4) * 2, (2 + 4 + 4 + 2 + 4) * 2 + 2 + (factor is not None))
        assert c.count(" / ") == 1
        got = lk.op_counts()
        assert (got["add"] - 1, got["mul"] - 1, got["div"]) == (add, mul, 1)


def test_shared_inputs_have_their_memberships_computed_once():
    """Three bases over three inputs, each read by two of them (the laws' pattern): three
    membership calls, not six; the op counts drop by the three memberships (1 mul 2 add each)."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    k = graph.to_ir(ca.Function("k", [x, y], [x * y + x]))
    u = [ca.SX.sym(f"u{i}") for i in range(3)]
    pairs = [(u[0], u[1]), (u[2], u[1]), (u[2], u[0])]

    def bases(share):
        out = []
        for b, (p, q) in enumerate(pairs):
            rb = _base(9 * b, bound=50.0)
            rb.x1, rb.x2 = (p, q) if share else (ca.SX.sym("p"), ca.SX.sym("q"))
            out.append(rb)
        return out
    shared = fuzzy_rules.LawKernel(k, k.body, [], bases(True), [], 27, [True] * 3)
    alone = fuzzy_rules.LawKernel(k, k.body, [], bases(False), [], 27, [True] * 3)
    distinct, per_base = fuzzy_rules.rule_inputs(shared)
    assert [j for j, _ in distinct] == [0, 1, 2] and per_base == [(0, 1), (2, 1), (2, 0)]
    later = bases(True)
    later[1].x1, later[1].x2 = u[0], u[2]                  # a new input as a later base's second
    d2, pb2 = fuzzy_rules.rule_inputs(fuzzy_rules.LawKernel(k, k.body, [], later, [], 27, [True] * 3))
    assert [j for j, _ in d2] == [0, 1, 3] and pb2 == [(0, 1), (0, 2), (2, 0)]
    assert len(fuzzy_rules.rule_inputs(alone)[0]) == 6
    est = fuzzy_rules.estimate_block(shared)
    assert est.count("_member0(") == 3 and "fz_mu[2], fz_mu[0], fz_w[2]" in est
    # the emitted lines, comments included (they name what the code reads)
    assert est.startswith("/* the rule bases' 3 distinct inputs (of 6): each one's memberships computed once */\n")
    assert ("/* rule base 2: centres state[9..17], inputs fz_x[2], fz_x[1]; at most 4 of 9 rules fire */\n"
            "fz_a[1] = (uint8_t)(3 * fz_i[2] + fz_i[1]);\n") in est
    a, b = shared.op_counts(), alone.op_counts()
    assert (b["mul"] - a["mul"], b["add"] - a["add"]) == (3, 6)
    # inputs over different sets are not shared
    other = bases(True)
    other[1].fuzzy = {**FUZZY, "Z": (-3.0, -0.5, 0.5, 3.0)}
    other[1].fuzzy = dict(other[1].fuzzy, N=(-1000.0, -999.0, -3.0, -0.5), P=(0.5, 3.0, 999.0, 1000.0))
    lk = fuzzy_rules.LawKernel(k, k.body, [], other, [], 27, [True] * 3)
    assert len(fuzzy_rules.rule_inputs(lk)[0]) == 5


def test_the_membership_drops_only_the_clamps_its_branch_makes_redundant():
    """x <= Zb: Zb − x >= 0, no lower clamp; x > Zb: the lower clamp stays unless Z is
    triangular (Zb = Zc)."""
    trap = fuzzy_rules._membership_c("x", 0, FUZZY)
    assert sum("symquad_max_c" in ln for ln in trap) == 1           # the (Z, P) branch only
    assert "symquad_max_c" in trap[3] and "symquad_max_c" not in trap[8]
    tri = fuzzy_rules._membership_c("x", 0, {"Z": (-1.5, 0.0, 0.0, 1.5)})
    assert not any("symquad_max_c" in ln for ln in tri)
    assert fuzzy_rules._membership_clamps(FUZZY) == 2
    assert fuzzy_rules._membership_clamps({"Z": (-1.5, 0.0, 0.0, 1.5)}) == 1


def _push_kernel(pushes, extra=None):
    """An IR whose output fz_push holds the given products (and, if any, an output reading one)."""
    x = ca.SX.sym("x", 8)
    outs = [ca.vertcat(*pushes(x))]
    names = ["fz_push"]
    if extra is not None:
        outs.append(extra(x))
        names.append("other")
    return graph.ssa(graph.optimise(ca.Function("k", [x], outs, ["x"], names), "k"))


def _outputs(k, name):
    oi = [n for n, _ in k.outputs].index(name)
    return [i.args[0] for i in k.body if i.op == "output" and i.out[0] == oi]


def test_the_pushes_common_factor_is_folded_only_when_every_push_has_it():
    """fuzzy_rules._fold_push_factor: T·z_b for every base (two or three of them) becomes z_b
    with T returned; a push without T (the first, or a later one), a push read elsewhere, or
    a single base leaves the kernel as it was."""
    def T(x):
        return x[0] * x[1]

    def U(x):
        return x[0] * x[7]
    for nb, first in ((2, True), (3, True), (3, False)):      # T as the first / second factor
        k = _push_kernel(lambda x: [T(x) * x[2 + b] if first else x[2 + b] * T(x) for b in range(nb)])
        pushes = [i for i in k.body if i.op == "mul" and i.out in {a.value for a in _outputs(k, "fz_push")}]
        assert {p.args[0 if first else 1].value for p in pushes} == {i.out for i in k.body
                                                                      if i.op == "mul" and i not in pushes}
        t = fuzzy_rules._fold_push_factor(k)
        assert t is not None
        muls = [i for i in k.body if i.op == "mul"]
        assert len(muls) == 1 and muls[0].out == t           # only T itself is left
        assert [a.value for a in _outputs(k, "fz_push")] == \
            [i.out for i in k.body if i.op == "input" and i.args[1] in range(2, 2 + nb)]
    for odd in range(3):                                    # one push without T
        k = _push_kernel(lambda x: [(U(x) if b == odd else T(x)) * x[2 + b] for b in range(3)])
        body = list(k.body)
        assert fuzzy_rules._fold_push_factor(k) is None and k.body == body, odd
    k = _push_kernel(lambda x: [T(x) * x[2 + b] for b in range(3)], extra=lambda x: T(x) * x[3] + 1)
    body = list(k.body)
    assert fuzzy_rules._fold_push_factor(k) is None and k.body == body      # a push read twice
    k = _push_kernel(lambda x: [T(x) * x[2]])
    assert fuzzy_rules._fold_push_factor(k) is None                          # one base
