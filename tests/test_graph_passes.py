"""Stage 2's bit-exact rewrites of issue 11 (codegen/graph.py), on small kernels built through
the same stages as the laws' (optimise → ssa → the pass → c_printer), the printed C compiled
for the host and run against numpy's float32 operations on special values (±0, subnormals,
the largest floats, infinities, NaN) and random ones:

* x + x becomes ×2 on the exponent field (mulpow2);
* x·(1 − min(n, 1)) with n a count of flags becomes ``zero_unless`` (x where n = 0, else x·0);
* (−c)·x after c·x becomes a negation;
* the flags move next to the values they test (hoist_flags) without changing a value;
* the rotor allocation (3.8) sums (U1/4b ± τψ/4k) first: 6 additions instead of 8, the same
  expression as printed (sympy), and the rule bases' contracting decay (fuzzy_rules.contracts)."""
from __future__ import annotations

import ctypes
from collections import Counter

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from symquad import compiled
from symquad.codegen import c_printer, fuzzy_rules, generate, graph
from symquad import laws as laws_mod
from symquad.laws import allocation
from symquad.laws import gains as gains_mod
from symquad.ops import CASADI, SYMPY

F32 = np.float32
SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 0.3, -2.5e-3, np.finfo(F32).max, -np.finfo(F32).max,
                    np.finfo(F32).tiny, -np.finfo(F32).tiny, np.finfo(F32).smallest_subnormal,
                    1.0e-40, 2.0 ** 127, 3.0e38, np.inf, -np.inf, np.nan], F32)


def _kernel(outs, x, name="k"):
    return graph.ssa(graph.optimise(ca.Function(name, [x], [ca.vertcat(*outs)], ["x"], ["y"]), name))


def _ops(k):
    return [i.op for i in k.body if i.op not in ("input", "output")]


def _host(kernels, tmp_path):
    """The kernels printed as the firmware prints them, compiled for the host (float32, no
    contraction): returns name -> f(x rows) -> y rows."""
    src = ["#include <math.h>", "#include <stdint.h>", c_printer.PRELUDE]
    for k in kernels:
        src.append(c_printer.kernel_function(k))
        n, m = k.inputs[0][1], k.outputs[0][1]
        src.append(f"void run_{k.name}(const float *x, float *y, long rows)\n{{\n  long i;\n"
                   f"  for (i = 0; i < rows; ++i) {k.name}(x + {n} * i, y + {m} * i);\n}}\n")
    lib = compiled.compile_c("\n".join(src), tmp_path, "passes", ("-Wno-unused-function",))
    fp = ctypes.POINTER(ctypes.c_float)

    def runner(k):
        def f(x):
            x = np.ascontiguousarray(x, F32)
            y = np.empty((len(x), k.outputs[0][1]), F32)
            getattr(lib, f"run_{k.name}")(x.ctypes.data_as(fp), y.ctypes.data_as(fp), ctypes.c_long(len(x)))
            return y
        return f
    return {k.name: runner(k) for k in kernels}


def _same_bits(a, b):
    a, b = np.asarray(a, F32), np.asarray(b, F32)
    nan = np.isnan(a) & np.isnan(b)
    return bool(np.all(nan | (a.view(np.uint32) == b.view(np.uint32))))


def _grid(rng, cols):
    vals = np.r_[SPECIAL, rng.uniform(-1e3, 1e3, 200).astype(F32),
                 rng.integers(0, 2 ** 32, 300, dtype=np.uint64).astype(np.uint32).view(F32)]
    return rng.choice(vals, (4000, cols)).astype(F32)


def test_a_doubling_becomes_the_exponent_operation_with_the_same_bits(tmp_path, rng):
    x = ca.SX.sym("x", 2)
    k = _kernel([x[0] + x[0], x[0] + x[1], 2 * x[1]], x, "dbl")
    ops = _ops(k)
    assert ops.count("mulpow2") == 2 and ops.count("add") == 1, ops
    assert all(graph.pow2_exponent(i.args[1]) == 1 for i in k.body if i.op == "mulpow2")
    v = _grid(rng, 2)
    y = _host([k], tmp_path)["dbl"](v)
    with np.errstate(over="ignore", invalid="ignore"):
        assert _same_bits(y[:, 0], v[:, 0] + v[:, 0])
        assert _same_bits(y[:, 1], v[:, 0] + v[:, 1])
        assert _same_bits(y[:, 2], v[:, 1] + v[:, 1])


