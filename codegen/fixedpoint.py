"""The fixed-point backend: formats from an interval analysis, integer C, a sound error bound.

Stage 3 alternative to :mod:`symquad.codegen.c_printer` for the laws' kernels.  From the
optimised IR (codegen/graph.py) and the declared input domain (:func:`intervals.step_domain`):

* **Formats.**  Every value is an ``int32_t`` X with a binary point: value = X·2⁻ⁿ (Qm.n,
  m + n = 31).  n is the largest that keeps |X| < 2³¹ for every value the analysis allows
  (its interval plus its accumulated rounding error), so no intermediate can overflow by
  construction: the interval analysis is the proof, and the C carries no saturation.  The
  clamps the law itself has (Ω² into [0, Ω_max²]) are the only ones.
* **Operations.**  Additions on aligned integers (shifts by constants); multiplications by
  ±2^k a change of format (no instruction); other products, constants included (the constant
  normalised to 31 bits), through ``symquad_fx_mul_s``: the exact signed 32 × 32 → 64-bit
  product's bits [32−s, 64−s) (floor), AVR inline assembly (16 hardware MULs, column-wise)
  and the same integer function in C on the host (products with ≥ TRUNCATE_FROM fraction bits
  leave out the three lowest byte products); a product is produced in the format its readers
  add it in; inputs from the float bit patterns (floor, integer shifts only); √ of Ω² from a
  table of the normalised radicand (:func:`sqrt_c`; :func:`sqrt_choice` against the float
  island ``(float)X`` + ``sqrtf``, by measured cycles), the float Ω built on its bits, so Ω
  leaves the kernel as float (the ABI of the float kernel, unchanged: the step, its checks and
  its safe command are the same code).
* **Error bound.**  Each value carries an interval containing (fixed − exact), where exact is
  the real-number evaluation of the same graph on the same float inputs with the generator's
  (double) constants: input floors, constant roundings, product floors, the table √'s chord
  error and roundings, first-order and second-order terms propagated through every operation
  (interval arithmetic over the domain, outward rounded: sound, as Daisy/FPTaylor's
  interval mode).  The bound on |Ω_fixed − Ω_exact| per rotor is the output's.
"""
from __future__ import annotations

import dataclasses
import math

from . import graph
from .intervals import Interval

WORD = 31                 # magnitude bits of int32: every |X| <= 2^31 - 2
FLT_EPS = 2.0 ** -24      # float32 unit roundoff (round to nearest)



MUST_BOUND = 0.46         # rad/s: half an ESC step (Ω_max/1000 ≈ 0.93 rad/s), issue 23


TRUNCATE_FROM = 20
"""Products whose result has at least this many fraction bits leave out the three byte products
below bit 16 (a0 b0, a0 b1, a1 b0: < 2^25.01, below the window's lowest bit 2^25): 3 MULs fewer,
the result floor(a b / 2^w) or one less (the bound counts 2 LSB); the host computes the same
integer (the dropped part subtracted).  Coarser products (the Ω² sums' terms, whose LSB is what
the bound is made of) are exact floors."""


def mul_name(s: int, truncated: bool, zero: int = 0) -> str:
    """The product routine: window s, truncated or not, ``zero`` the bit mask of b's bytes
    known to be 0 (a constant's: their byte products are left out, the result is the same)."""
    return f"symquad_fx_mul{'t' if truncated else ''}_{s}" + (f"_z{zero}" if zero else "")


def zero_bytes(K: int) -> int:
    """Bit j set where byte j of the int32 K (two's complement) is 0."""
    u = K & 0xFFFFFFFF
    return sum(1 << j for j in range(4) if (u >> (8 * j)) & 0xFF == 0)


class FixedError(ValueError):
    pass


@dataclasses.dataclass
class Val:
    n: int                  # fraction bits
    rng: Interval           # the exact value's range
    err: Interval           # fixed − exact
    c: str                  # C expression (a variable name) of X
    floor: float | None = None   # a lower bound of the fixed value itself (a clamp's constant)
    local: Interval = Interval(0.0, 0.0)   # the rounding this operation itself adds (its own floor,
    # its constant's rounding, its operands' alignment shifts): what :func:`contributions` ranks

    @property
    def mag(self) -> float:
        return max(abs(self.rng.lo + self.err.lo), abs(self.rng.hi + self.err.hi),
                   self.rng.mag + max(abs(self.err.lo), abs(self.err.hi)))


def frac_bits(mag: float) -> int:
    """The largest n with mag·2ⁿ ≤ 2^31 − 2 (n may be negative): the int32 holds the value."""
    top = 2.0 ** WORD - 2
    if mag <= 0:
        return WORD - 1
    n = WORD - math.ceil(math.log2(mag))
    while mag * 2.0 ** n > top:
        n -= 1
    while mag * 2.0 ** (n + 1) <= top:
        n += 1
    return min(n, 40)


def _u(x: float) -> float:
    return math.nextafter(x, math.inf)


def _e(lo: float, hi: float) -> Interval:
    return Interval(math.nextafter(lo, -math.inf), _u(hi))


def _mul_err(a: Val, b: Val) -> Interval:
    """(â b̂ − a b) for â = a + ea, b̂ = b + eb: a eb + b ea + ea eb."""
    return a.rng * b.err + b.rng * a.err + a.err * b.err


def norm_const(c: float) -> tuple[int, int]:
    """c = K·2⁻ᵉ with 2^30 ≤ |K| < 2^31 (K rounded to nearest): (K, e)."""
    if c == 0:
        return 0, 0
    e = 30 - math.floor(math.log2(abs(c)))
    K = round(c * 2.0 ** e)
    while abs(K) >= 2 ** 31:
        e -= 1
        K = round(c * 2.0 ** e)
    while abs(K) < 2 ** 30:
        e += 1
        K = round(c * 2.0 ** e)
    return K, e


@dataclasses.dataclass
class FixedKernel:
    name: str
    c_body: list[str]
    decls: list[str]
    vals: dict[int, Val]
    outputs: dict[tuple[int, int], dict]   # (output, element) -> {"bound", ...}
    mul_variants: set[tuple]
    n_ops: dict[str, int]
    signature: str

    def omega_bounds(self) -> list[float]:
        return [self.outputs[(0, i)]["bound"] for i in range(4)]

    def summary(self) -> dict:
        """The bound and the formats, as `symquad bench --json` reports them."""
        ns = [v.n for v in self.vals.values()]
        return {"omega_rad_s": [round(b, 6) for b in self.omega_bounds()],
                "max_rad_s": round(max(self.omega_bounds()), 6),
                "must_rad_s": MUST_BOUND, "within_must": max(self.omega_bounds()) <= MUST_BOUND,
                "formats": {"values": len(ns), "widest_int_bits": 31 - min(ns),
                            "narrowest_int_bits": 31 - max(ns),
                            "widest": f"Q{31 - min(ns)}.{min(ns)}", "narrowest": f"Q{31 - max(ns)}.{max(ns)}",
                            "int16": 0},
                "ops": dict(self.n_ops),
                "error_budget": self.error_budget()}

    def error_budget(self, rotor: int | None = None, top: int = 5) -> dict:
        """Where the worst rotor's bound comes from (:func:`contributions`): the √ radicand's error
        bound E ((rad/s)², the bound being about √E plus the √'s own error), its first-order
        part, the part of the float → Q input conversions (what no arithmetic after them removes)
        and the ``top`` largest single contributions (operation, format, half-width of the
        contribution's interval)."""
        if rotor is None:
            b = self.omega_bounds()
            rotor = b.index(max(b))
        cs = contributions(self, rotor)
        z = Interval(0.0, 0.0)
        tot, inp = z, z
        for c, nm, _ in cs:
            tot = tot + c
            if nm.startswith("input"):
                inp = inp + c
        o = self.outputs[(0, rotor)]
        return {"rotor": rotor, "radicand_error": round(o["sqrt_err_in"], 6),
                "sqrt_own_rad_s": round(o["sqrt_own"], 6),
                "first_order": [round(tot.lo, 6), round(tot.hi, 6)],
                "input_conversions": [round(inp.lo, 6), round(inp.hi, 6)],
                "input_conversions_rad_s": round(math.sqrt(inp.mag) + o["sqrt_own"], 4),
                "top": [{"op": nm, "format": f"Q{31 - v.n}.{v.n}", "half_width": round((c.hi - c.lo) / 2, 6)}
                        for c, nm, v in cs[:top]]}

    def formats(self) -> list[tuple[int, int]]:
        """(slot, n) of every int32 value."""
        return sorted((s, v.n) for s, v in self.vals.items())


