"""Stage 3: the IR of :mod:`symquad.codegen.graph` printed as float32-only C99.

Each IR instruction becomes one assignment to a ``float`` local, so the AVR compiler never
sees a mixed float/double expression (avr-libc's functions return ``double``, which
``-Wdouble-promotion`` would flag inside a larger expression).  Literals carry an ``f``
suffix; ``f``-functions are used (``sqrtf``, ``sinf`` …) so a host build computes in float32.
"""
from __future__ import annotations

import struct

import numpy as np

from .graph import Instr, Kernel, Operand, pow2_exponent
from .graph import int_slots as graph_int_slots

INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/"}
CMP = {"lt": "<", "le": "<=", "eq": "==", "ne": "!="}
FUNC1 = {"sqrt": "sqrtf", "sin": "sinf", "cos": "cosf", "tan": "tanf", "asin": "asinf",
         "acos": "acosf", "atan": "atanf", "fabs": "fabsf", "exp": "expf", "log": "logf",
         "floor": "floorf", "ceil": "ceilf"}
MATH1: dict[str, str] = {}
MATH2 = {"atan2": "symquad_atan2f"}
"""Functions of the generated math library (codegen/mathlib.py) instead of libm's: the same
float32 bits on the host and the AVR."""
FUNC2 = {"atan2": "atan2f", "fmin": "symquad_fmin", "fmax": "symquad_fmax", "pow": "powf",
         "constpow": "powf", "copysign": "copysignf", "fmod": "fmodf"}


def f32_bits(x: float) -> int:
    """The IEEE-754 single bit pattern of x as a signed 32-bit integer (the C int32 view)."""
    return struct.unpack("<i", struct.pack("<f", x))[0]


def float_literal(x: float) -> str:
    """Shortest literal that round-trips through float32, with an ``f`` suffix."""
    f = np.float32(x)
    if not np.isfinite(f):
        raise ValueError(f"constant {x!r} is not finite in float32")
    s = np.format_float_positional(f, unique=True, trim="0") if 1e-4 <= abs(f) < 1e7 or f == 0 \
        else np.format_float_scientific(f, unique=True, trim="0")
    if s.endswith("."):
        s += "0"
    if "." not in s and "e" not in s:
        s += ".0"
    return s + "f"


FP_MODE = """\
/* The float environment of the firmware's arithmetic.  The AVR's soft-float routines
 * (codegen/targets/atmega2560/templates/fplib.S) round to nearest even and flush every tiny
 * result to the zero of its sign (tininess after rounding; subnormal operands exact): on the
 * host build, an x86 SSE unit computes the same bits with MXCSR.FTZ set, DAZ clear, rounding to
 * nearest and every exception masked.  Every public function is defined through
 * SYMQUAD_FP_ENTRY(ret, name, (params), (args)) / SYMQUAD_FP_ENTRY_VOID(name, (params), (args))
 * followed by its body: on the AVR the plain definition; on the host the body is a function of
 * its own that the compiler may not inline (noipa: no float operation can move out of it) and
 * the public name sets that mode, calls it and restores the caller's mode (the Python process and
 * the bindings' plant and numpy keep gradual underflow).  SYMQUAD_FP_MODE() sets it for
 * the rest of a block (restored on leaving it): for a test's loop whose float operations read and
 * write memory (a compiler may move register-only float operations across a mode change). */
#if defined(__AVR__)
#define SYMQUAD_FP_ENTRY(ret, name, params, args) ret name params
#define SYMQUAD_FP_ENTRY_VOID(name, params, args) void name params
#define SYMQUAD_FP_MODE() ((void)0)
#elif defined(__GNUC__) && defined(__SSE_MATH__) && (defined(__x86_64__) || defined(__i386__))
#include <xmmintrin.h>
static inline unsigned int symquad_fp_enter(void)
{
  unsigned int csr = _mm_getcsr();
  _mm_setcsr((csr | 0x9F80u) & ~0x6040u);   /* FTZ (bit 15), masks (7..12); not DAZ (6), RC = 0 */
  return csr;
}
static inline void symquad_fp_leave(const unsigned int *csr) { _mm_setcsr(*csr); }
#define SYMQUAD_FP_ENTRY(ret, name, params, args) \\
  static __attribute__((noinline, noipa)) ret name##_fp params; \\
  ret name params \\
  { \\
    unsigned int csr_ = symquad_fp_enter(); \\
    ret r_ = name##_fp args; \\
    symquad_fp_leave(&csr_); \\
    return r_; \\
  } \\
  static __attribute__((noinline, noipa)) ret name##_fp params
#define SYMQUAD_FP_ENTRY_VOID(name, params, args) \\
  static __attribute__((noinline, noipa)) void name##_fp params; \\
  void name params \\
  { \\
    unsigned int csr_ = symquad_fp_enter(); \\
    name##_fp args; \\
    symquad_fp_leave(&csr_); \\
  } \\
  static __attribute__((noinline, noipa)) void name##_fp params
#define SYMQUAD_FP_MODE() \\
  unsigned int symquad_fp_csr_ __attribute__((cleanup(symquad_fp_leave))) = symquad_fp_enter()
#else
#error "symquad: the host build flushes tiny float results as the AVR's runtime does only on an x86 SSE unit (MXCSR.FTZ)"
#endif
"""
"""The host build's float mode (flush-to-zero like the AVR's fplib.S), first in the internal
header: every public function is defined through ``SYMQUAD_FP_ENTRY`` (:data:`FP_ENTRY`)."""
FP_ENTRY = ("SYMQUAD_FP_ENTRY(", "SYMQUAD_FP_ENTRY_VOID(")

