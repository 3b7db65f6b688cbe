"""The fixed-point backend of the estimators: formats from an interval analysis, integer C, a
sound bound on |q_fixed − q_exact| per update (issue 23, the estimator part).

The laws' backend (codegen/fixedpoint.py) handles the laws' operations; the estimators' kernels
(codegen/estimator_c.py, stage 2 of the registry's symbolic update) have more: the accelerometer
gate (compares and a logical and), the selects of the skipped correction, the clamps of the bias
and the increment, and 1/√|a|².  This module builds the fixed program of such a kernel with the
same pieces (fixedpoint's formats ``frac_bits``, constants ``norm_const``, its 32 × 32 → 32-bit
window products ``symquad_fx_mul_s`` on the AVR's hardware multiplier and its float → Q input
conversion ``symquad_fx_in``), plus what the estimators need:

* **1/√x** (the fused ``sqrt`` + ``inv`` of the accelerometer's norm, or ``c/sqrt`` of a constant c:
  the same, then a product by c): integer, a table of
  1/√t over the top byte of the normalised radicand and linear in the next 16 bits
  (:func:`rsqrt_c`, relative error :data:`RSQRT_REL`, computed from the table); the float island
  ``sqrtf`` + division costs sqrt + div of the cost table (≈ 960 cycles) against ≈ 250.
* **Selects and clamps**: integer compares in the value's format; the clamp is 1-Lipschitz, so
  its error is the operand's plus the rounding of its constant.
* **Gate compares**: integer compares of the fixed |a|² with the thresholds in its format.
* **Outputs**: int32 → float (``(float)X`` rounds to nearest, then an exact 2⁻ⁿ on the
  exponent): the estimator's ABI (float state, float outputs) is that of the float backend, the
  update's checks and statuses are the same code (estimator.c.j2).

**Two analyses.**  The formats come from the *box* the update lets into the kernel (the input
checks of estimator.c.j2: |q_i| ≤ √n_hi — a larger component makes |q|² > n_hi, a state the float
update resets as well —, |b_i| ≤ bias_max, |ω_i| ≤ rate_max, |a_i| < a_hi = the gate's upper bound
× g — a larger component closes the gate of the float update, the fixed update zeroes the sample
and the gate closes the same way —, 0 < dt ≤ dt_max): no value can overflow its int32 for any
input the update accepts, by construction.  The **bound** is computed on the *valid* domain: the
states the update writes (|q|² within 1 ± 2·NORM_TOLERANCE), where |q̃|² is known from the
increment's structure (common.e_range: Mahony's q ⊗ (0, u) ⊥ q), the same formats.  "Exact" is the
real-number evaluation of the same update on the same float inputs with the generator's (double)
constants; the bound holds wherever the fixed and the exact gate agree (they differ only for |a|²
within the gate threshold's error ``gate_margin`` of a threshold: a shell of relative width
~1e-8, where the float32 update differs from the exact one as well).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from symquad import estimators as est_mod

from . import estimator_c, fixedpoint as FP, graph
from .intervals import Interval

ZERO = Interval(0.0, 0.0)


def _sym(m: float) -> Interval:
    m = FP._u(abs(m))
    return Interval(-m, m)


def _emag(e: Interval) -> float:
    return max(abs(e.lo), abs(e.hi))


# ---- 1/sqrt ------------------------------------------------------------------------------------

def rsqrt_table() -> list[int]:
    """R[j] = round(2^15 / √((j + 64)/256)) − 2^15, j = 0..192 (1/√t for t = i/256, i = 64..256)."""
    return [round(2.0 ** 15 / math.sqrt((j + 64) / 256.0)) - 2 ** 15 for j in range(193)]


def _rsqrt_table_error() -> float:
    """A bound on |2^15/√t − r| in units of r (t = Y 2^-32 in [1/4, 1), i its top byte, f the
    next 16 bits, r = A_i − floor((A_i − A_{i+1}) f 2^-16), A = 2^15 + R): the chord of the convex
    1/√t lies above it by at most its largest gap (at the point where the slope is the chord's),
    the rounded entries move the chord by ≤ 1/2, the floor adds < 1, the 8 low bits of Y left out
    move 2^15/√t by < 2^15 · ½ t^(-3/2) · 2^-24 ≤ 2^15 · 4 · 2^-24."""
    worst = 0.0
    for i in range(64, 256):
        a, b = i / 256.0, (i + 1) / 256.0
        ga, gb = 2.0 ** 15 / math.sqrt(a), 2.0 ** 15 / math.sqrt(b)
        slope = (gb - ga) / (b - a)                       # < 0
        ts = (-2.0 * slope / 2.0 ** 15) ** (-2.0 / 3.0)  # g'(t) = −2^14 t^-1.5 = slope
        ts = min(max(ts, a), b)
        chord = ga + slope * (ts - a)
        worst = max(worst, chord - 2.0 ** 15 / math.sqrt(ts))
    return worst * (1 + 1e-9) + 0.5 + 1.0 + 2.0 ** 15 * 4 * 2.0 ** -24


RSQRT_REL = FP._u(_rsqrt_table_error() / 2.0 ** 15)
"""|r 2^-15 − 1/√t| ≤ this × 1/√t (1/√t ≥ 1 on [1/4, 1))."""

RSQRT_CYCLES = 260
"""symquad_fx_rsqrt on the AVR, the call included (the normalisation's four constant-shift steps,
two table reads, one 16 × 16 product, the output shift): the cost the choice below compares."""


def rsqrt_choice(costs: dict) -> tuple[str, int, int]:
    """("table" | "island", table cycles, the float island's: int32 → float, sqrtf and a division
    at the cost table's prices, and the float → Q conversion of the result)."""
    island = int(costs.get("sqrt", 483) + costs.get("div", 481) + 2 * costs.get("add", 118))
    return ("table" if RSQRT_CYCLES < island else "island"), RSQRT_CYCLES, island


def pow2(c: float) -> int | None:
    """k when c = ±2^k exactly (a change of format, no instruction), else None."""
    if c == 0 or not math.isfinite(c):
        return None
    m, e = math.frexp(abs(c))
    return e - 1 if m == 0.5 else None


def norm_const16(c: float) -> tuple[int, int]:
    """c = K·2⁻ᵉ with 2^14 ≤ |K| < 2^15 (K rounded to nearest): (K, e)."""
    e = 14 - math.floor(math.log2(abs(c)))
    K = round(c * 2.0 ** e)
    while abs(K) >= 2 ** 15:
        e -= 1
        K = round(c * 2.0 ** e)
    return K, e


MUL16_C = """\
/* the high word of an int32 (floor(x / 2^16)) and the exact signed 16 x 16 -> 32 product: on the
 * AVR four hardware multiplies (MULS, MUL, two MULSU; Atmel AVR201), inline */
#define symquad_fx_hi(x) ((int16_t)((x) >> 16))
/* rounded to nearest: floor((x + 2^15) / 2^16), for |x| + 2^15 < 2^31 (the analysis checks it) */
#define symquad_fx_hir(x) ((int16_t)(((x) + 32768L) >> 16))
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((always_inline))
#endif
static inline int32_t symquad_fx_mul16(int16_t a, int16_t b)
{
#if defined(__AVR__)
  int32_t r;
  uint8_t z;
  __asm__ (
      "clr %1\\n\\t"
      "muls %B2, %B3\\n\\t"
      "movw %C0, r0\\n\\t"
      "mul %A2, %A3\\n\\t"
      "movw %A0, r0\\n\\t"
      "mulsu %B2, %A3\\n\\t"
      "sbc %D0, %1\\n\\t"
      "add %B0, r0\\n\\t"
      "adc %C0, r1\\n\\t"
      "adc %D0, %1\\n\\t"
      "mulsu %B3, %A2\\n\\t"
      "sbc %D0, %1\\n\\t"
      "add %B0, r0\\n\\t"
      "adc %C0, r1\\n\\t"
      "adc %D0, %1\\n\\t"
      "clr __zero_reg__\\n\\t"
      : "=&r" (r), "=&r" (z)
      : "a" (a), "a" (b) : "r0");
  return r;
#else
  return (int32_t)a * b;
#endif
}"""


def rsqrt_c() -> str:
    rows = ", ".join(f"{d}U" for d in rsqrt_table())
    return f"""\
/* 1/sqrt(y 2^-n) in Q.m as floor(r 2^-d), d0 = 31 - m - n/2 (n even): y > 0 normalised by 2k bits
 * into [2^30, 2^32), t = y 2^-32, A = 2^15 + R[i] = 2^15/sqrt(i/256) of its top byte i (64..255),
 * linear in the next 16 bits; the result r 2^(15 + 16 - n/2 - k) ... shifted right by d0 - k
 * (codegen/fixed_estimator.py: the table's error RSQRT_REL) */
#if defined(__AVR__)
#include <avr/pgmspace.h>
#define SYMQUAD_FXR_PROGMEM PROGMEM
#define SYMQUAD_FXR_TAB(j) pgm_read_word(&symquad_fx_rsqrt_tab[j])
#else
#define SYMQUAD_FXR_PROGMEM
#define SYMQUAD_FXR_TAB(j) (symquad_fx_rsqrt_tab[j])
#endif
static const uint16_t symquad_fx_rsqrt_tab[193] SYMQUAD_FXR_PROGMEM = {{{rows}}};
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("O2")))
#endif
static int32_t symquad_fx_rsqrt(uint32_t y, int8_t d0)
{{
  union {{ uint32_t u; uint8_t b[4]; uint16_t w[2]; }} v;
  uint8_t k = 0, i;
  uint16_t f;
  uint32_t a, b, r;
  int8_t d;
  if (y < 0x10000UL) {{ y <<= 16; k = (uint8_t)(k + 8); }}
  if (y < 0x1000000UL) {{ y <<= 8; k = (uint8_t)(k + 4); }}
  if (y < 0x10000000UL) {{ y <<= 4; k = (uint8_t)(k + 2); }}
  if (y < 0x40000000UL) {{ y <<= 2; k = (uint8_t)(k + 1); }}
  v.u = y;                                /* little-endian bytes on the AVR and the host */
  i = v.b[3];
  f = (uint16_t)((uint16_t)v.b[2] << 8 | v.b[1]);
  a = 32768UL + SYMQUAD_FXR_TAB(i - 64);
  b = 32768UL + SYMQUAD_FXR_TAB(i - 63);
  v.u = (uint32_t)(uint16_t)(a - b) * f;
  r = a - v.w[1];
  d = (int8_t)(d0 - (int8_t)k);
  if (d >= 0) {{
    if (d & 16) r >>= 16;
    if (d & 8) r >>= 8;
    if (d & 4) r >>= 4;
    if (d & 2) r >>= 2;
    if (d & 1) r >>= 1;
  }} else {{
    d = (int8_t)-d;
    if (d & 8) r <<= 8;
    if (d & 4) r <<= 4;
    if (d & 2) r <<= 2;
    if (d & 1) r <<= 1;
  }}
  return (int32_t)r;
}}"""


OUT_C = """\
/* X 2^-n as a float: (float)X rounds to nearest, the 2^-n on the exponent field (exact) */
static float symquad_fx_out(int32_t x, int8_t n)
{
  union { float f; uint32_t u; } b;
  if (x == 0) return 0.0f;
  b.f = (float)x;
  b.u -= (uint32_t)((int32_t)n << 23);
  return b.f;
}"""


# ---- the program --------------------------------------------------------------------------------

@dataclasses.dataclass
class FixedEstimator:
    name: str
    lines: list[str]
    decls: list[str]
    vals: dict
    outputs: dict            # (output, element) -> {"bound": |fixed − exact|, "n": format}
    muls: set
    in_formats: set
    n_ops: dict
    gate_margin: float       # |a|² error at the gate's compares

    def q_bound(self) -> float:
        """|q⁺_fixed − q⁺_exact| (Euclidean; the float output, its rounding included): the
        renormalisation's Lipschitz bound (:func:`fixed_estimator`), tighter than the
        componentwise propagation (``q_componentwise``)."""
        return min(self.q2_bound, math.sqrt(sum(self.outputs[(0, i)]["bound"] ** 2 for i in range(4))))

    def q_componentwise(self) -> float:
        return max(self.outputs[(0, i)]["bound"] for i in range(4))

    def bias_bound(self) -> float:
        return max(self.outputs[(0, i)]["bound"] for i in range(4, 7))

    def omega_bound(self) -> float:
        return max(self.outputs[(1, i)]["bound"] for i in range(3))

    def formats(self) -> dict:
        ns = [v.n for v in self.vals.values()]
        return {"values": len(ns), "widest": f"Q{31 - min(ns)}.{min(ns)}",
                "narrowest": f"Q{31 - max(ns)}.{max(ns)}", "int16_products": self.n_ops["mul16"]}

    def summary(self) -> dict:
        return {"q_bound": self.q_bound(), "bias_bound": self.bias_bound(),
                "q_bound_at_rate": getattr(self, "q_bound_at_rate", None),
                "tilt_steady_state": getattr(self, "tilt_steady_state", None),
                "omega_bound": self.omega_bound(), "q_norm2_bound": self.norm2_bound(),
                "gate_margin": self.gate_margin, "formats": self.formats(), "ops": dict(self.n_ops)}

    def norm2_bound(self) -> float:
        """A bound on ||q⁺_fixed|² − 1| on the valid domain: |F(q̃_fixed)|² − 1 is the polynomial's
        norm_error at e = |q̃_fixed|² − 1 (whatever the error of q̃), plus the renormalisation's own
        rounding R: 2|F| ‖R‖ + ‖R‖²."""
        return self.norm2


def state_box(name: str, P, G, limits: dict, valid: bool) -> dict:
    """The kernel's input domain: the box the update lets in (``valid`` False: the formats) or
    the states the update writes (True: the bound; q components within 1 + NORM_TOLERANCE)."""
    spec = est_mod.get(name)
    Ge = est_mod.estimator_gains(name, P, G)
    d = {}
    qm = math.sqrt(1 + 2 * est_mod.common.NORM_TOLERANCE) if valid else q_box(name)
    for i in range(4):
        d[(0, i)] = _sym(qm)
    for i in range(4, spec.n_state):
        d[(0, i)] = _sym(float(np.float32(Ge["bias_max"])))
    for i in range(3):
        d[(1, i)] = _sym(float(np.float32(limits["rate_max"])))
        d[(2, i)] = _sym(accel_hi(name, P, G))
    d[(3, 0)] = Interval(0.0, float(np.float32(limits["dt_max"])))
    return d


def q_box(name: str = "mahony") -> float:
    """|q_i| above which the stored q gives |q̃|² > n_hi (the float update resets it after its
    kernel; the fixed one before): |q̃| ≥ |q| − s_max (q ⊗ (0, u) ⊥ q adds to the norm, the
    gradient step s ĝ takes at most s_max), so √n_hi + s_max of the renormalisation's interval
    (common.VALID_E) is a bound no accepted state exceeds."""
    s_max = getattr(est_mod.get(name), "S_MAX", 0.0)
    r = math.sqrt(float(np.float32(1.0 + est_mod.common.VALID_E[1]))) + s_max
    v = np.float32(r)
    while float(v) < r:
        v = np.nextafter(v, np.float32(np.inf))
    return float(v)


def accel_hi(name: str, P, G) -> float:
    """|a_i| at or above which |a|² is at or above the gate's upper threshold (hi g)²."""
    Ge = est_mod.estimator_gains(name, P, G)
    return float(np.float32(Ge["accel_gate"][1] * Ge["g"]))


def n_valid(name: str) -> Interval:
    """|q̃|² on the valid domain: |q|² (1 + e), e in common.e_range of the estimator's increments
    (for Madgwick's the gradient step's e range is for a unit q: scaled by |q| ≤ 1 + tol)."""
    spec = est_mod.get(name)
    lo, hi = est_mod.common.e_range(spec.U_MAX, getattr(spec, "S_MAX", 0.0))
    t = 2 * est_mod.common.NORM_TOLERANCE
    return Interval(math.nextafter((1 - t) * (1 + lo) * (1 - 1e-9), 0), FP._u((1 + t) * (1 + hi) * (1 + 1e-9)))


def build(k: graph.Kernel, domain: dict, formats: dict | None = None, overrides: dict | None = None,
          want: dict | None = None, exact_in: dict | None = None, narrow=frozenset()) -> FixedEstimator:
    """The fixed program of an estimator kernel.  ``formats`` None: each value gets the largest
    format its range (plus error) allows; else the given formats (the bound's pass)."""
    choose = formats is None
    want = want or {}
    aligned: dict[int, list[int]] = {}
    formats = {} if formats is None else formats
    overrides = overrides or {}
    exact_in = exact_in or {}
    vals: dict[int, FP.Val] = {}
    flags: dict[int, str] = {}
    lines: list[str] = []
    decls: list[str] = []
    outputs: dict = {}
    muls: set = set()
    in_formats: set = set()
    ops = {"mul": 0, "mul16": 0, "add": 0, "shift": 0, "in": 0, "out": 0, "cmp": 0, "rsqrt": 0, "select": 0}
    names = [nm for nm, _ in k.inputs]
    _, uses, _ = graph.readers(k.body)
    pending_sqrt: dict[int, FP.Val] = {}
    saturated: dict[int, FP.Val] = {}
    n_slot = _n_slot(k)
    n_band = (1.0 + est_mod.common.VALID_E[0], 1.0 + est_mod.common.VALID_E[1])
    gate_margin = 0.0

    def fmt(slot: int, mag: float) -> int:
        if choose:
            formats[slot] = FP.frac_bits(mag * (1 + 1e-9))
        return formats[slot]

    def new(slot: int, n: int, rng: Interval, err: Interval, expr: str, cname: str | None = None) -> FP.Val:
        rng = overrides.get(slot, rng)
        if slot in exact_in:          # the renormalisation's own rounding: its input taken as exact
            rng, err = exact_in[slot], ZERO
        v = FP.Val(n, rng, err, cname or f"x{slot}")
        if v.mag * 2.0 ** n > 2.0 ** FP.WORD - 1:
            raise FP.FixedError(f"{k.name}: slot {slot} overflows its format Q{31 - n}.{n}")
        decls.append(f"int32_t {v.c};")
        lines.append(f"{v.c} = {expr};")
        if slot == n_slot:
            # n = |q̃|² outside the renormalisation's interval discards the update (estimator.c.j2):
            # the Taylor factor reads n saturated to it (outward-rounded constants: inactive for
            # every n the update keeps), so that f and q⁺ get the formats of the kept updates
            lo, hi = n_band
            Klo, Khi = math.floor(lo * 2.0 ** n), math.ceil(hi * 2.0 ** n)
            c = FP.Val(n, Interval(max(rng.lo, Klo * 2.0 ** -n), min(max(rng.hi, Klo * 2.0 ** -n), Khi * 2.0 ** -n)),
                       err, f"x{slot}s")
            decls.append(f"int32_t {c.c};")
            lines.append(f"{c.c} = {v.c} < {Klo}L ? {Klo}L : ({v.c} > {Khi}L ? {Khi}L : {v.c});")
            ops["cmp"] += 2
            saturated[slot] = c
        return v

    def const_val(c: float, n: int) -> tuple[str, Interval, int]:
        K = round(c * 2.0 ** n)
        if abs(K) >= 2 ** 31:
            raise FP.FixedError(f"{k.name}: constant {c!r} does not fit Q.{n}")
        d = K * 2.0 ** -n - c
        return f"{K}L", FP._e(min(d, 0.0), max(d, 0.0)), K

    def product(a: FP.Val, b_c: str, bn: int, rng: Interval, err_exact: Interval, slot: int) -> FP.Val:
        mag = (rng.mag + _emag(err_exact)) * (1 + 1e-9)
        target = min(FP.frac_bits(mag + 2.0 ** -FP.frac_bits(mag)), want.get(slot, 99)) if choose \
            else formats[slot]
        s = target - (a.n + bn - 32)
        if s < 0:
            # finer than frac_bits' cap: the product's own format, when the value fits it
            if mag * 2.0 ** (a.n + bn - 32) > 2.0 ** FP.WORD - 2:
                raise FP.FixedError(f"{k.name}: slot {slot}: product window {s}")
            s = 0
        s = min(s, 7)
        nr = a.n + bn - 32 + s
        if choose:
            formats[slot] = nr
        tr = nr >= FP.TRUNCATE_FROM
        muls.add((s, tr))
        ops["mul"] += 1
        err = err_exact + FP._e(-((2.0 if tr else 1.0) * 2.0 ** -nr), 0.0)
        return new(slot, nr, rng, err, f"{FP.mul_name(s, tr)}({a.c}, {b_c})")

    def shift_to(x: FP.Val, n: int) -> tuple[str, Interval]:
        if x.c.startswith("x"):
            aligned.setdefault(int(x.c[1:]), []).append(n)
        if x.n != n:
            ops["shift"] += 1
        return FP._shift_to(x, n)

    def hi16(x: FP.Val) -> FP.Val:
        """The int16 high word of x (format n − 16), rounded to nearest where |X| + 2^15 < 2^31
        (unbiased: a floor's −½ LSB on average would bias the correction and, through the bias
        integral, the tilt), else the floor (a register pair, no instruction)."""
        lsb = 2.0 ** -(x.n - 16)
        if x.mag * 2.0 ** x.n + 2.0 ** 15 < 2.0 ** 31 - 1:
            return FP.Val(x.n - 16, x.rng, x.err + FP._e(-0.5 * lsb, 0.5 * lsb), f"symquad_fx_hir({x.c})")
        return FP.Val(x.n - 16, x.rng, x.err + FP._e(-lsb, 0.0), f"symquad_fx_hi({x.c})")

    def const_product(a: FP.Val, c: float, slot: int) -> FP.Val:
        """a times the constant c: a change of format for c = +-2^k, else a product (on 16-bit
        high words for a slot in ``narrow``)."""
        kx = pow2(c)
        rng = a.rng.scale(c)
        if kx is not None:
            n = a.n - kx
            formats[slot] = n
            return new(slot, n, rng, a.err.scale(c), a.c if c > 0 else f"-{a.c}")
        if slot in narrow:
            K, e = norm_const16(c)
            kc = K * 2.0 ** -e
            ah = hi16(a)
            err = ah.err.scale(kc) + ah.rng.scale(kc - c)
            formats[slot] = ah.n + e
            ops["mul16"] += 1
            return new(slot, ah.n + e, rng, err, f"symquad_fx_mul16({ah.c}, {K})")
        K, e = FP.norm_const(c)
        kc = K * 2.0 ** -e
        err_exact = a.err.scale(kc) + a.rng.scale(kc - c)
        return product(a, f"{K}L", e, rng, err_exact, slot)

    def rsqrt(slot: int, key, a: FP.Val, cname: str | None = None) -> FP.Val:
        """1/sqrt of the floored value a (its format under formats[key]): the table routine."""
        lo = min(a.floor, a.rng.lo) if a.rng.lo > 0 else a.floor
        lo_hat = a.floor                        # the fixed operand is >= its floor
        xlo = min(lo, lo_hat)
        ymax = 1.0 / math.sqrt(xlo)
        rng = a.rng.sqrt().inv() if a.rng.lo > 0 else Interval(0.0, FP._u(ymax))
        if choose:
            formats[key] = FP.frac_bits(ymax * (1 + RSQRT_REL) * (1 + 1e-9) + 2.0 ** -20)
        m = formats[key]
        # n even: an odd format shifted left by one (y < 2^31: exact in uint32)
        xa, na = (f"(uint32_t){a.c}", a.n) if a.n % 2 == 0 else (f"((uint32_t){a.c} << 1)", a.n + 1)
        d0 = 31 - m - na // 2
        # |1/√x̂ − 1/√x| ≤ ½ xlo^-1.5 |x̂ − x|; the table's relative error; the final floor
        e_in = 0.5 * xlo ** -1.5 * _emag(a.err) * (1 + 1e-9)
        e_tab = ymax * RSQRT_REL
        err = _sym(e_in + e_tab) + FP._e(-(2.0 ** -m), 0.0)
        ops["rsqrt"] += 1
        return new(slot, m, rng, err, f"symquad_fx_rsqrt({xa}, {d0})", cname)

    def opnd(a):
        if a.is_const():
            return float(a.value)
        if a.value in pending_sqrt:
            return pending_sqrt[a.value]
        if a.value in saturated:
            return saturated[a.value]
        return flags[a.value] if a.value in flags else vals[a.value]

    for ins in k.body:
        op, slot = ins.op, ins.out
        if op == "input":
            i, j = ins.args
            rng = domain[(i, j)]
            n = fmt(slot, rng.mag)
            if choose and slot in want:
                n = formats[slot] = min(n, want[slot])
            in_formats.add(n)
            ops["in"] += 1
            vals[slot] = new(slot, n, rng, FP._e(-(2.0 ** -n), 0.0), f"symquad_fx_in_{n}({names[i]}[{j}])")
            continue
        if op == "output":
            o, j = slot
            a = ins.args[0]
            oname = k.outputs[o][0]
            if not a.is_const() and a.value in flags:
                lines.append(f"{oname}[{j}] = {flags[a.value]};")
                continue
            v = vals[a.value]
            # (float)X: round to nearest, relative 2^-24 when |X| >= 2^24
            conv = (v.rng.mag + _emag(v.err)) * FP.FLT_EPS
            outputs[(o, j)] = {"bound": FP._u(_emag(v.err) + conv), "n": v.n, "range": v.rng}
            ops["out"] += 1
            lines.append(f"{oname}[{j}] = symquad_fx_out({v.c}, {v.n});")
            continue
        args = [opnd(a) for a in ins.args]
        if op == "assign":
            vals[slot] = args[0]
        elif op in ("lt",):
            x, y = ins.args
            if x.is_const():
                v = vals[y.value]
                cc, _, _ = const_val(float(x.value), v.n)
                expr = f"{cc} < {v.c}"
            else:
                v = vals[x.value]
                cc, _, _ = const_val(float(y.value), v.n)
                expr = f"{v.c} < {cc}"
            gate_margin = max(gate_margin, _emag(v.err) + 2.0 ** -v.n)
            ops["cmp"] += 1
            decls.append(f"uint8_t f{slot};")
            lines.append(f"f{slot} = (uint8_t)({expr});")
            flags[slot] = f"f{slot}"
        elif op == "and":
            decls.append(f"uint8_t f{slot};")
            lines.append(f"f{slot} = (uint8_t)({flags[ins.args[0].value]} && {flags[ins.args[1].value]});")
            flags[slot] = f"f{slot}"
        elif op in ("add", "sub"):
            a, b = args
            sgn = 1 if op == "add" else -1
            if isinstance(a, float) or isinstance(b, float):
                if isinstance(b, float):
                    x, c, sa = a, sgn * b, 1
                else:
                    x, c, sa = b, a, sgn
                rng = (x.rng + Interval.point(c)) if sa > 0 else (Interval.point(c) - x.rng)
                n = fmt(slot, max(rng.mag + _emag(x.err) + 2.0 ** -x.n, abs(c)))
                n = min(n, x.n) if choose else n
                formats[slot] = n
                cx, rx = shift_to(x, n)
                cc, rc, _ = const_val(c, n)
                ops["add"] += 1
                err = (x.err + rx if sa > 0 else -(x.err + rx)) + rc
                vals[slot] = new(slot, n, rng, err, f"{cx} + {cc}" if sa > 0 else f"{cc} - {cx}")
            else:
                rng = a.rng + b.rng if sgn > 0 else a.rng - b.rng
                err0 = a.err + (b.err if sgn > 0 else -b.err)
                if choose:
                    n = min(FP.frac_bits((rng.mag + _emag(err0)) * (1 + 1e-9) + 2.0 ** -min(a.n, b.n) * 2),
                            FP.frac_bits(a.mag), FP.frac_bits(b.mag), max(a.n, b.n))
                    formats[slot] = n
                n = formats[slot]
                ca, ra = shift_to(a, n)
                cb, rb = shift_to(b, n)
                ops["add"] += 1
                err = err0 + ra + (rb if sgn > 0 else -rb)
                vals[slot] = new(slot, n, rng, err, f"{ca} {'+' if sgn > 0 else '-'} {cb}")
        elif op in ("mul", "mulpow2", "sq"):
            if op == "sq":
                a = b = args[0]
            else:
                a, b = args
            if isinstance(a, float):
                a, b = b, a
            if isinstance(b, float):
                vals[slot] = const_product(a, b, slot)
            else:
                rng = a.rng.square() if op == "sq" else a.rng * b.rng
                if slot in narrow:
                    ah, bh = hi16(a), hi16(b)
                    formats[slot] = ah.n + bh.n
                    ops["mul16"] += 1
                    vals[slot] = new(slot, ah.n + bh.n, rng, FP._mul_err(ah, bh),
                                     f"symquad_fx_mul16({ah.c}, {bh.c})")
                    continue
                vals[slot] = product(a, b.c, b.n, rng, FP._mul_err(a, b), slot)
        elif op == "fmax":
            a, c = args
            if isinstance(a, float):
                a, c = c, a
            cc, rc, K = const_val(c, a.n)
            formats[slot] = a.n
            rng = Interval(max(a.rng.lo, c), max(a.rng.hi, c))
            err = _sym(max(_emag(a.err), _emag(rc)))
            ops["cmp"] += 1
            v = FP.Val(a.n, rng, err, f"x{slot}", K * 2.0 ** -a.n)
            decls.append(f"int32_t {v.c};")
            lines.append(f"{v.c} = {a.c} < {cc} ? {cc} : {a.c};")
            vals[slot] = v
        elif op == "clamp_abs":
            a = args[0]
            c = float(ins.args[1].value)
            cc, rc, K = const_val(c, a.n)
            formats[slot] = a.n
            rng = Interval(max(a.rng.lo, -c), min(a.rng.hi, c)) if a.rng.lo < c and a.rng.hi > -c \
                else Interval(-c, c)
            err = _sym(_emag(a.err) + _emag(rc))
            ops["cmp"] += 2
            v = FP.Val(a.n, rng, err, f"x{slot}")
            decls.append(f"int32_t {v.c};")
            lines.append(f"{v.c} = {a.c} > {cc} ? {cc} : ({a.c} < -{cc} ? -{cc} : {a.c});")
            vals[slot] = v
        elif op == "select_flag":
            f, x = ins.args
            a = vals[x.value]
            formats[slot] = a.n
            ops["select"] += 1
            vals[slot] = new(slot, a.n, a.rng.hull(ZERO), a.err.hull(ZERO), f"{flags[f.value]} ? {a.c} : 0L")
        elif op == "sqrt":
            a = args[0]
            if uses.get(slot, 0) != 1 or a.floor is None or not a.floor > 0:
                raise FP.FixedError(f"{k.name}: a sqrt that is not 1/sqrt of a floored value")
            pending_sqrt[slot] = a
        elif op == "inv":
            x = ins.args[0]
            if x.is_const() or x.value not in pending_sqrt:
                raise FP.FixedError(f"{k.name}: 1/x of a value other than a sqrt")
            vals[slot] = rsqrt(slot, slot, pending_sqrt.pop(x.value))
        elif op == "div":
            # c/sqrt(x) of a constant c: the table's 1/sqrt(x), then the product by c
            c, x = ins.args
            if not c.is_const() or x.is_const() or x.value not in pending_sqrt:
                raise FP.FixedError(f"{k.name}: a division other than a constant over a sqrt")
            r = rsqrt(slot, ("rsqrt", slot), pending_sqrt.pop(x.value), f"x{slot}r")
            vals[slot] = const_product(r, float(c.value), slot)
        else:
            raise FP.FixedError(f"{k.name}: operation {op!r} has no fixed-point form")
    fe = FixedEstimator(k.name, lines, decls, vals, outputs, muls, in_formats, ops, gate_margin)
    fe.formats_map = formats
    fe.aligned = aligned
    return fe


KNOWN = {"input", "output", "add", "sub", "mul", "mulpow2", "sq", "assign", "fmax", "clamp_abs",
         "select_flag", "lt", "and", "sqrt", "inv", "div"}


def supports(k: graph.Kernel) -> bool:
    """An estimator kernel made only of the operations :func:`build` knows."""
    return all(ins.op in KNOWN for ins in k.body)


def _n_slot(k: graph.Kernel) -> int:
    o = [nm for nm, _ in k.outputs].index("n")
    return next(ins.args[0].value for ins in k.body if ins.op == "output" and ins.out[0] == o)


NARROW_BUDGET = 4.0
"""A product runs on 16-bit high words (symquad_fx_mul16: 4 hardware MULs inline, ≈ 20 cycles,
against ≈ 115 for the 32 × 32 window call) when, with it and every product already narrowed,
each computed bound (q, bias, rate) stays within this factor of the all-32-bit program's and
||q|² − 1| within NORM2_MAX: a greedy pass over the products in program order."""
NORM2_MAX = 0.95e-5
"""The |q|² − 1 bound every program must keep (the fuzzer's 1e-5, a margin below it)."""


def fixed_estimator(name: str, P, G, limits: dict, k: graph.Kernel | None = None,
                    narrow: frozenset | None = None) -> FixedEstimator:
    """Formats over the accepted box, the bound over the valid domain (module docstring); the
    products narrowed to 16 bits chosen by :data:`NARROW_BUDGET` (``narrow``: given instead)."""
    k = k or estimator_c.kernel(name, P, G)
    box = state_box(name, P, G, limits, valid=False)
    valid = state_box(name, P, G, limits, valid=True)
    if narrow is not None:
        return _analyse(name, k, box, valid, frozenset(narrow))
    base = _analyse(name, k, box, valid, frozenset())
    limit = {key: NARROW_BUDGET * v for key, v in _bounds(base).items()}
    # each product alone first: the cheapest in bound tried first
    cost = []
    for ins in k.body:
        if ins.op not in ("mul", "sq", "mulpow2") or ins.out not in base.vals \
                or "symquad_fx_mul" not in _expr(base, ins.out):
            continue
        try:
            fe = _analyse(name, k, box, valid, frozenset({ins.out}))
        except FP.FixedError:
            continue
        b = _bounds(fe)
        cost.append((max(b[key] / limit[key] for key in limit), ins.out))
    chosen: frozenset = frozenset()
    best = base
    for c, slot in sorted(cost):
        if c > 1:
            break
        trial = chosen | {slot}
        try:
            fe = _analyse(name, k, box, valid, trial)
        except FP.FixedError:
            continue
        b = _bounds(fe)
        if all(b[key] <= limit[key] for key in limit) and fe.norm2 <= NORM2_MAX:
            chosen, best = trial, fe
    best.narrow = chosen
    best.base_bounds = _bounds(base)
    return best


def accumulation(name: str, P, G, limits: dict, fe: FixedEstimator) -> FixedEstimator:
    """How the per-update error accumulates (module docstring "Over time"): the same program's
    bound with dt at the control period (``q_bound_at_rate``), and the tilt's steady state of
    e_{k+1} = J e_k + δ_k, |δ_k| ≤ that bound, with J the update linearised at rest on the
    observable states (estimator_c.discrete_bias_loop): Σ_k ‖J^k‖₂ times the bound — an
    estimate of the linearisation, not a proof away from rest.  Yaw (eigenvalue 1, no
    measurement) has no steady state: its error grows at most by the bound per update."""
    k = estimator_c.kernel(name, P, G)
    box = state_box(name, P, G, limits, valid=False)
    valid = state_box(name, P, G, limits, valid=True)
    dt0 = float(np.float32(1.0 / G.rate_hz))
    valid[(3, 0)] = Interval(dt0, dt0)
    at_rate = _analyse(name, k, box, valid, frozenset(fe.narrow), formats=fe.box_formats.formats_map)
    J = estimator_c.discrete_bias_loop(name, P, G, G.rate_hz)["jacobian"]
    total, M = 0.0, np.eye(J.shape[0])
    for _ in range(200_000):
        nm = float(np.linalg.norm(M, 2))
        total += nm
        if nm < 1e-12:
            break
        M = J @ M
    fe.q_bound_at_rate = at_rate.q_bound()
    fe.gain_sum = total
    fe.tilt_steady_state = total * at_rate.q_bound()
    return fe


def _expr(fe: FixedEstimator, slot: int) -> str:
    return next((ln for ln in fe.lines if ln.startswith(f"x{slot} = ")), "")


def _bounds(fe: FixedEstimator) -> dict:
    return {"q": fe.q_bound(), "bias": fe.bias_bound(), "omega": fe.omega_bound()}


def _analyse(name: str, k: graph.Kernel, box: dict, valid: dict, narrow: frozenset,
             formats: dict | None = None) -> FixedEstimator:
    first = build(k, box, narrow=narrow)
    # a value every reader aligns to one coarser format is produced in it (no shift at each reader)
    want = {s: min(ns) for s, ns in first.aligned.items()
            if len(set(ns)) == 1 and min(ns) < first.vals[s].n and first.vals[s].c == f"x{s}"}
    if want:
        first = build(k, box, want=want, narrow=narrow)
    assert formats is None or formats == first.formats_map
    nv = n_valid(name)
    fe = build(k, valid, formats=dict(first.formats_map), overrides={_n_slot(k): nv}, narrow=narrow)
    # the renormalisation q⁺ = F(q̃) = q̃ P(|q̃|²) as a whole (module docstring "Renormalisation")
    qt = renorm_inputs(k)
    E = [_emag(fe.vals[s].err) for s in qt]
    e2 = math.sqrt(sum(e * e for e in E)) * (1 + 1e-12)
    qt_norm = math.sqrt(nv.hi)
    wide = Interval(max(nv.lo - 2 * qt_norm * e2 - e2 * e2, 0.0), FP._u(nv.hi + 2 * qt_norm * e2 + e2 * e2))
    local = build(k, valid, formats=dict(first.formats_map), overrides={_n_slot(k): wide},
                  exact_in={s: fe.vals[s].rng + _sym(E[i]) for i, s in enumerate(qt)}, narrow=narrow)
    R = [local.outputs[(0, i)]["bound"] for i in range(4)]
    r2 = math.sqrt(sum(r * r for r in R)) * (1 + 1e-12)
    L = renorm_lipschitz(wide)
    fe.renorm = {"lipschitz": L, "q_tilde_err_2norm": e2, "local_2norm": r2, "n_range": (wide.lo, wide.hi)}
    fe.q2_bound = FP._u(L * e2 + r2)
    qn = math.sqrt(wide.hi) * abs(poly_max(est_mod.common.taylor_factor_of_norm, 2, wide.lo, wide.hi))
    fe.exact_norm2 = poly_max(lambda n: est_mod.common.norm_error(n - 1), 5, wide.lo, wide.hi)
    fe.norm2 = FP._u(fe.exact_norm2 + 2 * qn * r2 + r2 * r2)
    fe.box_formats = first
    fe.narrow = narrow
    return fe


def poly_max(f, deg: int, lo: float, hi: float) -> float:
    """max |f| on [lo, hi] of a polynomial f of degree ``deg`` (its exact coefficients from
    deg + 1 Chebyshev nodes; the endpoints and the derivative's real roots inside), widened by
    1e-9 relative for the fit's rounding."""
    x = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.cos(np.pi * (np.arange(deg + 1) + 0.5) / (deg + 1))
    c = np.polynomial.polynomial.polyfit(x, [f(v) for v in x], deg)
    pts = [lo, hi] + [float(r.real) for r in np.polynomial.polynomial.polyroots(
        np.polynomial.polynomial.polyder(c)) if abs(r.imag) < 1e-12 and lo <= r.real <= hi]
    return FP._u(max(abs(f(v)) for v in pts) * (1 + 1e-9))


def renorm_inputs(k: graph.Kernel) -> list[int]:
    """The slots of q̃ (the squared terms of the output n = |q̃|², in the order of x_next's
    products q̃_i f)."""
    defs = {ins.out: ins for ins in k.body if ins.op != "output"}
    sqs, todo = [], [_n_slot(k)]
    while todo:
        ins = defs[todo.pop()]
        if ins.op == "sq":
            sqs.append(ins.args[0].value)
        elif ins.op == "add":
            todo += [a.value for a in ins.args if not a.is_const()]
        else:
            raise FP.FixedError(f"{k.name}: n is not a sum of squares")
    return sorted(sqs)


def renorm_lipschitz(n: Interval) -> float:
    """sup ‖DF‖₂ of F(x) = x P(|x|²) over |x|² in ``n``: DF = P I + 2 P′ x xᵀ has the eigenvalues P
    (across x) and P + 2|x|² P′ (along x: ≈ 0 near |x| = 1, where the renormalisation removes a
    radial error)."""
    P = est_mod.common.taylor_factor_of_norm
    h = 1e-3
    dP = lambda v: (P(v + h) - P(v - h)) / (2 * h)     # noqa: E731  exact for a quadratic
    return max(poly_max(P, 2, n.lo, n.hi), poly_max(lambda v: P(v) + 2 * v * dP(v), 2, n.lo, n.hi))


def kernel_c(fe: FixedEstimator, k: graph.Kernel) -> str:
    ins = ", ".join(f"const float *{nm}" for nm, _ in k.inputs)
    outs = ", ".join(f"{'uint8_t' if nm == 'gate' else 'float'} *{nm}" for nm, _ in k.outputs)
    head = ["#if defined(__GNUC__) && !defined(__clang__)", '__attribute__((optimize("O2")))', "#endif",
            f"static void {k.name}({ins}, {outs})", "{"]
    body = FP._decl_lines(fe.decls) + [f"  {ln}" for ln in fe.lines]
    return "\n".join(head + body + ["}"]) + "\n"


def code(name: str, P, G, limits: dict, costs: dict | None = None) -> tuple[str, list[str], FixedEstimator]:
    """(the kernel's C with its helpers, the estimator file's header lines, the program).
    ``costs``: the target's cost table, which decides 1/√ (:func:`rsqrt_choice`)."""
    k = estimator_c.kernel(name, P, G)
    form, table, island = rsqrt_choice(costs or {})
    if form != "table" and any(ins.op in ("inv", "div") for ins in k.body):
        raise FP.FixedError(f"{k.name}: the cost table prices the float island of 1/sqrt ({island} cycles) "
                            f"below the integer table ({table}): this backend has only the table")
    fe = fixed_estimator(name, P, G, limits, k)
    f = fe.formats()
    header = [f"fixed-point backend (codegen/fixed_estimator.py): {fe.n_ops['mul']} int32 products "
              f"(32 x 32 -> 64, a 32-bit window), {fe.n_ops['add']} int32 add, {fe.n_ops['in']} float -> Q "
              f"and {fe.n_ops['out']} Q -> float conversions, {fe.n_ops['rsqrt']} table 1/sqrt ({table} cycles, the "
              f"cost table's float island {island}), {fe.n_ops['mul16']} products on 16-bit high words; formats "
              f"{f['narrowest']} .. {f['widest']} from the interval analysis of the accepted inputs "
              "(no intermediate can overflow)",
              f"computed bound per update |q_fixed - q_exact| <= {fe.q_bound():.3g} (Euclidean), "
              f"|b_fixed - b_exact| <= {fe.bias_bound():.3g}, |omega_fixed - omega_exact| <= "
              f"{fe.omega_bound():.3g} rad/s, ||q|^2 - 1| <= {fe.norm2_bound():.3g}"]
    c = (FP.helpers_c(fe.muls, False, fe.in_formats) + (MUL16_C + "\n" if fe.n_ops["mul16"] else "")
         + rsqrt_c() + "\n" + OUT_C + "\n" + kernel_c(fe, k))
    return c, header, fe


def template_meta(name: str, P, G) -> dict:
    """What estimator.c.j2's fixed path needs: the q box and the accelerometer pre-check on bits."""
    from . import c_printer
    return {"q_box_bits": c_printer.f32_bits(q_box(name)), "q_box_doc": c_printer.float_literal(q_box(name)),
            "accel_hi_bits": c_printer.f32_bits(accel_hi(name, P, G)),
            "accel_hi_doc": c_printer.float_literal(accel_hi(name, P, G))}