def _shift_to(x: Val, n: int) -> tuple[str, Interval]:
    """C of X in format n, and the rounding added (floor of a right shift)."""
    d = x.n - n
    if d == 0:
        return x.c, Interval(0.0, 0.0)
    if d > 0:
        return f"({x.c} >> {d})", _e(-(2.0 ** -n - 2.0 ** -x.n), 0.0)
    return f"(int32_t)((uint32_t){x.c} << {-d})", Interval(0.0, 0.0)


def build(kernel: graph.Kernel, body: list, domain: dict, iv: dict, out_kinds: dict,
          want: dict[int, int] | None = None, sqrt_form: str = "int", rules=None) -> FixedKernel:
    """The fixed-point program of ``body`` (a law kernel).  ``want``: the format each value's
    readers align it to (from a first pass): a product's window or an input's conversion then
    produces it there directly, instead of a shift at every reader.  ``rules``: the law's rule
    bases (:class:`RuleIsland`): the estimates f̂ are inputs whose error bound it computes from
    the errors of the rule inputs' outputs (written before them), and the C lines split where
    the late part starts (the rule bases' float block goes there)."""
    want = want or {}
    out_vals: dict[tuple[int, int], Val] = {}    # fixed values written to float outputs
    fcache: dict[int, str] = {}                  # slot -> its float copy (one conversion)
    split_at = None
    reads: dict[int, list[int]] = {}
    vals: dict[int, Val] = {}
    flags: dict[int, str] = {}
    lines: list[str] = []
    decls: list[str] = []
    outputs: dict = {}
    muls: set[int] = set()
    ops = {"mul": 0, "add": 0, "shift": 0, "in": 0, "cmp": 0, "island_sqrt": 0, "table_sqrt": 0}
    ints = graph.int_slots(body)
    aligned: dict[str, list[int]] = {}
    ins_n: set[int] = set()
    trace: list = []          # (op, result, operands) in program order: :func:`contributions`

    def var(slot: int) -> str:
        return f"x{slot}"

    def new(slot: int, n: int, rng: Interval, err: Interval, expr: str, local: Interval | None = None) -> Val:
        v = Val(n, rng, err, var(slot), local=local if local is not None else Interval(0.0, 0.0))
        if v.mag * 2.0 ** n > 2.0 ** WORD - 1:
            raise FixedError(f"{kernel.name}: slot {slot} overflows its format Q{31 - n}.{n}")
        decls.append(f"int32_t {v.c};")
        lines.append(f"{v.c} = {expr};")
        return v

    def const_val(c: float, n: int) -> tuple[str, Interval]:
        K = round(c * 2.0 ** n)
        if abs(K) >= 2 ** 31:
            raise FixedError(f"constant {c!r} does not fit Q.{n}")
        return f"{K}L", _e(min(K * 2.0 ** -n - c, 0.0), max(K * 2.0 ** -n - c, 0.0))

    def mul_const(x: Val, c: float, slot: int) -> Val:
        rng = iv[slot]
        m, k = math.frexp(abs(c)) if c != 0 else (0.0, 0)
        k -= 1
        if m == 0.5:
            # ±2^k: the same integer in the format n − k (negated for c < 0)
            err = x.err.scale(c)
            expr = x.c if c > 0 else f"-{x.c}"
            return new(slot, x.n - k, rng, err, expr)
        K, e = norm_const(c)
        kc = K * 2.0 ** -e
        # product K·X in format e + n; window s: n_r = e + n − 32 + s
        err_exact = x.err.scale(kc) + x.rng.scale(kc - c)
        mag = (rng.mag + max(abs(err_exact.lo), abs(err_exact.hi))) * (1 + 1e-9)
        nr = min(frac_bits(mag + 2.0 ** -frac_bits(mag)), e + x.n, want.get(slot, 99))
        s = nr - (e + x.n - 32)
        if s < 0:
            # more than 32 bits below the point: pre-shift X right
            s = 0
        s = min(s, 7)
        nr = e + x.n - 32 + s
        tr = nr >= TRUNCATE_FROM
        z = zero_bytes(K)
        muls.add((s, tr, z))
        ops["mul"] += 1
        fl = _e(-((2.0 if tr else 1.0) * 2.0 ** -nr), 0.0)
        return new(slot, nr, rng, err_exact + fl, f"{mul_name(s, tr, z)}({x.c}, {K}L)", x.rng.scale(kc - c) + fl)

    def add(a: Val, b: Val, sign: int, slot: int) -> Val:
        rng = iv[slot]
        err0 = a.err + (b.err if sign > 0 else -b.err)
        mag = rng.mag + max(abs(err0.lo), abs(err0.hi))
        n = min(frac_bits(mag * (1 + 1e-9) + 2.0 ** -min(a.n, b.n) * 2), frac_bits(a.mag), frac_bits(b.mag),
                max(a.n, b.n))
        ca, ra = _shift_to(a, n)
        cb, rb = _shift_to(b, n)
        aligned.setdefault(a.c, []).append(n)
        aligned.setdefault(b.c, []).append(n)
        ops["add"] += 1
        ops["shift"] += (a.n != n) + (b.n != n)
        loc = ra + (rb if sign > 0 else -rb)
        return new(slot, n, rng, err0 + loc, f"{ca} {'+' if sign > 0 else '-'} {cb}", loc)

    def add_const(a: Val, c: float, sign_a: int, slot: int) -> Val:
        """a + c (sign_a = 1) or c − a (sign_a = −1)."""
        rng = iv[slot]
        n = min(a.n, frac_bits(rng.mag + max(abs(a.err.lo), abs(a.err.hi)) + 2.0 ** -a.n))
        ca, ra = _shift_to(a, n)
        aligned.setdefault(a.c, []).append(n)
        cc, rc = const_val(c, n)
        ops["add"] += 1
        err = (a.err + ra if sign_a > 0 else -(a.err + ra)) + rc
        return new(slot, n, rng, err, f"{ca} + {cc}" if sign_a > 0 else f"{cc} - {ca}",
                   (ra if sign_a > 0 else -ra) + rc)

    def opnd(a) -> Val | float:
        if a.is_const():
            return float(a.value)
        return vals[a.value]

    def float_of(v: Val, slot: int) -> str:
        """The float copy w<slot> of a fixed value (one conversion however many readers)."""
        if slot not in fcache:
            decls.append(f"float w{slot};")
            lines.append(f"w{slot} = symquad_fx_out({v.c}, {v.n});")
            ops["out"] = ops.get("out", 0) + 1
            fcache[slot] = f"w{slot}"
        return fcache[slot]

    for pos, ins in enumerate(body):
        if rules is not None and pos == rules.split and split_at is None:
            split_at = len(lines)
        op = ins.op
        if op == "input":
            i, j = ins.args
            rng = domain[(i, j)]
            n = min(frac_bits(rng.mag), want.get(ins.out, 99))
            names = [nm for nm, _ in kernel.inputs]
            src = f"{names[i]}[{j}]"
            ops["in"] += 1
            ins_n.add(n)
            loc = _e(-(2.0 ** -n), 0.0)
            label = "input"
            if rules is not None and i == rules.fhat_input:
                # f̂ of rule base j from the float block: its error against the exact estimate
                # (the rule inputs' fixed errors through the memberships, the block's roundings)
                E = rules.fhat_error(j, {jj: out_vals[(rules.x_output, jj)] for jj in rules.x_read(j)})
                loc = loc + Interval(-E, E)
                label = "rules"
            vals[ins.out] = new(ins.out, n, rng, loc, f"symquad_fx_in_{n}({src})", loc)
            trace.append((label, vals[ins.out], [(i, j)]))
            continue
        if op == "output":
            o, j = ins.out
            a = ins.args[0]
            kind = out_kinds.get(o)
            if kind == "flag":
                lines.append(f"{kernel.outputs[o][0]}[{j}] = {flags[a.value] if not a.is_const() else int(a.value)};")
                continue
            if kind == "float_done":
                lines.append(f"{kernel.outputs[o][0]}[{j}] = f{a.value};")
                outputs[(o, j)] = island[a.value]
                continue
            if kind == "float_out" and not a.is_const():
                # a state or rule-base output: the fixed value as a float (round to nearest)
                nm = kernel.outputs[o][0]
                idx = rules.out_index(nm, j) if rules is not None else j
                lines.append(f"{nm}[{idx}] = {float_of(vals[a.value], a.value)};")
                out_vals[(o, j)] = vals[a.value]
                continue
            raise FixedError(f"{kernel.name}: output {kernel.outputs[o][0]} of a fixed value is not supported")
        if ins.out in ints:
            # 0/1 flags and their counts (the clipped rotors): integer compares of the formats
            if op == "lt":
                x, y = ins.args
                if x.is_const():
                    v = vals[y.value]
                    cc, _ = const_val(float(x.value), v.n)
                    expr = f"{cc} < {v.c}"
                else:
                    v = vals[x.value]
                    cc, _ = const_val(float(y.value), v.n)
                    expr = f"{v.c} < {cc}"
                ops["cmp"] += 1
            elif op == "add":
                expr = " + ".join(flags[a.value] if not a.is_const() else str(int(a.value)) for a in ins.args)
            else:
                raise FixedError(f"{kernel.name}: flag operation {op!r} is not supported")
            decls.append(f"uint8_t f{ins.out};")
            lines.append(f"f{ins.out} = (uint8_t)({expr});")
            flags[ins.out] = f"f{ins.out}"
            continue
        if op == "zero_unless":
            # x while no rotor clips (the count n is 0), else 0: the count of the fixed compares
            # may differ from the exact one near a clip threshold, so the error covers either
            x, cnt = ins.args
            a = vals[x.value]
            rng = iv[ins.out]
            m = _u(a.mag)
            err = a.err.hull(Interval(-m, m))
            n = min(a.n, frac_bits(rng.mag + max(abs(err.lo), abs(err.hi)) + 2.0 ** -a.n))
            ca, ra = _shift_to(a, n)
            v = Val(n, rng, err + ra, var(ins.out), local=ra)
            decls.append(f"int32_t {v.c};")
            lines.append(f"{v.c} = {flags[cnt.value]} == 0 ? {ca} : 0L;")
            vals[ins.out] = v
            ops["cmp"] += 1
            continue
        args = [opnd(a) for a in ins.args]
        if op == "assign":
            vals[ins.out] = args[0]
        elif op == "neg":
            a = args[0]
            vals[ins.out] = new(ins.out, a.n, iv[ins.out], -a.err, f"-{a.c}")
            ops["add"] += 1
        elif op in ("add", "sub"):
            a, b = args
            sgn = 1 if op == "add" else -1
            if isinstance(a, float) and isinstance(b, float):
                raise FixedError("constant folding left two constants")
            if isinstance(b, float):
                vals[ins.out] = add_const(a, sgn * b, 1, ins.out)
            elif isinstance(a, float):
                vals[ins.out] = add_const(b, a, -1 if sgn < 0 else 1, ins.out)
            else:
                vals[ins.out] = add(a, b, sgn, ins.out)
        elif op in ("mul", "mulpow2"):
            a, b = args
            if isinstance(a, float):
                vals[ins.out] = mul_const(b, a, ins.out)
            elif isinstance(b, float):
                vals[ins.out] = mul_const(a, b, ins.out)
            else:
                rng = iv[ins.out]
                err_exact = _mul_err(a, b)
                mag = (rng.mag + max(abs(err_exact.lo), abs(err_exact.hi))) * (1 + 1e-9)
                nr = min(frac_bits(mag + 2.0 ** -frac_bits(mag)), want.get(ins.out, 99))
                s = nr - (a.n + b.n - 32)
                if s < 0:
                    if frac_bits(mag + 2.0 ** -frac_bits(mag)) < a.n + b.n - 32:
                        raise FixedError(f"{kernel.name}: slot {ins.out}: product window {s}")
                    s = 0
                s = min(s, 7)
                nr = a.n + b.n - 32 + s
                tr = nr >= TRUNCATE_FROM
                muls.add((s, tr, 0))
                ops["mul"] += 1
                fl = _e(-((2.0 if tr else 1.0) * 2.0 ** -nr), 0.0)
                vals[ins.out] = new(ins.out, nr, rng, err_exact + fl, f"{mul_name(s, tr)}({a.c}, {b.c})", fl)
        elif op in ("fmax", "fmin"):
            a, b = args
            if isinstance(a, float):
                a, b = b, a
            if not isinstance(b, float):
                raise FixedError(f"{kernel.name}: {op} of two variables is not supported")
            cc, rc = const_val(b, a.n)
            rng = iv[ins.out]
            # |min(â, ĉ) − min(a, c)| <= max(|â − a|, |ĉ − c|)
            err = a.err.hull(Interval(0.0, 0.0)).hull(rc)
            cmpop = "<" if op == "fmax" else ">"
            ops["cmp"] += 1
            kc = int(cc[:-1]) * 2.0 ** -a.n
            fl = kc if op == "fmax" else a.floor if a.floor is not None and a.floor <= kc else None
            v = Val(a.n, rng, err, var(ins.out), fl, local=rc.hull(Interval(0.0, 0.0)))
            decls.append(f"int32_t {v.c};")
            lines.append(f"{v.c} = {a.c} {cmpop} {cc} ? {cc} : {a.c};")
            vals[ins.out] = v
        elif op == "sqrt":
            a = args[0]
            if a.rng.lo + a.err.lo < 0 and not (a.floor is not None and a.floor >= 0):
                raise FixedError(f"{kernel.name}: sqrt of a value the analysis cannot keep >= 0")
            decls.append(f"float f{ins.out};")
            if sqrt_form == "table":
                # Ω = √X 2^(−n/2) from a table of √ (symquad_fx_sqrt): X normalised to [2^30, 2^32)
                # by 2k bits, 193 entries over its top byte, linear in the next 16 bits; the float
                # built from the 16-bit root and the exponent (exact)
                shift = a.n % 2
                xa = f"(uint32_t){a.c}" if not shift else f"((uint32_t){a.c} >> 1)"
                na = a.n - shift
                rshift = _e(-(2.0 ** -na - 2.0 ** -a.n), 0.0) if shift else Interval(0.0, 0.0)
                e2 = a.err + rshift
                E = max(abs(e2.lo), abs(e2.hi))
                top = math.sqrt(max(a.rng.hi + e2.hi, 0.0))
                if (a.rng.hi + e2.hi) * 2.0 ** na >= 2.0 ** 32:
                    raise FixedError(f"{kernel.name}: sqrt operand beyond 32 bits")
                bound = _u(math.sqrt(E) + top * SQRT_TABLE_REL)
                lines.append(f"f{ins.out} = symquad_fx_sqrt({xa}, {142 - na // 2});")
                ops["table_sqrt"] = ops.get("table_sqrt", 0) + 1
                island[ins.out] = {"bound": bound, "n_in": na, "sqrt_err_in": E, "radicand": a,
                                   "sqrt_own": bound - math.sqrt(E)}
            else:
                # float island: Ω = sqrtf((float)X_a) · 2^(−n/2) (n even: a pre-shift by one otherwise)
                shift = a.n % 2
                xa = a.c if not shift else f"({a.c} >> 1)"
                na = a.n - shift
                rshift = _e(-(2.0 ** -na - 2.0 ** -a.n), 0.0) if shift else Interval(0.0, 0.0)
                e2 = a.err + rshift
                hi = a.rng.hi + e2.hi
                conv = hi * FLT_EPS          # (float)X rounds to nearest: relative 2^-24
                E = max(abs(e2.lo), abs(e2.hi)) + conv
                top = math.sqrt(max(hi + conv, 0.0))
                bound = _u(math.sqrt(E) + top * FLT_EPS * 1.000001)
                k = na // 2
                lines.append(f"f{ins.out} = symquad_mul_2k_any(sqrtf((float)(uint32_t){xa}), {-k});")
                ops["island_sqrt"] += 1
                island[ins.out] = {"bound": bound, "n_in": na, "sqrt_err_in": E, "radicand": a,
                                   "sqrt_own": bound - math.sqrt(E)}
        else:
            raise FixedError(f"{kernel.name}: operation {op!r} has no fixed-point form")
        if op != "sqrt" and ins.out in vals:
            trace.append((op, vals[ins.out], args))
        if rules is not None and ins.out == rules.push_factor:
            float_of(vals[ins.out], ins.out)     # the rule update's common push factor (a float)
    sig = ", ".join(f"const float *{nm}" for nm, _ in kernel.inputs)
    fk = FixedKernel(kernel.name, lines, decls, vals, outputs, muls, ops, sig)
    fk.split = split_at if split_at is not None else len(lines)
    fk.out_vals = out_vals
    fk.aligned = aligned
    fk.trace = trace
    fk.in_formats = ins_n
    return fk