PRELUDE = FP_MODE + """\
/* Comparisons with a non-negative constant on the IEEE-754 bit patterns: for c >= 0 and any
 * finite x, x < c exactly when (int32)bits(x) < (int32)bits(c) (negative x have negative
 * patterns, non-negative ones are ordered like the integers).  A 32-bit integer compare
 * instead of a soft-float call on the AVR; identical results on the host build.
 * min/max propagate a NaN of either sign (never clamp it to a finite value), so the
 * finite check of the step sees every NaN that entered the kernel (README "Bad input"). */
static inline int32_t symquad_bits(float x)
{
  union { float f; int32_t i; } u;
  u.f = x;
  return u.i;
}
/* the float of a bit pattern */
static inline float symquad_float(uint32_t b)
{
  union { uint32_t u; float f; } u;
  u.u = b;
  return u.f;
}
static inline int symquad_isnan_bits(int32_t b) { return (b & 0x7FFFFFFFL) > 0x7F800000L; }
/* total order of the non-NaN floats as int32: negative patterns reversed */
static inline int32_t symquad_key(int32_t b) { return b < 0 ? (b ^ 0x7FFFFFFFL) : b; }
static inline float symquad_min_c(float x, float c)
{
  int32_t b = symquad_bits(x);
  return (b < symquad_bits(c) || symquad_isnan_bits(b)) ? x : c;
}
static inline float symquad_max_c(float x, float c)
{
  int32_t b = symquad_bits(x);
  return (b > symquad_bits(c) || symquad_isnan_bits(b)) ? x : c;
}
/* x, or a zero of x's sign where x is subnormal (exponent field 0): how a law's kernel reads
 * each input, so that no subnormal operand reaches avr-libc's soft-float routines (their slow
 * normalisation paths, up to 3x a multiply's usual cycles); identical on the host build.  The
 * exponent's top bits first (one byte test, the common path), bit 0 only where those are 0. */
static inline float symquad_ftz(float x)
{
#if defined(__AVR__) && defined(__GNUC__)
  /* on the float's registers (%D0 = sign and exponent bits 7..1, bit 7 of %C0 = exponent bit
   * 0): a C union here would make avr-gcc spill every input byte by byte */
  __asm__("mov __tmp_reg__, %D0\\n\\t"
          "lsl __tmp_reg__\\n\\t"
          "brne 1f\\n\\t"
          "sbrc %C0, 7\\n\\t"
          "rjmp 1f\\n\\t"
          "clr %A0\\n\\t"
          "clr %B0\\n\\t"
          "clr %C0\\n"
          "1:" : "+r"(x));
  return x;
#else
  union { float f; uint32_t u; } b;
  b.f = x;
  if ((uint8_t)((uint8_t)(b.u >> 24) & 0x7Fu) == 0u && !((uint8_t)(b.u >> 16) & 0x80u))
    b.u &= 0x80000000UL;
  return b.f;
#endif
}
/* x * c for c = +-2^k (k = -8..8, k != 0), the same value as the float multiply: where x and the
 * result are normal numbers, k added to the exponent field (integer ops), read back through
 * symquad_ftz (a normal number unchanged: on the AVR the static bound sees a value that is not
 * subnormal, codegen/wcet.py), else the multiply */
static inline float symquad_mul_2k(float x, float c, int8_t k)
{
  union { float f; uint32_t u; } b;
  uint8_t e;
  b.f = x;
  e = (uint8_t)((uint8_t)((uint8_t)(b.u >> 24) << 1) | (uint8_t)((uint8_t)(b.u >> 16) >> 7));
  if (e == 0 || e == 255 || (k > 0 ? e > (uint8_t)(254 - k) : e <= (uint8_t)(-k))) return x * c;
  b.u += (uint32_t)(int32_t)k << 23;
  if (symquad_bits(c) < 0) b.u ^= 0x80000000UL;
  return symquad_ftz(b.f);
}
/* *x = symquad_ftz(*x) * 0.5f in place, the same value as the float multiply of the firmware's
 * arithmetic (tiny results flushed, SYMQUAD_FP_MODE), on the float's two top bytes only
 * (little-endian: p[3] = sign and exponent bits 7..1, bit 7 of p[2] = exponent bit 0): where x is
 * normal and its half too (biased exponent 2..254: 1 taken from the exponent field); a zero of
 * x's sign where x is subnormal or zero (flushed) or its half is tiny (exponent 1: flushed); an
 * infinity or NaN kept (x * 0.5 is x for an infinity, a NaN for a NaN): no float operation */
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "symquad: symquad_halve and symquad_nonfinite read a float's bytes little-endian (the AVR's and the hosts' order)"
#endif
static inline void symquad_halve(float *x)
{
  uint8_t *p = (uint8_t *)x;
  uint8_t hi = (uint8_t)(p[3] & 0x7Fu), lo = p[2];
  if (lo & 0x80u) {                    /* odd exponent: 3..253 lose their low bit */
    if (hi == 0x7Fu) return;           /* 255: an infinity or NaN stays */
    if (hi != 0u) {
      p[2] = (uint8_t)(lo & 0x7Fu);
      return;
    }
  } else if (hi != 0u) {               /* even exponent 2..254: borrow from the high bits */
    p[2] = (uint8_t)(lo | 0x80u);
    p[3] = (uint8_t)(p[3] - 1u);
    return;
  }
  p[2] = 0u;                           /* exponent 0 (a zero, a subnormal) or 1 (a tiny half): */
  p[1] = 0u;                           /* the zero of x's sign */
  p[0] = 0u;
}
/* 1 when *x is infinite or NaN (exponent bits all ones), read from its two top bytes only
 * (little-endian: p[3] holds exponent bits 7..1, bit 7 of p[2] bit 0) */
static inline uint8_t symquad_nonfinite(const float *x)
{
  const uint8_t *p = (const uint8_t *)x;
  return (uint8_t)((uint8_t)(p[3] & 0x7Fu) == 0x7Fu && (p[2] & 0x80u));
}
/* x clamped to [-b, b] for b >= 0 given with its bit pattern bb, on the bit patterns: the same
 * value as `x < -b ? -b : (x > b ? b : x)` (an infinity clamps, a NaN is kept) */
static inline float symquad_clamp_abs(float x, int32_t bb, float b)
{
  int32_t u = symquad_bits(x), a = u & 0x7FFFFFFFL;
  if (a > bb && a <= 0x7F800000L) return u < 0 ? -b : b;
  return x;
}
static inline float symquad_fmin(float x, float y)
{
  int32_t a = symquad_bits(x), b = symquad_bits(y);
  if (symquad_isnan_bits(a)) return x;
  if (symquad_isnan_bits(b)) return y;
  return symquad_key(a) < symquad_key(b) ? x : y;
}
static inline float symquad_fmax(float x, float y)
{
  int32_t a = symquad_bits(x), b = symquad_bits(y);
  if (symquad_isnan_bits(a)) return x;
  if (symquad_isnan_bits(b)) return y;
  return symquad_key(a) > symquad_key(b) ? x : y;
}
static inline float symquad_lt_c(float x, float c) { return symquad_bits(x) < symquad_bits(c) ? 1.0f : 0.0f; }
static inline float symquad_gt_c(float x, float c) { return symquad_bits(x) > symquad_bits(c) ? 1.0f : 0.0f; }
"""


