"""The target's cost table: the worst-case cycles of each runtime routine the generated code
calls (soft-float add, subtract, multiply, divide, square root, conversions),
established in simavr over the routine's operand classes, with its provenance: avr-libc's, or the
target's own where it has them (templates/fplib.S, linked into every cost harness by :func:`runtime`).

The leaves of the static analysis (:mod:`symquad.codegen.wcet`): the routines' own branches
depend on the operands' exponents and significands (alignment shift by the exponent
difference, normalisation after cancellation, rounding, zeros, subnormals, infinities, NaN),
so each is run on a grid over those classes — every exponent difference of add/sub in
[-40, 40] with both signs and every cancellation depth 0..24 bits, every pair of exponent
classes of mul/div (normal, near overflow, near underflow, subnormal, zero, inf, NaN) with
extreme and random significands and every normalisation depth of a subnormal operand against
every exponent of the other, sqrt over both exponent parities, every significand
bit pattern class and every path of its root's correction (:func:`sqrt_classes`) — plus seeded random operands; for a known constant operand of mul and div, per biased exponent of
the constant, every exponent class of the other operand (:func:`measure_constant`).  A routine's figure is the maximum over
its vectors of the cycles from its first instruction to its return (simavr, cycle-exact); each
float-valued routine's count of subnormal results over its vectors (``subnormal_results``: 0 for
the target's flushing runtime, whose results the static bound then knows are not subnormal).
``symquad bench --target avr --measure-costs`` re-runs it; the table is stored in the target folder
(``costs.json``) and CI checks it is current (same routine code, same figures)."""
from __future__ import annotations

import hashlib
import json
import struct
import tempfile
from pathlib import Path

import numpy as np

from . import avr, generate
from . import targets as targets_mod


def _target(target):
    if isinstance(target, targets_mod.Target):
        return target
    return targets_mod.get(target or targets_mod.DEFAULT)

SEED = 20261219
# routine: (C expression of a, b; operands)
ROUTINES = {
    "__addsf3": ("a + b", 2),
    "__subsf3": ("a - b", 2),
    "__mulsf3": ("a * b", 2),
    "__divsf3": ("a / b", 2),
    "sqrt": ("sqrtf(a)", 1),
    "__fixunssfsi": ("(float)(uint32_t)a", 1),
    "__floatunsisf": ("(float)(uint32_t)(int32_t)b", 2),
}
PER_ELF = 1800                     # operand pairs per harness ELF (PROGMEM < 30 KB)


def _f(bits: int) -> float:
    return struct.unpack("<f", struct.pack("<I", bits & 0xFFFFFFFF))[0]


def _bits(e: int, m: int, s: int = 0) -> int:
    return (s << 31) | ((e & 0xFF) << 23) | (m & 0x7FFFFF)


SPECIAL = [0, 1, 0x7FFFFF, 0x400000, 0x00800000, 0x7F7FFFFF, 0x7F800000, 0x7FC00000,
           0x3F800000, 0x3F7FFFFF, 0x3FFFFFFF, 0x00FFFFFF]
MANT = [0, 1, 0x7FFFFF, 0x400000, 0x3FFFFF, 0x555555, 0x2AAAAA, 0x000001, 0x7FFFFE, 0x400001]


def sqrt_table(target=None) -> np.ndarray:
    """The square root's table as ``templates/fplib.S`` carries it (after ``.Lsq_tab:``): rows
    i = 64..255 of (S, D, K), rows below 64 zero."""
    text = (_target(target).templates / generate.RUNTIME_ASM).read_text()
    lines = text.split(".Lsq_tab:", 1)[1].splitlines()
    data = [int(b, 16) for ln in lines if ln.strip().startswith(".byte")
            for b in ln.split(".byte", 1)[1].split(",")]
    if len(data) != 4 * 192:
        raise ValueError(f"fplib.S: .Lsq_tab has {len(data)} bytes, expected {4 * 192}")
    tab = np.zeros((256, 3), np.int64)
    for k in range(192):
        tab[64 + k] = (data[4 * k] | data[4 * k + 1] << 8, data[4 * k + 2], data[4 * k + 3])
    return tab