island: dict[int, dict] = {}
"""slot -> the bound of a √ result (the kernel's float outputs), filled by :func:`build`."""


def out_kinds_of(kernel: graph.Kernel, body: list) -> dict[int, str]:
    """How each output is written: the flag count (uint8), or the float island's result."""
    ints = graph.int_slots(body)
    kinds = {}
    for ins in body:
        if ins.op == "output":
            o = ins.out[0]
            a = ins.args[0]
            if not a.is_const() and a.value in ints:
                kinds[o] = "flag"
            elif o == 0:
                kinds[o] = "float_done"      # Ω: the √'s float
            else:
                kinds[o] = "float_out"       # the state's and the rule bases' floats
    return kinds


OMEGA_FINITE = True
"""The kernel's Ω is finite for every input the step passes it: the table √ builds a normal float
(exponent field e0 − k, e0 = 142 − n/2 for the radicand's format n, k ≤ 15) or returns 0 (the
float island's sqrtf of a non-negative integer is finite too): the step needs no non-finite
fallback after it (codegen/templates/law.c.j2), a path the timing bound would otherwise count."""


TABLE_SQRT_CYCLES = 222
"""symquad_fx_sqrt (normalisation, two table reads, one 16 x 16 product, the float's bits),
the call included: simavr, the worst of the radicands 885468416, 12345, 1 and 2^30 (184..222)."""
def island_cycles(target: str = "atmega2560") -> int:
    """(float)X + sqrtf on an integer radicand at the target's measured cost table
    (codegen/costtable.py, the call not included): the conversion's worst case plus the root's
    worst over operands that are not subnormal (a whole-number radicand never is)."""
    from . import costtable
    return costtable.load(target)["__floatunsisf"] + costtable.load_not_subnormal(target)["sqrt"]


