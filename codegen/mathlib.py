"""The float32 math library of the generated kernels: one C text for the host and the AVR.

avr-libc's ``atan2``/``asin`` are not glibc's (the Euler laws' rotor speeds differed by up
to 1,800 ulp between the two builds) and cost ≈ 3,000 cycles each.  The kernels call
:data:`ATAN2` instead, C built only from IEEE-754 float32 add, multiply and one divide
(correctly rounded on both targets) plus integer tests on the bit patterns, so both builds
compute the same bits.  Its error against the correctly rounded atan2 is measured by
:func:`measure_atan2_ulp` (tests/test_fuzzy_rules.py, README
"Benchmark"): at most :data:`ATAN2_MAX_ULP` ulp over finite inputs.

Method: octant reduction on n = min(|y|, |x|), d = max(|y|, |x|) (integer compares of the bit
patterns), then three intervals of t = n/d, chosen by integer tests on bit patterns (doubling a
float is +1 in its exponent field, a shift if subnormal):

* t <= 1/4 (4n <= d, exact): t itself;
* 1/4 < t up to about 0.72: t_r = (2n − d)/(2d + n) ∈ (−2/9, 0.191], atan t = atan(1/2) +
  atan t_r (2n and 2d exact, 2n − d exact by Sterbenz);
* t above about 0.72 (:data:`UPPER_T`: bits(n) − bits(d), a piecewise-linear log2 t, against
  a threshold; the exact 2·(2n − d) > d for subnormal n): t_r = (n − d)/(n + d) ∈ [−0.192, 0],
  atan t = π/4 + atan t_r (n − d exact by Sterbenz).

One division on every path; atan t_r = t_r + q, q = t_r z P(z), z = t_r², |t_r| <= 1/4, P of
degree 2 (:data:`ATAN_P`, fitted by :func:`fit_atan_p`); the angle is B + (t_r + q) (or
B + (−q − t_r)) with the case's constant B (0, atan(1/2) or π/4, folded with the octant's π/2
and π) rounded to float32, the sign of y last.  Soft-float operations per path: 1 divide and
5 multiplies on every path; 3 adds (t <= 1/4, first octant), 4 (t <= 1/4 with an octant
constant), 6 (the middle interval: 2n − d, 2d + n; the upper one: n − d, n + d), against 7
and 8 adds of the former middle and upper intervals (B split in two floats, B_hi + (t_r +
(B_lo + q)), and 2n − d computed for the upper test: issue 27 measured those paths as the
Euler laws' worst case for banked attitudes; without B_lo the measured maximum error stays 2
ulp) and 1 divide, 7 multiplies and up to 9 adds of the first two-interval design (t <= 1/2 and
(n − d)/(n + d), |t| <= 1/2, P of degree 4).
:func:`avr_atan2_cycles` measures the calls in simavr.  |x|, |y| >= 2^126 in the two reduced
intervals are scaled by 1/4 on the exponent field (exact: both are normal there) so that
2d + n cannot overflow.  Non-finite inputs give NaN or the limit (the step's finite checks
reject them before and after).  The largest errors (2 ulp) are at t just above 1/4: there
t_r ≈ −2/9 is nearly as large as the result atan t ≈ 0.245 (the top of its binade), so the
roundings of 2d + n and of the division count almost in full."""
from __future__ import annotations

import math

import numpy as np

from .c_printer import float_literal

ATAN2_MAX_ULP = 2
"""Bound of the measured error (float32 ulp against the correctly rounded atan2)."""

ATAN_BOUND = 0.25
"""The polynomial's domain |t| <= ATAN_BOUND: the largest reduced argument of the three
intervals (t = 1/4 of the direct one; the middle one reaches 2/9, the upper one 1/7)."""
ATAN_P = (-0.3333288472141858, 0.19955913337577177, -0.13040012355567357)
"""atan t = t + t z P(z), z = t², on |t| <= 1/4: P = :func:`fit_atan_p` (3, ATAN_BOUND),
relative error 1.4e-8 (0.23 ulp) before float32 rounding of the coefficients and the
evaluation."""
UPPER_T = 0.72
"""The nominal start of the upper interval: t = n/d belongs to it where bits(n) − bits(d) >
round(log2(UPPER_T) 2^23) (normal n), a piecewise-linear log2 whose error (0 … 0.086) puts the
actual switch anywhere in [0.678, 0.764]: both sides' reduced arguments stay within 0.192 <
ATAN_BOUND."""
BOUNDARIES = (0.25, 0.75)
"""t = n/d of the interval tests' neighbourhoods the measurement visits: 1/4 (the exact test
4n <= d) and 3/4 (the upper test for subnormal n, 2(2n − d) > d; :func:`boundary_inputs` adds
the bit-pattern switch of the normal ones)."""


