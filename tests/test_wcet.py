"""The timing guarantee (issue 27): the bench runs the firmware's own objects, the static
bound ``wcet_cycles`` of each public step covers every measured vector, and the cost table of
the runtime routines is what simavr measures today."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from symquad import laws, params
from symquad.codegen import avr, bench, costtable, generate, harness, search, targets, wcet
from symquad.laws import gains as gains_mod


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    out = tmp_path_factory.mktemp("wcet") / "fw"
    generate.generate(out)
    return out


@pytest.fixture(scope="module")
def benches(fw, tmp_path_factory):
    """Per law: the bench ELF (firmware objects) on the README's vector set."""
    P, G = params.load(), gains_mod.load()
    work = tmp_path_factory.mktemp("wcet-bench")
    objs = bench.firmware_objects(fw, work, laws.LAWS)
    out = {}
    for law in laws.LAWS:
        vecs, _ = harness.bench_vectors(law, P, G, bench.N_VECTORS, bench.N_HOVER,
                                        search.load(law))
        sub = work / law
        sub.mkdir()
        out[law] = (bench.build_law_bench(law, fw, sub, vecs, G, objects=objs), vecs)
    return out


def test_step_is_byte_identical_to_the_make_build(fw, benches, tmp_path):
    """The example law's step in the bench ELF is the machine code of the ELF `make` builds
    (call targets compared by name: the linker places the callees differently)."""
    law = generate.EXAMPLE_LAW
    fw_elf = bench.firmware_elf(fw, tmp_path)
    name = f"symquad_{law}_step"
    code = avr.function_code(benches[law][0], name)
    assert code == avr.function_code(fw_elf, name)
    assert len(code) > 100 and any(ins.startswith("call symquad_check_meas") for _, ins in code)
    # and the bench harness is not the law's translation unit any more: no second state_ok
    src = (benches[law][0].parent / f"bench_{law}.c").read_text()
    assert f'#include "symquad_{law}.c"' not in src and "state_ok" not in src.split("*/", 1)[1]


@pytest.mark.parametrize("law", laws.LAWS)
def test_bound_covers_every_bench_vector(benches, law):
    """Every vector's step (the bench's classes and the searched winners), timed in simavr
    from its first instruction to its return, is within the static bound; the bound is not
    vacuous (within 4x of the measured max)."""
    elf, vecs = benches[law]
    assert len(search.load(law)) == search.KEEP
    name = f"symquad_{law}_step"
    bound = bench.wcet_bound(elf, name).cycles
    steps, _ = avr.simulate(elf, timed=name)
    measured = [s["kernel_cycles"] for s in steps]
    assert len(measured) == len(vecs) and min(measured) > 0
    assert max(measured) <= bound
    assert bound < 4 * max(measured), (bound, max(measured))


def test_bound_of_a_loop_free_check_is_its_longest_path(benches):
    """symquad_check_common: integer tests only, no loop, no call; its bound is reached by
    the invalid thrust and dt (both branches' longer arms), not more."""
    elf, _ = benches["bs_quat"]
    prog = wcet.Program(elf, costtable.load())
    r = prog.bound("symquad_check_common")
    assert r.leaves == {}
    assert 30 < r.cycles < 120


def test_an_unbounded_loop_is_an_error(benches):
    """symquad_all_finite alone: its trip count is its argument, unknown without a caller."""
    elf, _ = benches["bs_quat"]
    prog = wcet.Program(elf, costtable.load())
    with pytest.raises(wcet.WcetError, match="trip count"):
        prog.bound("symquad_all_finite")