def sqrt_first_root(A: np.ndarray, tab: np.ndarray) -> dict:
    """The square root's first root as the routine computes it (its bytes and truncations) for
    significands A = m or 2m in [2^23, 2^25): y0 (table), the remainder's bytes 2..4 (24-bit
    signed, the sign flipped: (y0^2 - M) >> 16), the Newton step, y1, and isqrt(A 2^23)."""
    i, t, W = A >> 17, (A >> 9) & 0xFF, (A << 7) & 0xFFFFFF
    y0 = (tab[i, 0] << 8) + t * tab[i, 1]
    a0, a1, a2 = y0 & 0xFF, (y0 >> 8) & 0xFF, y0 >> 16
    q = (2 * ((a0 * a1 >> 8) + a0 * a2 + (a1 * a2 << 8)) + a1 * a1 + (a2 * a2 << 16)) & 0xFFFFFF
    neg = (q - W) & 0xFFFFFF
    neg = np.where(neg >= 1 << 23, neg - (1 << 24), neg)
    step = (np.abs(neg) * tab[i, 2]) >> 16
    y1 = np.where(neg < 0, y0 + step, y0 - step)
    M = A << 23
    r = np.floor(np.sqrt(M.astype(np.float64))).astype(np.int64)
    r = np.where(r * r > M, r - 1, r)
    r = np.where((r + 1) * (r + 1) <= M, r + 1, r)
    return {"y0": y0, "neg": neg, "step": step, "y1": y1, "isqrt": r}


def sqrt_classes(target=None) -> list[int]:
    """Normal operands of every path through the square root's correction: for both exponent
    parities, each distance y1 - isqrt(M) the first root can have, with and without the
    rounding up (and the exact roots), the first few significands found on a seeded sample of
    [2^23, 2^25), at exponents across the range."""
    tab = sqrt_table(target)
    A = np.random.default_rng(SEED + 11).integers(1 << 23, 1 << 25, 1 << 18)
    f = sqrt_first_root(A, tab)
    M, r = A << 23, f["isqrt"]
    up = M - r * r > r
    out = []
    for odd in (0, 1):                              # A = m (E odd) or 2m (E even)
        sel = (A >> 24) == (1 - odd)
        for d in np.unique(f["y1"] - r):
            for u in (False, True):
                hit = np.flatnonzero(sel & (f["y1"] - r == d) & (up == u))[:4]
                for k, j in enumerate(hit):
                    a = int(A[j])
                    m = a if odd else a >> 1        # 2m is even: A's own bit 0 is m's zero
                    if not odd and a & 1:
                        continue
                    e = (1 + 2 * k * 31) | 1 if odd else 2 + 2 * k * 31
                    out.append(_bits(e, m & 0x7FFFFF))
    out += [_bits(e, 0) for e in (1, 2, 127, 128, 253, 254)]   # exact roots: D = 0
    return out