def sqrt_choice(target: str = "atmega2560") -> tuple[str, int, int]:
    """("table" | "island", table cycles, float island cycles): √ from the table when it costs
    less than the float island on the radicands the backend gives it (whole numbers)."""
    isl = island_cycles(target)
    return ("table" if TABLE_SQRT_CYCLES < isl else "island"), TABLE_SQRT_CYCLES, isl


def fixed_kernel(lk, domain: dict, target: str = "atmega2560", bilinear=None) -> FixedKernel:
    """The fixed-point form of a law's kernel (fuzzy_rules.LawKernel without rule bases)."""
    from .intervals import analyse
    rules = RuleIsland(lk) if lk.bases else None
    island.clear()
    iv = analyse(lk.body, domain, bilinear)
    kinds = out_kinds_of(lk.kernel, lk.body)
    form = sqrt_choice(target)[0]
    fk = build(lk.kernel, lk.body, domain, iv, kinds, sqrt_form=form, rules=rules)
    # second pass: a value every reader aligns to one format is produced in it (no shifts)
    want = {}
    for slot, v in fk.vals.items():
        ns = set(fk.aligned.get(v.c, []))
        if len(ns) == 1 and min(ns) < v.n and v.c == f"x{slot}":
            want[slot] = min(ns)
    if want:
        island.clear()
        fk = build(lk.kernel, lk.body, domain, iv, kinds, want, sqrt_form=form, rules=rules)
    fk.sqrt_form = form
    fk.rules = rules
    return fk


