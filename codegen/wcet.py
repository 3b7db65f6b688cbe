"""Static worst-case cycle bounds of the AVR code the firmware runs (``wcet_cycles``).

The bound is the longest path through the machine code of the linked ELF (``avr-objdump``),
found by an abstract execution of every path (:class:`Analysis`): registers and stack bytes
hold a known byte, the low or high byte of an unknown pointer plus a known offset, or nothing
known; a conditional branch or skip whose flags are not known follows both ways, each way
charged its own cycles (the AVR instruction set manual's table for a 22-bit program counter,
which simavr implements); paths meeting at an instruction are joined (a register that differs
becomes unknown, the cycles are the larger) unless that would forget a known value, so loop
counters and pointer walks stay exact and every loop runs its real trip count; a loop whose
count is not known is an error (an instruction budget), never a guess.  Calls are followed
into the callee with the caller's state, the data-dependent timing of each function is
covered by the path search.  The soft-float runtime routines (add, multiply, divide, square
root: the target's own where it has them, ``templates/fplib.S``; conversions: avr-libc's)
are leaves: their branches depend on the operands'
exponents and significands, so their worst case is measured over operand classes in simavr
and stored as the target's cost table (:mod:`symquad.codegen.costtable`); a leaf clobbers the
call-used registers.  Where the analysis knows all four bytes of an argument of ``__mulsf3`` or
``__divsf3`` at the call (the generated code loads its constants with ``ldi`` right before it),
the leaf costs the table's figure for that constant's exponent, the worst case over every class
of the other operand: a product by a constant near 1 cannot take the subnormal paths a product
by 2^14 can.  A float read through ``symquad_ftz`` (the flushing law kernels' input reads,
recognised by its exact instruction sequence, :func:`_ftz_idiom`) is known not to be subnormal
(``NS``, a tag on its four bytes that moves with them through registers and stack slots): a
routine whose arguments are all ``NS`` costs the table's figure over not-subnormal operands, a
constant's figure is the one over not-subnormal other operands; a result is ``NS`` where the
routine never returns a subnormal (a flushing runtime, fplib.S, flushes tiny results to zero:
its add, subtract, multiply and divide, and sqrt, as the cost table records, ``subnormal_results``
0) or where that follows from its operands (an ``NS`` value times a constant of magnitude at
least 1 or over one at most 1), every other result is unknown.  Where paths meet with an ``NS``
float in one and a constant that is not subnormal in the other (a select: min, max, clamp), the
float stays ``NS`` (four registers from an even one, as avr-gcc allocates a float, or four
stack bytes).  A call whose operands are not all known not subnormal costs the figure over
every operand class (``Result.unproven`` counts those on the worst path).

What the bound assumes, beyond the instruction timings: avr-gcc's calling convention (a C
function returns with r1 = 0 and the call-saved registers restored); the objects the step's
pointer arguments reach lie outside the stack frames of the analysed calls (stores through
them change no frame byte; a store through an address the analysis does not know forgets
the whole memory); pointers into one object compare without wrapping around the address
space; that the compiled code moves a float's four bytes together (an ``NS`` float assembled
from bytes of two values is not one); and the cost table's figures, the maxima over its operand
classes (exhaustive over exponent differences and cancellation depths, sampled over
significands), and its record of which routines return no subnormal (the runtime's flush,
bit-exact with the host's MXCSR.FTZ over every exponent pair, tests/test_fplib.py).
"""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from . import avr

# cycles of one instruction (ATmega2560: 3-byte return addresses); branches and skips below
CYCLES = {
    "call": 5, "rcall": 4, "icall": 4, "eicall": 4, "ret": 5, "reti": 5,
    "jmp": 3, "rjmp": 2, "ijmp": 2, "eijmp": 2,
    "ld": 2, "ldd": 2, "lds": 2, "st": 2, "std": 2, "sts": 2, "push": 2, "pop": 2,
    "lpm": 3, "elpm": 3, "adiw": 2, "sbiw": 2,
    "mul": 2, "muls": 2, "mulsu": 2, "fmul": 2, "fmuls": 2, "fmulsu": 2,
    "cbi": 2, "sbi": 2,
}
BRANCHES = {"breq", "brne", "brcs", "brcc", "brlo", "brsh", "brmi", "brpl", "brge", "brlt",
            "brhs", "brhc", "brts", "brtc", "brvs", "brvc", "brie", "brid", "brbs", "brbc"}
SKIPS = {"cpse", "sbrc", "sbrs", "sbic", "sbis"}


class WcetError(RuntimeError):
    pass


@dataclasses.dataclass(frozen=True)
class Ins:
    addr: int
    size: int
    mnem: str
    ops: str
    target: int | None      # branch / jump / call target (byte address)

    def __str__(self) -> str:
        return f"{self.addr:#x}: {self.mnem} {self.ops}"


_LINE = re.compile(r"^\s*([0-9a-f]+):\t([0-9a-f ]+?)\s*\t(\S+)\s*([^;]*)(?:;\s*(.*))?$")