def test_cost_table_is_current():
    """The stored worst cases are what the operand-class runs give now (same toolchain)."""
    stored = json.loads(costtable.path().read_text())
    assert stored["toolchain"] == costtable.toolchain()
    for routine in ("__addsf3", "__mulsf3", "__divsf3", "sqrt"):
        m = costtable.entry(routine, constant=False)
        for key in ("cycles", "worst_operands", "min", "subnormal_results", "not_subnormal"):
            assert m[key] == stored["routines"][routine][key], (routine, key)
        assert m["cycles"] > m["min"]
        # the runtime flushes: no result over the classes is subnormal, the bound's NS results
        assert m["subnormal_results"] == 0 and routine in costtable.load_ns_results()
        assert m["not_subnormal"]["cycles"] <= m["cycles"]
    # the figures for a known constant operand, per exponent of the constant
    stored_c = {c["position"]: c for c in stored["routines"]["__mulsf3"]["constant_operand"]}[1]
    lo = stored_c["exponents"][0]
    part = costtable.measure_constant("__mulsf3", 1, exponents=(120, 143))
    for key in ("cycles", "cycles_not_subnormal"):
        assert part[key] == stored_c[key][120 - lo:144 - lo], key
    # the figures depend on the constant's exponent and stay within the routine's worst case; a
    # not-subnormal operand times any constant takes no slow path (tiny results are flushed:
    # the same figure for every constant's exponent), a subnormal one the normalisation's
    assert min(stored_c["cycles"]) < max(stored_c["cycles"]) <= stored["routines"]["__mulsf3"]["cycles"]
    assert max(stored_c["cycles_not_subnormal"]) < min(stored_c["cycles"])
    for routine in ("__mulsf3", "__divsf3"):
        for c in stored["routines"][routine]["constant_operand"]:
            assert max(c["cycles"]) <= stored["routines"][routine]["cycles"], routine
    # and over not-subnormal operands: below the worst case where subnormal operands are slower
    for routine in ("sqrt", "__mulsf3", "__divsf3"):
        assert stored["routines"][routine]["not_subnormal"]["cycles"] < stored["routines"][routine]["cycles"]
    # the soft-float figures exceed the typical ones of the brief: the classes find the slow paths
    assert stored["routines"]["__addsf3"]["cycles"] > 118
    assert stored["routines"]["__divsf3"]["cycles"] > 481


def test_search_is_seeded_and_finds_valid_slower_inputs(fw, tmp_path):
    """One generation of the search on bs_quat: the same winners twice (seeded), every winner
    accepted by the step, the slowest above the README's hover maximum, and below the bound
    (the committed winners of the full search are checked above)."""
    P, G = params.load(), gains_mod.load()
    objs = bench.firmware_objects(fw, tmp_path, ["bs_quat"])
    runs = []
    for k in range(2):
        d = tmp_path / f"run{k}"
        d.mkdir()
        runs.append(search.search("bs_quat", fw, d, objs, P, G, search.targets_mod.get("avr"),
                                  generations=1))
    assert runs[0] == runs[1]
    r = runs[0]
    assert len(r["vectors"]) == search.KEEP and r["cycles"] == sorted(r["cycles"], reverse=True)
    hover, _ = harness.bench_vectors("bs_quat", P, G, 0, bench.N_HOVER)
    d = tmp_path / "check"
    d.mkdir()
    assert all(c is not None for c in search.evaluate("bs_quat", r["vectors"], fw, d, objs,
                                                      search.targets_mod.get("avr")))
    d = tmp_path / "hover"
    d.mkdir()
    assert r["cycles"][0] > max(search.evaluate("bs_quat", hover, fw, d, objs,
                                                search.targets_mod.get("avr")))


_TIMED_HARNESS = r"""
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <stdint.h>
#include <string.h>
%(code)s
static const %(type)s vecs[%(n)d][%(k)d] PROGMEM = {%(rows)s};
volatile %(type)s bench_out[%(nout)d];
int main(void)
{
  uint16_t i;
  %(type)s in[%(k)d], out[%(nout)d];
  for (i = 0; i < %(n)du; ++i) {
    memcpy_P(in, vecs[i], sizeof in);
    GPIOR0 = 1;
    %(fn)s(in, out);
    GPIOR0 = 2;
    memcpy((void *)bench_out, out, sizeof out);
    GPIOR0 = 3;
  }
  cli();
  sleep_enable();
  sleep_cpu();
  return 0;
}
"""


def _timed(tmp_path, name, code, ctype, rows, nout, fn):
    """``fn(in, out)`` of ``code`` run in simavr on every row: the ELF and each call's cycles."""
    src = tmp_path / f"{name}.c"
    src.write_text(_TIMED_HARNESS % {
        "code": code, "type": ctype, "n": len(rows), "k": len(rows[0]), "nout": nout, "fn": fn,
        "rows": ",".join("{" + ",".join(rows_k) + "}" for rows_k in rows)})
    elf = tmp_path / f"{name}.elf"
    # linked with the target's own soft-float routines, as every firmware image is (the cost
    # table's figures are theirs)
    avr.compile_elf([src, *costtable.runtime(targets.get("atmega2560"), tmp_path)], elf)
    steps, _ = avr.simulate(elf, timed=fn)
    assert len(steps) == len(rows)
    return elf, [s["kernel_cycles"] for s in steps]


