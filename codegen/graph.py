"""Stage 2: from a CasADi SX function to an optimised straight-line program (the IR).

``optimise(fn)`` re-evaluates the function on fresh symbols with dense outputs, applies
CasADi's common-subexpression elimination and converts the SX algorithm into a list of
:class:`Instr` where constants are inlined as operands and every division by a constant
has become a multiplication by its reciprocal (481 → 148 cycles on the AVR).  Nothing in
this module knows C: the printer (stage 3) turns the IR into text, so another printer
(fixed point, another target) can take its place.
"""
from __future__ import annotations

import dataclasses
import math
from collections import Counter

import casadi as ca

# op name -> CasADi op code
OPS = {n[3:].lower(): getattr(ca, n) for n in dir(ca) if n.startswith("OP_")}
NAMES = {v: k for k, v in OPS.items()}

UNARY = {"neg", "sqrt", "sq", "twice", "sin", "cos", "tan", "asin", "acos", "atan", "fabs",
         "inv", "exp", "log", "floor", "ceil", "not", "assign"}
BINARY = {"add", "sub", "mul", "div", "atan2", "fmin", "fmax", "lt", "le", "eq", "ne",
          "and", "or", "if_else_zero", "constpow", "pow", "copysign", "fmod"}

# cost classes of the operations; the cycles per class are a target's (codegen/targets/*/target.toml)
COST_CLASS = {"add": "add", "sub": "add", "twice": "add", "mul": "mul", "sq": "mul",
              "div": "div", "inv": "div", "sqrt": "sqrt", "sin": "trig", "cos": "trig",
              "tan": "trig", "asin": "trig", "acos": "trig", "atan": "trig", "atan2": "trig"}


def cycles_of(c: dict[str, int], costs: dict[str, int]) -> int:
    """Operation counts (:meth:`Kernel.op_counts`) × a cost table: the estimated cycles."""
    trig = c["trig"] - c["atan2"]
    return (c["mul"] * costs["mul"] + c["add"] * costs["add"] + c["div"] * costs["div"]
            + c["sqrt"] * costs["sqrt"] + trig * costs["trig"]
            + c["atan2"] * costs["atan2"] + c["other"] * costs["other"])


@dataclasses.dataclass(frozen=True)
class Operand:
    kind: str          # "w" work variable, "c" constant
    value: float | int

    def is_const(self) -> bool:
        return self.kind == "c"


@dataclasses.dataclass(frozen=True)
class Instr:
    op: str                         # an op name of OPS, or "input" / "output"
    out: int | tuple[int, int]      # work index, or (output, nonzero) for "output"
    args: tuple = ()                # Operands, or (input, nonzero) for "input"


@dataclasses.dataclass
class Kernel:
    name: str
    inputs: list[tuple[str, int]]   # (name, number of elements)
    outputs: list[tuple[str, int]]
    n_work: int
    body: list[Instr]

    def op_counts(self) -> dict[str, int]:
        c: Counter = Counter()
        for ins in self.body:
            if ins.op in ("input", "output", "assign"):
                continue
            if ins.op == "atan2":
                c["trig"] += 1
                c["atan2"] += 1
                continue
            c[COST_CLASS.get(ins.op, "other")] += 1
        return {k: c.get(k, 0) for k in ("mul", "add", "div", "sqrt", "trig", "atan2", "other")}

    def op_counts_detail(self) -> Counter:
        return Counter(i.op for i in self.body if i.op not in ("input", "output"))

    def estimated_cycles(self, costs: dict[str, int]) -> int:
        """Operation count × a target's cost table (cycles per cost class)."""
        return cycles_of(self.op_counts(), costs)


def dense_function(fn: ca.Function, name: str | None = None, cse: bool = True) -> ca.Function:
    """The same function on fresh SX symbols with dense outputs, CSE applied."""
    ins = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs = [ca.densify(o) for o in fn.call(ins)]
    if cse:
        outs = ca.cse(outs)
    return ca.Function(name or fn.name(), ins, outs, fn.name_in(), fn.name_out())


