"""``symquad bench --target MCU``: cycle-exact step timing, flash, SRAM and stack per law in
simavr, against a naive CasADi-codegen baseline of the same step, for any target of the avr
family (``codegen/targets/<name>/``)."""
from __future__ import annotations

import copy
import hashlib
import json
import statistics
import tempfile
from pathlib import Path

import casadi as ca

import symquad
from symquad import laws as laws_mod
from symquad import params as params_mod
from symquad.laws import gains as gains_mod

from . import avr, costtable, fixedpoint, generate, harness, wcet
from symquad.laws import registry
from . import search as search_mod
from . import targets as targets_mod

N_VECTORS = 40       # envelope + edge vectors (the generator of verify-firmware)
N_HOVER = 60         # hover vectors: the worst case of the sparse rule bases and allocation


def input_vectors(law: str, P, G, n: int = N_VECTORS, seed: int = harness.SEED_BENCH):
    """Fixed, seeded inputs in the harness layout (:mod:`symquad.codegen.harness`)."""
    return harness.vectors(law, P, G, n, seed)


def _render_harness(law: str, vectors, **extra) -> str:
    lay = harness.layout(law)
    return generate.template_env().get_template("bench_main.c.j2").render(
        version=symquad.__version__, law=law, vectors=vectors, n_vectors=len(vectors),
        n_state=lay.n_state, x_len=laws_mod.registry.get(law).x_len, o_meas=lay.o_meas, o_ref=lay.o_ref, o_thrust=lay.o_thrust,
        o_wl=lay.o_wl, o_dt=lay.o_dt, n_in=lay.n_in, n_out=lay.n_out, ref_fields=lay.ref_fields,
        n_ref=sum(n for _, _, n in lay.ref_fields), guard=generate.kernel_guard(law), **extra)


def firmware_objects(fw: Path, work: Path, laws, target=None) -> dict[str, Path]:
    """The library's objects as the generated Makefile builds them (``make`` in ``fw``, its
    rule and CFLAGS): ``symquad_io`` and one per law, by name."""
    names = ["symquad_io", *(f"symquad_{law}" for law in laws)]
    objs = avr.make_objects(fw, work / "objects", [f"{generate.SRC_DIR}/{n}.c" for n in names])
    return dict(zip(names, objs))


def build_law_bench(law: str, fw: Path, work: Path, vectors, G=None, target=None,
                    objects: dict[str, Path] | None = None) -> Path:
    """The harness (public API calls only) compiled with the target's flags and linked with
    the firmware's own objects of the law and ``symquad_io`` (built by ``fw``'s Makefile
    unless given)."""
    objects = objects or firmware_objects(fw, work, [law], target)
    src = work / f"bench_{law}.c"
    src.write_text(_render_harness(law, vectors, baseline=False))
    obj = work / f"bench_{law}.o"
    avr.compile_object(src, obj, include=[generate.src(fw)], target=target)
    elf = work / f"bench_{law}.elf"
    avr.link_elf([obj, objects["symquad_io"], objects[f"symquad_{law}"]], elf, target=target)
    return elf


def firmware_elf(fw: Path, work: Path) -> Path:
    """The example firmware as ``make`` in the generated tree builds it."""
    build = (work / "make-build").resolve()
    avr.run(["make", "-s", "-C", str(fw), f"BUILD={build}", f"{build}/symquad.elf"])
    return build / "symquad.elf"


def wcet_bound(elf: Path, function: str, target=None) -> wcet.Result:
    """The static worst-case cycles of ``function`` in the linked ``elf``
    (:mod:`symquad.codegen.wcet`, leaves from the target's cost table)."""
    return wcet.Program(elf, costtable.load(target), costtable.load_constant(target),
                        costtable.load_not_subnormal(target)).bound(function)


def kernel_symbol(elf: Path, law: str) -> str | None:
    """The law's kernel as avr-gcc emitted it in the law's object (a local symbol, maybe with a
    clone suffix such as ``.isra.0``), or None where it was inlined into the step."""
    base = f"symquad_{law}_kernel"
    names = [n for n in avr.symbols(elf) if n == base or n.startswith(base + ".")]
    return names[0] if len(names) == 1 else None


def build_baseline_bench(law: str, P, G, work: Path, vectors, target=None) -> tuple[Path, Path]:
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
    src = bdir / "bench_main.c"
    src.write_text(_render_harness(law, vectors, baseline=True, fname=name, sz_arg=fn.sz_arg(),
                                   sz_res=fn.sz_res(), sz_iw=fn.sz_iw(), sz_w=fn.sz_w()))
    elf = bdir / "bench.elf"
    avr.compile_elf([src, bdir / "baseline.c"], elf, include=[bdir], werror=False, target=target)
    obj = bdir / "baseline.o"
    avr.compile_object(bdir / "baseline.c", obj, include=[bdir], werror=False, target=target)
    return elf, obj