def test_a_known_constant_operand_tightens_the_bound_and_stays_a_bound(tmp_path):
    """x * 17386.848f (the laws' U1 / 4b) and x / 1.5f: the cost table's figure for the
    constant's exponent replaces the routine's worst case (subnormal operands, any constant);
    every operand class of x (each exponent, subnormals, zero, infinity, NaN) stays within it,
    the old bound was 30+ cycles looser per operation (the routines' own worst cases, fplib.S)."""
    code = ("__attribute__((noinline)) void f(const uint32_t *in, uint32_t *out)\n{\n"
            "  float x, y;\n  memcpy(&x, in, 4);\n  y = x * 17386.848f;\n  y = y + x / 1.5f;\n"
            "  memcpy(out, &y, 4);\n}\n")
    xs = costtable.other_operands(np.random.default_rng(1))
    elf, cyc = _timed(tmp_path, "const", code, "uint32_t", [[f"{x:#x}UL"] for x in xs], 1, "f")
    costs = costtable.load()
    old = wcet.Program(elf, costs).bound("f")
    new = wcet.Program(elf, costs, costtable.load_constant()).bound("f")
    assert new.path == {"__mulsf3": 1, "__divsf3": 1, "__addsf3": 1}
    assert max(cyc) <= new.cycles < old.cycles - 2 * 30
    const = costtable.load_constant()
    e_mul, e_div = 0x46 * 2 + 1, 0x3F * 2 + 1          # 17386.848 = 0x4687D5B2, 1.5 = 0x3FC00000
    assert new.path_cycles["__mulsf3"] == const["__mulsf3"][1][e_mul] < costs["__mulsf3"]
    assert new.path_cycles["__divsf3"] == const["__divsf3"][1][e_div] < costs["__divsf3"]


FIXED_CODE = r"""
typedef int32_t q16;
static inline q16 qmul(q16 a, q16 b) { return (q16)(((int64_t)a * b) >> 16); }
static inline q16 qsat(int32_t x, int32_t lo, int32_t hi) { return x < lo ? lo : x > hi ? hi : x; }
__attribute__((noinline)) void fx_step(const int32_t *in, int32_t *out)
{
  q16 e0 = in[0] - in[3], e1 = in[1] - in[4], e2 = in[2] - in[5];
  q16 a = qmul(e0, 123456) + qmul(e1, -23456) + qmul(e2, 777);
  q16 b = qmul(a, a) >> 3;
  int16_t s = (int16_t)(in[6] >> 8), h0 = (int16_t)in[5], h1 = (int16_t)(in[6] >> 16);
  int8_t b0 = (int8_t)in[7], b1 = (int8_t)(in[7] >> 8);
  int32_t c = (int32_t)s * (int16_t)(in[7] >> 4);
  out[0] = qsat(a + b, -65536L * 100, 65536L * 100);
  out[1] = qsat(c + in[0] * in[1], -1000000L, 1000000L);
  out[2] = (in[2] / 7) + (int32_t)((uint32_t)in[3] % 1000u);
  out[3] = (in[4] << 3) + (int32_t)h0 * h1 + (int16_t)(b0 * b1) + (int32_t)(uint16_t)in[1] * h0;
}
"""


def test_fixed_point_code_is_bounded_within_10_percent(tmp_path):
    """Integer code as a fixed-point backend emits it (Q16.16 products through int64, 16- and
    8-bit signed multiplies, saturation, a 32-bit division and remainder): the analysis follows
    libgcc's routines instruction by instruction (their loops have known trip counts), no cost
    table involved; the bound covers every vector and lies within 10 % of the measured max."""
    rng = np.random.default_rng(27)
    ext = [0, 1, -1, 0x7FFFFFFF, -0x80000000, 65536, -65536, 123456789, -987654321]
    rows = [[int(rng.choice(ext)) for _ in range(8)] for _ in range(200)]
    rows += [[int(rng.integers(-2 ** 31, 2 ** 31)) >> int(rng.integers(0, 32)) for _ in range(8)]
             for _ in range(500)]
    elf, cyc = _timed(tmp_path, "fixed", FIXED_CODE, "int32_t",
                      [[f"{v}L" if v != -0x80000000 else "(-2147483647L - 1)" for v in r] for r in rows],
                      4, "fx_step")
    r = wcet.Program(elf, {}).bound("fx_step")
    assert r.path == {}
    assert max(cyc) <= r.cycles <= 1.10 * max(cyc), (r.cycles, max(cyc))