def _nonneg_const(a: Operand) -> bool:
    return a.is_const() and a.value >= 0.0 and not str(a.value).startswith("-")


def operand(a: Operand) -> str:
    if a.is_const():
        lit = float_literal(a.value)
        return f"({lit})" if lit.startswith("-") else lit
    return f"w{a.value}"


def _cmp_const(x: str, op: str, c: float) -> str:
    """x < c or x > c for a constant c on the bit patterns (c >= 0) or as a float compare."""
    if c >= 0.0 and not str(c).startswith("-"):
        return f"symquad_bits({x}) {op} symquad_bits({float_literal(c)})"
    return f"{x} {op} {operand(Operand('c', c))}"


def condition(ins: Instr) -> str | None:
    """A comparison or logic instruction as a C condition (value 0 or 1), else None."""
    op, a = ins.op, ins.args
    if op == "lt" and _nonneg_const(a[1]):
        return f"symquad_bits({operand(a[0])}) < symquad_bits({operand(a[1])})"
    if op == "lt" and _nonneg_const(a[0]):
        return f"symquad_bits({operand(a[1])}) > symquad_bits({operand(a[0])})"
    if op in CMP:
        return f"{operand(a[0])} {CMP[op]} {operand(a[1])}"
    if op == "not":
        return f"{operand(a[0])} == 0"
    if op == "and":
        return f"{operand(a[0])} != 0 && {operand(a[1])} != 0"
    if op == "or":
        return f"{operand(a[0])} != 0 || {operand(a[1])} != 0"
    return None