def disassemble(elf: Path) -> dict[int, Ins]:
    avr.require("avr-objdump")
    out = avr.run(["avr-objdump", "-d", "-j", ".text", str(elf)]).stdout
    code = {}
    for line in out.splitlines():
        m = _LINE.match(line)
        if not m:
            continue
        addr = int(m.group(1), 16)
        size = len(m.group(2).split())
        mnem, ops, comment = m.group(3), m.group(4).strip(), m.group(5) or ""
        target = None
        if mnem in BRANCHES or mnem in ("rjmp", "rcall"):
            t = re.match(r"\s*0x([0-9a-f]+)", comment)
            target = int(t.group(1), 16) if t else None
        elif mnem in ("jmp", "call"):
            target = int(ops.split()[0], 16)
        code[addr] = Ins(addr, size, mnem, ops, target)
    return code



TOP = None                      # nothing known
CALL_USED = (0, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 30, 31)
ARGS = (22, 18)                 # first register of a float argument by position (avr-gcc ABI)
CALL_SAVED = (2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 28, 29)
DEBUG = False
MAX_STATES = 16                 # separate paths kept per instruction before joining them all
MAX_VISITS = 20_000             # of one instruction in one call
MAX_STEPS = 1_000_000           # abstract instructions per analysis: a loop without a known trip count


def _sym(v):
    return isinstance(v, tuple)


@dataclasses.dataclass
class State:
    regs: list                  # 32 entries: int 0..255, ('lo'|'hi', base, offset) or TOP
    flags: dict                 # 'C', 'Z', 'N', 'V', 'T' -> 0/1 (missing: unknown)
    mem: dict                   # data address -> value (missing: unknown)
    sp: int
    cycles: int
    path: tuple = ()            # the leaf calls on the path these cycles come from (routine,
    #                             cycles, operands known not subnormal)

    def copy(self):
        return State(list(self.regs), dict(self.flags), dict(self.mem), self.sp, self.cycles,
                     self.path)

    def key(self):
        return (tuple(self.regs), tuple(sorted(self.flags.items())),
                tuple(sorted(self.mem.items())), self.sp)

    def compatible(self, o) -> bool:
        """Joining loses no known value of either."""
        return self.sp == o.sp and self.regs == o.regs and self.mem == o.mem and \
            self.flags == o.flags

    def join(self, o):
        if self.sp != o.sp:
            raise WcetError(f"paths join with different stack pointers ({self.sp:#x}, {o.sp:#x})")
        regs = [_join(a, b) for a, b in zip(self.regs, o.regs)]
        # a float not subnormal on both paths (an NS value on one, an NS value or a constant on
        # the other: a select) stays NS: registers r(n)..r(n+3) from an even n, as avr-gcc
        # allocates them (no known byte is lost: a tag joined with a byte is unknown anyway)
        n = 0
        while n <= 28:
            a, b = self.regs[n:n + 4], o.regs[n:n + 4]
            if _ns_window(a) and _ns_window(b) and (_sym(a[0]) or _sym(b[0])):
                regs[n:n + 4] = [("f", "NS", k) for k in range(4)]
                n += 4
            else:
                n += 2
        mem = {k: j for k, v in self.mem.items() if (j := _join(v, o.mem.get(k))) is not TOP}
        starts = {k for m in (self.mem, o.mem) for k, v in m.items() if _sym(v) and v[:3] == ("f", "NS", 0)}
        for a in sorted(starts):
            w1 = [self.mem.get(a + k) for k in range(4)]
            w2 = [o.mem.get(a + k) for k in range(4)]
            if _ns_window(w1) and _ns_window(w2):
                for k in range(4):
                    mem[a + k] = ("f", "NS", k)
        self.regs = regs
        self.flags = {k: v for k, v in self.flags.items() if o.flags.get(k) == v}
        self.mem = mem
        if o.cycles > self.cycles:
            self.cycles, self.path = o.cycles, o.path


def _ns_window(v) -> bool:
    """Four bytes that are a float known not to be subnormal: an ``NS`` value's bytes 0..3 in
    order, or the bits of a normal number, a zero, an infinity or a NaN."""
    if len(v) != 4:
        return False
    if all(isinstance(b, int) for b in v):
        bits = v[0] | (v[1] << 8) | (v[2] << 16) | (v[3] << 24)
        return (bits >> 23) & 0xFF != 0 or bits & 0x7FFFFF == 0
    return all(_sym(b) and b[0] == "f" and b[1] == "NS" and b[2] == k for k, b in enumerate(v))


def _join(a, b):
    """One value for both: equal, or a byte of a pointer into one object at an unknown offset."""
    if a == b:
        return a
    if _sym(a) and _sym(b) and a[0] in ("lo", "hi") and a[:2] == b[:2]:
        return (a[0], a[1], None)
    return TOP


def _r(ops: str, k: int) -> int:
    return int(ops.split(",")[k].strip()[1:])


def _imm(ops: str, k: int = 1) -> int:
    return int(ops.split(",")[k].strip(), 0) & 0xFF