@pytest.mark.parametrize("law", laws.LAWS)
def test_law_header_states_the_bound(fw, benches, law):
    """The generated law file's header carries the step's wcet_cycles, the figure of the bench
    ELF linked from the firmware's objects (the same machine code, a different harness)."""
    head = (generate.src(fw) / f"symquad_{law}.c").read_text().split("*/", 1)[0]
    m = re.search(rf"symquad_{law}_step: wcet_cycles (\d+) ", head)
    assert m, head
    assert int(m.group(1)) == bench.wcet_bound(benches[law][0], f"symquad_{law}_step").cycles
    assert generate.WCET_MARK not in head


def _ftz_source() -> str:
    """symquad_ftz exactly as the flushing law kernels get it (codegen/c_printer.PRELUDE), renamed
    ftz: the instruction sequence the analysis must recognise is the one the generator emits."""
    from symquad.codegen import c_printer
    m = re.search(r"static inline float symquad_ftz\(float x\)\n\{\n.*?\n\}\n", c_printer.PRELUDE, re.S)
    assert m, "symquad_ftz not found in c_printer.PRELUDE"
    return "\n" + m.group(0).replace("symquad_ftz", "ftz")


FTZ = _ftz_source()


def test_flushed_operands_take_the_not_subnormal_figures(tmp_path):
    """Inputs read through the flush (no subnormal gets past it): their product costs the
    table's figure over not-subnormal operands, a flushed value times a constant >= 1 its
    exponent's not-subnormal figure and stays not subnormal (so does a square root, whatever its
    argument), and a product of those again the not-subnormal figure.  Every operand class of
    the inputs (subnormals included, flushed) stays within the bound; without the classes each
    product is the routine's worst case."""
    code = FTZ + ("__attribute__((noinline)) void f(const uint32_t *in, uint32_t *out)\n{\n"
                  "  float a, b, y, z, r;\n  memcpy(&a, in, 4);\n  memcpy(&b, in + 1, 4);\n"
                  "  a = ftz(a);\n  b = ftz(b);\n  y = a * b;\n  z = a * 17386.848f;\n"
                  "  r = sqrtf(y);\n  y = y + z * b + r * a;\n  memcpy(out, &y, 4);\n}\n")
    code = "#include <math.h>\n" + code
    rng = np.random.default_rng(5)
    xs = costtable.other_operands(rng)
    rows = [[f"{x:#x}UL", f"{int(rng.choice(xs)):#x}UL"] for x in xs]
    rows += [[f"{int(rng.choice(xs)):#x}UL", f"{x:#x}UL"] for x in xs[:1200]]
    elf, cyc = _timed(tmp_path, "ftz", code, "uint32_t", rows, 1, "f")
    costs, const, ns = costtable.load(), costtable.load_constant(), costtable.load_not_subnormal()
    old = wcet.Program(elf, costs, const).bound("f")
    new = wcet.Program(elf, costs, const, ns).bound("f")
    assert new.path == {"__mulsf3": 4, "__addsf3": 2, "sqrt": 1}
    # y = a b, z b, r a: the not-subnormal figure; a 17386.848: its exponent's
    e = 0x46 * 2 + 1
    assert new.path_cycles["__mulsf3"] == 3 * ns["__mulsf3"] + const["__mulsf3"][(1, "ns")][e]
    assert max(cyc) <= new.cycles <= old.cycles - 3 * (costs["__mulsf3"] - ns["__mulsf3"])


