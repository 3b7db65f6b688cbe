"""The target's own soft-float add, subtract, multiply and divide (codegen/targets/atmega2560/
templates/fplib.S, emitted into symquad_io.c): bit-exact with the host's IEEE-754 binary32
arithmetic (round to nearest even, gradual underflow).  The sum and difference exhaustively over
every pair of exponents with patterned significands and both signs, over every cancellation
depth at every exponent, and over 2·10^5 (10^6 with --slow) seeded random pairs (near exponents,
cancellations, subnormals, special values); the product over every pair of exponents and as
many random pairs, most across the underflow and overflow edges, and every ea at the exponent
sums that bound its fast path; the quotient over the same pairs.  NaN results are the one
pattern 0xffc00000.  And the firmware calls these routines."""
from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from symquad.codegen import avr, c_printer, costtable, generate, targets

pytestmark = pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="avr-gcc missing")

# the generators' draws: a hash of the pair number and the draw count, so that any range of
# pair numbers runs alone (the same C on the host and on the AVR)
RND = r"""static uint32_t s_key;             /* the pair number: draws depend on it only (any range runs alone) */
static uint8_t s_draw;
static uint32_t rnd(void)
{
  uint32_t h = s_key * 0x9e3779b1u + (uint32_t)(++s_draw) * 0x85ebca6bu;
  h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
  return h;
}
"""

# pair number k -> operands and the operation, the same C on the host and on the AVR
GEN = r"""
#include <stdint.h>
#define N_EXP (256ul * 256ul * 8ul)       /* every (ea, eb): 8 significand pairs, signs, +/- */
#define N_CAN (256ul * 32ul * 16ul)       /* every exponent, cancellation depth 0..31, 16 variants */
static const uint32_t mant[8][2] = {{0x7fffffu, 0x7fffffu}, {0u, 0x7fffffu}, {0x7fffffu, 1u},
  {0x400000u, 0x3fffffu}, {0u, 0u}, {1u, 0x7ffffeu}, {0x555555u, 0x2aaaaau}, {0x000001u, 0x000001u}};
static const uint32_t special[16] = {0, 0x80000000u, 1, 0x807fffffu, 0x00800000u, 0x7f7fffffu,
  0xff7fffffu, 0x7f800000u, 0xff800000u, 0x7fc00000u, 0x3f800000u, 0xbf7fffffu, 0x00ffffffu,
  0x80800001u, 0x7f000000u, 0x0b800000u};
""" + RND + r"""static uint32_t with_exp(uint32_t x, int32_t e)
{
  if (e < 0) e = 0;
  if (e > 255) e = 255;
  return (x & 0x807fffffu) | ((uint32_t)e << 23);
}
/* returns 1 for a - b, 0 for a + b */
static int gen(uint32_t k, uint32_t *pa, uint32_t *pb)
{
  uint32_t a, b, r, x, y;
  s_key = k;
  s_draw = 0;
  if (k < N_EXP) {
    uint32_t ea = (k >> 11) & 0xffu, eb = (k >> 3) & 0xffu;
    uint32_t m = (((k >> 2) & 1u) << 2) | ((ea ^ eb) & 3u);
    a = (ea << 23) | mant[m][0] | ((k & 1u) << 31);
    b = (eb << 23) | mant[m][1] | ((k & 2u) << 30);
    *pa = a; *pb = b;
    return (int)(((k >> 11) ^ (k >> 3)) & 1u);          /* ea + eb odd: a - b */
  }
  k -= N_EXP;
  if (k < N_CAN) {               /* the top depth bits equal, opposite effective signs */
    uint32_t e = (k >> 9) & 0xffu, depth = (k >> 4) & 31u, v = k & 15u, m;
    x = rnd();
    m = x & 0x7fffffu;
    a = (e << 23) | m;
    b = depth < 23u ? a ^ (1ul << (22u - depth)) ^ (rnd() & ((1ul << (22u - depth)) - 1u)) : a ^ (depth - 23u);
    if (v & 1u) b = with_exp(b, (int32_t)e - 1);    /* exponent difference 1 */
    if (v & 2u) { uint32_t t = a; a = b; b = t; }
    if (v & 4u) { a ^= 0x80000000u; b ^= 0x80000000u; }
    *pa = a; *pb = b;
    if (v & 8u) { *pb = b ^ 0x80000000u; return 0; }
    return 1;
  }
  r = rnd(); x = rnd(); y = rnd();
  a = x; b = y;
  switch (r & 7u) {
  case 0: case 1: break;
  case 2: case 3: b = with_exp(y, (int32_t)((x >> 23) & 0xffu) + (int32_t)((r >> 8) % 61u) - 30); break;
  case 4: b = a ^ 0x80000000u ^ (y & ((1ul << ((r >> 8) % 25u)) - 1u)); break;
  case 5: b = with_exp((a ^ 0x80000000u) ^ (y & ((1ul << ((r >> 8) % 24u)) - 1u)),
                       (int32_t)((x >> 23) & 0xffu) - 1); break;
  case 6: a = with_exp(x, (int32_t)((r >> 8) % 4u)); b = with_exp(y, (int32_t)((r >> 12) % 4u)); break;
  default:
    if (r & 0x100u) a = special[(r >> 9) & 15u];
    if (r & 0x2000u) b = special[(r >> 14) & 15u];
    break;
  }
  if (r & 0x40000000u) { uint32_t t = a; a = b; b = t; }
  *pa = a; *pb = b;
  return (int)(r >> 31);
}
"""
N_EXP, N_CAN = 256 * 256 * 8, 256 * 32 * 16