def operand_classes(routine: str, rng) -> list[tuple[int, int]]:
    """Bit patterns (a, b) covering the routine's operand classes."""
    out = []
    sp = SPECIAL + [s | 0x80000000 for s in SPECIAL]
    if routine in ("__addsf3", "__subsf3"):
        for d in range(-40, 41):                       # exponent difference
            for sa in (0, 1):
                for sb in (0, 1):
                    for ma, mb in ((0x7FFFFF, 0x7FFFFF), (0, 0x7FFFFF), (0x7FFFFF, 1),
                                   (0x400000, 0x3FFFFF)):
                        e = 127 if d >= 0 else 127 - d
                        out.append((_bits(e, ma, sa), _bits(e - d if d >= 0 else 127, mb, sb)))
                    for _ in range(3):
                        out.append((_bits(127 + max(d, 0), int(rng.integers(0, 1 << 23)), sa),
                                    _bits(127 - min(d, 0), int(rng.integers(0, 1 << 23)), sb)))
        for k in range(0, 25):                         # cancellation: k leading bits equal
            for e in (1, 2, 30, 127, 200, 254):
                for _ in range(4):
                    m = int(rng.integers(0, 1 << 23))
                    m2 = m ^ (1 << max(0, 22 - k)) if k < 24 else m
                    a, b = _bits(e, m), _bits(e, m2, 1)
                    out += [(a, b), (b, a)] if routine == "__addsf3" else [(a, b ^ 0x80000000)]
                    a, b = _bits(e, m), _bits(e - 1 if e > 1 else e, m2, 1)
                    out += [(a, b)] if routine == "__addsf3" else [(a, b ^ 0x80000000)]
        for e in range(0, 256, 1):                     # every exponent with a subnormal / zero
            out += [(_bits(e, 0x7FFFFF), 1), (_bits(e, 1), 0x807FFFFF), (1, _bits(e, 0x400001, 1))]
    elif routine in ("__mulsf3", "__divsf3"):
        exps = [0, 1, 2, 20, 63, 64, 100, 126, 127, 128, 150, 190, 191, 192, 253, 254, 255]
        for ea in exps:
            for eb in exps:
                for ma, mb in ((0x7FFFFF, 0x7FFFFF), (0, 0), (1, 0x7FFFFF), (0x7FFFFF, 1),
                               (0x400000, 0x3FFFFF)):
                    out.append((_bits(ea, ma), _bits(eb, mb, 1)))
                out.append((_bits(ea, int(rng.integers(0, 1 << 23))),
                             _bits(eb, int(rng.integers(0, 1 << 23)))))
        for k in range(23):        # every normalisation depth of a subnormal operand, against
            for eb in range(256):  # every exponent of the other (every depth of a subnormal result)
                for sub in (1 << k, (2 << k) - 1):
                    for mb in (0x7FFFFF, 1, 0x400000):    # 1.5: a product of ties
                        out += [(sub, _bits(eb, mb, 1)), (_bits(eb, mb), sub | 0x80000000)]
        for m in MANT:
            for m2 in MANT:
                out.append((_bits(127, m), _bits(127, m2)))
                out.append((_bits(1, m), _bits(127 if routine == "__mulsf3" else 254, m2)))
                out.append((_bits(0, m | 1), _bits(130, m2)))
    elif routine == "sqrt":
        for e in range(0, 256):
            for m in MANT:
                out.append((_bits(e, m), 0))
            out.append((_bits(e, int(rng.integers(0, 1 << 23))), 0))
        out += [(s, 0) for s in sp]
        out += [(x, 0) for x in sqrt_classes()]
        for k in range(23):                            # every normalisation depth of a subnormal
            out += [((1 << k) | (int(rng.integers(0, 1 << 23)) & ((1 << k) - 1)), 0), ((2 << k) - 1, 0)]
    elif routine == "__fixunssfsi":
        for e in range(0, 256):
            for m in (0, 1, 0x7FFFFF, 0x400000):
                out += [(_bits(e, m), 0), (_bits(e, m, 1), 0)]
    elif routine == "__floatunsisf":
        for k in range(32):
            for v in ((1 << k), (1 << k) - 1, (1 << k) | 1, (0xFFFFFFFF >> (31 - k))):
                out.append((0, v & 0xFFFFFFFF))
    for a in sp:                                       # every pair of special values
        for b in sp:
            out.append((a, b))
    for _ in range(400):                               # seeded random patterns
        out.append((int(rng.integers(0, 1 << 32)), int(rng.integers(0, 1 << 32))))
    return out


# the timed call and the end of a cost harness (its loop closed, the simulation ended)
TIMED = r"""
    GPIOR0 = 1;
    r = %(expr)s;
    GPIOR0 = 2;
    bench_out[0] = r;
    GPIOR0 = 3;
  }
  cli();
  sleep_enable();
  sleep_cpu();
  return 0;
}
"""
HARNESS = r"""
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <math.h>
#include <stdint.h>
#include <string.h>
static const uint32_t ops[%(n)d][2] PROGMEM = {%(rows)s};
volatile float bench_out[1];
int main(void)
{
  uint16_t k;
  for (k = 0; k < %(n)du; ++k) {
    volatile float va, vb;
    float a, b, r;
    uint32_t w[2];
    memcpy_P(w, ops[k], sizeof w);
    memcpy((void *)&va, &w[0], 4);
    memcpy((void *)&vb, &w[1], 4);
    a = va;
    b = vb;
    (void)b;
""" + "%(timed)s"


def runtime(tgt, d: Path) -> list[Path]:
    """The target's own runtime routines (:func:`generate.runtime_source`, what symquad_io.c
    carries) as a source to link into a cost harness: the table times the routines the
    firmware calls, avr-libc's only where the target has none of its own."""
    code = generate.runtime_source(tgt)
    if not code:
        return []
    f = d / "symquad_runtime.c"
    f.write_text(code)
    return [f]