def test_the_flush_idiom_is_recognised_exactly():
    """The eight instructions of symquad_ftz on r22..r25 are the idiom; a different bit
    tested, a register out of order or a branch elsewhere is not (it is analysed as code)."""
    def prog(lines):
        code, a = {}, 0x100
        for mnem, ops in lines:
            tgt = None
            if mnem in ("brne", "rjmp"):
                tgt = 0x100 + 16
            code[a] = wcet.Ins(a, 2, mnem, ops, tgt)
            a += 2
        return code
    good = [("mov", "r0, r25"), ("add", "r0, r0"), ("brne", ".+10"), ("sbrc", "r24, 7"),
            ("rjmp", ".+6"), ("eor", "r22, r22"), ("eor", "r23, r23"), ("eor", "r24, r24")]
    assert wcet._ftz_idiom(prog(good), 0x100) == (0x110, 22)
    for k, bad in ((3, ("sbrc", "r24, 6")), (5, ("eor", "r23, r23")), (0, ("mov", "r1, r25")),
                   (7, ("eor", "r20, r20"))):
        assert wcet._ftz_idiom(prog(good[:k] + [bad] + good[k + 1:]), 0x100) is None


def test_generation_without_a_bound_says_why(monkeypatch, tmp_path):
    """Code the analysis cannot bound (a loop without a known trip count) does not fail the
    generation: the header says there is no figure and why; nothing cached for it."""
    def unbounded(*a, **k):
        raise wcet.WcetError("bench_bs_quat.elf: 0x3902: a loop without a known trip count")
    monkeypatch.setattr(generate, "_compute_bounds", unbounded)
    monkeypatch.setattr(generate, "_WCET", {})
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    files = generate.render(params.load(), gains_mod.load())
    head = files[f"{generate.SRC_DIR}/symquad_bs_quat.c"].split("*/", 1)[0]
    assert "symquad_bs_quat_step: wcet_cycles not computed (no static bound: 0x3902: a loop " \
           "without a known trip count)" in head
    assert not (tmp_path / "symquad" / "wcet").exists() or not any((tmp_path / "symquad" / "wcet").iterdir())


@pytest.mark.parametrize("law", laws.LAWS)
def test_every_flushed_read_of_a_law_is_recognised(fw, benches, law):
    """Each symquad_ftz of the law's kernel (none where the kernels do not flush their inputs)
    is an idiom site in the step's code, and the analysis recognised every site there."""
    elf = benches[law][0]
    prog = wcet.Program(elf, costtable.load())
    sites = {pc for pc in prog.code if wcet._ftz_idiom(prog.code, pc) is not None}
    src = (generate.src(fw) / f"symquad_{law}.c").read_text()
    calls = src.count("symquad_ftz(") - src.count("static inline float symquad_ftz(")
    r = bench.wcet_bound(elf, f"symquad_{law}_step")
    assert len(sites) >= calls
    assert r.flushes == sites


def test_flushed_results_and_selects_take_the_not_subnormal_figures(tmp_path):
    """The runtime flushes tiny results (no result over the cost table's classes is subnormal:
    ``load_ns_results``), so a product of two unflushed reads, whose operands may be subnormal,
    costs the routine's worst case but its result is not subnormal: the product of that result
    by itself costs the not-subnormal figure, and so does its product with a select between it
    and a constant (paths meeting with an NS float and a normal constant keep NS).  Without the
    flush record every product is charged the worst case; every operand class stays within the
    bound, and the worst path counts the one product it could not prove."""
    code = ("static inline int32_t bits(float x) { int32_t b; memcpy(&b, &x, 4); return b; }\n"
            "__attribute__((noinline)) void f(const uint32_t *in, uint32_t *out)\n{\n"
            "  float a, b, y, z;\n  memcpy(&a, in, 4);\n  memcpy(&b, in + 1, 4);\n"
            "  y = a * b;\n  z = y * y;\n  z = bits(z) > bits(1.0f) ? z : 1.0f;\n  y = z * y;\n"
            "  memcpy(out, &y, 4);\n}\n")
    rng = np.random.default_rng(11)
    xs = costtable.other_operands(rng)
    rows = [[f"{x:#x}UL", f"{int(rng.choice(xs)):#x}UL"] for x in xs]
    elf, cyc = _timed(tmp_path, "ftzres", code, "uint32_t", rows, 1, "f")
    costs, const, ns = costtable.load(), costtable.load_constant(), costtable.load_not_subnormal()
    flush = costtable.load_ns_results()
    assert {"__addsf3", "__subsf3", "__mulsf3", "__divsf3", "sqrt"} <= flush
    old = wcet.Program(elf, costs, const, ns).bound("f")
    new = wcet.Program(elf, costs, const, ns, flush).bound("f")
    assert old.path == new.path == {"__mulsf3": 3}
    assert old.path_cycles["__mulsf3"] == 3 * costs["__mulsf3"]
    # the last product: z the NS value (the not-subnormal figure) or the constant 1 (its
    # exponent's not-subnormal figure), whichever path is longer
    one = const["__mulsf3"][(0, "ns")][127]
    assert new.path_cycles["__mulsf3"] in (costs["__mulsf3"] + 2 * ns["__mulsf3"],
                                           costs["__mulsf3"] + ns["__mulsf3"] + one)
    assert new.unproven == {"__mulsf3": 1} and old.unproven == {"__mulsf3": 3}
    assert max(cyc) <= new.cycles <= old.cycles - 2 * (costs["__mulsf3"] - ns["__mulsf3"]) + 5


