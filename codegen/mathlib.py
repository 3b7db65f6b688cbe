"""The float32 math library of the generated kernels: one C text for the host and the AVR.

avr-libc's ``atan2``/``asin`` are not glibc's (the Euler laws' rotor speeds differed by up
to 1,800 ulp between the two builds) and cost ≈ 3,000 cycles each.  The kernels call
:data:`ATAN2` instead, C built only from IEEE-754 float32 add, multiply and one divide
(correctly rounded on both targets) plus integer tests on the bit patterns, so both builds
compute the same bits.  Its error against the correctly rounded atan2 is measured by
:func:`measure_atan2_ulp` (tests/test_mathlib.py, README "Benchmark"): at most
:data:`ATAN2_MAX_ULP` ulp over finite inputs.

Method: octant reduction on |y|, |x| (integer compares of the bit patterns), then
t = num/den ∈ [0, 1/2] or t = (num − den)/(num + den) ∈ (−1/3, 0] (one division either
way); atan t = t + t z P(z), z = t², P of degree 4 (:data:`ATAN_P`); the angle is
B_hi + (B_lo ± r) with the octant's constant B split in two floats, the sign of y last.  Non-finite inputs give
NaN or the limit (the step's finite checks reject them before and after)."""
from __future__ import annotations

import math

import numpy as np

from .c_printer import float_literal

ATAN2_MAX_ULP = 2
"""Bound of the measured error (float32 ulp against the correctly rounded atan2)."""

ATAN_P = (-0.3333323430716145, 0.19994226719133124, -0.14175011113213434, 0.10160017352300092,
          -0.051326009172388436)
"""atan t = t + t z P(z), z = t², on |t| <= 1/2: P fitted for minimal relative error
(iteratively reweighted least squares on Chebyshev nodes; 5.3e-9 = 0.09 ulp before float32
rounding of the coefficients and the evaluation)."""
REDUCE = 0.5
"""num > REDUCE·den takes t = (num − den)/(num + den) ∈ (−1/3, 0]: then num − den is exact
(Sterbenz) and the polynomial's domain is |t| <= 1/2."""


def _bases() -> list[tuple[float, str]]:
    """(B, sign of r) per octant code k: bit 0 the second reduction, bit 1 |y| > |x|,
    bit 2 x < 0."""
    q = math.pi / 4
    return [(0.0, "+"), (q, "+"), (2 * q, "-"), (q, "-"),
            (4 * q, "-"), (3 * q, "-"), (2 * q, "+"), (3 * q, "+")]


def _split(b: float) -> tuple[float, float]:
    hi = float(np.float32(b))
    return hi, float(np.float32(b - hi))