def fit_atan_p(n_coef: int, bound: float, nodes: int = 2000, iters: int = 60) -> np.ndarray:
    """P of ``n_coef`` coefficients with atan t ≈ t + t z P(z), z = t², of minimal maximum
    relative error on 0 < t <= ``bound``: Lawson's iteratively reweighted least squares on
    ``nodes`` Chebyshev nodes in z (each iteration multiplies a node's weight by the square
    root of its relative error).  Gives both the current :data:`ATAN_P` and, with (5, 1/2),
    the former two-interval polynomial (relative error 5.3e-9)."""
    j = np.arange(nodes)
    z = bound ** 2 * (1 - np.cos((j + 0.5) * np.pi / nodes)) / 2
    t = np.sqrt(z)
    a = np.arctan(t)
    A = np.stack([t * z ** (i + 1) for i in range(n_coef)], axis=1) / a[:, None]
    b = (a - t) / a
    w = np.ones(nodes)
    for _ in range(iters):
        c = np.linalg.lstsq(A * w[:, None], b * w, rcond=None)[0]
        e = np.abs(A @ c - b)
        w = w * np.sqrt(e / e.max() + 1e-3)
        w /= w.max()
    return c


def atan_p_rel_error(coef, bound: float, n: int = 200_001) -> float:
    """max |t + t z P(z) − atan t| / atan t on a uniform grid of (0, bound], in float64."""
    t = np.linspace(bound / n, bound, n)
    z = t * t
    p = np.zeros_like(z)
    for c in reversed(coef):
        p = p * z + c
    return float(np.max(np.abs((t + t * z * p - np.arctan(t)) / np.arctan(t))))


def _bases() -> dict[int, tuple[float, str]]:
    """(B, sign of atan t_r) per case code k: bits 0-1 the interval (0 direct, 1 middle,
    2 upper), bit 2 |y| > |x|, bit 3 x < 0."""
    first = (0.0, math.atan(0.5), math.pi / 4)
    out = {}
    for red, b in enumerate(first):
        out[red] = (b, "+")
        out[red | 4] = (math.pi / 2 - b, "-")
        out[red | 8] = (math.pi - b, "-")
        out[red | 12] = (math.pi / 2 + b, "+")
    return out


def _split(b: float) -> tuple[float, float]:
    hi = float(np.float32(b))
    return hi, float(np.float32(b - hi))


_DOUBLE = "({0} >= 0x00800000UL) ? {0} + 0x00800000UL : {0} << 1"


def _atan2_c() -> str:
    lit = float_literal
    c = [lit(x) for x in ATAN_P]
    cases = []
    for k, (b, sgn) in sorted(_bases().items()):
        if b != 0.0:                 # B = 0: q + t (the default)
            hi, lo = _split(b)
            s = "t + q" if sgn == "+" else "-q - t"
            cases.append(f"    case {k}: r = {lit(hi)} + ({s}); break;")
    horner = [f"  p = {c[-1]} * z;"]
    for ci in reversed(c[:-1]):
        horner.append(f"  p = (p + ({ci})) * z;" if ci.startswith("-") else f"  p = (p + {ci}) * z;")
    upper_bits = int(round(math.log2(UPPER_T) * 2 ** 23))
    return f"""\
/* atan2 in float32, the same bits on the host and the AVR (codegen/mathlib.py): error at most
 * {ATAN2_MAX_ULP} ulp against the correctly rounded atan2 over finite inputs (measured). */
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("O2", "no-jump-tables")))
#endif
static float symquad_atan2f(float y, float x)
{{
  union {{ float f; uint32_t u; }} by, bx, bn, bd, b2, b4;
  float t, z, p, q, r;
  uint8_t k = 0, up;
  by.f = y;
  bx.f = x;
  bn.u = by.u & 0x7FFFFFFFUL;
  bd.u = bx.u & 0x7FFFFFFFUL;
  if (bn.u > bd.u) {{            /* |y| > |x|: the angle from the y axis */
    uint32_t tmp = bn.u;
    bn.u = bd.u;
    bd.u = tmp;
    k = 4;
  }}
  if (bd.u == 0UL) {{            /* x = y = 0: +-0 or +-pi by the signs, as C99 */
    r = (bx.u & 0x80000000UL) ? {lit(math.pi)} : 0.0f;
    return (by.u & 0x80000000UL) ? -r : r;
  }}
  /* 2n and 4n on the bit patterns (both >= 0): doubling is +1 in the exponent field of a
   * normal number (the maximum goes past the pattern of infinity, still above every finite
   * d) and a shift of a subnormal */
  b2.u = {_DOUBLE.format("bn.u")};
  b4.u = {_DOUBLE.format("b2.u")};
  if (b4.u <= bd.u || bd.u >= 0x7F800000UL) {{   /* t = n/d <= 1/4, or d not finite */
    t = bn.f / bd.f;
  }} else {{
    if (bd.u >= 0x7E800000UL) {{   /* d >= 2^126: 2d + n would overflow; n > d/4 is normal */
      bn.u -= 0x01000000UL;        /* both / 4, exactly */
      bd.u -= 0x01000000UL;
      b2.u -= 0x01000000UL;
    }}
    if (bn.u >= 0x00800000UL) {{    /* n (and d) normal: t above about {UPPER_T} when the bit
                                     * patterns' difference, a piecewise-linear log2(t) 2^23,
                                     * exceeds {upper_bits}: one integer compare, no float op */
      up = (int32_t)bn.u - (int32_t)bd.u > {upper_bits}L;
    }} else {{                      /* n subnormal (d < 4n tiny too): the exact test 2 (2n - d) > d */
      b4.f = b2.f - bd.f;
      if ((int32_t)b4.u > 0L) b4.u = {_DOUBLE.format("b4.u")};
      up = (int32_t)b4.u > (int32_t)bd.u;
    }}
    if (up) {{                       /* the upper interval: (n - d) / (n + d) */
      t = (bn.f - bd.f) / (bn.f + bd.f);
      k |= 2;
    }} else {{                      /* the middle interval: (2n - d) / (2d + n) */
      t = b2.f - bd.f;               /* 2n - d, exact (Sterbenz: d/2 < 2n <= 2d) */
      b2.u = {_DOUBLE.format("bd.u")};
      t = t / (b2.f + bn.f);
      k |= 1;
    }}
  }}
  if (bx.u & 0x80000000UL) k |= 8;
  z = t * t;
{chr(10).join(horner)}
  q = p * t;                   /* atan t = t + q, joined to B (float32) last */
  switch (k) {{
{chr(10).join(cases)}
    default: r = q + t; break;
  }}
  return (by.u & 0x80000000UL) ? -r : r;
}}
"""