# the multiplier's pairs: every (ea, eb) with 8 significand pairs (half of them with a random
# first significand) and mixed signs, then seeded random pairs, most with exponent sums across
# the underflow and overflow edges, subnormal operands and special values
MGEN = r"""#include <stdint.h>
""" + RND + r"""static const uint32_t mant[8][2] = {{0x7fffffu, 0x7fffffu}, {0u, 0x7fffffu}, {0x7fffffu, 1u},
  {0x400000u, 0x3fffffu}, {0u, 0u}, {1u, 0x7ffffeu}, {0x555555u, 0x2aaaaau}, {0x000001u, 0x000001u}};
static const uint32_t special[16] = {0, 0x80000000u, 1, 0x807fffffu, 0x00800000u, 0x7f7fffffu,
  0xff7fffffu, 0x7f800000u, 0xff800000u, 0x7fc00000u, 0x3f800000u, 0xbf7fffffu, 0x00ffffffu,
  0x80800001u, 0x7f000000u, 0x0b800000u};
#define NE (256ul * 256ul * 8ul)
static void mgen(uint32_t k, uint32_t *pa, uint32_t *pb)
{
  uint32_t a, b, r, x, y; int32_t e;
  s_key = k; s_draw = 0;
  if (k < NE) {
    uint32_t ea = (k >> 11) & 0xffu, eb = (k >> 3) & 0xffu, m = k & 7u;
    a = (ea << 23) | mant[m][0] | ((eb & 1u) << 31);
    b = (eb << 23) | mant[m][1] | ((ea & 1u) << 31);
    if ((k >> 2) & 1u) { a ^= rnd() & 0x7fffffu; }
    *pa = a; *pb = b; return;
  }
  r = rnd(); x = rnd(); y = rnd(); a = x; b = y;
  switch (r & 7u) {
  case 0: case 1: break;
  case 2: case 3: case 4:   /* exponent sum near the underflow / overflow edges */
    e = (int32_t)((r >> 8) % 300u) - 20;       /* ea + eb - 127 target */
    { int32_t ea = (int32_t)((x >> 23) & 0xffu), eb = e + 127 - ea;
      if (eb < 0) eb = 0; if (eb > 255) eb = 255;
      b = (y & 0x807fffffu) | ((uint32_t)eb << 23); }
    break;
  case 5: a = (x & 0x807fffffu) | (((r >> 8) % 3u) << 23); break;
  case 6: a = x & 0x80ffffffu; b = (y & 0x807fffffu) | ((uint32_t)(100u + (r >> 8) % 60u) << 23); break;
  default:
    if (r & 0x100u) a = special[(r >> 9) & 15u];
    if (r & 0x2000u) b = special[(r >> 14) & 15u];
    break;
  }
  *pa = a; *pb = b;
}
"""
N_MEXP = 256 * 256 * 8