def to_ir(fn: ca.Function, name: str | None = None, share_reciprocals: bool = True) -> Kernel:
    """Straight-line IR of an SX function (constants inlined, divisions by constants
    turned into multiplications by reciprocals; with ``share_reciprocals`` several
    divisions by one value, and a reciprocal 1/x with divisions by x, share one division:
    not bit-identical, x·(1/y) rounds twice, checked within a stated ulp bound in
    tests/test_fuzzy_rules.py)."""
    if not fn.is_a("SXFunction"):
        raise TypeError(f"{fn.name()}: stage 2 needs an SX function")
    const_of: dict[int, float] = {}
    body: list[Instr] = []
    # value numbering of the work slots: a division's denominator is (slot, version)
    version: dict[int, int] = {}
    den_key: dict[int, tuple[int, int]] = {}
    uses: Counter = Counter()
    for k in range(fn.n_instructions()):
        op, ins, outs = NAMES.get(fn.instruction_id(k)), fn.instruction_input(k), fn.instruction_output(k)
        if op in ("div", "inv"):   # a reciprocal 1/x and divisions by x share one division
            den_key[k] = (ins[1] if op == "div" else ins[0], version.get(ins[1] if op == "div" else ins[0], 0))
            uses[den_key[k]] += 1
        if op != "output":
            version[outs[0]] = version.get(outs[0], 0) + 1
    recip: dict[tuple[int, int], int] = {}
    n_work = fn.sz_w()

    def opnd(w: int) -> Operand:
        return Operand("c", const_of[w]) if w in const_of else Operand("w", w)

    for k in range(fn.n_instructions()):
        code = fn.instruction_id(k)
        op = NAMES.get(code)
        ins = fn.instruction_input(k)
        outs = fn.instruction_output(k)
        if op == "const":
            const_of[outs[0]] = float(fn.instruction_constant(k))
            continue
        if op == "input":
            const_of.pop(outs[0], None)
            body.append(Instr("input", outs[0], (ins[0], ins[1])))
            continue
        if op == "output":
            body.append(Instr("output", (outs[0], outs[1]), (opnd(ins[0]),)))
            continue
        if op in UNARY:
            args = (opnd(ins[0]),)
        elif op in BINARY:
            args = (opnd(ins[0]), opnd(ins[1]))
        else:
            raise NotImplementedError(f"{fn.name()}: operation {op or code} has no C form")
        if op == "div" and args[1].is_const():
            op, args = "mul", (args[0], Operand("c", 1.0 / args[1].value))
        elif op == "div" and share_reciprocals and uses[den_key[k]] > 1:
            # several divisions by one value: one reciprocal, then multiplications
            key = den_key[k]
            if key not in recip:
                recip[key] = n_work
                n_work += 1
                body.append(Instr("inv", recip[key], (args[1],)))
            op, args = "mul", (args[0], Operand("w", recip[key]))
        elif op == "inv" and share_reciprocals and not args[0].is_const() and uses[den_key[k]] > 1:
            key = den_key[k]
            if key not in recip:
                recip[key] = n_work
                n_work += 1
                body.append(Instr("inv", recip[key], (args[0],)))
            op, args = "assign", (Operand("w", recip[key]),)
        if op == "constpow" and args[1].is_const() and args[1].value == 2.0:
            op, args = "sq", (args[0],)
        if op == "mul" and (pow2_exponent(args[0]) or pow2_exponent(args[1])):
            # x * (+-2^k): exact on the exponent field (c_printer: symquad_mul_pow2), the value
            # of the multiply bit for bit
            x, c = (args[1], args[0]) if pow2_exponent(args[0]) else args
            op, args = "mulpow2", (x, c)
        if all(a.is_const() for a in args):
            raise NotImplementedError(f"{fn.name()}: unfolded constant expression {op}{args}")
        const_of.pop(outs[0], None)
        body.append(Instr(op, outs[0], args))
    inputs = [(fn.name_in(i), fn.nnz_in(i)) for i in range(fn.n_in())]
    outputs = [(fn.name_out(i), fn.nnz_out(i)) for i in range(fn.n_out())]
    for i, (oname, n) in enumerate(outputs):
        written = {ins.out[1] for ins in body if ins.op == "output" and ins.out[0] == i}
        if written != set(range(n)):
            raise ValueError(f"{fn.name()}: output {oname} is not fully written")
    return Kernel(name or fn.name(), inputs, outputs, n_work, body)