ATAN2 = _atan2_c()
FUNCTIONS = {"atan2": ("symquad_atan2f", ATAN2)}
"""IR op -> (C name, C definition) of the library."""


def source_for(ops: set[str], shared: bool = False) -> str:
    """The library functions a kernel using ``ops`` needs (empty if none): static, or with
    ``shared`` external, one copy for every law of the firmware (symquad_io.c; declared by
    :func:`declarations` in symquad_internal.h)."""
    src = "".join(FUNCTIONS[o][1] + "\n" for o in sorted(ops) if o in FUNCTIONS)
    return src.replace("\nstatic float symquad_", "\nfloat symquad_") if shared else src


def declarations(ops: set[str]) -> str:
    """Prototypes of the shared library functions (:func:`source_for` with ``shared``)."""
    return "".join(f"float {FUNCTIONS[o][0]}(float y, float x);\n" for o in sorted(ops) if o in FUNCTIONS)


# --- measurement (host build of the same C) -------------------------------------------

def host_library(tmp_dir):
    """The library compiled for the host (float32, no contraction) with a batch entry."""
    from symquad import compiled
    return compiled.compile_c("#include <stdint.h>\n" + ATAN2 + """
void batch_atan2(const float *y, const float *x, float *out, long n)
{
  long i;
  for (i = 0; i < n; ++i) out[i] = symquad_atan2f(y[i], x[i]);
}
""", tmp_dir, "mathlib")