# the multiplier's fast path and its edges: exponent sums ea + eb around 128 (its lower end; below
# it the general path's underflow) and around 381 (its upper end: 381 its own tail, infinity
# or the exponent 254 after the normalisation bit; above it infinity at once), every ea, with
# significand pairs whose product lies just below 2 (rounding into the next binade), at 1, 2
# and 4, and both signs
EGEN = r"""#include <stdint.h>
static const uint32_t em[8] = {0x3504f3u, 0x3504f2u, 0x3504f4u, 0u, 0x7fffffu, 0x400000u, 1u, 0x3504f0u};
static const uint16_t sums[10] = {126u, 127u, 128u, 129u, 130u, 379u, 380u, 381u, 382u, 383u};
static void egen(uint32_t k, uint32_t *pa, uint32_t *pb)
{
  uint32_t m = k & 63u, t = (k >> 6) % 2540u, s = sums[t % 10u], ea = 1u + t / 10u, eb;
  eb = s > ea ? s - ea : 0u;
  if (eb < 1u) eb = 1u;
  if (eb > 254u) eb = 254u;
  *pa = (ea << 23) | em[m & 7u] | ((k / (64ul * 2540ul)) << 31);
  *pb = (eb << 23) | em[m >> 3];
}
"""
N_EDGE = 64 * 2540 * 2

# the square root's operands: every exponent with patterned and random significands (both
# signs), the exact squares of 12-bit integers and their neighbours, the nearest floats to the
# squares of odd 13-bit integers (the roots nearest a rounding boundary) and theirs, at exponents
# of both parities across the range, then random patterns (any sign, subnormals, infinities, NaN)
# and random positive values
SGEN = r"""#include <stdint.h>
#include <string.h>
#include <math.h>
""" + RND + r"""static const uint32_t smant[8] = {0u, 1u, 0x7fffffu, 0x400000u, 0x3fffffu, 0x555555u, 0x2aaaaau, 0x7ffffeu};
#define N_SPAT 32768ul
#define N_SQ (6ul * 65536ul)
static uint32_t sgen(uint32_t k)
{
  uint32_t x, t, j, v, e;
  float f;
  s_key = k; s_draw = 0;
  if (k < N_SPAT) {
    e = (k >> 6) & 0xffu;
    x = (e << 23) | ((k & 63u) < 8u ? smant[k & 7u] : rnd() & 0x7fffffu);
    return (k & 16384u) ? x | 0x80000000u : x;
  }
  k -= N_SPAT;
  if (k < N_SQ) {
    t = k / 6u; v = k % 6u;
    j = 2048u + (t & 2047u);
    f = v < 3u ? (float)(j * j) : (float)((2u * j + 1u) * (2u * j + 1u));
    memcpy(&x, &f, 4);
    if (v % 3u == 1u) x += 1u;
    if (v % 3u == 2u) x -= 1u;
    e = (x >> 23) & 0xffu;
    e = e + 7u * ((t >> 11) & 31u) - 120u;
    return (x & 0x807fffffu) | ((e & 0xffu) << 23);
  }
  x = rnd();
  return (k & 1u) ? x & 0x7fffffffu : x;
}
"""
N_SQRT = 32768 + 6 * 65536