def contributions(fk: FixedKernel, rotor: int) -> list[tuple[Interval, str, Val]]:
    """Which roundings make rotor ``rotor``'s bound: for every operation, ∂Ω²/∂v (first order,
    over the domain: reverse mode with the operands' intervals) times the rounding the operation
    adds itself (:attr:`Val.local`), an interval in (rad/s)² of the √'s radicand, largest first,
    as (contribution, "op slot", value).  Their interval sum is the first-order part of the
    radicand's error bound (the bound adds the second-order terms; the reverse pass groups the
    interval products differently from the forward one, so the two differ by a few %); the √'s own error is
    ``fk.outputs[(0, rotor)]["sqrt_own"]``."""
    rad = fk.outputs[(0, rotor)]["radicand"]
    sens: dict[int, Interval] = {id(rad): Interval(1.0, 1.0)}
    z = Interval(0.0, 0.0)
    out = []
    for op, v, args in reversed(fk.trace):
        s = sens.get(id(v))
        if s is None or op == "assign":       # an assignment is its operand (the same value)
            continue
        if v.local.mag:
            out.append((s * v.local, f"{op} {v.c}", v))

        def give(a, d: Interval):
            if isinstance(a, Val):
                sens[id(a)] = sens.get(id(a), z) + d
        if op in ("add", "sub"):
            give(args[0], s)
            give(args[1], s if op == "add" else -s)
        elif op in ("mul", "mulpow2"):
            a, b = args
            if isinstance(a, float) or isinstance(b, float):
                c, x = (a, b) if isinstance(a, float) else (b, a)
                give(x, s.scale(c))
            else:
                give(a, s * b.rng)
                give(b, s * a.rng)
        elif op in ("fmax", "fmin"):
            give(args[0] if isinstance(args[0], Val) else args[1], s * Interval(0.0, 1.0))
        elif op == "neg":
            give(args[0], -s)
    return sorted(out, key=lambda t: -t[0].mag)


# ---- C ----------------------------------------------------------------------------------------

def _mul_asm(s: int, truncated: bool = False, zero: int = 0) -> str:
    """AVR assembly of symquad_fx_mul_s: bits [32−s, 64−s) of the signed 64-bit product a·b
    (floor), column-wise over the 16 byte products (unsigned MUL; those of b's bytes in the
    mask ``zero``, known 0, left out), then the two's-complement correction of the high word,
    then the window's s left shifts."""
    # operands: %0 the result r (written last: it may share registers with a or b), %1..%4
    # scratch bytes t0..t3, %5 a zero byte z, %6 a scratch byte u, %7 = a, %8 = b (single bytes:
    # the compiler finds them among the call-clobbered registers before it saves others)
    A = ["%A7", "%B7", "%C7", "%D7"]
    B = ["%A8", "%B8", "%C8", "%D8"]
    T = ["%1", "%2", "%3", "%4"]
    R = ["%A0", "%B0", "%C0", "%D0"]
    U = "%6"
    Z = "%5"
    lines = [f"clr {Z}", f"clr {T[0]}", f"clr {T[1]}", f"clr {T[2]}"]
    acc = [T[0], T[1], T[2]]
    free = [T[3], U]
    outs = {}
    for k in range(8):
        for i in range(4):
            j = k - i
            if 0 <= j < 4 and not (truncated and k < 2) and not (zero >> j) & 1:
                lines += [f"mul {A[i]}, {B[j]}", f"add {acc[0]}, r0", f"adc {acc[1]}, r1"]
                if acc[2] is not None:       # from column 5 on the product has no byte above to carry into
                    lines.append(f"adc {acc[2]}, {Z}")
        out = acc[0]
        if k == 7:
            outs[k] = out
            break
        if k < 3:
            new = out
        else:
            outs[k] = out
            new = free.pop(0) if free else None
        if new is not None:
            lines.append(f"clr {new}")
        acc = [acc[1], acc[2], new]
    p = [outs[k] for k in range(3, 8)]        # p3 .. p7
    # signed: subtract b (resp. a) from the high word when a (resp. b) is negative
    lines += [f"sbrs {A[3]}, 7", "rjmp 1f", f"sub {p[1]}, {B[0]}", f"sbc {p[2]}, {B[1]}",
              f"sbc {p[3]}, {B[2]}", f"sbc {p[4]}, {B[3]}", "1:",
              f"sbrs {B[3]}, 7", "rjmp 2f", f"sub {p[1]}, {A[0]}", f"sbc {p[2]}, {A[1]}",
              f"sbc {p[3]}, {A[2]}", f"sbc {p[4]}, {A[3]}", "2:"]
    for _ in range(s):
        lines += [f"lsl {p[0]}", f"rol {p[1]}", f"rol {p[2]}", f"rol {p[3]}", f"rol {p[4]}"]
    # result bytes p4..p7 into r, last (a and b are read no more: r may be their registers)
    assert p == [T[0], T[1], T[2], T[3], U]
    lines += [f"mov {R[3]}, {p[4]}", f"mov {R[2]}, {p[3]}", f"mov {R[1]}, {p[2]}", f"mov {R[0]}, {p[1]}",
              "clr __zero_reg__"]
    return "\n".join(f'      "{ln}\\n\\t"' for ln in lines)


def sqrt_table() -> list[int]:
    """D[j] = round(√((j + 64) 2^24)) − 2^15, j = 0..192: √ of the normalised radicand's top byte."""
    return [round(math.sqrt((j + 64) * 2.0 ** 24)) - 2 ** 15 for j in range(193)]


def _sqrt_table_error() -> float:
    """A bound on |√Y − r| in units of r (r = 2^15 + D[i] + floor((D[i+1] − D[i]) f / 2^16),
    Y in [2^30, 2^32), i its top byte, f the next 16 bits): the chord of the concave √ lies at
    most c_i below it (at the tangent point ((√a + √b)/2)²), the rounded entries move the chord
    by ≤ 1/2, the floor by < 1, the 8 low bits of Y left out move √Y by < 2^8 / (2 · 2^15)."""
    worst = 0.0
    for i in range(64, 256):
        a, b = i * 2.0 ** 24, (i + 1) * 2.0 ** 24
        sa, sb = math.sqrt(a), math.sqrt(b)
        xm = ((sa + sb) / 2) ** 2
        chord = sa + (sb - sa) * (xm - a) / (b - a)
        worst = max(worst, math.sqrt(xm) - chord)
    return worst * (1 + 1e-9) + 0.5 + 1.0 + 2.0 ** 8 / 2.0 ** 16


SQRT_TABLE_REL = _u(_sqrt_table_error() / 2.0 ** 15)
"""|Ω_table − √(X 2^-n)| ≤ this × √(X 2^-n): the root is ≥ 2^15 units."""


def sqrt_c() -> str:
    rows = ", ".join(str(d) + "U" for d in sqrt_table())
    return f"""\
/* sqrt(y 2^-n) as a float, e0 = 142 - n/2: y normalised by 2k bits into [2^30, 2^32), the root of
 * its top byte i (64..255) from the table (D = round(sqrt(i 2^24)) - 2^15), linear in the next 16
 * bits, 2^15 + D the 16-bit root r; the float r 2^(15 - k - n/2) built on its bits (exact) */
#if defined(__AVR__)
#include <avr/pgmspace.h>
#define SYMQUAD_FX_PROGMEM PROGMEM
#define SYMQUAD_FX_TAB(j) pgm_read_word(&symquad_fx_sqrt_tab[j])
#else
#define SYMQUAD_FX_PROGMEM
#define SYMQUAD_FX_TAB(j) (symquad_fx_sqrt_tab[j])
#endif
static const uint16_t symquad_fx_sqrt_tab[193] SYMQUAD_FX_PROGMEM = {{{rows}}};
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("O2")))
#endif
static float symquad_fx_sqrt(uint32_t y, uint8_t e0)
{{
  union {{ float f; uint8_t b[4]; }} o;
  union {{ uint32_t u; uint8_t b[4]; uint16_t w[2]; }} v;
  uint8_t k = 0, i, e;
  uint16_t a, b, f, r;
  if (y == 0) return 0.0f;
  if (y < 0x10000UL) {{ y <<= 16; k = (uint8_t)(k + 8); }}
  if (y < 0x1000000UL) {{ y <<= 8; k = (uint8_t)(k + 4); }}
  if (y < 0x10000000UL) {{ y <<= 4; k = (uint8_t)(k + 2); }}
  if (y < 0x40000000UL) {{ y <<= 2; k = (uint8_t)(k + 1); }}
  v.u = y;                                /* little-endian bytes on the AVR and the host */
  i = v.b[3];
  f = (uint16_t)((uint16_t)v.b[2] << 8 | v.b[1]);
  a = SYMQUAD_FX_TAB(i - 64);
  b = SYMQUAD_FX_TAB(i - 63);
  v.u = (uint32_t)(uint16_t)(b - a) * f;
  r = (uint16_t)(a + v.w[1]);             /* 15 bits: the root's fraction below its leading 1 */
  e = (uint8_t)(e0 - k);                  /* the float's exponent field */
  o.b[0] = 0;
  o.b[1] = (uint8_t)r;
  o.b[2] = (uint8_t)((uint8_t)(r >> 8) | (uint8_t)(e << 7));
  o.b[3] = (uint8_t)(e >> 1);
  return o.f;
}}"""