def _step_h(x):
    """h = dt·(1 − min(n, 1)) with n the number of limits passed (update_step's form)."""
    n = (x[1] < 0) + (x[1] > 1) + (x[2] < 0)
    return x[0] * (1 - ca.fmin(n, 1)), n


def test_the_frozen_step_becomes_a_select_with_the_same_bits(tmp_path, rng):
    x = ca.SX.sym("x", 3)
    h, n = _step_h(x)
    k = _kernel([h, n], x, "frz")
    ref = _kernel([h, n], x, "frz_ref")
    assert graph.select_flags(k) == 1
    ops = _ops(k)
    assert "zero_unless" in ops and "fmin" not in ops and "sub" not in ops, ops
    assert "zero_unless" not in _ops(ref)
    v = _grid(rng, 3)
    v[::3, 1:] = F32(0.5)                      # n = 0 on a third of the rows
    run = _host([k, ref], tmp_path)
    got, want = run["frz"](v), run["frz_ref"](v)
    assert _same_bits(got, want)
    # the printed comparisons with non-negative constants are on the int32 bit patterns
    # (c_printer.condition: −0 and a NaN with the sign bit below 0, a NaN above every bound)
    b1, b2 = v[:, 1].view(np.int32), v[:, 2].view(np.int32)
    n = (b1 < 0).astype(F32) + (b1 > F32(1).view(np.int32)) + (b2 < 0)
    assert np.array_equal(got[:, 1], n)
    free = n == 0
    assert free.sum() > 1000 and (~free).sum() > 1000
    fin = np.isfinite(v[:, 0])
    assert _same_bits(got[free, 0], v[free, 0])                   # n = 0: dt itself
    with np.errstate(invalid="ignore"):
        assert _same_bits(got[~free, 0], v[~free, 0] * F32(0))    # clipped: dt·0 (±0, NaN)
    assert np.isnan(got[~free & ~fin, 0]).all()


def test_only_the_flag_form_is_a_select():
    x = ca.SX.sym("x", 3)
    n = (x[1] < 0) + (x[2] < 0)
    for e in (x[0] * (1 - ca.fmin(n, 2)),          # min with 2: not a 0/1 test
              x[0] * (1 - ca.fmin(x[1], 1)),        # x[1] is not a flag count
              x[0] * (2 - ca.fmin(n, 1))):          # 2 − min
        k = _kernel([e], x)
        assert graph.select_flags(k) == 0 and "zero_unless" not in _ops(k)


def test_a_negated_constant_product_is_a_negation_with_the_same_bits(tmp_path, rng):
    x = ca.SX.sym("x", 2)
    c = 6.6404e-05
    k = _kernel([(-c) * x[0] * x[1], c * x[0], 3.0 * c * x[0], c * x[1]], x, "ngt")
    ref = _kernel([(-c) * x[0] * x[1], c * x[0], 3.0 * c * x[0], c * x[1]], x, "ngt_ref")
    muls = _ops(k).count("mul")
    assert graph.share_negated(k) == 1
    assert _ops(k).count("mul") == muls - 1 and _ops(k).count("neg") == 1
    assert graph.share_negated(k) == 0
    v = _grid(rng, 2)
    run = _host([k, ref], tmp_path)
    assert _same_bits(run["ngt"](v), run["ngt_ref"](v))
    z = _kernel([0.0 * x[0] + x[1], -0.0 * x[0] + x[1]], x)
    assert graph.share_negated(z) == 0


def test_flags_move_next_to_their_values_and_keep_them(tmp_path, rng):
    x = ca.SX.sym("x", 4)
    a, b = x[0] * x[1] + x[2], x[2] * x[3] - x[0]
    outs = [ca.sqrt(ca.fmax(a, 0)), ca.sqrt(ca.fmax(b, 0)), (a < 0) + (b < 0) + (b > 7)]
    k, ref = _kernel(outs, x, "hst"), _kernel(outs, x, "hst_ref")
    ints = graph.int_slots(k.body)
    assert graph.hoist_flags(k) == len([i for i in k.body if i.op != "output" and i.out in ints])
    pos = {i.out: j for j, i in enumerate(k.body) if i.op != "output"}
    for j, ins in enumerate(k.body):
        if ins.op != "output" and ins.out in ints:
            deps = [pos[a.value] for a in ins.args if a.kind == "w"]
            assert j == max(deps) + 1 or k.body[j - 1].out in ints, (j, ins)
    # the test of a comes before the square root of a, not after both
    first_sqrt = next(j for j, i in enumerate(k.body) if i.op == "sqrt")
    assert min(j for j, i in enumerate(k.body) if i.op != "output" and i.out in ints) < first_sqrt
    v = _grid(rng, 4)
    run = _host([k, ref], tmp_path)
    assert _same_bits(run["hst"](v), run["hst_ref"](v))