def statement(ins: Instr, kernel: Kernel, ints: frozenset = frozenset(), out_map=None,
              flush: bool = False) -> str:
    """One IR instruction as C; ``flush``: inputs read through ``symquad_ftz`` (subnormals as
    zeros of their sign)."""
    op, a = ins.op, ins.args
    if op == "input":
        i, nz = a
        read = f"{kernel.inputs[i][0]}[{nz}]"
        return f"w{ins.out} = {f'symquad_ftz({read})' if flush else read};"
    if op == "output":
        i, nz = ins.out
        name = kernel.outputs[i][0]
        idx = out_map[name][nz] if out_map and name in out_map else nz
        return f"{name}[{idx}] = {operand(a[0])};"
    lhs = f"w{ins.out}"
    if ins.out in ints:
        cond = condition(ins)
        if cond is not None:
            return f"{lhs} = {cond};"
        if op == "add":
            return f"{lhs} = {operand_int(a[0])} + {operand_int(a[1])};"
        raise NotImplementedError(op)  # pragma: no cover - graph.int_slots admits no other op
    if op == "zero_unless":
        rhs = f"({operand_int(a[1])} == 0) ? {operand(a[0])} : {operand(a[0])} * 0.0f"
    elif op == "mulpow2":
        rhs = f"symquad_mul_2k({operand(a[0])}, {operand(a[1])}, {pow2_exponent(a[1])})"
    elif op in INFIX:
        rhs = f"{operand(a[0])} {INFIX[op]} {operand(a[1])}"
    elif op == "neg":
        rhs = f"-{operand(a[0])}"
    elif op == "sq":
        rhs = f"{operand(a[0])} * {operand(a[0])}"
    elif op == "twice":
        rhs = f"{operand(a[0])} + {operand(a[0])}"
    elif op == "inv":
        rhs = f"1.0f / {operand(a[0])}"
    elif op == "assign":
        rhs = operand(a[0])
    elif op in MATH1:
        rhs = f"{MATH1[op]}({operand(a[0])})"
    elif op in MATH2:
        rhs = f"{MATH2[op]}({operand(a[0])}, {operand(a[1])})"
    elif op in FUNC1:
        rhs = f"{FUNC1[op]}({operand(a[0])})"
    elif op in ("fmin", "fmax") and (_nonneg_const(a[0]) or _nonneg_const(a[1])):
        x, c = (a[1], a[0]) if _nonneg_const(a[0]) else (a[0], a[1])
        rhs = f"symquad_{op[1:]}_c({operand(x)}, {operand(c)})"
    elif op == "lt" and _nonneg_const(a[1]):
        rhs = f"symquad_lt_c({operand(a[0])}, {operand(a[1])})"
    elif op == "lt" and _nonneg_const(a[0]):
        rhs = f"symquad_gt_c({operand(a[1])}, {operand(a[0])})"
    elif op in FUNC2:
        rhs = f"{FUNC2[op]}({operand(a[0])}, {operand(a[1])})"
    elif op in CMP:
        rhs = f"({operand(a[0])} {CMP[op]} {operand(a[1])}) ? 1.0f : 0.0f"
    elif op == "not":
        rhs = f"({operand(a[0])} == 0.0f) ? 1.0f : 0.0f"
    elif op == "and":
        rhs = f"({operand(a[0])} != 0.0f && {operand(a[1])} != 0.0f) ? 1.0f : 0.0f"
    elif op == "or":
        rhs = f"({operand(a[0])} != 0.0f || {operand(a[1])} != 0.0f) ? 1.0f : 0.0f"
    elif op == "if_else_zero":
        rhs = f"({operand(a[0])} != 0.0f) ? {operand(a[1])} : 0.0f"
    elif op == "select_flag":
        rhs = f"({operand_int(a[0])} != 0) ? {operand(a[1])} : 0.0f"
    elif op == "clamp_abs":
        rhs = f"symquad_clamp_abs({operand(a[0])}, {f32_bits(a[1].value)}L, {operand(a[1])})"
    else:  # pragma: no cover - graph.to_ir rejects unknown ops first
        raise NotImplementedError(op)
    return f"{lhs} = {rhs};"


