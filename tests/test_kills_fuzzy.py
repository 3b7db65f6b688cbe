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
    integer index arithmetic excluded."""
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
        if skip or s.startswith("/*") or "(uint8_t)" in s:
            continue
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
    # the rule-base function (one per set of fuzzy sets, here one) runs once per base
    c = (fuzzy_rules.rules_functions_c(lk) * len(bases) + fuzzy_rules.estimate_block(lk)
         + fuzzy_rules.update_block(lk))
    assert fuzzy_rules.rules_functions_c(lk).count("static float ") == 1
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
    lk = fuzzy_rules.LawKernel(k, k.body, [], bases, [], 18, [True, True], 0, [True, True], 18, True)
    c = (fuzzy_rules.rules_functions_c(lk) * len(bases) + fuzzy_rules.estimate_block(lk)
         + fuzzy_rules.update_block(lk))
    add, mul = _worst_case_ops(c)
    assert (add, mul) == ((2 * 2 + 3 + 4) * 2, (2 + 4 + 4 + 2 + 4) * 2 + 2)   # as printed
    assert c.count(" / ") == 1
    got = lk.op_counts()
    assert (got["add"] - 1, got["mul"] - 1, got["div"]) == (add, mul, 1)