def measure(routine: str, target=None, work: Path | None = None) -> dict:
    """The routine's cycles over its operand classes: max, the worst operands, the count."""
    tgt = _target(target)
    rng = np.random.default_rng(SEED)
    pairs = operand_classes(routine, rng)
    expr, _ = ROUTINES[routine]
    worst, cyc, tiny, ns = (0, None), [], 0, (0, None)
    with tempfile.TemporaryDirectory(prefix="symquad-costs-") as tmp:
        d = Path(work or tmp)
        for c in range(0, len(pairs), PER_ELF):
            chunk = pairs[c:c + PER_ELF]
            src = d / f"{routine}-{c}.c"
            rows = ",".join(f"{{{a:#x}UL,{b:#x}UL}}" for a, b in chunk)
            src.write_text(HARNESS % {"n": len(chunk), "rows": rows, "timed": TIMED % {"expr": expr}})
            elf = d / f"{routine}-{c}.elf"
            avr.compile_elf([src, *runtime(tgt, d)], elf, werror=False, target=tgt,
                            extra=["-fno-builtin"])
            steps, _ = avr.simulate(elf, target=tgt, timed=routine)
            for (a, b), s in zip(chunk, steps):
                cyc.append(s["kernel_cycles"])
                if s["kernel_cycles"] > worst[0]:
                    worst = (s["kernel_cycles"], (a, b))
                if routine in FLOAT_RESULTS:
                    tiny += not not_subnormal(struct.unpack("<I", s["out"][:4])[0])
                if not_subnormal(a) and (ROUTINES[routine][1] == 1 or not_subnormal(b)) and \
                        s["kernel_cycles"] > ns[0]:
                    ns = (s["kernel_cycles"], (a, b))
    out = {"cycles": worst[0], "worst_operands": [f"{worst[1][0]:#010x}", f"{worst[1][1]:#010x}"],
           "vectors": len(pairs), "min": min(cyc)}
    if routine in FLOAT_RESULTS:
        out["subnormal_results"] = tiny
    out["ns"] = ns      # the worst where no operand is subnormal (build_table merges it)
    return out


FLOAT_RESULTS = ("__addsf3", "__subsf3", "__mulsf3", "__divsf3", "sqrt", "__floatunsisf")
"""The routines whose result is a float: :func:`measure` counts its subnormal results over the
operand classes (none for a flushing runtime, fplib.S, and for sqrt and the conversion, whose
results are never subnormal)."""


# A known constant operand (the generated code loads its constants with ldi right before the
# call, so the static analysis sees their bits): the worst case of the routine over every class
# of the other operand, per biased exponent of the constant in CONST_EXPONENTS (the constants of
# the laws' kernels: gains, parameters, limits), the maximum over CONST_MANT significands.
CONST_ROUTINES = {"__mulsf3": (0, 1), "__divsf3": (1,)}   # routine: positions of the constant
CONST_EXPONENTS = (96, 160)
CONST_MANT = (0, 0x7FFFFF, 0x400000, 0x2AAAAA)
X_MANT = (0, 1, 0x7FFFFF, 0x400000, 0x3FFFFF, 0x555555)

CONST_HARNESS = r"""
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <stdint.h>
#include <string.h>
static const uint32_t cs[%(nc)d] PROGMEM = {%(cs)s};
static const uint32_t xs[%(nx)d] PROGMEM = {%(xs)s};
volatile float bench_out[1];
int main(void)
{
  uint16_t i, j;
  for (i = 0; i < %(nc)du; ++i)
    for (j = 0; j < %(nx)du; ++j) {
      volatile float vc, vx;
      float c, x, r;
      uint32_t w;
      memcpy_P(&w, &cs[i], 4);
      memcpy((void *)&vc, &w, 4);
      memcpy_P(&w, &xs[j], 4);
      memcpy((void *)&vx, &w, 4);
      c = vc;
      x = vx;
""" + "%(timed)s"


def not_subnormal(bits: int) -> bool:
    """Normal, zero, infinity or NaN: what a flushed input (``symquad_ftz``) can be."""
    return (bits >> 23) & 0xFF != 0 or bits & 0x7FFFFF == 0


def other_operands(rng, ns: bool = False) -> list[int]:
    """Every exponent (subnormals, zero, infinity and NaN included) with extreme and
    patterned significands, both signs of a few, and seeded random patterns; ``ns``: only
    those that are not subnormal."""
    out = [_bits(e, m) for e in range(256) for m in X_MANT]
    out += [_bits(e, int(rng.integers(0, 1 << 23)), 1) for e in range(256)]
    return [x for x in out if not_subnormal(x)] if ns else out


NS_EXPONENTS = (1, 2, 20, 63, 64, 100, 126, 127, 128, 150, 190, 191, 192, 253, 254, 255)