def _host_drop(truncated: bool) -> str:
    if not truncated:
        return ""
    return ("  {  /* the byte products the AVR leaves out (a0 b0, a0 b1, a1 b0: unsigned low bytes) */\n"
            "    uint32_t a0 = (uint8_t)a, a1 = (uint8_t)((uint32_t)a >> 8), b0 = (uint8_t)b, "
            "b1 = (uint8_t)((uint32_t)b >> 8);\n"
            "    p -= (int64_t)(a0 * b0 + ((a0 * b1 + a1 * b0) << 8));\n  }\n")


FX_OUT_C = """\
/* the float of X 2^-n, rounded to nearest (ties away from 0; relative error <= 2^-24: FX_OUT_REL):
 * |X| normalised by constant shifts, the float built on its bits (no library call, whose
 * normalisation loop has no static trip count) */
static float symquad_fx_out(int32_t x, int8_t n)
{
  union { float f; uint32_t u; } o;
  uint32_t m;
  int16_t e = (int16_t)(158 - n);
  if (x == 0) return 0.0f;
  m = x < 0 ? (uint32_t)0 - (uint32_t)x : (uint32_t)x;
  if (m < 0x10000UL) { m <<= 16; e -= 16; }
  if (m < 0x1000000UL) { m <<= 8; e -= 8; }
  if (m < 0x10000000UL) { m <<= 4; e -= 4; }
  if (m < 0x40000000UL) { m <<= 2; e -= 2; }
  if (m < 0x80000000UL) { m <<= 1; e -= 1; }
  m += 0x80UL;                                  /* round the 8 bits below the float's 24 */
  if (m < 0x80UL) { m = 0x80000000UL; e += 1; } /* carried out of bit 31: the next power of 2 */
  o.u = ((m >> 8) & 0x7FFFFFUL) | ((uint32_t)e << 23) | (x < 0 ? 0x80000000UL : 0UL);
  return o.f;
}"""
FX_OUT_REL = 2.0 ** -24
"""|symquad_fx_out(X, n) − X 2^-n| ≤ this × |X 2^-n| (24 significant bits, rounded to nearest)."""


def helpers_c(muls: set[int], table_sqrt: bool = False, in_formats=(), float_out: bool = False) -> str:
    out = ["""\
/* fixed-point helpers (codegen/fixedpoint.py) */
/* floor(x * 2^n) of a float whose |x| 2^n < 2^31 (the interval analysis guarantees it) */
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((always_inline, optimize("O2")))
#endif
static inline int32_t symquad_fx_in(float x, int8_t n)
{
  union { float f; uint32_t u; uint8_t b[4]; } v;
  uint8_t e, neg, k;
  uint32_t m;
  v.f = x;
  neg = (uint8_t)(v.b[3] & 0x80);
  e = (uint8_t)((uint8_t)(v.b[3] << 1) | (uint8_t)(v.b[2] >> 7));   /* the exponent field, on bytes */
  if (e == 0) return (neg && (v.u & 0x7FFFFFFFUL)) ? -1L : 0L;   /* zero, subnormal */
  if ((int16_t)e + n < 119) return neg ? -1L : 0L;              /* |x| 2^n < 2^-8: floor is 0 or -1 */
  v.b[3] = 0;
  v.b[2] |= 0x80;                                              /* the 24-bit significand */
  m = v.u;
  if ((int16_t)e + n >= 150) {   /* m 2^sh, sh = e + n - 150 in 0..7 (|x| 2^n < 2^31) */
    k = (uint8_t)(e + (uint8_t)n - 150);
    if (k & 4) m <<= 4;
    if (k & 2) m <<= 2;
    if (k & 1) m <<= 1;
    return neg ? -(int32_t)m : (int32_t)m;
  }
  k = (uint8_t)(150 - e - (uint8_t)n);          /* 1..31 */
  if (neg) m -= 1UL;                              /* floor(-m/2^k) = ~((m - 1) >> k) */
  /* constant shifts only (no loop whose trip count depends on the data) */
  if (k & 16) m >>= 16;
  if (k & 8) m >>= 8;
  if (k & 4) m >>= 4;
  if (k & 2) m >>= 2;
  if (k & 1) m >>= 1;
  return neg ? ~(int32_t)m : (int32_t)m;
}
/* x * 2^k for a float x (exact while the result stays normal; k small): on the exponent field */
static inline float symquad_mul_2k_any(float x, int8_t k)
{
  union { float f; uint32_t u; } b;
  b.f = x;
  if (b.u == 0) return x;
  b.u += (uint32_t)((int32_t)k << 23);
  return b.f;
}"""]
    for n in sorted(in_formats):     # inlined at each input: n a constant there (11.9k cycles, 11.4 KB
        # for bs_quat; one called copy per format: 12.4k cycles, 6.0 KB)
        out.append(f"#define symquad_fx_in_{n}(x) symquad_fx_in((x), {n})")
    if float_out:
        out.append(FX_OUT_C)
    if table_sqrt:
        out.append(sqrt_c())
    for s, tr, z in sorted(tuple(m) + (0,) * (3 - len(m)) for m in muls):
        zs = "".join(f" b{j}" for j in range(4) if (z >> j) & 1)
        out.append(f"""\
/* bits [{32 - s}, {64 - s}) of the signed product a*b{" less its three low byte products (TRUNCATE_FROM)" if tr else ""} (floor){f"; b's bytes{zs} are 0 (a constant's): their products left out" if z else ""} */
static int32_t {mul_name(s, tr, z)}(int32_t a, int32_t b)
{{
#if defined(__AVR__)
  int32_t r;
  uint8_t t0, t1, t2, t3, z, u;
  __asm__ (
{_mul_asm(s, tr, z)}
      : "=r" (r), "=&r" (t0), "=&r" (t1), "=&r" (t2), "=&r" (t3), "=&r" (z), "=&r" (u)
      : "r" (a), "r" (b) : "r0");
  return r;
#else
  int64_t p = (int64_t)a * (int64_t)b;
{_host_drop(tr)}  return (int32_t)(p >> {32 - s});   /* arithmetic shift: floor (gcc) */
#endif
}}""")
    return "\n".join(out) + "\n"