def test_the_allocation_shares_two_sums_and_is_the_printed_mixing():
    P = {"b": 2.9e-5, "l": 0.23, "k": 1.1e-6}
    U1, t0, t1, t2 = sp.symbols("U1 t0 t1 t2")
    fast = allocation.rotor_speeds_squared(U1, [t0, t1, t2], P, SYMPY)
    naive = allocation.rotor_speeds_squared(U1, [t0, t1, t2], P, SYMPY, naive=True)
    assert all(sp.simplify(a - b) == 0 for a, b in zip(fast, naive))
    u = ca.SX.sym("u", 4)

    def adds(naive_form):
        e = allocation.rotor_speeds_squared(u[0], [u[1], u[2], u[3]], P, CASADI, naive=naive_form)
        return sum(1 for i in _ops(_kernel([e], u)) if i in ("add", "sub"))
    assert (adds(False), adds(True)) == (6, 8)


def _rule_base(bound=50.0, decay=-0.01):
    return fuzzy_rules.RuleBase(0, ca.SX.sym("a"), ca.SX.sym("b"), {}, ca.SX.sym("f"),
                                [ca.SX.sym(f"S{k}") for k in range(9)], decay=decay, gain=1.0,
                                bound=bound)


def test_a_decay_contracts_only_within_the_steps_limit():
    dt_max = generate.LIMITS["dt_max"]
    assert fuzzy_rules.contracts(_rule_base(), dt_max)
    assert fuzzy_rules.contracts(_rule_base(decay=0.0), dt_max)
    assert fuzzy_rules.contracts(_rule_base(decay=-1.0 / dt_max), dt_max)          # keep = 0
    assert not fuzzy_rules.contracts(_rule_base(decay=-1.0 / dt_max * 1.001), dt_max)
    assert not fuzzy_rules.contracts(_rule_base(decay=1e-3), dt_max)              # growth
    assert not fuzzy_rules.contracts(_rule_base(bound=None), dt_max)
    assert not fuzzy_rules.contracts(_rule_base(), None)
    assert not fuzzy_rules.contracts(_rule_base(decay=ca.SX.sym("d")), dt_max)


@pytest.mark.parametrize("law", ["afbs_quat", "afibs_euler"])
def test_the_generated_update_clamps_only_the_pushed_centres(law, P):
    G = gains_mod.load()
    lk = generate.law_kernel(law, P, G)
    assert lk.contracting == [True, True, True] and lk.lazy
    c = fuzzy_rules.update_block(lk)          # lazy: the four pushed, against the scaled bound
    lines = c.split("\n")
    assert lines[0].startswith("/* the centres decay lazily") and lines[1].startswith("fz_s = symquad_ftz(state[")
    for b in range(3):                        # each base: its comment, then its push over the scale
        at = lines.index(next(ln for ln in lines if ln.startswith(f"/* rule base {b + 1}: the four active")))
        assert lines[at + 1].startswith(f"fz_p = fz_push[{b}] * ") and lines[at + 2].startswith("fz_c = x_next + ")
    for b in range(3):
        assert [f"fz_c[{d}] = symquad_clamp_abs(symquad_ftz(fz_c[{d}]) + fz_p * fz_w[{b}][{r}], fz_mb, fz_m);" in c
                for r, d in enumerate(fuzzy_rules.RULE_OFFSETS)] == [True] * 4
    assert c.count("symquad_clamp_abs(") == 12 and c.count("fz_nf |= symquad_nonfinite(fz_c + ") == 12
    assert "x_next[fz_k] = symquad_clamp_abs(x_next[fz_k]," not in c and " * fz_keep[0];" in c
    assert [f"/* rule base {b}: the four active centres" in c for b in (1, 2, 3, 4)] == [True] * 3 + [False]
    # the pushes' common factor dt·γ over the scale once (fuzzy_rules._fold_push_factor)
    assert lk.push_factor is not None and f"fz_t = w{lk.push_factor} * fz_rs;" in c
    assert c.count("fz_p = fz_push[") == 3 and c.count("* fz_t;") == 3
    eager = fuzzy_rules.law_kernel(law, P, G, dt_max=generate.LIMITS["dt_max"], lazy=False)
    c = fuzzy_rules.update_block(eager)
    n = laws_mod.MODULES[law].N_STATE
    assert c.startswith(f"x_next[{n}] = state[{n}];")     # the scale (1) carried over
    assert c.count("symquad_clamp_abs(x_next[fz_k] + fz_push[") == 3
    assert "x_next[fz_k] = symquad_clamp_abs(x_next[fz_k]," not in c
    loose = fuzzy_rules.law_kernel(law, P, G)      # no dt limit known: every centre clamped
    assert loose.contracting == [False, False, False]
    assert fuzzy_rules.update_block(loose).count("x_next[fz_k] = symquad_clamp_abs(x_next[fz_k],") == 3
    # the step h = dt·(1 − min(n_sat, 1)) of the frozen adaptation is a select
    assert sum(i.op == "zero_unless" for i in lk.body) == 1