class Program:
    """A linked ELF: its code, its function symbols and the leaf costs of its target."""

    def __init__(self, elf: Path, costs: dict[str, int], constant: dict | None = None,
                 not_subnormal: dict | None = None, ns_results=frozenset()):
        self.elf = Path(elf)
        self.code = disassemble(elf)
        self.costs = dict(costs)
        # routine -> argument position -> {biased exponent of a known constant there: cycles}
        self.constant = constant or {}
        # routine -> worst case where no operand is subnormal
        self.not_subnormal = dict(not_subnormal or {})
        # routines whose result is never subnormal (a flushing runtime's arithmetic, sqrt)
        self.ns_results = frozenset(ns_results)
        syms = avr.symbols(elf)
        self.funcs = {n: (a, s) for n, (a, s, t) in syms.items() if t in "tTwW"}
        self.by_addr: dict[int, str] = {}
        self._order: dict[int, tuple] = {}
        for n, (a, s) in sorted(self.funcs.items(), key=lambda kv: (kv[0] not in costs, kv[0])):
            self.by_addr.setdefault(a, n)

    def order(self, entry: int) -> tuple[dict[int, int], dict[int, set[int]]]:
        """Reverse post-order of the instructions of the function at ``entry`` (its control flow
        graph, calls as straight-line instructions): the analysis takes the instruction first in
        it among those with waiting paths, so the paths of a branch meet at its join before the
        join goes on, wherever the compiler laid the branch's blocks out (avr-gcc moves the rare
        side of a branch past the function's end and jumps back; in address order the paths
        through such blocks would each go on alone: a number of paths exponential in the
        branches).  A loop's header (the target of a back edge) waits until no path inside its
        loop does, so the paths of one iteration meet there (as the address order has them where
        the compiler lays a loop out ahead of its header).  Returns (order, loop bodies by header)."""
        if entry in self._order:
            return self._order[entry]
        code = self.code
        post: list[int] = []
        seen = {entry}
        stack = [(entry, iter(self._succ(entry)))]
        while stack:
            pc, it = stack[-1]
            for nx in it:
                if nx not in seen and nx in code:
                    seen.add(nx)
                    stack.append((nx, iter(self._succ(nx))))
                    break
            else:
                post.append(pc)
                stack.pop()
        order = {pc: k for k, pc in enumerate(reversed(post))}
        # natural loops: a back edge u -> h (h not after u), the body the instructions that reach
        # u without passing h
        preds: dict[int, list[int]] = {}
        for pc in order:
            for nx in self._succ(pc):
                preds.setdefault(nx, []).append(pc)
        bodies: dict[int, set[int]] = {}
        for u in order:
            for h in self._succ(u):
                if h in order and order[h] <= order[u]:
                    body = bodies.setdefault(h, set())
                    work = [u]
                    while work:
                        x = work.pop()
                        if x == h or x in body:
                            continue
                        body.add(x)
                        work.extend(preds.get(x, ()))
        self._order[entry] = (order, bodies)
        return order, bodies

    def _succ(self, pc: int) -> list[int]:
        i = self.code.get(pc)
        if i is None:
            return []
        nxt = pc + i.size
        if i.mnem in BRANCHES:
            return [nxt, i.target]
        if i.mnem in SKIPS:
            j = self.code.get(nxt)
            return [nxt] + ([nxt + j.size] if j is not None else [])
        if i.mnem in ("rjmp", "jmp"):
            return [i.target]
        if i.mnem in ("ret", "reti", "icall", "eicall", "ijmp", "eijmp"):
            return []
        return [nxt]

    def name_at(self, addr: int) -> str:
        if addr not in self.by_addr:
            raise WcetError(f"{self.elf.name}: call to {addr:#x}, no function symbol there")
        return self.by_addr[addr]

    def bound(self, name: str) -> "Result":
        """The worst case of ``name`` from its first instruction to its return, over all paths
        from an unknown entry state (every register pair an unknown pointer)."""
        if name not in self.funcs:
            raise WcetError(f"{self.elf.name}: no function {name}")
        a = Analysis(self)
        regs = [TOP] * 32
        for k in range(0, 32, 2):
            regs[k], regs[k + 1] = ("lo", f"r{k}", 0), ("hi", f"r{k}", 0)
        regs[1] = 0
        st = State(regs, {}, {}, 0x21FF - 3, 0)
        outs = a.run(self.funcs[name][0], st)
        worst = max(outs, key=lambda o: o.cycles)
        path, leaf_cycles, unproven = {}, {}, {}
        for r, c, ns in worst.path:
            path[r] = path.get(r, 0) + 1
            leaf_cycles[r] = leaf_cycles.get(r, 0) + c
            if not ns:
                unproven[r] = unproven.get(r, 0) + 1
        return Result(name, worst.cycles, dict(a.leaves), a.steps, path, leaf_cycles,
                      frozenset(a.ftz), unproven)


@dataclasses.dataclass
class Result:
    name: str
    cycles: int
    leaves: dict                # routine -> calls on the analysed paths (any path)
    steps: int
    path: dict = dataclasses.field(default_factory=dict)   # routine -> calls on the worst path
    path_cycles: dict = dataclasses.field(default_factory=dict)   # routine -> their cycles there
    flushes: frozenset = frozenset()    # addresses of the flushed reads (symquad_ftz) recognised
    # routine -> calls on the worst path whose operands are not all known not to be subnormal
    # (charged a figure over subnormal operands too)
    unproven: dict = dataclasses.field(default_factory=dict)


ADDRESS_ORDER_STEPS = 200_000  # abstract instructions of one call in address order before reverse post-order


class _Reorder(Exception):
    def __init__(self, entry: int):
        super().__init__(entry)
        self.entry = entry


