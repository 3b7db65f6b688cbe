"""``symquad bench --target avr``: cycle-exact step timing, flash, SRAM and stack per law in
simavr, against a naive CasADi-codegen baseline of the same step."""
from __future__ import annotations

import statistics
import struct
import tempfile
from pathlib import Path

import casadi as ca

import symquad
from symquad import laws as laws_mod
from symquad import params as params_mod
from symquad.laws import gains as gains_mod

from . import avr, generate

N_VECTORS = 24
SEED = 20261214
REF_FULL = 16   # euler 3, euler_rate 3, euler_acc 3, q 4, omega 3


def input_vectors(law: str, P, G, n: int = N_VECTORS, seed: int = SEED) -> list[list[float]]:
    """Fixed, seeded inputs in the harness layout (:func:`layout`), the generator of
    ``verify-firmware``: random in the flight envelope plus its edge cases."""
    from symquad import verify
    return verify.vectors(law, P, G, n, seed)


def layout(law: str) -> dict:
    mod = laws_mod.MODULES[law]
    n = mod.N_STATE
    o_meas = n
    o_ref = n + 7
    o_u1 = o_ref + len(mod.REF)
    o_wl = o_u1 + 1
    o_dt = o_wl + 4
    o_rfull = o_dt + 1
    return dict(n_state=n, o_meas=o_meas, o_ref=o_ref, o_u1=o_u1, o_wl=o_wl, o_dt=o_dt,
                o_rfull=o_rfull, n_in=o_rfull + REF_FULL, n_out=5 + n)


def decode(out: bytes, n_state: int) -> dict:
    vals = struct.unpack(f"<{len(out) // 4}f", out)
    return {"omega": list(vals[:4]), "status": vals[4], "state": list(vals[5:5 + n_state])}


def build_law_bench(law: str, fw: Path, work: Path, vectors, G) -> Path:
    lay = layout(law)
    src = work / f"bench_{law}.c"
    src.write_text(generate.template_env().get_template("bench_main.c.j2").render(
        version=symquad.__version__, law=law, baseline=False, vectors=vectors,
        n_vectors=len(vectors), **lay))
    elf = work / f"bench_{law}.elf"
    avr.compile_elf([src, generate.src(fw) / "symquad_io.c"], elf, include=[generate.src(fw)])
    return elf


def build_baseline_bench(law: str, P, G, work: Path, vectors) -> tuple[Path, Path]:
    """The same step built from the equations as printed (``build_step(naive=True)``)
    through CasADi's own code generator with only casadi_real=float and casadi_int=int: no
    CSE, no rewriting (compiled without -Werror: CasADi's output is not
    -Wdouble-promotion clean)."""
    fn = laws_mod.build_step(law, P, G, naive=True)
    name = f"{law}_baseline"
    fn = ca.Function(name, fn.sx_in(), fn.call(fn.sx_in()), fn.name_in(), fn.name_out())
    bdir = work / f"baseline_{law}"
    bdir.mkdir(exist_ok=True)
    cg = ca.CodeGenerator("baseline.c", {"casadi_real": "float", "casadi_int": "int",
                                         "with_header": True})
    cg.add(fn)
    cg.generate(str(bdir) + "/")
    lay = layout(law)
    src = bdir / "bench_main.c"
    src.write_text(generate.template_env().get_template("bench_main.c.j2").render(
        version=symquad.__version__, law=law, baseline=True, vectors=vectors,
        n_vectors=len(vectors), fname=name, sz_arg=fn.sz_arg(), sz_res=fn.sz_res(),
        sz_iw=fn.sz_iw(), sz_w=fn.sz_w(), **lay))
    elf = bdir / "bench.elf"
    avr.compile_elf([src, bdir / "baseline.c"], elf, include=[bdir], werror=False)
    obj = bdir / "baseline.o"
    avr.compile_object(bdir / "baseline.c", obj, include=[bdir], werror=False)
    return elf, obj


def _cycles(steps) -> dict:
    c = [s["cycles"] for s in steps]
    return {"min": min(c), "median": int(statistics.median(c)), "max": max(c)}


def run_avr_bench(params_path=None, gains_path=None, laws=laws_mod.LAWS, work_dir=None,
                  n_vectors: int = N_VECTORS, baseline: bool = True) -> dict:
    P = params_mod.load(params_path)
    G = gains_mod.load(gains_path)
    with tempfile.TemporaryDirectory(prefix="symquad-bench-") as tmp:
        work = Path(work_dir or tmp)
        fw = work / "fw"
        files = generate.generate(fw, params_path, gains_path)
        result = {"mcu": avr.MCU, "f_cpu": avr.F_CPU, "rate_hz": G.rate_hz,
                  "budget_cycles": int(avr.F_CPU / G.rate_hz), "vectors": n_vectors, "laws": {}}
        for law in laws:
            vectors = input_vectors(law, P, G, n_vectors)
            elf = build_law_bench(law, fw, work, vectors, G)
            steps, _ = avr.simulate(elf)
            obj = work / f"{law}.o"
            avr.compile_object(generate.src(fw) / f"symquad_{law}.c", obj, include=[generate.src(fw)])
            osz = avr.section_sizes(obj)
            syms = avr.symbols(elf)
            kernel = generate.law_kernel(law, P, G)
            entry = {"cycles": _cycles(steps),
                     "kernel_cycles": _cycles([{"cycles": s["kernel_cycles"]} for s in steps]),
                     "flash_bytes": osz["text"] + osz["data"],
                     "sram_bytes": syms["bench_state"][1] + osz["data"] + osz["bss"],
                     "stack_bytes": max(s["stack"] for s in steps),
                     "ops": kernel.op_counts(), "estimated_cycles": kernel.estimated_cycles(),
                     "statuses": sorted({int(decode(s["out"], 0)["status"]) for s in steps})}
            if baseline:
                belf, bobj = build_baseline_bench(law, P, G, work, vectors)
                bsteps, _ = avr.simulate(belf)
                bsz = avr.section_sizes(bobj)
                entry["baseline"] = {"cycles": _cycles(bsteps),
                                     "flash_bytes": bsz["text"] + bsz["data"],
                                     "stack_bytes": max(s["stack"] for s in bsteps)}
            result["laws"][law] = entry
        # the example firmware, built with its own Makefile flags
        fw_elf = work / "firmware.elf"
        lib = generate.src(fw)
        srcs = [fw / "main_avr.c", lib / "symquad_io.c"] + [lib / f"symquad_{l}.c" for l in laws_mod.LAWS]
        avr.compile_elf(srcs, fw_elf, include=[lib])
        sz = avr.section_sizes(fw_elf)
        result["firmware"] = {"flash_bytes": sz["text"] + sz["data"], "sram_bytes": sz["data"] + sz["bss"],
                              "example_law": generate.EXAMPLE_LAW,
                              "description_hash": __import__("json").loads(files["build.json"])["description_hash"]}
    return result