def test_centres_decay_lazily_only_with_one_constant_decay_and_bound():
    dt_max = generate.LIMITS["dt_max"]
    three = [_rule_base(), _rule_base(), _rule_base()]
    assert fuzzy_rules.decays_lazily(three, 30, dt_max)
    assert not fuzzy_rules.decays_lazily(three, None, dt_max)          # no scale in the state
    assert not fuzzy_rules.decays_lazily(three, 30, None)
    assert not fuzzy_rules.decays_lazily([], 30, dt_max)
    assert not fuzzy_rules.decays_lazily([_rule_base(), _rule_base(decay=-0.02)], 30, dt_max)
    assert not fuzzy_rules.decays_lazily([_rule_base(), _rule_base(bound=40.0)], 30, dt_max)
    assert fuzzy_rules.decays_lazily([_rule_base(bound=None)] * 2, 30, dt_max)   # thesis-exact
    assert not fuzzy_rules.decays_lazily([_rule_base(decay=0.0)], 30, dt_max)     # no decay
    assert not fuzzy_rules.decays_lazily([_rule_base(decay=ca.SX.sym("d"))], 30, dt_max)
    edge = -(1.0 - fuzzy_rules.LAZY_KEEP_MIN) / dt_max            # keep = 1/2 at dt_max
    assert fuzzy_rules.decays_lazily([_rule_base(decay=edge)], 30, dt_max)
    assert not fuzzy_rules.decays_lazily([_rule_base(decay=edge * 1.001)], 30, dt_max)


def test_the_scaled_bound_decodes_within_the_bound():
    """bound_prime: fl(s·fl(B'·fl(1/s))) <= B for scales across [1/2, 1], three float steps below B."""
    rng = np.random.default_rng(5)
    for b in (50.0, 0.15, 1.0, 3.0e30):
        bp = F32(fuzzy_rules.bound_prime(b))
        assert bp < F32(b) and np.nextafter(np.nextafter(np.nextafter(bp, F32(np.inf)), F32(np.inf)),
                                            F32(np.inf)) == F32(b)
        s = np.r_[rng.uniform(0.5, 1.0, 200_000), 0.5, 1.0, np.nextafter(0.5, 1.0)].astype(F32)
        m = (bp * (F32(1) / s)).astype(F32)
        assert ((s * m).astype(F32) <= F32(b)).all()