def _atan2_c() -> str:
    lit = float_literal
    c = [lit(x) for x in ATAN_P]
    cases = []
    for k, (b, sgn) in enumerate(_bases()):
        if b == 0.0:
            expr = "r"
        else:
            hi, lo = _split(b)
            expr = f"{lit(hi)} + ({lit(lo)} {sgn} r)"
        cases.append(f"    case {k}: r = {expr}; break;")
    horner = [f"  p = {c[-1]} * z;"]
    for ci in reversed(c[:-1]):
        horner.append(f"  p = (p + ({ci})) * z;" if ci.startswith("-") else f"  p = (p + {ci}) * z;")
    return f"""\
/* atan2 in float32, the same bits on the host and the AVR (codegen/mathlib.py): error at most
 * {ATAN2_MAX_ULP} ulp against the correctly rounded atan2 over finite inputs (measured). */
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("O2")))
#endif
static float symquad_atan2f(float y, float x)
{{
  union {{ float f; uint32_t u; }} by, bx, bn, bd, b2;
  float t, z, p, r;
  uint8_t k = 0;
  by.f = y;
  bx.f = x;
  bn.u = by.u & 0x7FFFFFFFUL;
  bd.u = bx.u & 0x7FFFFFFFUL;
  if (bn.u > bd.u) {{            /* |y| > |x|: the angle from the y axis */
    uint32_t tmp = bn.u;
    bn.u = bd.u;
    bd.u = tmp;
    k = 2;
  }}
  if (bd.u == 0UL) {{            /* x = y = 0: +-0 or +-pi by the signs, as C99 */
    r = (bx.u & 0x80000000UL) ? {lit(math.pi)} : 0.0f;
    return (by.u & 0x80000000UL) ? -r : r;
  }}
  /* 2 num > den on the bit patterns (both >= 0): doubling is +1 in the exponent field of a
   * normal number (the maximum becomes the pattern of infinity) and a shift of a subnormal */
  b2.u = (bn.u >= 0x00800000UL) ? bn.u + 0x00800000UL : bn.u << 1;
  if (b2.u > bd.u) {{
    if (bd.u >= 0x7E800000UL) {{   /* |x|, |y| >= 2^126: num + den would overflow */
      bn.f = bn.f * 0.25f;
      bd.f = bd.f * 0.25f;
    }}
    t = (bn.f - bd.f) / (bn.f + bd.f);
    k |= 1;
  }} else {{
    t = bn.f / bd.f;
  }}
  if (bx.u & 0x80000000UL) k |= 4;
  z = t * t;
{chr(10).join(horner)}
  r = p * t + t;
  switch (k) {{
{chr(10).join(cases)}
    default: break;
  }}
  return (by.u & 0x80000000UL) ? -r : r;
}}
"""


ATAN2 = _atan2_c()
FUNCTIONS = {"atan2": ("symquad_atan2f", ATAN2)}
"""IR op -> (C name, C definition) of the library."""


def source_for(ops: set[str]) -> str:
    """The library functions a kernel using ``ops`` needs (empty if none)."""
    return "".join(FUNCTIONS[o][1] + "\n" for o in sorted(ops) if o in FUNCTIONS)


# --- measurement (host build of the same C) -------------------------------------------

def host_library(tmp_dir) -> "ctypes.CDLL":
    """The library compiled for the host (float32, no contraction) with a batch entry."""
    import ctypes
    import subprocess
    from pathlib import Path
    d = Path(tmp_dir)
    src = d / "mathlib.c"
    src.write_text("#include <stdint.h>\n" + ATAN2 + """
void batch_atan2(const float *y, const float *x, float *out, long n)
{
  long i;
  for (i = 0; i < n; ++i) out[i] = symquad_atan2f(y[i], x[i]);
}
""")
    so = d / "mathlib.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off",
                    "-fno-fast-math", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion",
                    "-o", str(so), str(src)], check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(so))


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


def atan2_inputs(n: int = 1 << 20, seed: int = 11) -> tuple[np.ndarray, np.ndarray]:
    """Inputs covering the whole finite range: every direction at radii 2^-60 … 2^60,
    random finite bit patterns, the axes, diagonals and octant boundaries (tan π/8)."""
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
    r = np.exp2(rng.uniform(-30, 30, 4096))
    e = np.float32(REDUCE)
    near = np.concatenate([r * np.nextafter(e, 0), r * e, r * np.nextafter(e, 1), r, -r])
    y = np.concatenate([y1, yb[ok], ys.ravel(), near, r])
    x = np.concatenate([x1, xb[ok], xs.ravel(), np.concatenate([r] * 3 + [r, r]), -near[:4096]])
    return y.astype(np.float32), x.astype(np.float32)


def measure_atan2_ulp(tmp_dir, n: int = 1 << 20) -> dict:
    """max / mean ulp of :data:`ATAN2` against atan2 in float64 rounded to float32."""
    lib = host_library(tmp_dir)
    y, x = atan2_inputs(n)
    got = atan2_host(lib, y, x)
    ref = np.arctan2(y.astype(np.float64), x.astype(np.float64)).astype(np.float32)
    u = ulp(got, ref)
    return {"n": int(y.size), "max_ulp": int(u.max()), "mean_ulp": float(u.mean()),
            "exact_fraction": float(np.mean(u == 0))}
