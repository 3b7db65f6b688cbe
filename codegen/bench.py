"""``symquad bench --target avr``: cycle-exact step timing, flash, SRAM and stack per law in
simavr, against a naive CasADi-codegen baseline of the same step."""
from __future__ import annotations

import statistics
import struct
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

import symquad
from symquad import laws as laws_mod
from symquad import params as params_mod
from symquad.laws import gains as gains_mod

from . import avr, generate

N_VECTORS = 40       # envelope + edge vectors (the generator of verify-firmware)
N_HOVER = 60         # hover vectors: the worst case of the sparse rule bases and allocation
SEED = 20261214
REF_FULL = 16   # euler 3, euler_rate 3, euler_acc 3, q 4, omega 3
HOVER_RATE = 1.3     # rad/s: |body rate| bound of the hover class (inside Z's support ±1.5)


def input_vectors(law: str, P, G, n: int = N_VECTORS, seed: int = SEED) -> list[list[float]]:
    """Fixed, seeded inputs in the harness layout (:func:`layout`), the generator of
    ``verify-firmware``: random in the flight envelope plus its edge cases."""
    from symquad import verify
    return verify.vectors(law, P, G, n, seed)


def _hover_ok(law: str, step, v, lay, P, G) -> bool:
    """No rotor clipped (all four √ evaluated) and every fuzzy input strictly inside the
    overlap of two sets (4 rules per basis fire)."""
    from symquad.laws import common, fuzzy
    ns = lay["n_state"]
    r = step(v[:ns], v[lay["o_meas"]:lay["o_ref"]], v[lay["o_ref"]:lay["o_u1"]], v[lay["o_u1"]],
             v[lay["o_wl"]:lay["o_dt"]], v[lay["o_dt"]])
    if float(r[3]) != 0.0:
        return False
    q, w = np.array(v[lay["o_meas"]:lay["o_meas"] + 4]), np.array(v[lay["o_meas"] + 4:lay["o_ref"]])
    if laws_mod.MODULES[law].REF == common.EULER_REF:
        from symquad.ops import NUMPY
        _, w = common.euler_and_rates_from_quaternion(q, w, NUMPY)
    z = G.fuzzy["Z"]
    inner = fuzzy.partition_of_unity(G.fuzzy)
    return all(z[0] < x < z[3] and x not in (z[1], z[2]) for x in np.asarray(w, float)) if inner else True


def hover_vectors(law: str, P, G, n: int = N_HOVER, seed: int = SEED + 1) -> list[list[float]]:
    """Level flight: tilt within ±0.1 rad, any heading, body rates within ±HOVER_RATE, a
    reference near the attitude, thrust m g ± 10 %, rotors near hover speed, adapted states
    near their initial values; kept only when no rotor is clipped and 4 rules per fuzzy
    basis fire (:func:`_hover_ok`, checked on the CasADi step).  The worst case of the
    kernels: every √ evaluated, every active rule."""
    from symquad import attitude as att
    rng = np.random.default_rng(seed)
    lay = layout(law)
    step = laws_mod.build_step(law, P, G)
    x0 = np.array(laws_mod.initial_state(law, P, G), float)
    out = []
    while len(out) < n:
        eta = np.r_[rng.uniform(-0.1, 0.1, 2), rng.uniform(-np.pi, np.pi)]
        w = rng.uniform(-HOVER_RATE, HOVER_RATE, 3)
        eta_d = eta + rng.uniform(-0.05, 0.05, 3)
        eta_dd = rng.uniform(-0.5, 0.5, 3)
        q = att.euler_to_quaternion(*eta)
        ref = laws_mod.reference(law, eta_d, eta_dd * 0.5)
        full = [*eta_d, *(eta_dd * 0.5), 0.0, 0.0, 0.0] + list(laws_mod.reference("bs_quat", eta_d, eta_dd * 0.5))
        if laws_mod.MODULES[law].REF == laws_mod.common.EULER_REF:
            full[0:9] = ref
        else:
            full[9:16] = ref
        state = x0.copy()
        if state.size:
            state[:-3] = rng.uniform(-0.05, 0.05, state.size - 3)
            state[-3:] *= rng.uniform(0.8, 1.25, 3)
        u1 = P.mass * P.g * rng.uniform(0.9, 1.1)
        wl = P.omega_hover * rng.uniform(0.9, 1.1, 4)
        v = np.array([*state, *q, *w, *ref, u1, *wl, 1.0 / G.rate_hz, *full], np.float32)
        v = v.astype(np.float64).tolist()
        if _hover_ok(law, step, v, lay, P, G):
            out.append(v)
    return out