def operand_int(a: Operand) -> str:
    return str(int(a.value)) if a.is_const() else f"w{a.value}"


def uses_prelude(kernel: Kernel) -> bool:
    return any("symquad_" in statement(i, kernel) and i.op not in ("input", "output")
               for i in kernel.body)


KERNEL_OPT = ("O2", "no-reorder-blocks")
"""Optimisation of the generated kernels (a function attribute, so the wrapper and the rest
of the firmware keep the Makefile's -Os): measured in simavr, -O2 saves about 1k cycles per
step on the laws for a few hundred bytes of flash (README "Benchmark"); without its block
reordering the adaptive laws' kernels are smaller at the same cycles (the four law objects
within issue 11's 24 KB)."""


def opt_head(opt=None) -> list[str]:
    """The lines before a kernel function that compile it with ``opt`` (default KERNEL_OPT; GCC)."""
    opt = KERNEL_OPT if opt is None else opt
    if not opt:
        return []
    return ["#if defined(__GNUC__) && !defined(__clang__)",
            "__attribute__((optimize(" + ", ".join(f'"{o}"' for o in opt) + ")))", "#endif"]


def _inline(stmt: str, reads: dict) -> str:
    """``stmt`` with the work variables of the inlined input reads replaced by the reads."""
    if not reads:
        return stmt
    import re
    return re.sub(r"\bw(\d+)\b", lambda m: reads.get(int(m.group(1)), m.group(0)), stmt)