AVR_MAIN = r"""
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include <string.h>
#include "pairs.h"
volatile float bench_out[1];
int main(void)
{
  uint32_t k;
  for (k = FIRST; k < LAST; ++k) {
    volatile float va, vb;
    float a, b, r;
    uint32_t wa, wb;
    int sub = PAIR(k, &wa, &wb);
    memcpy((void *)&va, &wa, 4);
    memcpy((void *)&vb, &wb, 4);
    a = va;
    b = vb;
""" + costtable.TIMED % {"expr": "OP"}      # the cost table's own timed call and end
HOST_MAIN = c_printer.FP_MODE + r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "pairs.h"
int main(int argc, char **argv)
{
  uint32_t k, n = (uint32_t)strtoul(argv[1], 0, 10);
  SYMQUAD_FP_MODE();        /* the host build's mode: tiny results flushed, like fplib.S */
  for (k = 0; k < n; ++k) {
    volatile float va, vb;
    float r;
    uint32_t wa, wb, wr;
    int sub = PAIR(k, &wa, &wb);
    float a, b;
    memcpy((void *)&va, &wa, 4);
    memcpy((void *)&vb, &wb, 4);
    a = va;
    b = vb;
    r = OP;
    memcpy(&wr, &r, 4);
    fwrite(&wr, 4, 1, stdout);
  }
  return 0;
}
"""
TGT = targets.get("atmega2560")


def _is_nan(w: int) -> bool:
    return (w & 0x7FFFFFFF) > 0x7F800000


def _compare(tmp_path, gen: str, pair: str, op: str, n: int) -> list[int]:
    """The host's and the AVR's results of pairs 0..n-1 compared; returns the host's."""
    (tmp_path / "pairs.h").write_text(gen + f"\n#define PAIR(k, pa, pb) {pair}\n#define OP ({op})\n")
    (tmp_path / "host.c").write_text(HOST_MAIN)
    (tmp_path / "avr.c").write_text(AVR_MAIN)
    host = tmp_path / "host"
    subprocess.run(["cc", "-O1", "-ffp-contract=off", "-Wno-unused-variable", "-o", str(host),
                    str(tmp_path / "host.c"), "-lm"], check=True)
    want = struct.unpack(f"<{n}I", subprocess.run([str(host), str(n)], capture_output=True,
                                                  check=True).stdout)
    runtime = costtable.runtime(TGT, tmp_path)
    assert runtime, "the target has its own routines"
    got = []
    # one ELF per range (the pairs depend on their number only)
    edges = list(range(0, n, 1_200_000)) + [n]
    for lo, hi in zip(edges, edges[1:]):
        elf = tmp_path / f"fp-{lo}.elf"
        avr.compile_elf([tmp_path / "avr.c", *runtime], elf, include=[tmp_path], werror=False,
                        target=TGT, extra=[f"-DFIRST={lo}UL", f"-DLAST={hi}UL", "-fno-builtin"])
        steps, _ = avr.simulate(elf, target=TGT)
        assert len(steps) == hi - lo
        got += [struct.unpack("<I", s["out"][:4])[0] for s in steps]
    bad = [(k, w, g) for k, (w, g) in enumerate(zip(want, got))
           if (g != 0xFFC00000 if _is_nan(w) else g != w)]
    assert not bad, f"{len(bad)} results differ, first (pair, host, avr): {[tuple(map(hex, b)) for b in bad[:5]]}"
    return list(want)


def _is_subnormal(w: int) -> bool:
    return (w >> 23) & 0xFF == 0 and w & 0x7FFFFF != 0


def _classes_reached(want):
    """NaN, infinities, exact zeros of both signs, and no subnormal result (flushed: FTZ)."""
    for cls in (lambda w: _is_nan(w), lambda w: w & 0x7FFFFFFF == 0x7F800000,
                lambda w: w == 0, lambda w: w == 0x80000000):
        assert sum(map(cls, want)) >= 20
    assert not any(map(_is_subnormal, want))