def _nested(routine: str, expr: str, cs: list[int], xs: list[int], tgt, d: Path, tag: str) -> list[int]:
    """Cycles of ``expr`` for every (c, x) in cs x xs, c-major."""
    src = d / f"{routine}-{tag}.c"
    src.write_text(CONST_HARNESS % {
        "nc": len(cs), "nx": len(xs), "timed": TIMED % {"expr": expr},
        "cs": ",".join(f"{c:#x}UL" for c in cs), "xs": ",".join(f"{x:#x}UL" for x in xs)})
    elf = src.with_suffix(".elf")
    avr.compile_elf([src, *runtime(tgt, d)], elf, werror=False, target=tgt, extra=["-fno-builtin"])
    steps, _ = avr.simulate(elf, target=tgt, timed=routine)
    if len(steps) != len(cs) * len(xs):
        raise RuntimeError(f"{elf.name}: {len(steps)} steps, expected {len(cs) * len(xs)}")
    return [s["kernel_cycles"] for s in steps]


_OPS = {"__mulsf3": "*", "__divsf3": "/", "__addsf3": "+", "__subsf3": "-"}


def measure_constant(routine: str, position: int, target=None, exponents=None) -> dict:
    """The routine's worst case with operand ``position`` a constant, per the constant's biased
    exponent (CONST_EXPONENTS), over every class of the other operand (:func:`other_operands`):
    ``cycles``, and ``cycles_not_subnormal`` where the other operand is not subnormal
    (``exponents``: a part of the range, to check the stored table)."""
    tgt = _target(target)
    rng = np.random.default_rng(SEED + position)
    lo, hi = exponents or CONST_EXPONENTS      # a part (multiples of 8 above the table's start)
    op = _OPS[routine]
    expr = f"c {op} x" if position == 0 else f"x {op} c"
    xs = other_operands(rng)
    ns = [not_subnormal(x) for x in xs]
    worst, worst_ns = {}, {}
    with tempfile.TemporaryDirectory(prefix="symquad-costs-") as tmp:
        for e0 in range(lo, hi + 1, 8):
            exps = list(range(e0, min(e0 + 8, hi + 1)))
            cs = [_bits(e, m, k & 1) for e in exps for k, m in enumerate(CONST_MANT)]
            cyc = _nested(routine, expr, cs, xs, tgt, Path(tmp), f"c{position}-{e0}")
            for k, c in enumerate(cs):
                e = (c >> 23) & 0xFF
                row = cyc[k * len(xs):(k + 1) * len(xs)]
                worst[e] = max(worst.get(e, 0), max(row))
                worst_ns[e] = max(worst_ns.get(e, 0), max(v for v, n in zip(row, ns) if n))
    return {"position": position, "exponents": [lo, hi],
            "cycles": [worst[e] for e in range(lo, hi + 1)],
            "cycles_not_subnormal": [worst_ns[e] for e in range(lo, hi + 1)],
            "vectors": len(xs) * len(CONST_MANT) * (hi - lo + 1)}


NS_ROUTINES = ("__addsf3", "__subsf3", "__mulsf3", "__divsf3", "sqrt")


def measure_not_subnormal(routine: str, target=None) -> dict:
    """The routine's worst case where no operand is subnormal (normal, zero, infinity, NaN:
    flushed inputs), over every exponent of one operand against NS_EXPONENTS of the other (both
    orders for mul and div), with extreme, patterned and random significands."""
    tgt = _target(target)
    rng = np.random.default_rng(SEED + 7)
    full = other_operands(rng, ns=True)
    with tempfile.TemporaryDirectory(prefix="symquad-costs-") as tmp:
        if routine == "sqrt":
            full = full + sqrt_classes(tgt)
            cyc = _nested(routine, "sqrtf(x) + 0.0f * c", [0], full, tgt, Path(tmp), "ns")
            worst = max(cyc)
            n = len(full)
            arg = full[cyc.index(worst)]
            ops = [f"{arg:#010x}", "0x00000000"]
        else:
            part = [_bits(e, m, k & 1) for e in NS_EXPONENTS for k, m in enumerate(X_MANT[:4])] + [0]
            op = _OPS[routine]
            c1 = _nested(routine, f"c {op} x", part, full, tgt, Path(tmp), "ns-cx")
            c2 = _nested(routine, f"x {op} c", part, full, tgt, Path(tmp), "ns-xc")
            worst = max(max(c1), max(c2))
            n = len(c1) + len(c2)
            if worst in c1:
                k = c1.index(worst)
                ops = [f"{part[k // len(full)]:#010x}", f"{full[k % len(full)]:#010x}"]
            else:
                k = c2.index(worst)
                ops = [f"{full[k % len(full)]:#010x}", f"{part[k // len(full)]:#010x}"]
    return {"cycles": worst, "worst_operands": ops, "vectors": n}