def kernel_function(kernel: Kernel, storage: str = "static", *, sections=None,
                    local_arrays: dict | None = None, out_map: dict | None = None,
                    out_types: dict | None = None, declare: list[str] = (), opt=None,
                    inline_inputs: bool = False, flush_inputs: bool = False) -> str:
    """``void name(const float *in..., float *out...)`` computing the kernel.

    ``sections``: the body as a list of IR instruction lists and C text blocks (default: the
    kernel's body); ``local_arrays``: inputs/outputs that are local ``float`` arrays of the
    function instead of parameters (name -> length), read and written by the C blocks;
    ``out_map``: output name -> element index for each nonzero (an output written sparsely);
    ``out_types``: parameter type of an output other than float (its values are integer flags,
    graph.int_slots); ``declare``: extra declarations the C blocks need; ``flush_inputs``: every
    input read as ``symquad_ftz(input[i])`` (a law's kernel: no subnormal operand in its float
    operations; not with ``inline_inputs``)."""
    if flush_inputs and inline_inputs:
        raise ValueError(f"{kernel.name}: flush_inputs reads each input once into a local")
    local_arrays = local_arrays or {}
    out_types = out_types or {}
    sections = sections if sections is not None else [kernel.body]
    body = [ins for sec in sections if not isinstance(sec, str) for ins in sec]
    ints = frozenset(graph_int_slots(body))
    params = ([f"const float *{n}" for n, _ in kernel.inputs if n not in local_arrays]
              + [f"{out_types.get(n, 'float')} *{n}" for n, _ in kernel.outputs if n not in local_arrays])
    used = {kernel.inputs[ins.args[0]][0] for ins in body if ins.op == "input"}
    written = {kernel.outputs[ins.out[0]][0] for ins in body if ins.op == "output"}
    reads = ({ins.out: f"{kernel.inputs[ins.args[0]][0]}[{ins.args[1]}]" for ins in body
              if ins.op == "input"} if inline_inputs else {})
    lines = opt_head(opt) + [f"{storage} void {kernel.name}({', '.join(params)})", "{"]
    for n, size in local_arrays.items():
        lines.append(f"  float {n}[{size}];")
    lines += [f"  {d}" for d in declare]
    for n, _ in kernel.inputs:
        if n not in used and n not in local_arrays and not any(
                isinstance(sec, str) and n in sec for sec in sections):
            lines.append(f"  (void){n};")
    for n, _ in kernel.outputs:
        if n not in written and n not in local_arrays and not any(
                isinstance(sec, str) and n in sec for sec in sections):
            lines.append(f"  (void){n};")
    for n, _ in kernel.outputs:
        if n in out_types:
            for ins in body:
                if ins.op == "output" and kernel.outputs[ins.out[0]][0] == n:
                    a = ins.args[0]
                    if not ((a.kind == "w" and a.value in ints) or a.is_const()):
                        raise ValueError(f"{kernel.name}: output {n} is declared {out_types[n]} "
                                         "but is not an integer flag count")
    slots = sorted({ins.out for ins in body if ins.op != "output" and ins.out not in reads})
    fl = [s for s in slots if s not in ints]
    it = [s for s in slots if s in ints]
    for i in range(0, len(fl), 12):
        lines.append("  float " + ", ".join(f"w{s}" for s in fl[i:i + 12]) + ";")
    for i in range(0, len(it), 12):
        lines.append("  uint8_t " + ", ".join(f"w{s}" for s in it[i:i + 12]) + ";")
    for sec in sections:
        if isinstance(sec, str):
            lines += [("  " + ln) if ln else "" for ln in sec.rstrip("\n").split("\n")]
        else:
            lines += ["  " + _inline(statement(ins, kernel, ints, out_map, flush_inputs), reads)
                      for ins in sec
                      if ins.out not in reads or ins.op != "input"]
    lines.append("}")
    return "\n".join(lines) + "\n"