def _decl_lines(decls: list[str]) -> list[str]:
    by_type: dict[str, list[str]] = {}
    for d in decls:
        t, v = d.rstrip(";").rsplit(" ", 1)
        by_type.setdefault(t, []).append(v)
    out = []
    for t, vs in by_type.items():
        for i in range(0, len(vs), 12):
            out.append(f"  {t} {', '.join(vs[i:i + 12])};")
    return out


def update_function_c(lk, declare: list[str]) -> str:
    """The centres' update (fuzzy_rules.update_block, its C unchanged) as a function of its own,
    on the state the step passes as both the kernel's state and its next state (generate.
    state_in_place, checked by :class:`RuleIsland`): ``state`` is ``x_next`` there, so the
    block's copy for a separate next state is dead code — inlined into the fixed kernel with
    its two pointers, that loop's bounds lived in the kernel's stack frame where
    codegen/wcet.py cannot follow them."""
    from . import c_printer, fuzzy_rules
    T = f"w{lk.push_factor}" if lk.push_factor is not None else "fz_t0"
    body = fuzzy_rules.update_block(lk).splitlines()
    return "\n".join(
        ["/* the rule centres' update (codegen/fuzzy_rules.py, float32), after the fixed-point IR */",
         *c_printer.opt_head(),
         "#if defined(__GNUC__)",
         "__attribute__((noinline))",
         "#endif",
         f"static void {lk.name}_update(float *x_next, const float *fz_keep, "
         f"const float *fz_push, const float fz_w[][4], const uint8_t *fz_a, float {T})",
         "{",
         "  const float *state = x_next;   /* the step's state, updated in place */",
         "  uint8_t fz_k;",
         *[f"  {d}" for d in declare],
         *([] if lk.push_factor is not None else [f"  (void){T};"]),
         *[f"  {ln}" for ln in body],
         "}", ""])


def kernel_c(fk: FixedKernel, kernel: graph.Kernel, lk=None) -> str:
    """The kernel function; with rule bases (``lk.bases``) their float C (codegen/fuzzy_rules.py)
    between the IR's two parts and the centres' update after them, on local float arrays."""
    from . import c_printer, fuzzy_rules
    local, declare, pre, mid, post = {}, [], "", [], []
    if lk is not None and lk.bases:
        local, declare = fuzzy_rules.block_declarations(lk)
        nb, nu = len(lk.bases), len(fuzzy_rules.rule_inputs(lk)[0])
        pre = fuzzy_rules.rules_functions_c(lk, fuzzy_rules.HALVE_COUNTED) + update_function_c(lk, declare[3:])
        declare = declare[:2] + [f"uint8_t fz_a[{nb}], fz_i[{nu}];"]
        mid = fuzzy_rules.estimate_block(lk).splitlines()
        t = f"w{lk.push_factor}" if lk.push_factor is not None else "0.0f"
        post = [f"{lk.name}_update(x_next, fz_keep, fz_push, (const float (*)[4])fz_w, fz_a, {t});"]
    ins = [(nm, n) for nm, n in kernel.inputs if nm not in local]
    sig = ", ".join(f"const float *{nm}" for nm, _ in ins)
    outs = ", ".join(f"{'uint8_t' if nm == 'n_sat' else 'float'} *{nm}" for nm, _ in kernel.outputs
                     if nm not in local)
    # with the rule bases' loops: the float kernels' options (c_printer.KERNEL_OPT: their block
    # order keeps the centres' copy loop in the form codegen/wcet.py bounds)
    opt = c_printer.opt_head() if local else [
        "#if defined(__GNUC__) && !defined(__clang__)", '__attribute__((optimize("O2")))', "#endif"]
    head = opt + [f"static void {fk.name}({sig}, {outs})", "{"]
    text = fk.c_body + mid + post
    used = {nm for nm, _ in ins if any(f"{nm}[" in ln or f"{nm} +" in ln for ln in text)}
    used |= {nm for nm, _ in kernel.outputs if any(ln.lstrip().startswith(f"{nm}[") or f"{nm} +" in ln
                                                   or f"{nm} !=" in ln for ln in text)}
    voids = [f"  (void){nm};" for nm, _ in ins + [o for o in kernel.outputs if o[0] not in local] if nm not in used]
    arrays = [f"  float {nm}[{n}];" for nm, n in local.items()]
    body = (arrays + [f"  {d}" for d in declare] + _decl_lines(fk.decls) + voids
            + [f"  {ln}" for ln in fk.c_body[:fk.split]] + [f"  {ln}" for ln in mid]
            + [f"  {ln}" for ln in fk.c_body[fk.split:]] + [f"  {ln}" for ln in post])
    return pre + "\n".join(head + body + ["}"]) + "\n"


FHAT_MARGIN = 1e-3
"""The declared range of a rule estimate f̂ is ±bound·(1 + FHAT_MARGIN) (|scale·centre| <= bound,
the weights summing to 1): :meth:`RuleIsland.fhat_range` checks that the computed bound of the
float block's f̂ stays inside it."""