def test_products_sharing_two_factors_multiply_them_once(tmp_path, rng):
    """graph.share_factors: three products h·c·a_i·b_i (the gains' updates) and three h·g·z_i
    (the pushes) share (h, c) and (h, g): 4 multiplications fewer; a product read twice is a
    factor, not a chain; the values within 2(n − 1) roundings of the original order."""
    x = ca.SX.sym("x", 8)
    h = x[0] * x[7]                                   # read by every product: one value
    outs = [h * (-0.1 * x[1]) * x[2], h * (-0.1 * x[3]) * x[4], h * (-0.1 * x[5]) * x[6],
            h * (0.02 * x[2]), h * (0.02 * x[4]), h * (0.02 * x[6]),
            x[1] * x[3] * x[5]]                       # shares no two factors with the rest
    k = _kernel(outs, x, "shf")
    ref = _kernel(outs, x, "shf_ref")
    n0 = _ops(k).count("mul")
    chains = graph._product_chains(k.body)
    assert sorted(len(f) for f in chains.values()) == [3, 3, 3, 3, 4, 4, 4]
    assert graph.share_factors(k) == 4
    assert _ops(k).count("mul") == n0 - 4
    assert graph.share_factors(k) == 0                # nothing left to share
    v = rng.uniform(-3, 3, (20000, 8)).astype(F32)
    v[:, 0] = rng.uniform(0, 0.01, 20000)
    run = _host([k, ref], tmp_path)
    got, want = run["shf"](v).astype(float), run["shf_ref"](v).astype(float)
    exact = v.astype(float)
    e = exact[:, 0] * exact[:, 7]
    truth = np.c_[e * -0.1 * exact[:, 1] * exact[:, 2], e * -0.1 * exact[:, 3] * exact[:, 4],
                  e * -0.1 * exact[:, 5] * exact[:, 6], e * 0.02 * exact[:, 2], e * 0.02 * exact[:, 4],
                  e * 0.02 * exact[:, 6], exact[:, 1] * exact[:, 3] * exact[:, 5]]
    ulp = np.spacing(np.abs(truth).astype(F32)).astype(float)
    # n factors, n − 1 roundings in each order (plus h's own): within 2n ulp of each other
    for col, n in zip(range(7), (5, 5, 5, 4, 4, 4, 3)):
        assert np.abs(got[:, col] - want[:, col]).max() <= 2 * n * ulp[:, col].max()
        assert (np.abs(got[:, col] - truth[:, col]) <= n * ulp[:, col]).all()
    assert np.array_equal(got[:, 6], want[:, 6])      # the unshared product: untouched
    assert len([i for i in ref.body if i.op != "output"]) > len([i for i in k.body if i.op != "output"])


def test_no_product_changes_without_two_shared_factors(tmp_path, rng):
    x = ca.SX.sym("x", 6)
    outs = [x[0] * x[1] * x[2], x[0] * x[3] * x[4], x[5] * x[1] * x[3]]    # pairs shared once each
    k = _kernel(outs, x, "nsh")
    body = list(k.body)
    assert graph.share_factors(k) == 0 and k.body == body
    y = x[0] * x[1]
    k2 = _kernel([y * x[2], y * x[3], y], x, "rd2")       # x0·x1 read three times: a factor
    assert all(len(f) == 2 for f in graph._product_chains(k2.body).values()) or not graph._product_chains(k2.body)
    assert graph.share_factors(k2) == 0


def _prelude_lib(tmp_path):
    src = ["#include <math.h>", "#include <stdint.h>", c_printer.PRELUDE,
           "void halve_all(float *x, long n) { long i; for (i = 0; i < n; ++i) symquad_halve(x + i); }",
           "void mul_all(float *x, float c, long n) { long i; SYMQUAD_FP_MODE(); for (i = 0; i < n; ++i) x[i] = x[i] * c; }",
           "void nonfinite_all(const float *x, uint8_t *y, long n) { long i; for (i = 0; i < n; ++i) y[i] = symquad_nonfinite(x + i); }",
           "void from_bits(const uint32_t *b, float *y, long n) { long i; for (i = 0; i < n; ++i) y[i] = symquad_float(b[i]); }"]
    return compiled.compile_c("\n".join(src), tmp_path, "prelude", ("-Wno-unused-function",))


