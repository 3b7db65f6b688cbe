"""Stage 3: the IR of :mod:`symquad.codegen.graph` printed as float32-only C99.

Each IR instruction becomes one assignment to a ``float`` local, so the AVR compiler never
sees a mixed float/double expression (avr-libc's functions return ``double``, which
``-Wdouble-promotion`` would flag inside a larger expression).  Literals carry an ``f``
suffix; ``f``-functions are used (``sqrtf``, ``sinf`` …) so a host build computes in float32.
"""
from __future__ import annotations

import numpy as np

from .graph import Instr, Kernel, Operand

INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/"}
CMP = {"lt": "<", "le": "<=", "eq": "==", "ne": "!="}
FUNC1 = {"sqrt": "sqrtf", "sin": "sinf", "cos": "cosf", "tan": "tanf", "asin": "asinf",
         "acos": "acosf", "atan": "atanf", "fabs": "fabsf", "exp": "expf", "log": "logf",
         "floor": "floorf", "ceil": "ceilf"}
FUNC2 = {"atan2": "atan2f", "fmin": "symquad_fmin", "fmax": "symquad_fmax", "pow": "powf",
         "constpow": "powf", "copysign": "copysignf", "fmod": "fmodf"}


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


PRELUDE = """\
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


def statement(ins: Instr, kernel: Kernel) -> str:
    op, a = ins.op, ins.args
    if op == "input":
        i, nz = a
        return f"w{ins.out} = {kernel.inputs[i][0]}[{nz}];"
    if op == "output":
        i, nz = ins.out
        return f"{kernel.outputs[i][0]}[{nz}] = {operand(a[0])};"
    lhs = f"w{ins.out}"
    if op in INFIX:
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
    else:  # pragma: no cover - graph.to_ir rejects unknown ops first
        raise NotImplementedError(op)
    return f"{lhs} = {rhs};"


def uses_prelude(kernel: Kernel) -> bool:
    return any("symquad_" in statement(i, kernel) and i.op not in ("input", "output")
               for i in kernel.body)


def kernel_function(kernel: Kernel, storage: str = "static") -> str:
    """``void name(const float *in..., float *out...)`` computing the kernel."""
    params = [f"const float *{n}" for n, _ in kernel.inputs] + [f"float *{n}" for n, _ in kernel.outputs]
    used = {kernel.inputs[ins.args[0]][0] for ins in kernel.body if ins.op == "input"}
    lines = [f"{storage} void {kernel.name}({', '.join(params)})", "{"]
    written = {kernel.outputs[ins.out[0]][0] for ins in kernel.body if ins.op == "output"}
    for n, _ in kernel.inputs:
        if n not in used:
            lines.append(f"  (void){n};")
    for n, _ in kernel.outputs:
        if n not in written:
            lines.append(f"  (void){n};")
    slots = sorted({ins.out for ins in kernel.body if ins.op != "output"})
    for i in range(0, len(slots), 12):
        lines.append("  float " + ", ".join(f"w{s}" for s in slots[i:i + 12]) + ";")
    lines += ["  " + statement(ins, kernel) for ins in kernel.body]
    lines.append("}")
    return "\n".join(lines) + "\n"