class RuleIsland:
    """A law's rule bases under the fixed-point backend: the fixed IR writes the rule inputs
    fz_x and the update factors as floats, the rule bases' own C (codegen/fuzzy_rules.py:
    memberships, the four active rules' weights, f̂ = scale·Σ centre·weight, the centres'
    lazy update) runs in float32 between the IR's two parts — the centres are the state's
    floats, and every estimate costs 4 products of float centres: converting them to Q formats
    would cost as much as the float products themselves — and f̂ enters the fixed late part
    as an input whose error bound :meth:`fhat_error` computes."""

    def __init__(self, lk):
        from . import fuzzy_rules
        if not lk.lazy or lk.scale is None:
            raise FixedError(f"{lk.name}: rule bases without the lazy scale have no fixed-point form")
        from .generate import state_in_place
        if not state_in_place(lk.kernel):
            raise FixedError(f"{lk.name}: the rule centres' fixed-point update needs the state updated in place")
        names_in = [nm for nm, _ in lk.kernel.inputs]
        names_out = [nm for nm, _ in lk.kernel.outputs]
        self.lk = lk
        self.split = len(lk.early)
        self.fhat_input = names_in.index("fz_fhat")
        self.x_output = names_out.index("fz_x")
        self.push_factor = lk.push_factor
        distinct, self.per_base = fuzzy_rules.rule_inputs(lk)
        self.slot_of = [j for j, _ in distinct]
        self.bound = max(float(rb.bound) for rb in lk.bases)

    def x_read(self, b: int) -> list[int]:
        """The fz_x elements rule base b reads (its two distinct inputs' first slots)."""
        u0, u1 = self.per_base[b]
        return [self.slot_of[u0], self.slot_of[u1]]

    def out_index(self, name: str, j: int) -> int:
        return self.lk.kept[j] if name == "x_next" else j

    def fhat_range(self) -> Interval:
        m = self.bound * (1 + FHAT_MARGIN)
        return Interval(-m, m)

    def fhat_error(self, b: int, xs: dict[int, Val]) -> float:
        """A bound on |f̂_b − f_b|: f_b = Σₖ (s xₖ) µᵢ(x1) νⱼ(x2) over the nine rules, the
        real-number estimate of the exact rule inputs (fuzzy.memberships' partition form: µN =
        clamp((Zb − x) kn), µP = clamp((x − Zc) kp), µZ = 1 − µN − µP, each a k-Lipschitz
        function of x, k = max(kn, kp)), f̂_b the float block's on the fixed inputs.

        Per input: Δx = the fixed value's error bound plus its float conversion (FX_OUT_REL
        times min(|x|, R), R the outer breakpoints' magnitude: beyond them x and its float give
        the same constant memberships);
        every computed membership (0 for the inactive set) lies within δ = k Δx + 4ε of its
        exact value (ε = 2⁻²⁴: the product by the rounded 1/(Zb − Za), the clamp, 1 − µ; an
        inactive set's exact µ is at most k Δx, the branch test having seen x on the other side
        of the breakpoint), so Σ|Δµ| ≤ A = 3δ; the weights µν (ν summing to 1) move by
        Σ|ΔW| ≤ A + B + AB plus their own rounding ε Σŵ; |s xₖ| ≤ bound (the step's state check:
        fl(scale·max|x|) ≤ bound, so ≤ bound (1 + 2⁻²²)); the sum of 4 rounded products and
        the scale's product round by at most γ₆ Σ|s xₖ ŵₖ|; a subnormal centre read as 0 adds
        ≤ 2⁻¹²⁶ per rule."""
        rb = self.lk.bases[b]
        za, zb, zc, zd = rb.fuzzy["Z"]
        k = max(1.0 / (zb - za), 1.0 / (zd - zc)) * (1 + 1e-15)
        # beyond the outer breakpoints every membership is constant: the float conversion's
        # error matters only where |x| <= R (past R·(1 + 2^-22) x and its float lie on the
        # same constant side)
        R = max(abs(za), abs(zd)) * (1 + 2.0 ** -22)
        eps = FLT_EPS
        sums = []
        for j in self.x_read(b):
            v = xs[j]
            dx = max(abs(v.err.lo), abs(v.err.hi)) + min(v.mag, R) * FX_OUT_REL
            sums.append(_u(3 * (k * dx + 4 * eps)))
        A, B = sums
        M = float(rb.bound) * (1 + 2.0 ** -22)
        sw = (1 + A) * (1 + B) * (1 + eps)
        D = A + B + A * B + eps * sw
        g6 = 6 * eps / (1 - 6 * eps)
        E = _u(_u(M * D) + _u(M * sw * g6) + 4 * 2.0 ** -126)
        top = M * sw * (1 + g6)
        if top > self.fhat_range().hi:
            raise FixedError(f"{self.lk.name}: rule base {b}: |f_hat| up to {top!r} exceeds its declared range")
        return E


def supports(lk) -> bool:
    """A law kernel the backend can emit (only the operations :func:`build` knows; rule bases
    with the lazy scale (:class:`RuleIsland`); the others stay float32, their header says so)."""
    if lk.bases and not (lk.lazy and lk.scale is not None) or lk.n_guard:
        return False
    known = {"input", "output", "add", "sub", "mul", "mulpow2", "assign", "fmin", "fmax", "sqrt", "lt",
             "neg", "zero_unless"}
    return all(ins.op in known for ins in lk.body)


def law_bound(law: str, lk, P, G, limits: dict, ref_kind: str) -> FixedKernel:
    from .intervals import step_bilinear, step_domain
    n_meas = 7
    domain = step_domain(law, P, G, limits, n_meas, ref_kind)
    if lk.bases:
        rules = RuleIsland(lk)
        for b in range(len(lk.bases)):
            domain[(rules.fhat_input, b)] = rules.fhat_range()
    return fixed_kernel(lk, domain, bilinear=step_bilinear(ref_kind, limits))


def law_code(law: str, lk, P, G, limits: dict, ref_kind: str) -> tuple[str, list[str]]:
    """(C of the fixed-point kernel with its helpers, the law file's header lines)."""
    fk = law_bound(law, lk, P, G, limits, ref_kind)
    ns = [v.n for v in fk.vals.values()]
    header = [f"fixed-point backend (codegen/fixedpoint.py): {fk.n_ops['mul']} int32 products "
              f"(32 x 32 -> 64, a 32-bit window), {fk.n_ops['add']} int32 add, {fk.n_ops['in']} "
              f"float -> Q conversions, {fk.n_ops['table_sqrt']} table sqrt, {fk.n_ops['island_sqrt']} float-island sqrt (the cost table decides); formats "
              f"Q{31 - max(ns)}.{max(ns)} .. Q{31 - min(ns)}.{min(ns)} from the interval analysis "
              "of the input checks' domain (no intermediate can overflow)",
              "computed bound |Omega_fixed - Omega_exact| per rotor (rad/s): "
              + ", ".join(f"{b:.4f}" for b in fk.omega_bounds())]
    return (helpers_c(fk.mul_variants, fk.n_ops["table_sqrt"] > 0, fk.in_formats, fk.n_ops.get("out", 0) > 0)
            + kernel_c(fk, lk.kernel, lk)), header


def float32_bound(lk, domain: dict, bilinear=None) -> list[float]:
    """The same analysis for the float32 kernel (codegen/c_printer.py): every operation rounds
    to nearest, |error| ≤ 2⁻²⁴ |result| plus 2⁻¹²⁶ (the firmware's arithmetic flushes a tiny
    result to zero: an absolute error below the least normal, which cannot matter at these
    magnitudes but is added), inputs exact but for the flush of a subnormal (2⁻¹²⁶ too),
    constants rounded to float32; the bound on |Ω_float − Ω_exact| per rotor, the figure the
    fixed backend is compared with."""
    from .intervals import analyse
    iv = analyse(lk.body, domain, bilinear)
    err: dict[int, Interval] = {}
    z = Interval(0.0, 0.0)
    tiny = 2.0 ** -126              # a flushed tiny result (fplib.S, MXCSR.FTZ on the host)
    out = {}

    def rnd(r: Interval) -> Interval:
        m = _u(r.mag * FLT_EPS + tiny)
        return Interval(-m, m)

    def ev(a):
        if a.is_const():
            c = float(a.value)
            import numpy as np
            d = abs(float(np.float32(c)) - c)
            return Interval.point(c), Interval(-d, d)
        return iv[a.value], err[a.value]

    for ins in lk.body:
        op = ins.op
        if op == "input":
            err[ins.out] = Interval(-tiny, tiny)     # read through symquad_ftz
            continue
        if op == "output":
            a = ins.args[0]
            if not a.is_const() and ins.out[0] == 0:
                out[ins.out[1]] = max(abs(err[a.value].lo), abs(err[a.value].hi))
            continue
        args = [ev(a) for a in ins.args]
        r = iv[ins.out]
        if op in ("add", "sub"):
            (ra, ea), (rb, eb) = args
            e = (ea + eb if op == "add" else ea - eb) + rnd(r)
        elif op in ("mul", "mulpow2"):
            (ra, ea), (rb, eb) = args
            e = ra * eb + rb * ea + ea * eb + (rnd(r) if op == "mul" else z)
        elif op == "assign":
            e = args[0][1]
        elif op in ("fmin", "fmax"):
            e = args[0][1].hull(args[1][1]).hull(z)
        elif op == "lt":
            e = z
        elif op == "sqrt":
            ea = args[0][1]
            E = max(abs(ea.lo), abs(ea.hi))
            m = _u(math.sqrt(E) + r.mag * FLT_EPS)
            e = Interval(-m, m)
        else:
            raise FixedError(f"float32 bound: operation {op!r}")
        err[ins.out] = e
    return [out[i] for i in range(4)]