def test_the_byte_helpers_equal_the_float_operations(tmp_path, rng):
    """symquad_halve = ftz(ftz(x)·0.5) bit for bit, ftz = a subnormal as the zero of its sign
    (the firmware's flushing multiply: the exponent path for normal halves, the zero of x's sign
    for tiny halves of normal numbers, ±0 kept, inf kept, a NaN a NaN); symquad_nonfinite = not
    isfinite; symquad_float inverts the bit view.  Every exponent, both signs, edge mantissas."""
    lib = _prelude_lib(tmp_path)
    fp, bp = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_uint8)
    e = np.arange(256, dtype=np.uint32)
    mant = np.r_[np.array([0, 1, 2, 0x7FFFFF, 0x400000, 0x3FFFFF], np.uint32),
                 rng.integers(0, 1 << 23, 40, dtype=np.uint64).astype(np.uint32)]
    bits = ((e[:, None] << 23) | mant[None, :]).ravel()
    bits = np.r_[bits, bits | np.uint32(0x80000000),
                 rng.integers(0, 2 ** 32, 200_000, dtype=np.uint64).astype(np.uint32)]
    x = bits.view(F32).copy()
    y = x.copy()
    lib.halve_all(y.ctypes.data_as(fp), ctypes.c_long(len(y)))
    sub = (bits & 0x7F800000) == 0
    ftz = np.where(sub, bits & 0x80000000, bits).astype(np.uint32).view(F32)
    want = ftz.copy()            # the multiply of the host build's float mode (FTZ, as the AVR's)
    lib.mul_all(want.ctypes.data_as(fp), ctypes.c_float(0.5), ctypes.c_long(len(want)))
    assert _same_bits(y, want)
    assert ((((bits >> 23) & 0xFF) == 1) & ((bits & 0x7FFFFF) != 0)).sum() > 50   # tiny halves
    assert (sub & ((bits & 0x7FFFFF) != 0)).sum() > 50            # subnormals among the inputs
    exact = (((bits >> 23) & 0xFF) >= 2) & (((bits >> 23) & 0xFF) <= 254)
    assert exact.sum() > 100_000 and (~exact).sum() > 1000      # both paths taken
    nf = np.empty(len(x), np.uint8)
    lib.nonfinite_all(x.ctypes.data_as(fp), nf.ctypes.data_as(bp), ctypes.c_long(len(x)))
    assert np.array_equal(nf.astype(bool), ~np.isfinite(x))
    back = np.empty(len(x), F32)
    lib.from_bits(bits.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)), back.ctypes.data_as(fp),
                  ctypes.c_long(len(x)))
    assert np.array_equal(back.view(np.uint32), bits)


def test_a_linear_chain_collapses_to_its_combination(tmp_path, rng):
    """graph.collapse_linear on the Euler laws' virtual-control form
    −10 v − 2 (v + 10 e) − e + a − (e + 10 χ) = −12 v − 22 e − 10 χ + a: three multiplications
    and three subtractions instead of three multiplications, a doubling and six additions; a
    value read twice stays an operand (its chain is not duplicated); a chain that would not get
    cheaper is left alone; the result within 7.5 ulp of the largest term of the exact sum."""
    x = ca.SX.sym("x", 4)
    v, e, a, chi = x[0], x[1], x[2], x[3]
    ctl = -10 * v - 2 * (v + 10 * e) - e + a - (e + 10 * chi)
    shared = v + 3 * e                                      # read twice: an operand of both
    outs = [ctl, shared * x[2], shared * x[3], v - e + 1.5]
    k = _kernel(outs, x, "lin")
    ref = _kernel(outs, x, "lin_ref")
    before = Counter(_ops(k))
    assert graph.collapse_linear(k) == 1
    after = Counter(_ops(k))
    # the chain's 3 mul, 1 doubling, 6 add/sub become 3 mul, 3 sub; the rest (v + 3e, its two
    # products, v − e + 1.5: no cheaper) stays: 3 mul, 3 add/sub
    assert (before["mul"], before["mulpow2"], before["add"] + before["sub"]) == (6, 1, 9)
    assert (after["mul"], after["mulpow2"], after["add"] + after["sub"]) == (6, 0, 6)
    assert graph.collapse_linear(k) == 0
    consts = sorted(abs(i.args[1].value) for i in k.body if i.op == "mul" and i.args[1].is_const())
    assert consts[-3:] == [10.0, 12.0, 22.0] or {10.0, 12.0, 22.0} <= set(consts)
    vals = rng.uniform(-5, 5, (50000, 4)).astype(F32)
    run = _host([k, ref], tmp_path)
    got, want = run["lin"](vals), run["lin_ref"](vals)
    d = vals.astype(float)
    exact = -12 * d[:, 0] - 22 * d[:, 1] + d[:, 2] - 10 * d[:, 3]
    scale = np.abs(np.c_[12 * d[:, 0], 22 * d[:, 1], d[:, 2], 10 * d[:, 3]]).max(axis=1)
    ulp = np.spacing(scale.astype(F32)).astype(float)
    # 3 products (half an ulp of the largest term each) and 3 sums (half an ulp of a partial sum
    # of at most 4 terms, 4 ulp of the largest): within 7.5 ulp of the largest term
    assert (np.abs(got[:, 0] - exact) <= 7.5 * ulp).all()
    assert (np.abs(want[:, 0] - exact) <= 16 * ulp).all()
    assert not np.array_equal(got[:, 0], want[:, 0])          # a different rounding order
    assert np.array_equal(got[:, 1:], want[:, 1:])            # the other outputs untouched