def bench_classes(law: str, P, G, n: int = N_VECTORS, n_hover: int = N_HOVER):
    """(vectors, class of each): hover, envelope (random in the flight envelope) and edge
    (zero rates at the reference, saturation, near ±90° pitch, small errors: the verify
    generator's kinds 6–9)."""
    hov = hover_vectors(law, P, G, n_hover)
    rest = input_vectors(law, P, G, n)
    cls = ["hover"] * len(hov) + ["envelope" if k % 10 < 6 else "edge" for k in range(len(rest))]
    return hov + rest, cls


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
    avr.compile_elf([src, fw / "symquad_io.c"], elf, include=[fw])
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


def _by_class(steps, classes, key="cycles") -> dict:
    out = {}
    for name in dict.fromkeys(classes):
        sel = [{"cycles": s[key]} for s, c in zip(steps, classes) if c == name]
        out[name] = {"n": len(sel), "cycles": _cycles(sel)}
    return out


def run_avr_bench(params_path=None, gains_path=None, laws=laws_mod.LAWS, work_dir=None,
                  n_vectors: int = N_VECTORS, baseline: bool = True, n_hover: int = N_HOVER) -> dict:
    """Per law: the whole step's cycles over all vectors and per class (hover, envelope,
    edge), the kernel's, flash/SRAM/stack, and against the CasADi baseline on the same
    vectors the ratio of the kernels' cycles (max and median)."""
    P = params_mod.load(params_path)
    G = gains_mod.load(gains_path)
    with tempfile.TemporaryDirectory(prefix="symquad-bench-") as tmp:
        work = Path(work_dir or tmp)
        fw = work / "fw"
        files = generate.generate(fw, params_path, gains_path)
        result = {"mcu": avr.MCU, "f_cpu": avr.F_CPU, "rate_hz": G.rate_hz,
                  "budget_cycles": int(avr.F_CPU / G.rate_hz), "laws": {}}
        for law in laws:
            vectors, classes = bench_classes(law, P, G, n_vectors, n_hover)
            result["vectors"] = len(vectors)
            elf = build_law_bench(law, fw, work, vectors, G)
            steps, _ = avr.simulate(elf)
            obj = work / f"{law}.o"
            avr.compile_object(fw / f"symquad_{law}.c", obj, include=[fw])
            osz = avr.section_sizes(obj)
            syms = avr.symbols(elf)
            kernel = generate.law_kernel(law, P, G)
            entry = {"cycles": _cycles(steps),
                     "classes": _by_class(steps, classes),
                     "kernel_cycles": _cycles([{"cycles": s["kernel_cycles"]} for s in steps]),
                     "kernel_classes": _by_class(steps, classes, "kernel_cycles"),
                     "flash_bytes": osz["text"] + osz["data"],
                     "sram_bytes": syms["bench_state"][1] + osz["data"] + osz["bss"],
                     "stack_bytes": max(s["stack"] for s in steps),
                     "ops": kernel.op_counts(), "estimated_cycles": kernel.estimated_cycles(),
                     "statuses": sorted({int(decode(s["out"], 0)["status"]) for s in steps})}
            if baseline:
                belf, bobj = build_baseline_bench(law, P, G, work, vectors)
                bsteps, _ = avr.simulate(belf)
                bsz = avr.section_sizes(bobj)
                bc = _cycles(bsteps)
                entry["baseline"] = {"cycles": bc, "classes": _by_class(bsteps, classes),
                                     "flash_bytes": bsz["text"] + bsz["data"],
                                     "stack_bytes": max(s["stack"] for s in bsteps)}
                kc = entry["kernel_cycles"]
                entry["kernel_vs_baseline"] = {"max": round(kc["max"] / bc["max"], 3),
                                               "median": round(kc["median"] / bc["median"], 3)}
            result["laws"][law] = entry
        # the example firmware, built with its own Makefile flags
        fw_elf = work / "firmware.elf"
        srcs = [fw / "main_avr.c", fw / "symquad_io.c"] + [fw / f"symquad_{l}.c" for l in laws_mod.LAWS]
        avr.compile_elf(srcs, fw_elf, include=[fw])
        sz = avr.section_sizes(fw_elf)
        result["firmware"] = {"flash_bytes": sz["text"] + sz["data"], "sram_bytes": sz["data"] + sz["bss"],
                              "example_law": generate.EXAMPLE_LAW,
                              "description_hash": __import__("json").loads(files["build.json"])["description_hash"]}
    return result