class Analysis:
    def __init__(self, prog: Program):
        self.prog = prog
        self.ftz: set[int] = set()  # addresses of the flushed reads recognised
        self.steps = 0
        self.leaves: dict[str, int] = {}

    def run(self, entry: int, st: State) -> list[State]:
        """Every path of the function at ``entry`` from ``st`` to its return: the states
        after ``ret`` (their cycles include it).  In address order first (paths meet where the
        code falls through to them: the most path-sensitive, the tightest bound); where that
        takes more than ADDRESS_ORDER_STEPS (branches whose sides the compiler laid out past the
        function's end: every path goes on alone), again in reverse post-order
        (:meth:`Program.order`), where the paths of every branch meet at its join."""
        start, leaves, ftz = self.steps, dict(self.leaves), set(self.ftz)
        try:
            return self._run(entry, st, False, start + ADDRESS_ORDER_STEPS)
        except _Reorder as r:
            if r.entry != entry:
                raise
        self.steps, self.leaves, self.ftz = start, leaves, ftz
        return self._run(entry, st, True, None)

    def _run(self, entry: int, st: State, rpo: bool, limit: int | None) -> list[State]:
        pending: dict[int, list[State]] = {entry: [st]}
        order, bodies = self.prog.order(entry) if rpo else ({}, {})
        exits: list[State] = []
        visits: dict[int, int] = {}

        def rank(pc):
            return order.get(pc, pc + (1 << 24))

        while pending:
            if limit is not None and self.steps > limit:
                raise _Reorder(entry)
            # the first waiting instruction in reverse post-order, but a loop's header only once
            # no path inside its loop waits (they meet at the header first)
            ready = sorted(pending, key=rank)
            pc = next((q for q in ready if not (q in bodies and any(o in bodies[q] for o in ready))),
                      ready[0])
            visits[pc] = visits.get(pc, 0) + 1
            if visits[pc] > MAX_VISITS:
                raise WcetError(f"{self.prog.elf.name}: {pc:#x} reached {MAX_VISITS} times in one "
                                "call (a loop without a known trip count)")
            group = pending.pop(pc, None)
            if not group:
                continue
            for s in group:
                for pc2, s2 in self.step(pc, s):
                    if pc2 is None:
                        _add(exits, s2)
                        continue
                    if pc2 not in pending:
                        pending[pc2] = []
                    _add(pending[pc2], s2)
        if not exits:
            raise WcetError(f"function at {entry:#x}: no path returns")
        return exits

    def leaf_cost(self, name: str, st: State) -> tuple[int, str | None, bool]:
        """The routine's worst case from the cost table for what the analysis knows of its
        arguments at the call, the class of its result (``NS`` or None), and whether every
        argument is known not to be subnormal:

        - a constant (all four bytes known): the table's figure for the constant's exponent,
          over every class of the other operand, or over the not-subnormal ones where the other
          argument is ``NS``;
        - ``NS`` (not subnormal: the value a flushed input read, :func:`_ftz_idiom`, or a result
          below) or a constant that is not subnormal for every argument: the routine's figure
          over not-subnormal operands;
        - results: those of a routine in ``ns_results`` (none of its results over the cost
          table's classes is subnormal: a flushing runtime's arithmetic, sqrt) are never
          subnormal, whatever the operands; without it, an ``NS`` value times a constant of
          magnitude at least 1, or over one of magnitude at most 1, is not either (|x c| >= |x|
          >= 2^-126 or zero, infinity, NaN)."""
        args = [_float_arg(st.regs, ARGS[k]) for k in range(2 if name != "sqrt" else 1)]
        c = self.prog.costs[name]
        ns = all(a == "NS" or (isinstance(a, int) and _ns_window(
            [(a >> (8 * k)) & 0xFF for k in range(4)])) for a in args)
        if ns and name in self.prog.not_subnormal:
            c = min(c, self.prog.not_subnormal[name])
        table = self.prog.constant.get(name, {})
        result = "NS" if name == "sqrt" or name in self.prog.ns_results else None
        for pos, a in enumerate(args):
            if not isinstance(a, int):
                continue
            e = (a >> 23) & 0xFF
            other = args[1 - pos] if len(args) == 2 else None
            key = (pos, "ns") if other == "NS" and (pos, "ns") in table else pos
            if e in table.get(key, {}):
                c = min(c, table[key][e])
            mag1 = 0 < e < 255 and (e >= 127 if name == "__mulsf3" else
                                     (e < 127 or (e == 127 and a & 0x7FFFFF == 0)))
            if other == "NS" and mag1 and (name == "__mulsf3" or pos == 1):
                result = "NS"
        return c, result, ns

    def call(self, target: int, st: State, ret_pc: int, cost: int):
        name = self.prog.name_at(target)
        if name in self.prog.costs:
            self.leaves[name] = self.leaves.get(name, 0) + 1
            leaf, cls, ns = self.leaf_cost(name, st)
            s = st.copy()
            for r in CALL_USED:
                s.regs[r] = TOP
            if cls is not None:
                for k in range(4):
                    s.regs[22 + k] = ("f", cls, k)
            s.regs[1] = 0
            s.flags = {}
            s.cycles += cost + leaf
            s.path = s.path + ((name, leaf, ns),)
            return [(ret_pc, s)]
        inner = st.copy()
        inner.sp -= 3
        inner.cycles += cost
        out = []
        for e in self.run(target, inner):
            e.sp += 3
            # avr-gcc's ABI: a C function returns r1 = 0 and the call-saved registers unchanged
            for r in CALL_SAVED:
                e.regs[r] = st.regs[r]
            e.regs[1] = 0
            out.append((ret_pc, e))
        return out

    def step(self, pc: int, s: State):
        self.steps += 1
        if self.steps > MAX_STEPS:
            raise WcetError(f"{self.prog.elf.name}: more than {MAX_STEPS} abstract steps "
                            f"(a loop without a known trip count near {pc:#x})")
        code = self.prog.code
        if pc not in code:
            raise WcetError(f"{self.prog.elf.name}: no instruction at {pc:#x}")
        i = code[pc]
        m, ops, nxt = i.mnem, i.ops, pc + i.size
        R, F = s.regs, s.flags
        s = s.copy()
        R, F = s.regs, s.flags
        cyc = CYCLES.get(m, 1)

        def go(pc2=nxt, c=cyc):
            s.cycles += c
            return [(pc2, s)]

        if m in BRANCHES:
            cond = _branch(m, ops, F)
            if cond is None:
                t = s.copy()
                t.cycles += 2
                s.cycles += 1
                return [(i.target, t), (nxt, s)]
            return go(i.target, 2) if cond else go(nxt, 1)
        if m in SKIPS:
            j = code[nxt]
            skip = nxt + j.size
            cond = _skip(m, ops, R)
            if cond is None:
                t = s.copy()
                t.cycles += 1 + j.size // 2
                s.cycles += 1
                return [(skip, t), (nxt, s)]
            return go(skip, 1 + j.size // 2) if cond else go(nxt, 1)
        if m in ("rjmp", "jmp"):
            a0, sz = self.prog.funcs.get(self.prog.by_addr.get(i.target, ""), (None, None))
            return go(i.target)
        if m == "rcall" and i.target == nxt:      # avr-gcc's 3 bytes of stack frame in one word
            for _ in range(3):
                s.mem.pop(s.sp, None)
                s.sp -= 1
            return go()
        if m in ("call", "rcall"):
            return self.call(i.target, s, nxt, cyc)
        if m in ("ret", "reti"):
            s.cycles += cyc
            return [(None, s)]
        if m in ("icall", "eicall", "ijmp", "eijmp", "sleep", "break", "spm"):
            raise WcetError(f"{self.prog.elf.name}: {i}: no static bound")
        ftz = _ftz_idiom(code, pc)
        if ftz is not None and not all(isinstance(R[ftz[1] + k], int) for k in range(4)):
            end, base = ftz
            for k in range(4):
                R[base + k] = ("f", "NS", k)
            R[0] = TOP
            F.clear()
            self.ftz.add(pc)
            return go(end, FTZ_CYCLES)
        if _execute(m, ops, s, i, code.get(nxt)):      # fused with the next instruction
            j = code[nxt]
            return go(nxt + j.size, cyc + CYCLES.get(j.mnem, 1))
        return go()


FTZ_CYCLES = 8                  # the idiom's longest way: a zero exponent, bit 0 clear


def _ftz_idiom(code: dict, pc: int):
    """``symquad_ftz`` on the AVR (codegen/c_printer.py, inline assembly): a float in r(n)..r(n+3)
    read as itself, or as a zero of its sign where its exponent is 0 (a subnormal or a zero):

        mov r0, r(n+3); add r0, r0; brne L; sbrc r(n+2), 7; rjmp L;
        eor r(n), r(n); eor r(n+1), r(n+1); eor r(n+2), r(n+2); L:

    The exact sequence, or None: (L, n).  Afterwards the value is not subnormal (``NS``)."""
    seq = []
    a = pc
    for _ in range(8):
        i = code.get(a)
        if i is None:
            return None
        seq.append(i)
        a += i.size
    mnem = [i.mnem for i in seq]
    if mnem != ["mov", "add", "brne", "sbrc", "rjmp", "eor", "eor", "eor"]:
        return None
    try:
        d = _r(seq[0].ops, 1)
        ok = (_r(seq[0].ops, 0) == 0 and _r(seq[1].ops, 0) == 0 == _r(seq[1].ops, 1)
              and seq[2].target == a and seq[4].target == a
              and _r(seq[3].ops, 0) == d - 1 and seq[3].ops.split(",")[1].strip() == "7"
              and all(_r(seq[5 + k].ops, 0) == _r(seq[5 + k].ops, 1) == d - 3 + k for k in range(3)))
    except (ValueError, IndexError):
        return None
    return (a, d - 3) if ok and d >= 3 else None


def _float_arg(R, lo: int):
    """What the analysis knows of the float in R[lo..lo+3]: its bits (an int), a class
    (``"NS"``) when its four bytes are that class's bytes 0..3 in order, or None."""
    v = R[lo:lo + 4]
    if all(isinstance(b, int) for b in v):
        return v[0] | (v[1] << 8) | (v[2] << 16) | (v[3] << 24)
    if all(_sym(b) and b[0] == "f" for b in v) and len({b[1] for b in v}) == 1 and \
            [b[2] for b in v] == [0, 1, 2, 3]:
        return v[0][1]
    return None


def _add(lst: list, s: State) -> None:
    for o in lst:
        if o.compatible(s):
            if s.cycles > o.cycles:
                o.cycles, o.path = s.cycles, s.path
            return
    lst.append(s)
    if len(lst) > MAX_STATES:
        j = lst[0]
        for o in lst[1:]:
            j.join(o)
        lst[:] = [j]


def _branch(m, ops, F):
    def f(k):
        return F.get(k)
    if m in ("breq", "brne"):
        z = f("Z")
        return None if z is None else (z == 1) == (m == "breq")
    if m in ("brcs", "brlo", "brcc", "brsh"):
        c = f("C")
        return None if c is None else (c == 1) == (m in ("brcs", "brlo"))
    if m in ("brmi", "brpl"):
        n = f("N")
        return None if n is None else (n == 1) == (m == "brmi")
    if m in ("brvs", "brvc"):
        v = f("V")
        return None if v is None else (v == 1) == (m == "brvs")
    if m in ("brlt", "brge"):
        n, v = f("N"), f("V")
        return None if n is None or v is None else ((n ^ v) == 1) == (m == "brlt")
    if m in ("brts", "brtc"):
        t = f("T")
        return None if t is None else (t == 1) == (m == "brts")
    return None


def _skip(m, ops, R):
    if m in ("sbrc", "sbrs"):
        v = R[_r(ops, 0)]
        if not isinstance(v, int):
            return None
        bit = (v >> int(ops.split(",")[1], 0)) & 1
        return bit == 0 if m == "sbrc" else bit == 1
    if m == "cpse":
        a, b = R[_r(ops, 0)], R[_r(ops, 1)]
        if isinstance(a, int) and isinstance(b, int):
            return a == b
        if _sym(a) and a[0] in ("lo", "hi") and a[2] is not None and a == b:
            return True
        return None
    return None           # sbic/sbis: I/O bits


PAIRS = {"X": 26, "Y": 28, "Z": 30}


def _pair(R, lo):
    a, b = R[lo], R[lo + 1]
    if isinstance(a, int) and isinstance(b, int):
        return a | (b << 8)
    if _sym(a) and _sym(b) and a[0] == "lo" and b[0] == "hi" and a[1:] == b[1:]:
        return (a[1], a[2])
    return TOP


def _set_pair(R, lo, v):
    if v is TOP:
        R[lo] = R[lo + 1] = TOP
    elif isinstance(v, int):
        v &= 0xFFFF
        R[lo], R[lo + 1] = v & 0xFF, v >> 8
    else:
        base, off = v
        off = None if off is None else off & 0xFFFF
        R[lo], R[lo + 1] = ("lo", base, off), ("hi", base, off)


def _padd(v, k):
    if v is TOP:
        return TOP
    if isinstance(v, int):
        return (v + k) & 0xFFFF
    return (v[0], None if v[1] is None else (v[1] + k) & 0xFFFF)


def _flags_res(F, res, c=None, v=None, zchain=False):
    """N, Z, S from an 8-bit result; C and V as given (None: unknown)."""
    if res is None:
        F.clear()
        return
    z = 1 if res == 0 else 0
    if zchain:
        z = None if F.get("Z") is None else (z & F["Z"])
    F["N"] = res >> 7
    for k, val in (("Z", z), ("C", c), ("V", v)):
        if val is None:
            F.pop(k, None)
        else:
            F[k] = val


def _execute(m, ops, s: State, ins: Ins, nx: Ins | None) -> bool:
    """Apply one instruction; True when it was executed together with the next one ``nx``
    (a pointer's 16-bit add or compare, done on the pair)."""
    R, F = s.regs, s.flags
    t_keep = F.get("T")

    def keep_t():
        if t_keep is not None:
            F["T"] = t_keep
        else:
            F.pop("T", None)

    if m == "ldi" or m == "ser":
        R[_r(ops, 0)] = _imm(ops) if m == "ldi" else 0xFF
        return
    if m == "mov":
        R[_r(ops, 0)] = R[_r(ops, 1)]
        return
    if m == "movw":
        d, r = _r(ops, 0), _r(ops, 1)
        R[d], R[d + 1] = R[r], R[r + 1]
        return
    if m in ("nop", "cli", "sei", "wdr", "clt", "set"):
        if m in ("clt", "set"):
            F["T"] = 1 if m == "set" else 0
        return
    if m in ("clc", "sec"):
        F["C"] = 1 if m == "sec" else 0
        return
    if m in ("adiw", "sbiw"):
        d = _r(ops, 0)
        k = int(ops.split(",")[1], 0)
        v = _pair(R, d)
        _set_pair(R, d, _padd(v, k if m == "adiw" else -k))
        F.clear()
        keep_t()
        if isinstance(v, int):
            res = _pair(R, d)
            F["Z"] = 1 if res == 0 else 0
            F["C"] = (1 if v + k > 0xFFFF else 0) if m == "adiw" else (1 if k > v else 0)
            F["N"] = res >> 15
        return
    if m in ("subi", "sbci", "cpi", "andi", "ori"):
        d, k = _r(ops, 0), _imm(ops)
        a = R[d]
        if ((m in ("subi", "ori") and k == 0x80) or (m == "andi" and k == 0x7F)) and _sym(a) \
                and a[0] == "f" and a[2] == 3:
            F.clear()                  # a float's sign flipped, set or cleared: the same class
            keep_t()
            return
        # a pointer's 16-bit add of a constant: subi lo; sbci hi (gcc's add of -k)
        if m == "subi" and _sym(a) and a[0] == "lo":
            if nx is not None and nx.mnem == "sbci" and _r(nx.ops, 0) == d + 1 and \
                    R[d + 1] == ("hi", a[1], a[2]):
                kk = k | (_imm(nx.ops) << 8)
                _set_pair(R, d, (a[1], None if a[2] is None else (a[2] - kk) & 0xFFFF))
                F.clear()
                keep_t()
                return True
        if not isinstance(a, int) or (m in ("sbci",) and F.get("C") is None):
            if m == "andi" and k == 0:
                R[d] = 0
                _flags_res(F, 0, F.get("C"), 0)
                keep_t()
                return
            if m != "cpi":
                R[d] = TOP
            F.clear()
            keep_t()
            return
        if m in ("subi", "sbci", "cpi"):
            c = F.get("C", 0) if m == "sbci" else 0
            res = (a - k - c) & 0xFF
            cf = 1 if a < k + c else 0
            vf = ((a ^ k) & (a ^ res) & 0x80) >> 7
            _flags_res(F, res, cf, vf, zchain=(m == "sbci"))
            if m != "cpi":
                R[d] = res
        else:
            res = (a & k) if m == "andi" else (a | k)
            R[d] = res
            _flags_res(F, res, F.get("C"), 0)
        keep_t()
        return
    if m in ("muls", "mulsu", "fmul", "fmuls", "fmulsu"):
        d, r = _r(ops, 0), _r(ops, 1)
        a, b = R[d], R[r]
        if isinstance(a, int) and isinstance(b, int):
            sa = a - 256 if m in ("muls", "mulsu", "fmuls", "fmulsu") and a & 0x80 else a
            sb = b - 256 if m in ("muls", "fmuls") and b & 0x80 else b
            p = (sa * sb) & 0xFFFF
            c = p >> 15
            if m.startswith("fmul"):
                p = (p << 1) & 0xFFFF
            R[0], R[1] = p & 0xFF, p >> 8
            F["Z"] = 1 if p == 0 else 0
            F["C"] = c
        else:
            R[0] = R[1] = TOP
            F.pop("Z", None)
            F.pop("C", None)
        return
    if m in ("add", "adc", "sub", "sbc", "cp", "cpc", "and", "or", "eor", "mul"):
        d, r = _r(ops, 0), _r(ops, 1)
        a, b = R[d], R[r]
        if m == "eor" and d == r:
            R[d] = 0
            _flags_res(F, 0, F.get("C"), 0)
            keep_t()
            return
        if m == "and" and d == r and isinstance(a, int):
            _flags_res(F, a, F.get("C"), 0)
            keep_t()
            return
        # a 16-bit compare of two pointers with one base: cp lo, lo; cpc hi, hi
        if m == "cp" and _sym(a) and _sym(b) and a[0] == b[0] == "lo" and a[1] == b[1]:
            if nx is not None and nx.mnem == "cpc" and _pair(R, d) == (a[1], a[2]) and \
                    _r(nx.ops, 0) == d + 1 and _r(nx.ops, 1) == r + 1 and \
                    _pair(R, r) == (b[1], b[2]):
                F.clear()
                keep_t()
                if a[2] is not None and b[2] is not None:
                    F["Z"] = 1 if a[2] == b[2] else 0
                return True
        if m == "mul":
            if isinstance(a, int) and isinstance(b, int):
                p = a * b
                R[0], R[1] = p & 0xFF, p >> 8
                F["Z"] = 1 if p == 0 else 0
                F["C"] = p >> 15
            else:
                R[0] = R[1] = TOP
                F.pop("Z", None)
                F.pop("C", None)
            return
        # a pointer plus a known 16-bit value: add lo, klo; adc hi, khi
        # (an unknown 16-bit value: a pointer into the same object, its offset unknown; the
        # objects the step's pointers reach lie outside the analysed stack frames)
        if m == "add" and _sym(a) and a[0] == "lo":
            if nx is not None and nx.mnem == "adc" and _r(nx.ops, 0) == d + 1 and \
                    R[d + 1] == ("hi", a[1], a[2]) and not _sym(b) and \
                    not _sym(R[_r(nx.ops, 1)]):
                hi = R[_r(nx.ops, 1)]
                if isinstance(b, int) and isinstance(hi, int) and a[2] is not None:
                    _set_pair(R, d, (a[1], (a[2] + (b | (hi << 8))) & 0xFFFF))
                else:
                    _set_pair(R, d, (a[1], None))
                F.clear()
                keep_t()
                return True
        carry_in = m in ("adc", "sbc", "cpc")
        c = F.get("C") if carry_in else 0
        if not isinstance(a, int) or not isinstance(b, int) or c is None:
            if m not in ("cp", "cpc"):
                R[d] = TOP
            F.clear()
            keep_t()
            return
        if m in ("add", "adc"):
            tot = a + b + c
            res = tot & 0xFF
            vf = ((~(a ^ b)) & (a ^ res) & 0x80) >> 7
            _flags_res(F, res, 1 if tot > 0xFF else 0, vf)
            R[d] = res
        elif m in ("sub", "sbc", "cp", "cpc"):
            res = (a - b - c) & 0xFF
            vf = ((a ^ b) & (a ^ res) & 0x80) >> 7
            _flags_res(F, res, 1 if a < b + c else 0, vf, zchain=(m in ("sbc", "cpc")))
            if m in ("sub", "sbc"):
                R[d] = res
        else:
            res = {"and": a & b, "or": a | b, "eor": a ^ b}[m]
            _flags_res(F, res, F.get("C"), 0)
            R[d] = res
        keep_t()
        return
    if m in ("com", "neg", "inc", "dec", "lsr", "asr", "ror", "swap"):
        d = _r(ops, 0)
        a = R[d]
        c = F.get("C")
        if not isinstance(a, int) or (m == "ror" and c is None):
            R[d] = TOP
            if m not in ("swap",):
                if m in ("inc", "dec"):
                    cc = F.get("C")
                    F.clear()
                    if cc is not None:
                        F["C"] = cc
                else:
                    F.clear()
            keep_t()
            return
        if m == "com":
            res = (~a) & 0xFF
            _flags_res(F, res, 1, 0)
        elif m == "neg":
            res = (-a) & 0xFF
            _flags_res(F, res, 1 if res != 0 else 0, 1 if res == 0x80 else 0)
        elif m == "inc":
            res = (a + 1) & 0xFF
            _flags_res(F, res, F.get("C"), 1 if res == 0x80 else 0)
        elif m == "dec":
            res = (a - 1) & 0xFF
            _flags_res(F, res, F.get("C"), 1 if res == 0x7F else 0)
        elif m == "swap":
            R[d] = ((a >> 4) | (a << 4)) & 0xFF
            return
        else:
            cout = a & 1
            res = {"lsr": a >> 1, "asr": (a >> 1) | (a & 0x80),
                   "ror": (a >> 1) | ((c or 0) << 7)}[m]
            n = res >> 7
            _flags_res(F, res, cout, n ^ cout)
        R[d] = res
        keep_t()
        return
    if m in ("bst", "bld"):
        d, b = _r(ops, 0), int(ops.split(",")[1], 0)
        a = R[d]
        if m == "bst":
            if isinstance(a, int):
                F["T"] = (a >> b) & 1
            else:
                F.pop("T", None)
        else:
            t = F.get("T")
            if b == 7 and _sym(a) and a[0] == "f" and a[2] == 3:
                return                 # a float's sign set (fabs, copysign): the same class
            R[d] = TOP if (t is None or not isinstance(a, int)) else \
                ((a & ~(1 << b)) | (t << b)) & 0xFF
        return
    if m in ("ld", "ldd", "st", "std"):
        parts = [p.strip() for p in ops.split(",")]
        addr_txt = parts[1] if m in ("ld", "ldd") else parts[0]
        reg = _r(ops, 0 if m in ("ld", "ldd") else 1)
        pre, post, q = addr_txt.startswith("-"), addr_txt.endswith("+"), 0
        name = addr_txt.strip("-+")
        if "+" in name:
            name, q = name.split("+")[0], int(name.split("+")[1])
        lo = PAIRS[name]
        ptr = _pair(R, lo)
        if pre:
            ptr = _padd(ptr, -1)
            _set_pair(R, lo, ptr)
        ea = _padd(ptr, q)
        if m in ("ld", "ldd"):
            R[reg] = s.mem.get(ea, TOP) if isinstance(ea, int) else TOP
        else:
            if isinstance(ea, int):
                val = R[reg]
                if val is TOP:
                    s.mem.pop(ea, None)
                else:
                    s.mem[ea] = val
            elif ea is TOP:
                if DEBUG:
                    print("unknown store", ins)
                s.mem.clear()              # an unknown address: anything may change
        if post:
            _set_pair(R, lo, _padd(ptr, 1))
        return
    if m in ("lds", "sts"):
        parts = [p.strip() for p in ops.split(",")]
        if m == "lds":
            ea = int(parts[1], 0)
            R[_r(ops, 0)] = s.mem.get(ea, TOP)
        else:
            ea = int(parts[0], 0)
            val = R[_r(ops, 1)]
            if val is TOP:
                s.mem.pop(ea, None)
            else:
                s.mem[ea] = val
        return
    if m == "push":
        val = R[_r(ops, 0)]
        if val is TOP:
            s.mem.pop(s.sp, None)
        else:
            s.mem[s.sp] = val
        s.sp -= 1
        return
    if m == "pop":
        s.sp += 1
        R[_r(ops, 0)] = s.mem.get(s.sp, TOP)
        return
    if m == "in":
        d, port = _r(ops, 0), int(ops.split(",")[1], 0)
        R[d] = (s.sp & 0xFF) if port == 0x3D else (s.sp >> 8) if port == 0x3E else TOP
        return
    if m == "out":
        port, v = int(ops.split(",")[0], 0), R[_r(ops, 1)]
        if port in (0x3D, 0x3E):
            if not isinstance(v, int):
                raise WcetError(f"{ins}: the stack pointer set to an unknown value")
            s.sp = (s.sp & 0xFF00) | v if port == 0x3D else (s.sp & 0xFF) | (v << 8)
        elif port == 0x3F:
            F.clear()
        return
    if m in ("lpm", "elpm"):
        parts = [p.strip() for p in ops.split(",")] if ops else []
        d = _r(ops, 0) if parts else 0
        R[d] = TOP
        if parts and parts[1].endswith("+"):
            _set_pair(R, 30, _padd(_pair(R, 30), 1))
        return
    if m in ("lsl", "rol", "clr", "tst"):       # objdump prints these as add/adc/eor/and
        raise WcetError(f"{ins}: unexpected alias")
    if m in ("cbi", "sbi"):
        return
    raise WcetError(f"{ins}: instruction not modelled")