PROGMEM_MAX = 30000      # bytes: a PROGMEM array stays below 32 KB (16-bit size_t on the AVR)


def vectors_per_elf(law: str, tgt) -> int:
    """How many harness vectors one bench ELF holds: its PROGMEM table within 30 KB and within
    half of the target's flash (the law, the C library and the harness need the rest)."""
    size = 4 * harness.layout(law).n_in
    return max(1, min(PROGMEM_MAX, tgt.flash_bytes // 2) // size)


def _cycles(values) -> dict:
    c = list(values)
    return {"min": min(c), "median": int(statistics.median(c)), "max": max(c)}


def _by_class(steps, classes, key="cycles") -> dict:
    out = {}
    for name in dict.fromkeys(classes):
        sel = [s[key] for s, c in zip(steps, classes) if c == name]
        out[name] = {"n": len(sel), "cycles": _cycles(sel)}
    return out


def run_avr_bench(params_path=None, gains_path=None, laws=None, work_dir=None,
                  n_vectors: int = N_VECTORS, baseline: bool = True, n_hover: int = N_HOVER,
                  target: str = targets_mod.DEFAULT, searched: bool = True,
                  backend: str | None = None) -> dict:
    """Per law: the whole step's cycles over all vectors and per class (hover, the envelope
    and its edge classes), the kernel's, flash/SRAM/stack, and against the CasADi baseline on
    the same vectors the ratio of the kernels' cycles (max and median)."""
    tgt = targets_mod.get(target)
    if tgt.family != "avr":
        raise ValueError(f"target {tgt.name}: no simulator bench (avr family only)")
    P = params_mod.load(params_path)
    G = gains_mod.load(gains_path)
    if backend is not None:          # --backend: the gains file's [control] backend overridden
        G = G.with_backend(backend)
    laws = tuple(laws) if laws is not None else tuple(laws_mod.LAWS)
    example = generate.EXAMPLE_LAW if generate.EXAMPLE_LAW in laws else laws[0]
    # simavr is cycle-exact: the same rendered tree and vectors give the same figures, so one
    # process (the test suite, `python -m dev.report`) runs each bench once
    found = search_mod.path(tgt).read_text() if searched and search_mod.path(tgt).is_file() else ""
    key = _key(generate.render(P, G, laws, example, tgt.name, budget=False), laws, n_vectors, baseline,
               n_hover, tgt.name, found)
    if work_dir is None and key in _RESULTS:
        return copy.deepcopy(_RESULTS[key])
    result = _run(P, G, params_path, gains_path, laws, example, work_dir, n_vectors, baseline,
                  n_hover, tgt, searched)
    if work_dir is None:
        _RESULTS[key] = copy.deepcopy(result)
    return result


_RESULTS: dict[str, dict] = {}


def _key(files: dict[str, str], *args) -> str:
    h = hashlib.sha256(json.dumps([sorted(files.items()), args]).encode())
    return h.hexdigest()


def _run(P, G, params_path, gains_path, laws, example, work_dir, n_vectors, baseline, n_hover,
         tgt, searched) -> dict:
    with tempfile.TemporaryDirectory(prefix="symquad-bench-") as tmp:
        work = Path(work_dir or tmp)
        fw = work / "fw"
        files = generate.generate(fw, params_path, gains=G, laws=laws, example_law=example,
                                  target=tgt.name, budget=False)   # measures the laws, whatever their loop
        result = {"mcu": tgt.mcu, "target": tgt.name, "f_cpu": tgt.f_cpu, "rate_hz": G.rate_hz,
                  "budget_cycles": int(tgt.f_cpu / G.rate_hz),
                  "sram_bytes_total": tgt.sram_bytes, "flash_bytes_total": tgt.flash_bytes,
                  "laws": {}}
        objs = firmware_objects(fw, work, laws, tgt)
        for law in laws:
            kernel = generate.law_kernel(law, P, G)
            backend = search_mod.law_backend(law, P, G, kernel)
            # the searched class: the winners of the search in this backend's program
            vectors, classes = harness.bench_vectors(law, P, G, n_vectors, n_hover,
                                                     search_mod.load(law, tgt, backend) if searched else ())
            result["vectors"] = len(vectors)
            per_elf = vectors_per_elf(law, tgt)
            steps = []
            for c in range(0, len(vectors), per_elf):      # as many ELFs as the flash needs
                sub = work / f"{law}-{c}"
                sub.mkdir()
                elf = build_law_bench(law, fw, sub, vectors[c:c + per_elf], G, target=tgt,
                                      objects=objs)
                steps += avr.simulate(elf, target=tgt, timed=kernel_symbol(elf, law))[0]
            osz = avr.section_sizes(objs[f"symquad_{law}"])
            # the static bound where the target has a cost table of its runtime routines (the
            # fixed-point kernels included: their branches' paths meet at their joins)
            bound = (wcet_bound(elf, f"symquad_{law}_step", tgt)
                     if costtable.path(tgt).is_file() else None)
            syms = avr.symbols(elf)
            state_bytes = syms["bench_state"][1]
            stack = max(s["stack"] for s in steps)
            entry = {"cycles": _cycles(s["cycles"] for s in steps),
                     "classes": _by_class(steps, classes),
                     "kernel_cycles": _cycles(s["kernel_cycles"] for s in steps),
                     "kernel_classes": _by_class(steps, classes, "kernel_cycles"),
                     "flash_bytes": osz["text"] + osz["data"],
                     "sram_bytes": state_bytes + osz["data"] + osz["bss"],
                     "stack_bytes": stack,
                     "fits_sram": state_bytes + stack <= tgt.sram_bytes,
                     "ops": kernel.op_counts(), "estimated_cycles": kernel.estimated_cycles(tgt.costs),
                     "statuses": sorted({int(harness.decode(s["out"], 0)["status"]) for s in steps}),
                     "wcet_cycles": bound.cycles if bound else None,
                     "wcet_vs_measured": (round(bound.cycles / max(s["cycles"] for s in steps), 3)
                                          if bound else None),
                     "wcet_leaves": bound.leaves if bound else None,
                     # the worst path's runtime-routine calls and their cycles (the rest: the
                     # step's own instructions)
                     "wcet_path": bound.path if bound else None,
                     "wcet_path_cycles": bound.path_cycles if bound else None}
            if baseline:
                bsteps = []
                for c in range(0, len(vectors), per_elf):
                    sub = work / f"{law}-{c}"
                    belf, bobj = build_baseline_bench(law, P, G, sub, vectors[c:c + per_elf], target=tgt)
                    bsteps += avr.simulate(belf, target=tgt)[0]
                bsz = avr.section_sizes(bobj)
                bc = _cycles(s["cycles"] for s in bsteps)
                entry["baseline"] = {"cycles": bc, "classes": _by_class(bsteps, classes),
                                     "flash_bytes": bsz["text"] + bsz["data"],
                                     "stack_bytes": max(s["stack"] for s in bsteps)}
                kc = entry["kernel_cycles"]
                entry["kernel_vs_baseline"] = {"max": round(kc["max"] / bc["max"], 3),
                                               "median": round(kc["median"] / bc["median"], 3)}
            entry["backend"] = backend
            if entry["backend"] == "fixed":
                fk = fixedpoint.law_bound(law, kernel, P, G, generate.LIMITS, registry.get(law).ref_kind)
                entry["error_bound"] = fk.summary()
                # the kernel's own static bound (integer code: no cost-table leaf on its paths)
                ks = kernel_symbol(elf, law)
                kb = wcet_bound(elf, ks, tgt) if ks and bound else None
                entry["kernel_wcet_cycles"] = kb.cycles if kb else None
                entry["kernel_wcet_vs_measured"] = (round(kb.cycles / entry["kernel_cycles"]["max"], 3)
                                                    if kb else None)
            if "board_io_max" in tgt.timing:     # the example firmware's whole loop with this law (issue 22)
                lc = generate.loop_cycles(tgt, P, G, law)
                whole = entry["cycles"]["max"] + lc["estimator"] + lc["io"]
                entry["loop"] = {"law_cycles": entry["cycles"]["max"], "estimator": lc["estimator_name"],
                                 "estimator_cycles": lc["estimator"], "board_io_cycles": lc["io"],
                                 "cycles": whole, "max_rate_hz": int(tgt.f_cpu // whole),
                                 "fits_rate": whole <= tgt.f_cpu / G.rate_hz}
            result["laws"][law] = entry
        # what the law objects share: symquad_io.c (input checks, safe command, ESC/RC
        # mappings, the math library of the Euler laws)
        lib = generate.src(fw)
        isz = avr.section_sizes(objs["symquad_io"])
        result["shared_flash_bytes"] = isz["text"] + isz["data"]
        # the example firmware, built with its own Makefile's sources and the target's flags
        fw_elf = firmware_elf(fw, work)
        sz = avr.section_sizes(fw_elf)
        desc = json.loads(files["build.json"])
        result["firmware"] = {"flash_bytes": sz["text"] + sz["data"], "sram_bytes": sz["data"] + sz["bss"],
                              "example_law": desc["example_law"],
                              "description_hash": desc["description_hash"]}
    return result