def pow2_exponent(a) -> int:
    """k when the operand is the constant +-2^k with k in -8..8, k != 0 (else 0)."""
    if not isinstance(a, Operand) or not a.is_const() or a.value == 0.0 \
            or not math.isfinite(a.value):
        return 0
    m, e = math.frexp(abs(a.value))
    return e - 1 if m == 0.5 and e - 1 != 0 and -8 <= e - 1 <= 8 else 0


def optimise(fn: ca.Function, name: str | None = None, cse: bool = True,
             share_reciprocals: bool = True) -> Kernel:
    """Stage 2 entry point."""
    return to_ir(dense_function(fn, name, cse=cse), name, share_reciprocals)


def finite_constants(kernel: Kernel) -> None:
    for ins in kernel.body:
        for a in ins.args:
            if isinstance(a, Operand) and a.is_const() and not math.isfinite(a.value):
                raise ValueError(f"{kernel.name}: non-finite constant {a.value} in the step "
                                 "(a gain or parameter of 0 or infinity?)")


INT_OPS = {"lt", "le", "eq", "ne", "not", "and", "or"}
"""Operations whose value is 0 or 1: the printer keeps such values (and sums of them) as
small integers, e.g. the count of clipped rotors, instead of soft-float additions."""


def ssa(kernel: Kernel) -> Kernel:
    """The same program with one work slot per definition (CasADi reuses slots), so that
    instructions can be reordered by their dependencies alone (:func:`schedule`)."""
    current: dict[int, int] = {}
    body: list[Instr] = []
    n = 0

    def ren(a):
        return Operand("w", current[a.value]) if isinstance(a, Operand) and a.kind == "w" else a

    for ins in kernel.body:
        if ins.op == "output":
            body.append(Instr("output", ins.out, tuple(ren(a) for a in ins.args)))
            continue
        args = ins.args if ins.op == "input" else tuple(ren(a) for a in ins.args)
        current[ins.out] = n
        body.append(Instr(ins.op, n, args))
        n += 1
    return Kernel(kernel.name, kernel.inputs, kernel.outputs, n, body)


def schedule(kernel: Kernel, late_inputs: set[int]) -> tuple[list[Instr], list[Instr]]:
    """Split an SSA body (:func:`ssa`) into the instructions that do not depend on the
    ``late_inputs`` (computed first) and those that do, each in its original order: the
    generator puts code that produces the late inputs between the two (the sparse rule
    evaluation of :mod:`symquad.codegen.fuzzy_rules`).  Whether an output the code in
    between reads landed in the first part is checked by the caller, which knows them."""
    late: set[int] = set()
    early_body, late_body = [], []
    for ins in kernel.body:
        if ins.op == "input":
            is_late = ins.args[0] in late_inputs
        else:
            is_late = any(isinstance(a, Operand) and a.kind == "w" and a.value in late for a in ins.args)
        if is_late:
            if ins.op != "output":
                late.add(ins.out)
            late_body.append(ins)
        else:
            early_body.append(ins)
    return early_body, late_body


def closure(body: list[Instr], root) -> list[Instr]:
    """The instructions of an SSA body that the instructions selected by ``root`` depend on
    (with them), in body order."""
    by_slot = {ins.out: ins for ins in body if ins.op != "output"}
    keep: set[int] = set()
    stack = [i for i, ins in enumerate(body) if root(ins)]
    index = {id(ins): i for i, ins in enumerate(body)}
    while stack:
        i = stack.pop()
        if i in keep:
            continue
        keep.add(i)
        ins = body[i]
        if ins.op == "input":
            continue
        for a in ins.args:
            if isinstance(a, Operand) and a.kind == "w" and a.value in by_slot:
                stack.append(index[id(by_slot[a.value])])
    return [body[i] for i in sorted(keep)]


def int_slots(body: list[Instr]) -> set[int]:
    """Work slots whose value is an integer 0/1 flag or a sum of such flags."""
    ints: set[int] = set()
    for ins in body:
        if ins.op in INT_OPS:
            ints.add(ins.out)
        elif ins.op == "add" and all((a.kind == "w" and a.value in ints)
                                     or (a.is_const() and float(a.value).is_integer())
                                     for a in ins.args) \
                and any(a.kind == "w" for a in ins.args):
            ints.add(ins.out)
    return ints