@pytest.mark.parametrize("law", ["bs_quat", "afbs_quat"])
def test_every_call_of_the_quaternion_steps_has_operands_known_not_subnormal(benches, law):
    """The premise of the bound's not-subnormal figures holds for every soft-float call on the
    worst path of the quaternion laws' steps (flushed reads, constants, flushed results,
    selects): none is charged a figure over subnormal operands."""
    r = bench.wcet_bound(benches[law][0], f"symquad_{law}_step")
    assert r.unproven == {} and sum(r.path.values()) > 80
# --- the fixed-point backend: its searched class and its bound within 10 % -----------------

G_FIXED = gains_mod.load().with_backend("fixed")
FIXED_LAWS = [law for law in laws.LAWS if search.law_backend(law, params.load(), G_FIXED) == "fixed"]


@pytest.fixture(scope="module")
def fixed_benches(tmp_path_factory):
    """Per law the fixed-point backend emits: the bench ELF of the fixed-point firmware's
    objects on the bench's vectors with the fixed search's committed winners, and the classes."""
    P = params.load()
    work = tmp_path_factory.mktemp("wcet-fixed")
    fw = work / "fw"
    generate.generate(fw, gains=G_FIXED, laws=FIXED_LAWS, example_law=FIXED_LAWS[0], budget=False)
    objs = bench.firmware_objects(fw, work, FIXED_LAWS)
    out = {}
    for law in FIXED_LAWS:
        vecs, classes = harness.bench_vectors(law, P, G_FIXED, bench.N_VECTORS, bench.N_HOVER,
                                              search.load(law, backend="fixed"))
        sub = work / law
        sub.mkdir()
        out[law] = (bench.build_law_bench(law, fw, sub, vecs, G_FIXED, objects=objs), vecs, classes)
    return out


def test_the_fixed_backend_covers_a_law():
    assert "bs_quat" in FIXED_LAWS


FLOAT_BLOCK_GAP = {"afbs_quat": "its rule bases' float32 block (memberships, weights, the centres' update) "
                   "is bounded at the cost table's worst per soft-float call: step bound 35,516 against "
                   "29,408 measured with the searched class (1.21), kernel 32,109 against 26,307"}
"""Fixed-point laws whose bound is not yet within 10 % of the measured maximum, and why."""


@pytest.mark.parametrize("law", [pytest.param(law, marks=pytest.mark.xfail(strict=True, reason=FLOAT_BLOCK_GAP[law]))
                                 if law in FLOAT_BLOCK_GAP else law for law in FIXED_LAWS])
