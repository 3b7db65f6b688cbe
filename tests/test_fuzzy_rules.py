"""Stage 2 rewrites against the dense form, on the host build of the generated C.

The sparse rule bases (codegen/fuzzy_rules.py) with every centre decayed each step
(``lazy=False``) compute the same operations as the dense basis minus the zero terms, so the
kernels must agree bit for bit (±0 equal) on every output (the firmware's lazy decay: within
the bounds stated below); 120k vectors per adaptive law, a third of them on the sets' breakpoints (rates of
exactly ±1.5, 0, ±0.0 and their float neighbours, at level attitude where the Euler laws'
fuzzy inputs η̇ equal the body rates exactly).  Plus the shared atan2 against the
correctly rounded one (codegen/mathlib.py): its fit, interval boundaries, non-finite inputs
and the AVR build's bits."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

from symquad import attitude as att
from symquad import compiled
from symquad import laws, params
from symquad.codegen import c_printer, fuzzy_rules, generate, mathlib
from symquad.laws import gains as gains_mod

N_VEC = 120_000
F32 = np.float32


def _build(law, P, G, tmp_path, pair=None):
    """Host library running kernel 1 (sparse) or 0 (dense), or the ``pair`` given."""
    if pair is None:
        # the generator's form: the step's dt limit known, so a contracting decay clamps only
        # the four pushed centres (fuzzy_rules.contracts)
        # without the reassociating rewrites (graph.collapse_linear, share_factors), which see
        # the estimate as one value in the sparse form and as its sum in the dense one: the
        # generator's kernel is compared with the dense form within stated ulp below
        sparse = fuzzy_rules.law_kernel(law, P, G, dt_max=generate.LIMITS["dt_max"], lazy=False,
                                        reassociate=False)
        assert all(sparse.contracting) and not sparse.lazy
        dense = fuzzy_rules.law_kernel(law, P, G, sparse=False, reassociate=False)
        assert sparse.bases and not dense.bases
    else:
        sparse, dense = pair
    sparse.kernel.name, dense.kernel.name = "k_sparse", "k_dense"
    nr = len(laws.MODULES[law].REF)
    n = laws.MODULES[law].N_STATE
    src = ["#include <math.h>", "#include <stdint.h>", c_printer.PRELUDE,
           mathlib.source_for({"atan2"}), fuzzy_rules.kernel_c(sparse, with_library=False),
           fuzzy_rules.kernel_c(dense, with_library=False)]
    w = n + 7 + nr + 1 + 4 + 1
    src.append(f"""