def atan2_host(lib, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    import ctypes
    y = np.ascontiguousarray(y, np.float32)
    x = np.ascontiguousarray(x, np.float32)
    out = np.empty_like(y)
    p = ctypes.POINTER(ctypes.c_float)
    lib.batch_atan2(y.ctypes.data_as(p), x.ctypes.data_as(p), out.ctypes.data_as(p),
                    ctypes.c_long(y.size))
    return out


def ulp(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """float32 ulp distance on the ordered bit patterns (−0 = +0): verify's measure."""
    from symquad.verify import ulp_distance
    return ulp_distance(a, b)


def boundary_inputs(n: int = 1024, seed: int = 12, ulps: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """y/x at and within ``ulps`` float32 steps of each interval boundary (:data:`BOUNDARIES`),
    the middle interval's centre 1/2 and the diagonal, for ``n`` random x of radii
    2^-140 … 2^127.9 (subnormal up to the exponent-field scaling), in all eight octants."""
    rng = np.random.default_rng(seed)
    x = np.exp2(rng.uniform(-140, 127.9, n)).astype(np.float32)
    ys = []
    for e in (*BOUNDARIES, 0.5, 1.0):
        base = (x.astype(np.float64) * e).astype(np.float32).view(np.int32)
        ys += [(base + k).view(np.float32) for k in range(-ulps, ulps + 1)]
    # the upper test's switch on the bit patterns (normal n): bits(n) - bits(d) at its threshold
    base = x.view(np.int32) + int(round(math.log2(UPPER_T) * 2 ** 23))
    ys += [(base + k).view(np.float32) for k in range(-ulps, ulps + 1)]
    y = np.concatenate(ys)
    x = np.tile(x, len(ys))
    ok = np.isfinite(y)
    y, x = y[ok], x[ok]
    return (np.concatenate([y, x, -y, -x, y, x, -y, -x]),
            np.concatenate([x, y, x, y, -x, -y, -x, -y]))


def atan2_inputs(n: int = 1 << 20, seed: int = 11) -> tuple[np.ndarray, np.ndarray]:
    """Inputs covering the whole finite range: every direction at radii 2^-60 … 2^60,
    random finite bit patterns, the axes, zeros, and the neighbourhoods of the reduction's
    interval boundaries (:func:`boundary_inputs`)."""
    rng = np.random.default_rng(seed)
    m = n // 2
    ang = rng.uniform(-math.pi, math.pi, m)
    rad = np.exp2(rng.uniform(-60, 60, m))
    y1, x1 = rad * np.sin(ang), rad * np.cos(ang)
    bits = rng.integers(0, 1 << 32, size=(2, n - m), dtype=np.uint64).astype(np.uint32)
    yb, xb = bits[0].view(np.float32), bits[1].view(np.float32)
    ok = np.isfinite(yb) & np.isfinite(xb)
    s = np.array([0.0, -0.0, 1.0, -1.0, 1e-30, -1e-30, 3e38, -3e38])
    ys, xs = np.meshgrid(s, s)
    yn, xn = boundary_inputs()
    y = np.concatenate([y1, yb[ok], ys.ravel(), yn])
    x = np.concatenate([x1, xb[ok], xs.ravel(), xn])
    return y.astype(np.float32), x.astype(np.float32)


def measure_atan2_ulp(tmp_dir, n: int = 1 << 20, inputs=None) -> dict:
    """max / mean ulp of :data:`ATAN2` against atan2 in float64 rounded to float32, on
    :func:`atan2_inputs` (``n``) or the given (y, x)."""
    lib = host_library(tmp_dir)
    y, x = atan2_inputs(n) if inputs is None else inputs
    got = atan2_host(lib, y, x)
    ref = np.arctan2(y.astype(np.float64), x.astype(np.float64)).astype(np.float32)
    u = ulp(got, ref)
    return {"n": int(y.size), "max_ulp": int(u.max()), "mean_ulp": float(u.mean()),
            "exact_fraction": float(np.mean(u == 0))}


# --- AVR cycles (simavr) ----------------------------------------------------------------

def avr_atan2_cycles(work_dir, y, x, source: str | None = None, target=None) -> tuple[list[int], np.ndarray]:
    """Cycles of one call (the call included) of :data:`ATAN2`, or of another C text defining
    ``symquad_atan2f``, on each (y, x) in simavr (codegen/avr_runner.c, GPIOR0 markers around
    the call), and the AVR's float32 results (for comparison with :func:`atan2_host`)."""
    from pathlib import Path

    from . import avr
    d = Path(work_dir)
    y = np.asarray(y, np.float32).ravel()
    x = np.asarray(x, np.float32).ravel()

    def arr(v) -> str:
        return ", ".join(float_literal(float(a)) for a in v)

    src = d / "atan2_cycles.c"
    src.write_text(f"""\
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <stdint.h>
{source or ATAN2}
static volatile float in_y[{y.size}] = {{{arr(y)}}};
static volatile float in_x[{x.size}] = {{{arr(x)}}};
volatile float bench_out[1];
int main(void)
{{
  float (*volatile f)(float, float) = symquad_atan2f;   /* an opaque call, as in a kernel */
  uint16_t i;
  for (i = 0; i < {y.size}U; ++i) {{
    float a = in_y[i], b = in_x[i], r;
    GPIOR0 = 1;
    r = f(a, b);
    GPIOR0 = 2;
    bench_out[0] = r;
    GPIOR0 = 3;
  }}
  cli();
  sleep_enable();
  sleep_cpu();
  return 0;
}}
""")
    elf = d / "atan2_cycles.elf"
    avr.compile_elf([src], elf, target=target)
    steps, _ = avr.simulate(elf, target=target)
    return [s["cycles"] for s in steps], np.frombuffer(b"".join(s["out"] for s in steps), "<f4")
