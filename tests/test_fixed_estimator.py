"""The estimators' fixed-point backend (codegen/fixed_estimator.py, issue 23): Mahony.

The computed per-update bound on |q_fixed − q_exact| (and on the bias, the rate and |q|² − 1)
holds on 1e6 valid vectors; the interval analysis contains every value of the accepted box and
every format holds it; the host build with -fsanitize=undefined -ftrapv runs valid, box-edge and
corrupt vectors without a report; host and AVR (simavr) give the same bits; the statuses are the
float update's; a long run never leaves |q|² = 1 ± 1e-5; the closed loop with the fixed estimator
settles within 1 % of the float estimator's.
"""
from __future__ import annotations

import ctypes
import math
import shutil

import numpy as np
import pytest

from symquad import compiled
from symquad import params as params_mod
from symquad.codegen import estimator_c, fixed_est_check as FC, fixed_estimator as FE, generate
from symquad.laws import gains as gains_mod

EST = "mahony"
needs_avr = pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="avr-gcc not installed")
MEAS_DT = 2 | 32          # SYMQUAD_ERR_MEAS | SYMQUAD_ERR_DT: the kernel did not run


@pytest.fixture(scope="module")
def P():
    return params_mod.load()


@pytest.fixture(scope="module")
def G():
    return gains_mod.load()


@pytest.fixture(scope="module")
def fixed_files(P, G):
    return generate.render(P, G.with_backend("fixed"), budget=False)


@pytest.fixture(scope="module")
def float_files(P, G):
    return generate.render(P, G, budget=False)


@pytest.fixture(scope="module")
def fe(P, G):
    return FE.fixed_estimator(EST, P, G, generate.LIMITS)


def test_float_is_the_default_and_the_fixed_file_carries_the_bound(float_files, fixed_files, fe):
    assert "fixed-point" not in float_files[f"src/symquad_{EST}.c"]
    text = fixed_files[f"src/symquad_{EST}.c"]
    line = next(ln for ln in text.splitlines() if "computed bound per update" in ln)
    printed = float(line.split("<=")[1].split()[0])
    assert printed == pytest.approx(fe.q_bound(), rel=1e-2)
    assert "sqrtf" not in text and "1.0f /" not in text        # integer 1/sqrt, no float island
    # Madgwick (fmin of the gradient's floor, two square roots) stays float32 in this backend
    assert "fixed-point" not in fixed_files["src/symquad_madgwick.c"]


def test_rsqrt_table_within_its_computed_error(tmp_path):
    """symquad_fx_rsqrt(y, d0) against 1/√(y 2^-n) on the host: relative error ≤ RSQRT_REL + the
    final floor, for radicands of every normalisation shift, the table's ends included."""
    src = ("#include <stdint.h>\n" + FE.rsqrt_c() +
           "\nint32_t rs(uint32_t y, int d0) { return symquad_fx_rsqrt(y, (int8_t)d0); }\n")
    lib = compiled.compile_c(src, tmp_path, "rsqrt")
    lib.rs.restype = ctypes.c_int32
    lib.rs.argtypes = [ctypes.c_uint32, ctypes.c_int]
    rng = np.random.default_rng(5)
    n, m = 20, 33                        # x = y 2^-20 (|a|^2 of Q.21 halved), result Q.33
    ys = np.concatenate([rng.integers(1, 2 ** 31, 4000), 2 ** rng.integers(0, 31, 200),
                         [1, 2, 3, 2 ** 30, 2 ** 31 - 1, 0x3FFFFFFF, 0x40000000]]).astype(np.int64)
    worst = 0.0
    for y in ys:
        x = int(y) * 2.0 ** -n
        want = 1 / math.sqrt(x)
        d0 = 31 - m - n // 2
        if want * 2.0 ** m >= 2 ** 31:
            continue
        got = lib.rs(int(y), d0) * 2.0 ** -m
        err = abs(got - want)
        assert err <= want * FE.RSQRT_REL + 2.0 ** -m, (int(y), got, want)
        worst = max(worst, err / want)
    assert worst > FE.RSQRT_REL / 4           # the computed error is not vacuous