void run(int which, const float *v, float *out, long m)
{{
  long i;
  for (i = 0; i < m; ++i) {{
    const float *x = v + i * {w};
    float *o = out + i * {4 + n + 1};
    uint8_t ns;
    if (which) k_sparse(x, x + {n}, x + {n + 7}, x + {n + 7 + nr}, x + {n + 8 + nr}, x + {n + 12 + nr}, o, o + 4, &ns);
    else k_dense(x, x + {n}, x + {n + 7}, x + {n + 7 + nr}, x + {n + 8 + nr}, x + {n + 12 + nr}, o, o + 4, &ns);
    o[{4 + n}] = (float)ns;
  }}
}}
""")
    lib = compiled.compile_c("\n".join(src), tmp_path, f"{law}_{id(sparse)}", ("-Wno-unused-function",))
    return lib, w, 4 + n + 1


def _vectors(law, P, G, rng, m, valid=True):
    mod = laws.MODULES[law]
    n = mod.N_STATE
    x0 = np.array(laws.initial_state(law, P, G))
    z = G.fuzzy["Z"]
    edges = np.array([z[0], z[1], z[2], z[3], 0.0, -0.0], np.float32)
    edges = np.concatenate([edges, np.nextafter(edges, np.float32(np.inf)),
                            np.nextafter(edges, np.float32(-np.inf))])
    third = m // 3
    eta = np.c_[rng.uniform(-1.2, 1.2, (m, 2)), rng.uniform(-3, 3, m)]
    eta[:third] = 0.0                         # level: the Euler laws' η̇ = ω exactly
    q = np.array([att.euler_to_quaternion(*e) for e in eta[third:]])
    q = np.r_[np.tile([1.0, 0, 0, 0], (third, 1)), q]
    w = rng.uniform(-4, 4, (m, 3))
    w[:third] = rng.choice(edges, (third, 3))
    mix = rng.random((third, 3)) < 0.3        # some inputs inside the sets, some on edges
    w[:third][mix] = rng.uniform(-2, 2, mix.sum())
    ref = np.array([laws.reference(law, rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3))
                    for _ in range(2000)])[rng.integers(0, 2000, m)]
    state = x0 + rng.normal(scale=0.3, size=(m, n))
    # centres within their projection box (state_ok rejects any other state), a share of them on
    # the bound and one float inside it, where the decay alone must not leave the box
    for rb in fuzzy_rules.law_kernel(law, P, G).bases:
        b = F32(rb.bound)
        rim = np.array([b, -b, np.nextafter(b, F32(0)), -np.nextafter(b, F32(0))])
        cols = slice(rb.offset, rb.offset + 9)
        if valid:
            state[:, cols] = np.clip(state[:, cols], -b, b)     # a state the step accepts
        pick = rng.random((m, 9)) < 0.15
        pick[: m // 2] = False
        sub = state[:, cols]
        sub[pick] = rng.choice(rim, pick.sum())
        state[:, cols] = sub
    u1 = P.mass * P.g * rng.uniform(0.5, 1.5, (m, 1))
    wl = rng.uniform(0, P.omega_max, (m, 4))
    dt = np.full((m, 1), 1.0 / G.rate_hz)
    return np.ascontiguousarray(np.c_[state, q, w, ref, u1, wl, dt], np.float32)


def _run_both(lib, v, nout):
    outs = []
    fp = ctypes.POINTER(ctypes.c_float)
    for which in (0, 1):
        o = np.empty((len(v), nout), np.float32)
        lib.run(which, v.ctypes.data_as(fp), o.ctypes.data_as(fp), ctypes.c_long(len(v)))
        outs.append(o)
    return outs


@pytest.mark.parametrize("law", ["afbs_quat", "afibs_euler"])
def test_sparse_rule_bases_equal_the_dense_form_bit_for_bit(law, tmp_path, rng):
    P, G = params.load(), gains_mod.load()
    lib, w, nout = _build(law, P, G, tmp_path)
    v = _vectors(law, P, G, rng, N_VEC)
    d, s = _run_both(lib, v, nout)
    fin = np.isfinite(d).all(axis=1)
    assert fin.mean() > 0.99
    u = mathlib.ulp(d[fin], s[fin])
    assert u.max() == 0, f"{law}: sparse differs from dense by {u.max()} ulp"
    assert np.array_equal(np.isfinite(d), np.isfinite(s))
    # the edge vectors really exercised both sides of every breakpoint
    n = laws.MODULES[law].N_STATE
    rates = v[:, n + 4:n + 7]
    assert (rates == 0).any() and (np.abs(rates) == 1.5).any() and (np.abs(rates) < 1.5).any()


RECIPROCAL_MAX_ULP = 8192
"""Stated bound of the shared reciprocal (x·(1/y) for x/y, ≤ 1.5 ulp where it happens) on
any kernel output after the laws' gains and the allocation's cancellation amplify it."""


@pytest.mark.parametrize("law", laws.LAWS)
def test_shared_reciprocals_within_the_stated_bound(law, tmp_path, rng):
    """graph.to_ir's shared reciprocals against separate divisions, on 100k vectors: most
    outputs bit-identical, every output within RECIPROCAL_MAX_ULP, Ω within 0.02 rad/s
    (1/45 of one ESC step)."""
    P, G = params.load(), gains_mod.load()
    pair = (fuzzy_rules.law_kernel(law, P, G),
            fuzzy_rules.law_kernel(law, P, G, share_reciprocals=False))
    lib, w, nout = _build(law, P, G, tmp_path, pair)
    v = _vectors(law, P, G, rng, 100_000)
    sep, shared = _run_both(lib, v, nout)
    fin = np.isfinite(sep).all(axis=1)
    assert np.array_equal(fin, np.isfinite(shared).all(axis=1))
    u = mathlib.ulp(sep[fin], shared[fin])
    assert u.max() <= RECIPROCAL_MAX_ULP
    assert (u == 0).mean() > 0.998
    assert np.abs(sep[fin, :4] - shared[fin, :4]).max() <= 0.02
    n_inv = sum(1 for i in pair[0].body if i.op == "inv")
    if "euler" in law:   # 1/cos θ and the divisions by cos θ: one division
        assert n_inv == 1 and sum(1 for i in pair[1].body if i.op in ("inv", "div")) == 2
        assert u.max() > 0
    else:
        assert u.max() == 0


def test_projection_of_the_centres(tmp_path, rng, monkeypatch):
    """A bound declared through fuzzy.adapt is applied by the dense step and by the sparse
    update alike (bit for bit), and it binds."""
    from symquad.laws import fuzzy
    orig = fuzzy.adapt
    monkeypatch.setattr(fuzzy, "adapt", lambda rate, d, g, S, rules=None, bound=None:
                        orig(rate, d, g, S, rules, 0.15))
    P, G = params.load(), gains_mod.load()
    b = np.float32(0.15)
    # the generator's form (only the pushed centres clamped) on the states the step accepts;
    # adaptation not frozen by the (mostly saturating) random vectors, so the rules push
    G = G.replace("afbs_quat", freeze_on_saturation=False)
    lib, w, nout = _build("afbs_quat", P, G, tmp_path)
    v = _vectors("afbs_quat", P, G, rng, 20_000)
    d, s = _run_both(lib, v, nout)
    assert mathlib.ulp(d, s).max() == 0
    centres, before = s[:, 4:4 + 27], np.abs(v[:, :27])
    assert np.abs(centres).max() == b and before.max() == b
    assert ((np.abs(centres) == b) & (before < b)).sum() > 100    # pushed past the bound: clamped
    # without the step's dt limit every centre is clamped: also a state outside the box
    loose = (fuzzy_rules.law_kernel("afbs_quat", P, G), fuzzy_rules.law_kernel("afbs_quat", P, G, sparse=False))
    assert not any(loose[0].contracting)
    lib, w, nout = _build("afbs_quat", P, G, tmp_path, pair=loose)
    v = _vectors("afbs_quat", P, G, rng, 20_000, valid=False)
    d, s = _run_both(lib, v, nout)
    assert mathlib.ulp(d, s).max() == 0
    assert np.abs(s[:, 4:4 + 27]).max() == b
    assert (np.abs(v[:, :27]) > 0.2).any()       # states outside the bound were clamped


def test_an_undeclared_change_of_the_centres_update_fails_generation(monkeypatch):
    from symquad.laws import common
    orig = common.StateRate.euler_step
    monkeypatch.setattr(common.StateRate, "euler_step",
                        lambda self, state, dt, ops=None: 0.5 * orig(self, state, dt))
    P, G = params.load(), gains_mod.load()
    with pytest.raises(ValueError, match="not keep"):
        fuzzy_rules.law_kernel("afbs_quat", P, G)


@pytest.mark.parametrize("law", ["afbs_quat", "afibs_euler"])
def test_a_wrong_sign_centres_update_fails_generation_with_the_default_gains(monkeypatch, law):
    """With freeze_on_saturation (default) the centres' step is 0 at most random points (a
    rotor clips), so the update-form check also runs on the same law with the step dt: the
    dense update with −gain while the recorder is told +gain must fail generation."""
    from symquad.laws import fuzzy
    G = gains_mod.load()
    assert G[law]["freeze_on_saturation"]

    def adapt(rate, decay, gain, S, rules=None, bound=None):
        for j in range(9):
            rate.add(decay, -gain, S[j], bound)
        if rules is not None:
            rules.adapt(S, decay, gain, bound)

    monkeypatch.setattr(fuzzy, "adapt", adapt)
    with pytest.raises(ValueError, match="not keep"):
        fuzzy_rules.law_kernel(law, params.load(), G)


def test_kernels_have_no_tau_and_count_clipped_rotors_as_an_integer():
    P, G = params.load(), gains_mod.load()
    for law in laws.LAWS:
        lk = fuzzy_rules.law_kernel(law, P, G)
        assert [n for n, _ in lk.kernel.outputs][:3] == ["omega", "x_next", "n_sat"]
        c = fuzzy_rules.kernel_c(lk)
        assert "uint8_t *n_sat" in c and "tau" not in c
        assert c.count("sqrtf(") == (5 if "euler" in law else 4)
        assert ("symquad_atan2f(" in c) == ("euler" in law) and "atan2f(" not in c.replace("symquad_atan2f(", "")
        assert "asinf" not in c


def test_shared_atan2_error_in_ulp(tmp_path):
    """|atan2 − correctly rounded| ≤ ATAN2_MAX_ULP over 1M inputs across the finite range
    (every direction at radii 2^-60…2^60, random bit patterns, axes, zeros, octant edges)."""
    r = mathlib.measure_atan2_ulp(tmp_path)
    assert r["n"] > 1_000_000
    assert r["max_ulp"] <= mathlib.ATAN2_MAX_ULP
    assert r["max_ulp"] >= 1            # a polynomial: not correctly rounded everywhere
    assert r["exact_fraction"] > 0.75
    lib = mathlib.host_library(tmp_path)
    z = np.float32(0.0)
    got = mathlib.atan2_host(lib, np.array([z, -z, z, -z, 1, -1], np.float32),
                             np.array([z, z, -z, -z, 0, 0], np.float32))
    assert np.array_equal(np.signbit(got[:4]), [False, True, False, True])
    assert got[2] == np.float32(np.pi) and got[3] == -np.float32(np.pi)
    assert got[4] == np.float32(np.pi / 2) and got[5] == -np.float32(np.pi / 2)



LAZY_STATE_MAX_ULP = 4
"""Stated bound of the lazily decayed centres (η̂' = s'·x', codegen/fuzzy_rules.py
_lazy_update_block) against the dense update keep·η̂ + push·w: ulp of the largest of |η̂|, |η̂'|
and 2^-20 (the operands' roundings; a centre near 0 is absolutely as close)."""


LAZY_OTHER_MAX_ULP = 64
"""Stated bound of the other state entries (the ξ̂ updates read the estimates f̂)."""


def _lazy_lib(law, P, G, tmp_path):
    """Host library: per row the dense kernel on η̂ = s·x and the lazy kernel on (x, s) in place."""
    lazy = fuzzy_rules.law_kernel(law, P, G, dt_max=generate.LIMITS["dt_max"])
    # the dense form through the same stage 2 (its reassociating rewrites included): what
    # differs is the lazy decay (graph_passes tests the rewrites, verify-firmware the whole step)
    dense = fuzzy_rules.law_kernel(law, P, G, sparse=False)
    n = laws.MODULES[law].N_STATE
    assert lazy.lazy and lazy.scale == n
    lazy.kernel.name, dense.kernel.name = "k_lazy", "k_dense"
    nr = len(laws.MODULES[law].REF)
    w, nout = n + 1 + 7 + nr + 1 + 4 + 1, 2 * n + 11
    decode = "".join(f"    for (k = {a}; k < {b}; ++k) eta[k] = x[{n}] * x[k];\n"
                     for a, b in fuzzy_rules.ranges(lazy.centres))
    src = ["#include <math.h>", "#include <stdint.h>", "#include <string.h>", c_printer.PRELUDE,
           mathlib.source_for({"atan2"}), fuzzy_rules.kernel_c(lazy, with_library=False),
           fuzzy_rules.kernel_c(dense, with_library=False), f"""
void run(const float *v, float *out, long m)
{{
  long i;
  for (i = 0; i < m; ++i) {{
    const float *x = v + i * {w}, *u = x + {n + 1};
    float eta[{n}], *o = out + i * {nout}, *ol = o + {n + 5}, *xl = ol + 4;
    uint8_t ns;
    int k;
    for (k = 0; k < {n}; ++k) eta[k] = x[k];
{decode}    k_dense(eta, u, u + 7, u + 7 + {nr}, u + 8 + {nr}, u + 12 + {nr}, o, o + 4, &ns);
    o[{n + 4}] = (float)ns;
    memcpy(xl, x, sizeof(float) * {n + 1});     /* the state written in place, as the step runs it */
    k_lazy(xl, u, u + 7, u + 7 + {nr}, u + 8 + {nr}, u + 12 + {nr}, ol, xl, &ns);
    xl[{n + 1}] = (float)ns;
  }}
}}
"""]
    lib = compiled.compile_c("\n".join(src), tmp_path, f"lazy_{law}", ("-Wno-unused-function",))
    return lib, lazy, n, nout


@pytest.mark.parametrize("law", ["afbs_quat", "afibs_euler"])
def test_lazily_decayed_centres_equal_the_dense_update_within_the_stated_bound(law, tmp_path, rng):
    """100k vectors, scales s of 1, of [1/2, 1] and just above 1/2 (the step renormalises):
    Ω within 0.01 rad/s of the dense form (a rounding of Ω² near 0 through the square root) and the same clipped-rotor count, every decoded centre
    within LAZY_STATE_MAX_ULP and within its bound, the other state entries within
    LAZY_OTHER_MAX_ULP, and the next scale in [1/2, 1]."""
    P, G = params.load(), gains_mod.load()
    G = G.replace(law, freeze_on_saturation=False)     # the centres move on every row
    lib, lazy, n, nout = _lazy_lib(law, P, G, tmp_path)
    v = _vectors(law, P, G, rng, 100_000)
    m = len(v)
    s = np.ones(m, F32)
    s[m // 3:2 * m // 3] = rng.uniform(0.5, 1.0, 2 * m // 3 - m // 3)
    s[2 * m // 3:] = np.nextafter(F32(0.5), F32(1))
    c = lazy.centres
    x = v[:, :n].copy()
    x[:, c] = (x[:, c] / s[:, None]).astype(F32)
    bound = F32(lazy.bases[0].bound)
    mb = (F32(fuzzy_rules.bound_prime(bound)) * (F32(1) / s)).astype(F32)
    x[:, c] = np.clip(x[:, c], -mb[:, None], mb[:, None])        # a state state_ok accepts
    rows = np.ascontiguousarray(np.c_[x, s, v[:, n:]], F32)
    out = np.empty((m, nout), F32)
    fp = ctypes.POINTER(ctypes.c_float)
    lib.run(rows.ctypes.data_as(fp), out.ctypes.data_as(fp), ctypes.c_long(m))
    d_om, d_st, d_ns = out[:, :4], out[:, 4:4 + n], out[:, n + 4]
    l_om, l_x, l_s, l_ns = out[:, n + 5:n + 9], out[:, n + 9:2 * n + 9], out[:, 2 * n + 9], out[:, 2 * n + 10]
    fin = np.isfinite(out).all(axis=1)
    assert fin.mean() > 0.99
    assert np.abs(d_om[fin] - l_om[fin]).max() <= 0.01    # the issue-11 criterion (sqrt near 0)
    assert (d_ns[fin] == l_ns[fin]).mean() > 0.999
    eta = (l_x[:, c] * l_s[:, None]).astype(F32)
    eta_in = (x[:, c] * s[:, None]).astype(F32)
    scale = np.maximum(np.maximum(np.abs(d_st[:, c]), np.abs(eta_in)), F32(2.0 ** -20))
    err = np.abs(eta[fin] - d_st[fin][:, c]) / np.spacing(scale[fin])
    assert err.max() <= LAZY_STATE_MAX_ULP, err.max()
    assert np.abs(eta[fin]).max() <= bound
    other = [i for i in range(n) if i not in set(c)]
    # the rest reads the estimates f̂ = s·Σ x w (rounded apart from Σ (s x) w): within a bound
    assert mathlib.ulp(l_x[fin][:, other], d_st[fin][:, other]).max() <= LAZY_OTHER_MAX_ULP
    assert ((l_s[fin] >= 0.5) & (l_s[fin] <= 1)).all()
    renorm = fin & (s == np.nextafter(F32(0.5), F32(1)))
    assert (l_s[renorm] > 0.99).mean() > 0.9          # doubled back from just below 1/2


def test_atan_polynomial_is_the_documented_fit():
    """ATAN_P is fit_atan_p(3, 1/4) (Lawson's reweighted least squares), of relative error
    1.4e-8 on |t| <= 1/4, also with the coefficients rounded to float32; the same fit of
    degree 2 is 90 times worse (the three coefficients are needed)."""
    c = mathlib.fit_atan_p(3, mathlib.ATAN_BOUND)
    assert np.allclose(c, mathlib.ATAN_P, rtol=1e-7, atol=0)
    e = mathlib.atan_p_rel_error(mathlib.ATAN_P, mathlib.ATAN_BOUND)
    assert 1.3e-8 < e < 1.45e-8
    e32 = mathlib.atan_p_rel_error([float(np.float32(x)) for x in mathlib.ATAN_P], mathlib.ATAN_BOUND)
    assert e32 < 1.6e-8
    assert mathlib.atan_p_rel_error(mathlib.fit_atan_p(2, mathlib.ATAN_BOUND), mathlib.ATAN_BOUND) > 1e-6
    # beyond the domain the error grows: the reduction must keep |t_r| <= 1/4
    assert mathlib.atan_p_rel_error(mathlib.ATAN_P, 1 / 3) > 1e-7


def test_atan2_at_the_interval_boundaries(tmp_path):
    """≤ ATAN2_MAX_ULP within 5 float steps of t = 1/4, 1/2, 3/4, 1 and of the upper test's
    bit-pattern switch (t ≈ 0.72) at radii 2^-140…2^127.9
    (subnormal to the exponent-field scaling) in all octants, and on every float y of
    t ∈ (1/4, 0.2565] at x = 1, 1.5 (the middle interval's largest error: its result falls
    below 0.25)."""
    r = mathlib.measure_atan2_ulp(tmp_path, inputs=mathlib.boundary_inputs(4096, ulps=5))
    # correctly rounded on 71 % of them (95 % with B split in two floats, one add more on
    # every path but the first: the speed of issue 27's banked attitudes)
    assert r["n"] > 1_500_000 and r["max_ulp"] <= mathlib.ATAN2_MAX_ULP and r["exact_fraction"] > 0.7
    for xv in (1.0, 1.5):
        a, b = (np.float32(v * xv).view(np.uint32) for v in (0.25, 0.2565))
        y = np.arange(a, b + 1, dtype=np.uint32).view(np.float32)
        x = np.full_like(y, xv)
        r = mathlib.measure_atan2_ulp(tmp_path, inputs=(y, x))
        assert r["max_ulp"] == mathlib.ATAN2_MAX_ULP       # the bound is reached here, not exceeded


def test_atan2_non_finite_inputs_give_nan_or_the_limit(tmp_path):
    lib = mathlib.host_library(tmp_path)
    inf, big = np.float32(np.inf), np.float32(3e38)
    y = np.array([1, big, -big, 0, inf, -inf, inf, big, inf, np.nan, 1, inf], np.float32)
    x = np.array([inf, inf, -inf, -inf, 1, big, -big, np.nan, inf, 1, np.nan, np.nan], np.float32)
    got = mathlib.atan2_host(lib, y, x)
    pi, h = np.float32(np.pi), np.float32(np.pi / 2)
    assert got[:7].tolist() == [0.0, 0.0, -pi, pi, h, -h, h]
    assert np.isnan(got[7:]).all()


def test_atan2_avr_bits_equal_host_bits_in_every_interval(tmp_path):
    """The AVR build (simavr) of ATAN2 computes the host's bits on t near 0, 1/4, 0.3, 1/2,
    3/4, 0.8, 1 in all eight octants, subnormal and ≥ 2^126 radii included."""
    t = np.array([1e-5, 0.2, 0.25, 0.2500001, 0.3, 0.5, 0.68, 0.7, 0.72, 0.74, 0.76, 0.75,
                  0.7500001, 0.8, 1.0], np.float64)
    rad = np.array([1.0, 3.7e-41, 1.5e38])
    d = np.repeat(rad, t.size)
    n = (np.tile(t, rad.size) * d).astype(np.float32)
    d = d.astype(np.float32)
    y = np.concatenate([n, d, -n, -d, n, d, -n, -d])
    x = np.concatenate([d, n, d, n, -d, -n, -d, -n])
    cycles, out = mathlib.avr_atan2_cycles(tmp_path, y, x)
    host = mathlib.atan2_host(mathlib.host_library(tmp_path), y, x)
    assert len(cycles) == y.size and min(cycles) > 0
    assert np.array_equal(out.view(np.uint32), host.view(np.uint32))