def toolchain(target=None) -> dict:
    """What the figures hold for: the compiler and the C library (its libm.a's hash)."""
    tgt = _target(target)
    cc = avr.run([tgt.cc, "--version"]).stdout.splitlines()[0]
    libm = avr.run([tgt.cc, *tgt.mcu_flags()[:1], "-print-file-name=libm.a"]).stdout.strip()
    out = {"cc": cc, "libm_sha256": hashlib.sha256(Path(libm).read_bytes()).hexdigest()[:16]}
    if generate.runtime_source(tgt):
        out["runtime_sha256"] = hashlib.sha256(generate.runtime_source(tgt).encode()).hexdigest()[:16]
    return out


def path(target=None) -> Path:
    return _target(target).folder / "costs.json"


def load(target=None) -> dict[str, int]:
    """routine -> worst-case cycles (first instruction to return)."""
    p = path(target)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no cost table; run `symquad bench --target avr --measure-costs`")
    return {r: e["cycles"] for r, e in json.loads(p.read_text())["routines"].items()}


def load_constant(target=None) -> dict:
    """routine -> position of the constant -> {biased exponent: worst-case cycles}; under the
    key ``(position, "ns")`` the figures where the other operand is not subnormal."""
    t = json.loads(path(target).read_text())["routines"]
    out = {}
    for r, e in t.items():
        for c in e.get("constant_operand", ()):
            lo = c["exponents"][0]
            out.setdefault(r, {})[c["position"]] = {lo + k: v for k, v in enumerate(c["cycles"])}
            if "cycles_not_subnormal" in c:
                out[r][(c["position"], "ns")] = {lo + k: v for k, v in
                                                 enumerate(c["cycles_not_subnormal"])}
    return out


def load_ns_results(target=None) -> frozenset[str]:
    """The routines none of whose results over the table's operand classes is subnormal (a
    flushing runtime's add, subtract, multiply and divide; sqrt; the conversion): their results
    are known not to be subnormal (the static analysis' ``NS``), whatever the operands."""
    t = json.loads(path(target).read_text())["routines"]
    return frozenset(r for r, e in t.items() if e.get("subnormal_results") == 0)


def load_not_subnormal(target=None) -> dict[str, int]:
    """routine -> worst-case cycles where no operand is subnormal."""
    t = json.loads(path(target).read_text())["routines"]
    return {r: e["not_subnormal"]["cycles"] for r, e in t.items() if "not_subnormal" in e}


def entry(routine: str, target=None, constant: bool = True) -> dict:
    """The table's entry of one routine: its worst case over its operand classes
    (:func:`measure`), where NS_ROUTINES has it the worst case over not-subnormal operands (the
    not-subnormal grid, :func:`measure_not_subnormal`, and the routine's own classes'
    not-subnormal vectors: for add and subtract every exponent difference and cancellation
    depth), the routine's worst case at least that (the grid's vectors are its vectors too);
    with ``constant`` the figures for a known constant operand (:func:`measure_constant`)."""
    tgt = _target(target)
    e = measure(routine, tgt)
    c, ops = e.pop("ns")
    if routine in NS_ROUTINES:
        ns = measure_not_subnormal(routine, tgt)
        if c > ns["cycles"]:
            ns["cycles"], ns["worst_operands"] = c, [f"{ops[0]:#010x}", f"{ops[1]:#010x}"]
        if ns["cycles"] > e["cycles"]:
            e["cycles"], e["worst_operands"] = ns["cycles"], ns["worst_operands"]
        e["not_subnormal"] = ns
    if constant and routine in CONST_ROUTINES:
        e["constant_operand"] = [measure_constant(routine, k, tgt) for k in CONST_ROUTINES[routine]]
    return e


def build_table(target=None) -> dict:
    tgt = _target(target)
    routines = {r: entry(r, tgt) for r in ROUTINES}
    return {"target": tgt.name, "toolchain": toolchain(tgt), "simulator": "simavr (libsimavr), cycle-exact",
            "method": "codegen/costtable.py: max over operand classes, seed %d" % SEED,
            "cycles": "the routine's first instruction to its return, the call not included",
            "routines": routines}


def write(target=None) -> Path:
    p = path(target)
    p.write_text(json.dumps(build_table(target), indent=2) + "\n")
    return p