def test_formats_hold_every_value_of_the_accepted_box(P, G, fe):
    """Every IR value of 200k inputs of the accepted box (|q_i| up to the box, non-unit q, rates
    and dt to their limits, |a_i| below the gate's bound) lies in the format pass's interval, and
    its int32 holds it with its error."""
    k = estimator_c.kernel(EST, P, G)
    first = fe.box_formats
    rng = np.random.default_rng(6)
    n = 200_000
    box = FE.state_box(EST, P, G, generate.LIMITS, valid=False)
    X = np.zeros((n, FC.N_IN))
    for (i, j), r in box.items():
        col = {0: 0, 1: 7, 2: 10, 3: 13}[i] + j
        X[:, col] = rng.uniform(r.lo, r.hi, n)
    X[: n // 10, 0:4] = np.sign(X[: n // 10, 0:4]) * box[(0, 0)].hi       # the box's corners
    X = X.astype(np.float32).astype(np.float64)
    cols = {0: X[:, 0:7], 1: X[:, 7:10], 2: X[:, 10:13], 3: X[:, 13:14]}
    w = {}
    v = lambda a: np.float64(a.value) if a.is_const() else w[a.value]    # noqa: E731
    checked = 0
    n_slot = FE._n_slot(k)
    band = (1 + FE.est_mod.common.VALID_E[0], 1 + FE.est_mod.common.VALID_E[1])
    for ins in k.body:
        if ins.op == "output":
            continue
        if ins.op == "input":
            w[ins.out] = cols[ins.args[0]][:, ins.args[1]]
        else:
            a = [v(x) for x in ins.args]
            w[ins.out] = {"add": lambda: a[0] + a[1], "sub": lambda: a[0] - a[1], "mul": lambda: a[0] * a[1],
                          "mulpow2": lambda: a[0] * a[1], "sq": lambda: a[0] * a[0],
                          "fmax": lambda: np.maximum(a[0], a[1]), "clamp_abs": lambda: np.clip(a[0], -a[1], a[1]),
                          "select_flag": lambda: np.where(a[0] != 0, a[1], 0.0),
                          "lt": lambda: (a[0] < a[1]) * 1.0, "and": lambda: ((a[0] != 0) & (a[1] != 0)) * 1.0,
                          "sqrt": lambda: np.sqrt(a[0]), "inv": lambda: 1 / a[0],
                          "div": lambda: a[0] / a[1]}[ins.op]()
            w[ins.out] = np.broadcast_to(w[ins.out], (n,))
        if ins.out in first.vals:
            f = first.vals[ins.out]
            assert f.rng.lo <= w[ins.out].min() and w[ins.out].max() <= f.rng.hi, (ins, f.rng)
            assert f.mag * 2.0 ** f.n < 2.0 ** 31
            checked += 1
        if ins.out == n_slot:       # the Taylor factor reads n saturated to the kept interval
            w[ins.out] = np.clip(w[ins.out], *band)
    assert checked > 100


def test_bound_holds_on_a_million_vectors(fe):
    """Measured max errors of the fixed update against the exact one ≤ the computed bounds on 1e6
    valid vectors (hover, envelope, gate edges, long dt); |q|² of every output within 1 ± 1e-5;
    the bounds are not vacuous where the analysis is tight (observed ratios: q 0.035 — the
    interval analysis cannot see |v × v̂| ≤ |v| |v̂| —, bias 0.16, rate 0.9, |q|² 0.9)."""
    m = FC.measure(EST, 1_000_000, seed=23)
    got, b = m["measured"], m["bound"]
    assert got["statuses"] == [0, 1] and got["accel_skipped"] > 50_000
    for key in ("q", "bias", "omega", "norm2"):
        assert got[key] <= b[key], (key, m)
    assert got["norm2"] <= 1e-5 and b["norm2"] <= 1e-5
    assert m["ratio"]["omega"] > 0.5 and m["ratio"]["norm2"] > 0.5 and m["ratio"]["bias"] > 0.1
    assert got["gate_differs"] <= 10             # only within gate_margin of a threshold
    assert b["q"] == pytest.approx(fe.q_bound())


def test_sanitizers_report_nothing(fixed_files, P, G, tmp_path):
    """-fsanitize=undefined (no recovery) and -ftrapv on valid, corrupt and box-edge vectors:
    exit 0, nothing on stderr (no signed overflow, no invalid shift); every output finite."""
    exe = FC.build_host_exe(fixed_files, EST, tmp_path, ["-fsanitize=undefined", "-fno-sanitize-recover=all",
                                                         "-ftrapv"])
    X = FC.sample(EST, 100_000, 7, P, G)
    edge = X[:20_000].copy()
    qb = np.float32(FE.q_box(EST))
    edge[:, 0:4] = np.sign(edge[:, 0:4]) * qb                  # |q_i| at the box: |q|^2 = 4 n_hi
    edge[::2, 10:13] = np.sign(edge[::2, 10:13]) * np.nextafter(np.float32(FE.accel_hi(EST, P, G)), 0)
    edge[:, 7:10] = np.sign(edge[:, 7:10]) * np.float32(generate.LIMITS["rate_max"])
    edge[:, 13] = np.float32(generate.LIMITS["dt_max"])
    X = np.concatenate([X, FC.corrupt(X[:50_000], 8), edge])
    Y, r = FC.exe_run(exe, X, tmp_path)
    assert r.returncode == 0 and r.stderr == "", r.stderr[:2000]
    assert np.isfinite(Y).all()


def test_statuses_are_the_float_updates(fixed_files, float_files, P, G, tmp_path):
    """On valid and corrupt vectors the fixed update returns the float update's status bits
    (NaN/inf, rates beyond the gyro range, dt, corrupt states, the gate); where the kernel did
    not run (an input rejected) the outputs and the state are the float update's bit for bit;
    where it ran, q within the fixed bound plus float32's rounding of the float update."""
    (tmp_path / "fx").mkdir()
    (tmp_path / "fl").mkdir()
    lx, ll = FC.build_host(fixed_files, EST, tmp_path / "fx"), FC.build_host(float_files, EST, tmp_path / "fl")
    X = FC.corrupt(FC.sample(EST, 60_000, 9, P, G), 10)
    Yx, Yl = FC.host_run(lx, X), FC.host_run(ll, X)
    sx, sl = Yx[:, 7].astype(int), Yl[:, 7].astype(int)
    assert (sx == sl).all()
    assert {1, 2, 32, 256} <= set(np.unique(sl).tolist())
    rej = (sl & MEAS_DT) != 0
    assert rej.sum() > 10_000
    assert (Yx[rej].view(np.uint32) == Yl[rej].view(np.uint32)).all()
    ran = ~rej
    dq = np.linalg.norm(Yx[ran, 0:4].astype(np.float64) - Yl[ran, 0:4], axis=1)
    assert dq.max() <= FE.fixed_estimator(EST, P, G, generate.LIMITS).q_bound() + 1e-6


@needs_avr
def test_host_and_avr_identical(fixed_files, P, G, tmp_path):
    """The same vectors (valid, box-edge and corrupt: NaN and ±inf as bit patterns) through the
    generated update on the host and on the ATmega2560 in simavr: identical output and state bits."""
    X = FC.sample(EST, 240, 11, P, G)
    X = np.concatenate([X, FC.corrupt(X[:120], 12)])
    (tmp_path / "h").mkdir()
    (tmp_path / "a").mkdir()
    Yh = FC.host_run(FC.build_host(fixed_files, EST, tmp_path / "h"), X)
    Ya, _cycles = FC.avr_run(fixed_files, EST, X, tmp_path / "a")
    assert Ya.shape == Yh.shape
    assert (Ya.view(np.uint32) == Yh.view(np.uint32)).all()


def test_long_run_stays_unit_and_is_never_reset(P, G):
    """200,000 consecutive updates (5 s of motion repeated, noisy gyro and accelerometer, the gate
    opening and closing) through the compiled fixed update: |q|² within 1 ± 1e-5 after every
    update, no SYMQUAD_ERR_STATE (the update's own output is always a state it accepts)."""
    est = compiled.load_estimator(EST, P, G.with_backend("fixed"))
    rng = np.random.default_rng(13)
    dt = 1.0 / G.rate_hz
    worst = 0.0
    for k in range(200_000):
        t = k * dt
        gyro = [3 * math.sin(0.7 * t), 2 * math.cos(1.3 * t), 5 * math.sin(0.2 * t)] + rng.normal(0, 0.05, 3)
        accel = np.array([0, 0, float(P.g)]) * (1 + 0.8 * math.sin(0.05 * t)) + rng.normal(0, 0.5, 3)
        q, _, st = est.update(gyro, accel, dt)
        assert st in (0, 1), (k, st)
        worst = max(worst, abs(float(np.dot(q, q)) - 1))
    assert worst <= 1e-5


@pytest.mark.parametrize("law, law_backend", [("bs_quat", "float"), ("bs_quat", "fixed"), ("bs_euler", "float"),
                                               ("afbs_quat", "float"), ("afbs_quat", "fixed"), ("afibs_euler", "float")])
def test_closed_loop_with_the_fixed_estimator_settles_as_with_the_float_one(P, G, law, law_backend):
    """regulate through the IMU model and the compiled estimator of each backend, every law (its
    compiled float32 step; bs_quat's and afbs_quat's fixed steps too): every
    axis's settle time within 1 % of the float estimator's."""
    from symquad import closedloop as cl
    m = {}
    ctrl = compiled.load(law, P, G.with_backend(law_backend))
    for b in ("float", "fixed"):
        est = compiled.load_estimator(EST, P, G.with_backend(b))
        m[b] = cl.run(law, "regulate", 5.0, params=P, gains=G, controller=ctrl, estimator=est).metrics()
    for axis, a in m["float"]["axes"].items():
        f, x = a["settle_s"], m["fixed"]["axes"][axis]["settle_s"]
        assert math.isfinite(f) and abs(x - f) <= 0.01 * f, (axis, f, x)


@needs_avr
def test_avr_mul16_is_the_exact_product(tmp_path):
    """symquad_fx_mul16 on the AVR (the inline MULS/MUL/MULSU sequence) = a b exactly, and
    symquad_fx_hi the floor of x / 2^16, for extreme and random operands."""
    from symquad.codegen import avr
    rng = np.random.default_rng(14)
    ext = [0, 1, -1, 32767, -32768, 255, -256, 256, 12345, -12345, 0x7F00, -0x00FF]
    pairs = [(a, b) for a in ext for b in ext] + [tuple(int(x) for x in rng.integers(-2 ** 15, 2 ** 15, 2))
                                                  for _ in range(150)]
    xs = [int(x) for x in rng.integers(-2 ** 31, 2 ** 31, len(pairs))]
    src = tmp_path / "m16.c"
    src.write_text(f"""\
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <stdint.h>
{FE.MUL16_C}
static const int16_t A[{len(pairs)}] = {{{", ".join(str(p[0]) for p in pairs)}}};
static const int16_t B[{len(pairs)}] = {{{", ".join(str(p[1]) for p in pairs)}}};
static const int32_t X[{len(pairs)}] = {{{", ".join(f"({x}L)" if x != -2 ** 31 else "(-2147483647L - 1)" for x in xs)}}};
volatile int32_t bench_out[2];
int main(void)
{{
  uint16_t i;
  for (i = 0; i < {len(pairs)}U; ++i) {{
    int16_t a = A[i], b = B[i];
    GPIOR0 = 1;
    bench_out[0] = symquad_fx_mul16(a, b);
    GPIOR0 = 2;
    bench_out[1] = symquad_fx_hi(X[i]);
    GPIOR0 = 3;
  }}
  cli();
  sleep_enable();
  sleep_cpu();
  return 0;
}}
""")
    elf = tmp_path / "m16.elf"
    avr.compile_elf([src], elf, werror=False)
    steps, _ = avr.simulate(elf)
    assert len(steps) == len(pairs)
    for (a, b), x, st in zip(pairs, xs, steps):
        got = np.frombuffer(st["out"], "<i4").tolist()
        assert got == [a * b, x >> 16], (a, b, x)
    assert max(s["cycles"] for s in steps) < 40        # inline: no call


def test_project_fuzzer_passes_with_the_fixed_estimator(tmp_path):
    """`symquad fuzz`'s estimator harness (ASan + UBSan, NaN/inf/huge/denormal samples, corrupt
    states, long noisy runs, 1e6 cases) on the tree with [control] backend = "fixed": 0 non-finite
    outputs, |q|² within 1 ± 1e-5 after every update, the expected statuses, no sanitizer report."""
    from symquad import fuzz
    g = tmp_path / "fixed_gains.toml"
    g.write_text(gains_mod.DEFAULT_PATH.read_text().replace("[control]\n", '[control]\nbackend = "fixed"\n', 1))
    assert gains_mod.load(g).backend == "fixed"
    res = fuzz.run_estimators(1_000_000, gains_path=g)
    assert fuzz.estimators_passed(res), res
    assert res[EST]["norm_violations"] == 0 and res[EST]["sanitizer_errors"] == 0


def test_the_cost_table_decides_the_form_of_one_over_sqrt(P, G):
    """1/√|a|² is the integer table when the target's cost table prices the float island (sqrt +
    div) higher, as the ATmega2560's does; a table pricing it lower is refused by name."""
    from symquad.codegen import fixedpoint, targets
    form, table, island = FE.rsqrt_choice(targets.get("atmega2560").costs)
    assert form == "table" and island > 3 * table
    _, header, _ = FE.code(EST, P, G, generate.LIMITS, targets.get("atmega2560").costs)
    assert f"1 table 1/sqrt ({table} cycles, the cost table's float island {island})" in header[0]
    with pytest.raises(fixedpoint.FixedError, match="float island of 1/sqrt"):
        FE.code(EST, P, G, generate.LIMITS, {"sqrt": 50, "div": 50, "add": 10})


def test_a_constant_over_the_square_root_is_the_table_times_the_constant(P, G, fe):
    """Mahony's 2 k_P/|a| (one float division of the constant, symquad/estimators/mahony.py) is,
    in fixed point, the table's 1/√|a|² and then the product by 2 k_P; a division of anything but
    a constant by a square root is refused by name."""
    import dataclasses
    from symquad import estimators as est_mod
    from symquad.codegen import fixedpoint
    k = estimator_c.kernel(EST, P, G)
    div = [ins for ins in k.body if ins.op == "div"]
    assert len(div) == 1 and div[0].args[0].is_const()
    assert div[0].args[0].value == pytest.approx(2 * est_mod.estimator_gains(EST, P, G)["k_P"])
    s = div[0].out
    assert any(ln.startswith(f"x{s}r = symquad_fx_rsqrt(") for ln in fe.lines)
    assert any(ln.startswith(f"x{s} = symquad_fx_mul") and f"(x{s}r, " in ln for ln in fe.lines)
    sq = next(ins for ins in k.body if ins.op == "sqrt")
    bad = dataclasses.replace(k, body=[dataclasses.replace(ins, args=(sq.args[0], ins.args[1]))
                                       if ins is div[0] else ins for ins in k.body])
    with pytest.raises(fixedpoint.FixedError, match="a division other than a constant over a sqrt"):
        FE.fixed_estimator(EST, P, G, generate.LIMITS, bad)


def test_the_bound_at_the_control_rate_keeps_its_resolution(P, G, fe):
    """dt stays out of Mahony's correction c = (k a) × (v̂/2) (it enters in the bias step and in
    dt w/2): the per-update bound at the control period, 2.0e-6, is the 49-multiplication form's
    (2.0e-6); with dt/2 folded into k (the reverted form of commit 1594763) the formats, chosen
    over dt up to dt_max, lose resolution at the control rate and the bound is 1.6e-5."""
    acc = FE.accumulation(EST, P, G, generate.LIMITS, FE.fixed_estimator(EST, P, G, generate.LIMITS))
    assert acc.q_bound_at_rate <= 3e-6
    assert acc.q_bound_at_rate < 0.1 * fe.q_bound()
