"""Stage 2's constant sinking (codegen/graph.py sink_constants): a multiplication by a constant
of a sum used only there moves into the sum's terms when they take it without a new
multiplication.  Counted on small kernels, and the values of the rewritten IR (run by a float32
interpreter of the IR) against CasADi in double."""
from __future__ import annotations

import casadi as ca
import numpy as np

from symquad.codegen import graph


def _kernel(outs, *syms):
    fn = ca.Function("k", [ca.vertcat(*syms)], [ca.vertcat(*outs)])
    return graph.ssa(graph.optimise(fn, "k"))


def _run(k: graph.Kernel, x: np.ndarray) -> np.ndarray:
    """The IR evaluated in float32, one operation at a time (as the printed C does)."""
    f = np.float32
    w: dict[int, np.float32] = {}
    out = np.zeros(k.outputs[0][1], np.float32)
    val = lambda a: f(a.value) if a.is_const() else w[a.value]   # noqa: E731
    for ins in k.body:
        if ins.op == "input":
            w[ins.out] = f(x[ins.args[1]])
        elif ins.op == "output":
            out[ins.out[1]] = val(ins.args[0])
        elif ins.op == "assign":
            w[ins.out] = val(ins.args[0])
        elif ins.op in ("mul", "mulpow2"):
            w[ins.out] = f(val(ins.args[0]) * val(ins.args[1]))
        elif ins.op == "add":
            w[ins.out] = f(val(ins.args[0]) + val(ins.args[1]))
        elif ins.op == "sub":
            w[ins.out] = f(val(ins.args[0]) - val(ins.args[1]))
        elif ins.op == "neg":
            w[ins.out] = f(-val(ins.args[0]))
        elif ins.op == "twice":
            w[ins.out] = f(val(ins.args[0]) + val(ins.args[0]))
        else:
            raise NotImplementedError(ins.op)
    return out


def _muls(k):
    return k.op_counts()["mul"]


def test_a_constant_moves_into_constant_terms():
    x = ca.SX.sym("x", 3)
    e = 115912.32 * (0.0195 * x[0] - 401.0 * x[1] + 3.0)
    k = _kernel([e], x)
    assert _muls(k) == 3
    assert graph.sink_constants(k) == 1
    assert _muls(k) == 2
    v = np.array([0.3, -0.02, 0.0])
    got = _run(k, v)[0]
    want = 115912.32 * (0.0195 * v[0] - 401.0 * v[1] + 3.0)
    assert abs(got - want) <= 4 * np.spacing(np.float32(abs(want)))


def test_a_shared_term_is_scaled_once_for_both_sinks():
    """K (a x + S) and K (b y − S) with S = c z read by both: (K c) z once, the old S dropped:
    5 multiplications become 3."""
    x = ca.SX.sym("x", 3)
    S = 6.64e-5 * x[2]
    outs = [115912.32 * (0.0192 * x[0] + S), 115912.32 * (0.0188 * x[1] - S)]
    k = _kernel(outs, x)
    assert _muls(k) == 5
    assert graph.sink_constants(k) == 2
    assert _muls(k) == 3
    rng = np.random.default_rng(3)
    for v in rng.uniform(-10, 10, (200, 3)):
        want = np.array([115912.32 * (0.0192 * v[0] + 6.64e-5 * v[2]),
                         115912.32 * (0.0188 * v[1] - 6.64e-5 * v[2])])
        got = _run(k, np.float32(v).astype(float))
        assert np.all(np.abs(got - want) <= 1e-5 * np.abs(want).max() + 1e-6), (v, got, want)


def test_into_one_factor_of_a_product():
    x = ca.SX.sym("x", 3)
    k = _kernel([1000.0 * (x[0] * (0.3 * x[1] + 0.7 * x[2]))], x)
    n = _muls(k)
    assert graph.sink_constants(k) == 1 and _muls(k) == n - 1


def test_nothing_to_gain_is_left_alone():
    """A sum of plain inputs, a term read elsewhere by one sink only, or a folded constant
    that would leave float32: no rewrite."""
    x = ca.SX.sym("x", 3)
    k = _kernel([7.0 * (x[0] + x[1])], x)
    assert graph.sink_constants(k) == 0
    S = 3.0 * x[2]
    k = _kernel([7.0 * (0.5 * x[0] + S), S], x)
    assert graph.sink_constants(k) == 0
    k = _kernel([1e30 * (1e20 * x[0] + 2.0 * x[1])], x)
    assert graph.sink_constants(k) == 0
    k = _kernel([1e30 * (3.0 * x[0] + 1e20)], x)          # the sum's constant would overflow
    assert graph.sink_constants(k) == 0
    k = _kernel([1e-30 * (3.0 * x[0] + 1e-20)], x)        # ... or underflow
    assert graph.sink_constants(k) == 0


def test_the_outer_constant_first_and_powers_of_two_kept():
    """K (I (−2 a − 100 b) − g) with I, K ordinary constants: the outer K is sunk first (the
    last multiplication) into I·(...) and g's constant; the exact multiplication by −2 does not
    take a constant, so I K stays on the sum: 4 multiplications (one by −2) become 3 (and −2)."""
    x = ca.SX.sym("x", 3)
    e = 115912.32 * (0.0195 * (-2.0 * x[0] - 100.0 * x[1]) - 0.0192 * x[2])
    k = _kernel([e], x)
    ops = [i.op for i in k.body if i.op not in ("input", "output")]
    assert ops.count("mulpow2") == 1 and ops.count("mul") == 4
    assert graph.sink_constants(k) == 1
    ops = [i.op for i in k.body if i.op not in ("input", "output", "assign")]
    assert ops.count("mulpow2") == 1 and ops.count("mul") == 3, ops
    consts = sorted(round(a.value, 3) for i in k.body if i.op == "mul" for a in i.args if a.is_const())
    assert consts == [100.0, 2225.517, 2260.29], consts           # 100, K·0.0192, K·0.0195
    v = np.array([0.3, -0.02, 0.7])
    want = 115912.32 * (0.0195 * (-2.0 * v[0] - 100.0 * v[1]) - 0.0192 * v[2])
    assert abs(_run(k, v)[0] - want) <= 8 * np.spacing(np.float32(abs(want)))


def test_float32_constant_limits():
    """One check of every constant (the generator's, and the limit of the constants stage 2
    folds): finite, at most FLT_MAX, and 0 or at least the smallest normal float32."""
    assert graph.f32_problem(0.0) is None and graph.f32_problem(2.0 ** -126) is None
    assert graph.f32_problem(-3.4028234663852886e38) is None
    assert "normal range" in graph.f32_problem(1.5 * 2.0 ** -127)
    assert "overflows" in graph.f32_problem(3.5e38)
    assert graph.f32_problem(float("nan")) == "is not finite"