def test_linear_chains_with_constants_and_negations_collapse_exactly(tmp_path, rng):
    """The constants of sums and differences (either operand) and a negation enter the
    combination with their signs; a term that cancels is dropped; a form no cheaper
    (2a + 2b as printed) is left alone."""
    x = ca.SX.sym("x", 3)
    a, b, c = x[0], x[1], x[2]
    y1 = (3 - b) - (a - 2) + 4 * (a + 1.5) - (b + 0.25)            # 3a − 2b + 10.75
    y2 = -(a + 3 * b) + c - (c - a)                                   # −3b
    k = _kernel([y1, y2], x, "lic")
    ops = Counter(_ops(k))
    assert ops["neg"] >= 1 or ops["sub"] >= 4                         # the negation is in the IR
    assert graph.collapse_linear(k) == 2
    muls = sorted((abs(i.args[1].value), i.op) for i in k.body if i.op in ("mul", "mulpow2"))
    assert muls == [(2.0, "mulpow2"), (3.0, "mul"), (3.0, "mul")]
    adds = [i for i in k.body if i.op in ("add", "sub")]
    assert [a_.args[1].value for a_ in adds if a_.args[1].is_const()] == [10.75]
    v = rng.uniform(-4, 4, (20000, 3)).astype(F32)
    got = _host([k], tmp_path)["lic"](v).astype(float)
    d = v.astype(float)
    assert np.abs(got[:, 0] - (3 * d[:, 0] - 2 * d[:, 1] + 10.75)).max() <= 8e-6
    assert np.array_equal(got[:, 1], (F32(-3) * v[:, 1]).astype(float))
    same = _kernel([2 * a + 2 * b], x, "two")
    assert graph.collapse_linear(same) == 0


def _ir(n_in, body_spec):
    """A hand-built SSA kernel: inputs w0..w{n_in-1}, then (op, *args) with args a slot number
    or ("c", value); the last instruction is the one output."""
    body = [graph.Instr("input", i, (0, i)) for i in range(n_in)]
    slot = n_in
    for op, *args in body_spec:
        ops = tuple(graph.Operand("c", a[1]) if isinstance(a, tuple) else graph.Operand("w", a) for a in args)
        body.append(graph.Instr(op, slot, ops))
        slot += 1
    body.append(graph.Instr("output", (0, 0), (graph.Operand("w", slot - 1),)))
    return graph.Kernel("h", [("x", n_in)], [("y", 1)], slot, body)


def _emitted(k):
    return [(i.op, *(a.value if a.is_const() else f"w{a.value}" for a in i.args))
            for i in k.body if i.op not in ("input", "output")]


@pytest.mark.parametrize("spec, collapsed, want", [
    # (a + b) + (a + c) = 2a + b + c: 40 + 2·118 < 3·118 — just cheaper
    ([("add", 0, 1), ("add", 0, 2), ("add", 3, 4)], True, lambda a, b, c: 2 * a + b + c),
    # 2·(2·a) = 4a: one doubling-class multiplication instead of two
    ([("mulpow2", 0, ("c", 2.0)), ("mulpow2", 3, ("c", 2.0))], True, lambda a, b, c: 4 * a),
    # (a + b) − b = a: nothing left to compute
    ([("add", 0, 1), ("sub", 3, 1)], True, lambda a, b, c: a),
    # −a + (b + a) = b: the negation's sign
    ([("neg", 0), ("add", 1, 0), ("add", 3, 4)], True, lambda a, b, c: b),
    # (b − 3a) + (c + 2a) = −a + b + c: a +1 term after the first is added, −1 subtracted
    ([("mul", 0, ("c", 3.0)), ("sub", 1, 3), ("mul", 0, ("c", 2.0)), ("add", 2, 5), ("add", 4, 6)],
     True, lambda a, b, c: -a + b + c),
    # (a + 0.25) + (b + 0.25) = a + b + 0.5: a constant below 1 is added
    ([("add", 0, ("c", 0.25)), ("add", 1, ("c", 0.25)), ("add", 3, 4)], True, lambda a, b, c: a + b + 0.5),
    # 2a + 2b as printed: as cheap as its collapse (2·40 + 118), left alone
    ([("mulpow2", 0, ("c", 2.0)), ("mulpow2", 1, ("c", 2.0)), ("add", 3, 4)], False, None),
    # a + b alone: one operation, nothing to collapse
    ([("add", 0, 1)], False, None),
])
def test_collapse_linear_decides_on_the_cost_and_keeps_the_value(spec, collapsed, want, tmp_path, rng):
    k = _ir(3, spec)
    before = _emitted(k)
    assert graph.collapse_linear(k) == int(collapsed)
    if not collapsed:
        assert _emitted(k) == before
        return
    assert not any(op == "assign" for op, *_ in _emitted(k)) or len(_emitted(k)) == 1
    assert graph.LINEAR_COST == {"mul": 148, "add": 118, "mulpow2": 40}
    v = rng.uniform(-4, 4, (5000, 3)).astype(F32)
    got = _host([k], tmp_path)["h"](v)[:, 0].astype(float)
    d = v.astype(float)
    assert np.abs(got - want(d[:, 0], d[:, 1], d[:, 2])).max() <= 4e-6