@pytest.mark.parametrize("n_random", [200_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_add_subtract_bit_exact_with_host(tmp_path, n_random):
    want = _compare(tmp_path, GEN, "gen(k, pa, pb)", "sub ? a - b : a + b", N_EXP + N_CAN + n_random)
    _classes_reached(want)


@pytest.mark.parametrize("n_random", [200_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_multiply_bit_exact_with_host(tmp_path, n_random):
    want = _compare(tmp_path, MGEN, "(mgen(k, pa, pb), 0)", "(void)sub, a * b", N_MEXP + n_random)
    _classes_reached(want)


def test_multiply_fast_path_edges_bit_exact_with_host(tmp_path):
    """Every ea at the exponent sums that bound the multiplier's fast path (126..130, 379..383)
    with products just below 2, at 1, 2 and 4: the same results as the host's, infinities and
    the largest finite values, the least normal ones and the flushed tiny products (zeros of
    both signs) all reached, no result subnormal."""
    want = _compare(tmp_path, EGEN, "(egen(k, pa, pb), 0)", "(void)sub, a * b", N_EDGE)
    assert sum(w & 0x7FFFFFFF == 0x7F800000 for w in want) > 1000
    assert sum((w >> 23) & 0xFF == 254 for w in want) > 1000
    assert sum((w >> 23) & 0xFF == 1 for w in want) > 100
    assert sum(w == 0 for w in want) > 100 and sum(w == 0x80000000 for w in want) > 100
    assert not any(map(_is_subnormal, want))


@pytest.mark.parametrize("n_random", [200_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_divide_bit_exact_with_host(tmp_path, n_random):
    """The multiplier's pairs divided: quotients across underflow and overflow, subnormal
    divisors and dividends, zeros and infinities either side."""
    want = _compare(tmp_path, MGEN, "(mgen(k, pa, pb), 0)", "(void)sub, a / b", N_MEXP + n_random)
    _classes_reached(want)


@pytest.mark.parametrize("n_random", [200_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_sqrt_bit_exact_with_host(tmp_path, n_random):
    """sqrtf against the host's (IEEE: correctly rounded): every exponent, exact squares and
    their neighbours, the roots nearest a rounding boundary, random operands; NaN for every
    negative but -0, -0 itself, +inf itself."""
    want = _compare(tmp_path, SGEN, "(*(pa) = sgen(k), *(pb) = 0, 0)", "(void)sub, (void)b, sqrtf(a)",
                    N_SQRT + n_random)
    assert sum(map(_is_nan, want)) > 1000 and want.count(0x80000000) > 0 and want.count(0x7F800000) > 0
    assert sum(w & 0x7FFFFFFF < 0x7F800000 and (w >> 23) > 0 for w in want) > 400_000


def test_sqrt_table_is_its_formula():
    """S 2^8 the chord of sqrt(A 2^23) over A in [i 2^17, (i + 1) 2^17) at its start, raised by
    half the sagitta, D its slope per 2^9 (clamped so that S 2^8 + 255 D < 2^24), K = 2^32 /
    (2 sqrt(M)) at the interval's centre."""
    import math
    tab = costtable.sqrt_table(TGT)
    for i in range(64, 256):
        s, d, k = (int(v) for v in tab[i])
        lo, hi = i << 17, (i + 1) << 17
        ylo, yhi, ymid = (math.sqrt(v * 2.0 ** 23) for v in (lo, hi, (lo + hi) / 2))
        sag = (ylo + yhi) / 2 - ymid
        assert s == round((ylo - sag / 2) / 256)
        assert d == min(round((yhi - ylo) / 256), ((1 << 24) - 1 - s * 256) // 255)
        assert k == round(2.0 ** 32 / (2 * ymid))


def test_sqrt_first_root_within_two_over_a_binade_pair():
    """The table root and its Newton step as the routine computes them (costtable.sqrt_first_root),
    for every significand of both exponent parities (A = m, 2m: all of [2^23, 2^25)): y0 and y1
    fit 24 bits, the remainder's bytes 2..4 fit 24 signed bits, the step 16, and y1 lies within
    2 of isqrt(A 2^23), so the exact remainder's correction takes at most two steps."""
    import numpy as np
    tab = costtable.sqrt_table(TGT)
    worst = 0
    for lo in range(1 << 23, 1 << 25, 1 << 22):
        f = costtable.sqrt_first_root(np.arange(lo, lo + (1 << 22), dtype=np.int64), tab)
        assert f["y0"].max() < 1 << 24 and np.abs(f["neg"]).max() < 1 << 23 and f["step"].max() < 1 << 16
        assert f["y1"].max() < 1 << 24 and f["y1"].min() >= 1 << 23
        worst = max(worst, int(np.abs(f["y1"] - f["isqrt"]).max()))
    assert worst == 2                    # (the cost table's sqrt classes cover -2..2)


def test_firmware_calls_the_runtime(tmp_path):
    """The image make builds links the runtime's add, subtract, multiply, divide and square root,
    not avr-libc's, and the cost
    table's figure is that code's (its hash in the table's toolchain)."""
    from symquad.codegen import bench
    elf = bench.firmware_elf(Path(generate.DEFAULT_OUT), tmp_path)
    src = tmp_path / "only.c"
    src.write_text("#include <math.h>\nint main(void) { volatile float a = 1.0f, b = 2.0f; a = a + b; a = a - b; a = a * b; "
                   "a = a / b; a = sqrtf(a); return 0; }\n")
    ref = tmp_path / "only.elf"
    avr.compile_elf([src, *costtable.runtime(TGT, tmp_path)], ref, werror=False, target=TGT)
    for f in ("__addsf3", "__subsf3", "__mulsf3", "__divsf3", "sqrt"):
        code = avr.function_code(elf, f)
        assert code and code == avr.function_code(ref, f)
    syms = avr.symbols(elf)
    assert not {"__addsf3x", "__mulsf3x", "__divsf3x"} & set(syms)   # avr-libc's are not linked
    assert costtable.toolchain(TGT)["runtime_sha256"] == \
        __import__("json").loads(costtable.path(TGT).read_text())["toolchain"]["runtime_sha256"]


# ---------------------------------------------------------------------------------------------
# The flush's edge: results within a few units of the least normal 2^-126, where a tiny result
# is flushed and one whose rounding to 24 bits (exponent unbounded) carries to 2^-126 is kept
# (x86's tininess after rounding, which the host build's MXCSR.FTZ applies).
LEAST = 2.0 ** -126
EDGE_TARGETS = (LEAST * (1 - 2.0 ** -23), LEAST * (1 - 2.0 ** -24), LEAST * (1 - 1.5 * 2.0 ** -25),
                LEAST * (1 - 2.0 ** -25), LEAST * (1 - 2.0 ** -26), LEAST, LEAST * (1 + 2.0 ** -24))
TABLE = r"""#include <stdint.h>
#if defined(__AVR__)
#include <avr/pgmspace.h>
#define RD(p) pgm_read_dword(p)
#else
#define PROGMEM
#define RD(p) (*(p))
#endif
static const uint32_t tab[%(n)d][3] PROGMEM = {%(rows)s};
static int tpair(uint32_t k, uint32_t *pa, uint32_t *pb)
{
  *pa = RD(&tab[k][0]);
  *pb = RD(&tab[k][1]);
  return (int)RD(&tab[k][2]);
}
"""


def _f32(x: float) -> int:
    return struct.unpack("<I", struct.pack("<f", x))[0]


def _edge_pairs(op: str, n: int = 50, seed: int = 20261220) -> list[tuple[int, int, int]]:
    """Operand pairs whose exact result lies at the flush's edge: for each of ``n`` seeded first
    operands (normal over every exponent that allows it, and subnormal), the second chosen so
    that the result is each of EDGE_TARGETS (either sign), then moved by up to 3 units; for the
    sum, differences on the 2^-149 grid that land exactly at and below 2^-126."""
    import numpy as np
    rng = np.random.default_rng(seed)
    out = []
    if op in ("mul", "div"):
        for k in range(n):
            e = int(rng.integers(0, 254)) if k % 4 else 0          # every 4th a subnormal
            a = (e << 23) | int(rng.integers(1, 1 << 23)) | (int(rng.integers(0, 2)) << 31)
            av = float(np.frombuffer(struct.pack("<I", a), "<f4")[0])
            for t in EDGE_TARGETS:
                bv = t / av if op == "mul" else av / t
                if not (0 < abs(bv) < 3.4e38):
                    continue
                b0 = _f32(bv)
                for d in (-3, -2, -1, 0, 1, 2, 3):
                    b = (b0 + d) & 0xFFFFFFFF
                    if (b >> 23) & 0xFF not in (0xFF,):
                        out.append((a, b ^ (int(rng.integers(0, 2)) << 31), 0))
    else:
        for k in range(n):
            ai = int(rng.integers(1 << 23, 1 << 25))               # a / 2^-149
            for xi in (1 << 23, (1 << 23) + 1, (1 << 23) - 1, 1 << 22, 1, 0, -1, -(1 << 23)):
                bi = ai - xi                                       # a - b = x 2^-149, exact
                if bi <= 0 or bi >= (1 << 25) or (bi >= 1 << 24 and bi & 1):
                    continue
                a, b = _f32(ai * 2.0 ** -149), _f32(bi * 2.0 ** -149)
                s = int(rng.integers(0, 2)) << 31
                out += [(a ^ s, b ^ s, 1), (a ^ s, b ^ s ^ 0x80000000, 0), (b ^ s, a ^ s, 1)]
    return out


@pytest.mark.parametrize("op", ["mul", "div", "add"])
def test_flush_edge_bit_exact_with_host(tmp_path, op):
    """At the least normal the AVR's result is the host's under MXCSR.FTZ bit for bit: tiny
    results, exact ones included, are zeros of their sign, a product whose rounding to 24 bits
    carries to 2^-126 is 2^-126 (where gradual underflow and the flush round differently, both
    outcomes occur), no result is subnormal."""
    pairs = _edge_pairs(op)
    rows = ",".join(f"{{{a:#x}UL,{b:#x}UL,{s}UL}}" for a, b, s in pairs)
    expr = {"mul": "(void)sub, a * b", "div": "(void)sub, a / b", "add": "sub ? a - b : a + b"}[op]
    want = _compare(tmp_path, TABLE % {"n": len(pairs), "rows": rows}, "tpair(k, pa, pb)", expr,
                    len(pairs))
    assert not any(map(_is_subnormal, want))
    least = sum(w & 0x7FFFFFFF == 0x00800000 for w in want)
    zeros = sum(w & 0x7FFFFFFF == 0 for w in want)
    assert least >= 50 and zeros >= 50, (least, zeros)
    assert {w >> 31 for w in want if w & 0x7FFFFFFF == 0} == {0, 1}    # zeros of both signs
    if op == "mul":
        # the results that gradual underflow rounds to 2^-126 and the flush zeroes (exact
        # value in [1 - 2^-24, 1 - 2^-25) 2^-126), and those kept by the rounding's carry
        import numpy as np
        exact = [abs(float(np.float64(np.frombuffer(struct.pack("<I", a), "<f4")[0]))
                     * float(np.frombuffer(struct.pack("<I", b), "<f4")[0])) for a, b, _ in pairs]
        lo, hi = LEAST * (1 - 2.0 ** -24), LEAST * (1 - 2.0 ** -25)
        between = [w for x, w in zip(exact, want) if lo <= x < hi]
        carried = [w for x, w in zip(exact, want) if hi <= x < LEAST]
        assert between and all(w & 0x7FFFFFFF == 0 for w in between)
        assert carried and all(w & 0x7FFFFFFF == 0x00800000 for w in carried)