def test_fixed_bound_covers_every_vector_within_10_percent(fixed_benches, law):
    """Every fixed-point law has committed winners of its own search (searched.json's
    ``fixed``), each a valid input (status OK or SATURATED) within the step's static bound; the
    bound is within 10 % of the measured maximum (issue 27), which the searched class sets:
    the bench's other classes reach neither the conversions' slowest shifts nor the products'
    sign corrections together."""
    elf, vecs, classes = fixed_benches[law]
    found = search.load(law, backend="fixed")
    assert len(found) == search.KEEP and found != search.load(law)
    name = f"symquad_{law}_step"
    bound = bench.wcet_bound(elf, name).cycles
    steps, _ = avr.simulate(elf, timed=name)
    cyc = [s["kernel_cycles"] for s in steps]
    assert len(cyc) == len(vecs)
    assert max(cyc) <= bound <= 1.10 * max(cyc), (bound, max(cyc))
    searched = [c for c, k in zip(cyc, classes) if k == "searched"]
    others = [c for c, k in zip(cyc, classes) if k != "searched"]
    assert len(searched) == search.KEEP and max(searched) == max(cyc) > max(others)
    assert all(int(harness.decode(s["out"], 0)["status"]) in (0, 1)
               for s, k in zip(steps, classes) if k == "searched")
    # the kernel (integer code only) against its own bound, on the same vectors
    ks = bench.kernel_symbol(elf, law)
    kb = bench.wcet_bound(elf, ks).cycles
    kc = [s["kernel_cycles"] for s in avr.simulate(elf, timed=ks)[0]]
    assert max(kc) <= kb <= 1.10 * max(kc), (kb, max(kc))


@pytest.mark.parametrize("n", [20, 30])
def test_the_slowest_conversion_class_is_the_static_bound(tmp_path, n):
    """The float -> Q conversion (symquad_fx_in) over every exponent and both signs: its slowest
    class, the one the fixed search draws its inputs from, takes exactly the static bound of the
    conversion (the analysis's worst path is a real one): a negative input 2^-8 below the
    format's LSB (exponent 119 - n, all five right shifts), slower than a typical input."""
    elf, ops = search.conversion_elf(n, tmp_path)
    bound = wcet.Program(elf, costtable.load()).bound("symquad_fx_in_probe").cycles
    cl = search.conversion_classes(n)
    assert len(cl) == 512
    assert cl[0] == (bound, 119 - n, 1)
    typical = {(e, sg): c for c, e, sg in cl}[(126, 0)]         # 0.5 <= x < 1
    assert typical < bound - 25


def test_converted_inputs_are_the_kernels(fixed_benches):
    """bs_quat's fixed kernel converts its 19 float inputs (q, omega, qd, omega_d, U1 and the
    four last rotor speeds); each maps to its harness position and format, the quaternions at
    Q1.30, the rates at Q6.25; the slow classes lie in each input's interval (no negative rotor
    speed or thrust)."""
    P = params.load()
    lay = harness.layout("bs_quat")
    inp = search.converted_inputs("bs_quat", P, G_FIXED)
    pos = {p: n for p, n, _ in inp}
    assert len(pos) == len(inp) == 19
    assert all(pos[lay.o_meas + j] == 30 for j in range(4))
    assert all(pos[lay.o_meas + 4 + j] == 25 for j in range(3))
    assert lay.o_dt not in pos and set(range(lay.o_wl, lay.o_dt)) <= set(pos)
    for (p, n, (lo, hi)), cl in zip(inp, search.slow_classes(inp)):
        assert len(cl) == search.SLOW_CLASSES
        assert all(sg == 0 for _, sg in cl) if lo >= 0 else cl[0] == (119 - n, 1)
    assert search.converted_inputs("bs_quat", P, gains_mod.load()) == []


def test_fixed_search_is_seeded_and_finds_slower_valid_inputs(tmp_path):
    """Two generations of the fixed search on bs_quat: the same winners twice, all accepted by
    the step, the slowest above every class of the bench but the searched one."""
    P = params.load()
    fw = tmp_path / "fw"
    generate.generate(fw, gains=G_FIXED, laws=["bs_quat"], example_law="bs_quat", budget=False)
    objs = bench.firmware_objects(fw, tmp_path, ["bs_quat"])
    tgt = targets.get("avr")
    runs = []
    for k in range(2):
        d = tmp_path / f"run{k}"
        d.mkdir()
        runs.append(search.search("bs_quat", fw, d, objs, P, G_FIXED, tgt, generations=2))
    assert runs[0] == runs[1]
    r = runs[0]
    vecs, _ = harness.bench_vectors("bs_quat", P, G_FIXED, bench.N_VECTORS, bench.N_HOVER)
    d = tmp_path / "check"
    d.mkdir()
    assert all(c is not None for c in search.evaluate("bs_quat", r["vectors"], fw, d, objs, tgt))
    d = tmp_path / "bench"
    d.mkdir()
    assert r["cycles"][0] > max(search.evaluate("bs_quat", vecs, fw, d, objs, tgt))