def test_the_collapsed_chain_is_emitted_in_first_appearance_order():
    """−10 v − 2 (v + 10 e) − e + a − (e + 10 χ): the terms in the order the chain first reads
    them (v, e, a, χ), the sum started from the first positive one (a) and the result written
    to the chain's own slot (no copy)."""
    x = ca.SX.sym("x", 4)
    v, e, a, chi = x[0], x[1], x[2], x[3]
    k = _kernel([-10 * v - 2 * (v + 10 * e) - e + a - (e + 10 * chi)], x, "ord")
    root = [i for i in k.body if i.op == "output"][0].args[0].value
    assert graph.collapse_linear(k) == 1
    got = _emitted(k)
    assert [(op, *rest[1:]) for op, *rest in got] == [
        ("mul", 12.0), ("sub", "w" + str([i for i in k.body if i.op == "mul" and i.args[1].value == 12.0][0].out)),
        ("mul", 22.0), ("sub", "w" + str([i for i in k.body if i.op == "mul" and i.args[1].value == 22.0][0].out)),
        ("mul", 10.0), ("sub", "w" + str([i for i in k.body if i.op == "mul" and i.args[1].value == 10.0][0].out))]
    inputs = {i.args[1]: f"w{i.out}" for i in k.body if i.op == "input"}
    assert got[0][1] == inputs[0] and got[1][1] == inputs[2]       # 12·v first; a − 12 v
    assert got[2][1] == inputs[1] and got[4][1] == inputs[3]
    assert [i for i in k.body if i.op != "output"][-1].out == root


def test_the_shared_product_is_defined_before_its_first_reader(tmp_path, rng):
    """share_factors puts a·b right after the later of a's and b's definitions: here b (an
    input read late) is defined just before the first product that reads it."""
    C = graph.Instr
    def w(i):
        return graph.Operand("w", i)
    body = [C("input", 0, (0, 0)), C("input", 1, (0, 1)), C("mul", 2, (w(0), w(1))),   # a·c
            C("input", 3, (0, 2)), C("mul", 4, (w(2), w(3))),                          # (a·c)·b
            C("input", 5, (0, 3)), C("mul", 6, (w(0), w(5))), C("mul", 7, (w(6), w(3))),  # (a·d)·b
            C("output", (0, 0), (w(4),)), C("output", (0, 1), (w(7),))]
    k = graph.Kernel("late", [("x", 4)], [("y", 2)], 8, body)
    assert graph.share_factors(k) == 1
    order = [i.out for i in k.body if i.op != "output"]
    shared = [i for i in k.body if i.op == "mul" and {a.value for a in i.args} == {0, 3}][0]
    assert order.index(shared.out) == order.index(3) + 1
    v = rng.uniform(-2, 2, (1000, 4)).astype(F32)
    got = _host([k], tmp_path)["late"](v).astype(float)
    d = v.astype(float)
    assert np.allclose(got, np.c_[d[:, 0] * d[:, 1] * d[:, 2], d[:, 0] * d[:, 3] * d[:, 2]], rtol=1e-6)
