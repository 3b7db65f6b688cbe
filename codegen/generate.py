"""Firmware generation: one build description → every file of ``firmware_out/``.

Stages (each replaceable): the symbolic law (``symquad.laws.build_step``) → the optimised
expression graph (:mod:`symquad.codegen.graph`) → the C printer (:mod:`symquad.codegen.c_printer`) → the
jinja2 templates (``codegen/templates``, installed as ``symquad/codegen/templates``, one per emitted file).

Everything a template needs comes from the build description (:func:`describe`), which is
written into the tree as ``build.json``; its hash is in every file's header, so a stale tree
is a comparison of descriptions.  Output is deterministic (no time stamps, no absolute paths,
sorted keys), and :func:`generate` writes into a temporary folder and replaces the target
only when every file has been rendered.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import casadi as ca
import jinja2

import symquad
from symquad import laws as laws_mod
from symquad import params as params_mod
from symquad import attitude as att
from symquad.laws import allocation, common
from symquad.laws import gains as gains_mod
from symquad.ops import CASADI

from symquad import abi
from symquad.laws import registry

from . import c_printer, fuzzy_rules, graph
from . import targets as targets_mod

TEMPLATES = Path(__file__).resolve().parent / "templates"
DEFAULT_OUT = Path("firmware_out")   # relative: ./firmware_out of the current folder
EXAMPLE_LAW = "afbs_quat"   # the law the thesis flew last (5.4.2)

# Input validation of every generated step (README "Bad input").
LIMITS = {
    "quat_norm2_min": 0.81,      # |Q| within ±10 % of 1
    "quat_norm2_max": 1.21,
    "rate_max": 34.9,            # rad/s: the MPU-6050's ±2000 °/s range (thesis 4.2)
    "tilt_max": 1.3963,          # rad: 80°, the Euler laws are singular at 90° pitch (3.1)
    "yaw_max": 3.2,              # rad: ±180° (3.1) plus rounding of the RC mapping
    "ref_rate_max": 10.0,        # rad/s
    "ref_acc_max": 100.0,        # rad/s²
    "dt_max": 0.1,               # s
}


# The tree is an Arduino library (1.5 format: library.properties, the sources under src/, an
# example sketch under examples/<name>/) with the bare-metal example build beside it
# (main_avr.c + Makefile, outside src/ so that the Arduino build does not compile its main()).
SRC_DIR = "src"
LIBRARY_NAME = "symquad"
SKETCH_NAME = "APM26Attitude"
SKETCH = f"examples/{SKETCH_NAME}/{SKETCH_NAME}.ino"
FILES = ("build.json", "library.properties", f"{SRC_DIR}/symquad_config.h", f"{SRC_DIR}/symquad.h",
         f"{SRC_DIR}/symquad_internal.h", f"{SRC_DIR}/symquad_io.c", SKETCH, "main_avr.c", "Makefile")
"""The ATmega2560 tree's files besides the per-law ``src/symquad_<law>.c``, as paths relative to
its root (a target without a ``sketch.ino.j2`` has no example sketch)."""



def esc_outputs(tgt) -> tuple[tuple, ...]:
    """The ESC outputs the target's example programs drive: (motor, compare register, AVR pin,
    Arduino pin, board output label), from its target.toml ([firmware] esc)."""
    return tuple(tuple(row) for row in tgt.firmware.get("esc", ()))


def src(fw: str | Path) -> Path:
    """The folder of a tree's library sources (the C API and the laws)."""
    return Path(fw) / SRC_DIR


class GenerateError(RuntimeError):
    pass


# the code the generated tree is made from (a change to any of these makes it stale), as
# "package/pattern" under the installed package folders: the same names and bytes in a clone
# and in an installed wheel, so both render the same tree
SOURCES = ("symquad/__init__.py", "symquad/ops.py", "symquad/abi.py", "symquad/attitude.py",
           "symquad/models.py", "symquad/params.py", "symquad/laws/*.py", "codegen/generate.py",
           "codegen/graph.py", "codegen/c_printer.py", "codegen/fuzzy_rules.py", "codegen/mathlib.py",
           "codegen/templates/*.j2", "codegen/targets/__init__.py", "codegen/targets/*/target.toml",
           "codegen/targets/*/templates/*.j2")
PACKAGE_ROOTS = {"symquad": Path(symquad.__file__).resolve().parent,
                 "codegen": Path(__file__).resolve().parent}


def source_hash() -> str:
    """Hash of the generator's inputs that are code (:data:`SOURCES`)."""
    h = hashlib.sha256()
    files = set()
    for pat in SOURCES:
        pkg, rest = pat.split("/", 1)
        root = PACKAGE_ROOTS[pkg]
        files |= {(f"{pkg}/{f.relative_to(root).as_posix()}", f) for f in root.glob(rest)
                  if not f.name.startswith(("bench", "host_"))}
    for name, f in sorted(files):
        h.update(name.encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _laws(laws) -> tuple[str, ...]:
    return tuple(laws) if laws is not None else registry.names()


def describe(P: params_mod.Params, G: gains_mod.Gains, laws=None,
             example_law: str = EXAMPLE_LAW, target: str = targets_mod.DEFAULT) -> dict:
    """The build description: everything the generated tree depends on."""
    laws = _laws(laws)
    for law in laws:
        registry.get(law)
    if example_law not in laws:
        raise GenerateError(f"example law {example_law!r} is not among the generated laws")
    tgt = targets_mod.get(target)
    pj = P.as_json()
    pj.pop("file")
    return {
        "generator": {"name": "symquad", "version": symquad.__version__,
                      "source_hash": source_hash()},
        "target": tgt.describe(),
        "control_rate_hz": G.rate_hz,
        "laws": list(laws),
        "example_law": example_law,
        "params_file": Path(P.path).name,
        "gains_file": Path(G.path).name,
        "params": pj,
        "gains": {s: v for s, v in G.as_json().items() if s in gains_mod.COMMON or s in laws},
        "limits": LIMITS,
        "abi": abi.describe([registry.get(law) for law in laws]),
    }


def description_hash(desc: dict) -> str:
    blob = json.dumps(desc, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def ops_lines(kernel: graph.Kernel, tgt: targets_mod.Target) -> list[str]:
    c = kernel.op_counts()
    est = (f"estimated {kernel.estimated_cycles(tgt.costs)} {tgt.name} cycles" if tgt.costs
           else "no cost table for this target")
    return [f"{kernel.name}: {c['mul']} mul, {c['add']} add, {c['div']} div, {c['sqrt']} sqrt, "
            f"{c['trig']} trig ({c['atan2']} atan2), {c['other']} other (min/max/compare); {est}"]


def wrapper_ops_line(meta: dict) -> str:
    """Operation counts of the templated step around the kernel (symquad_io.c's checks)."""
    norms = 2 if meta["ref_kind"] == "quat" else 1
    return (f"symquad_{meta['name']}_step: the kernel plus input checks with {4 * norms} mul, "
            f"{3 * norms} add ({norms} quaternion norm{'s' if norms > 1 else ''}); every other "
            "check is an integer test on the float bit patterns; symquad_"
            f"{meta['name']}_init: no float operation")


def law_kernel(law: str, P, G) -> fuzzy_rules.LawKernel:
    """The law's step kernel (codegen/fuzzy_rules.py: rule bases evaluated sparsely)."""
    return fuzzy_rules.law_kernel(law, P, G)


def esc_kernel(P) -> graph.Kernel:
    omega = ca.SX.sym("omega", 4)
    lo, hi = P.get("esc", "pulse_min"), P.get("esc", "pulse_max")
    us = ca.vertcat(*[allocation.esc_pulse_us(omega[i], P.model_dict(), lo, hi) for i in range(4)])
    return graph.optimise(ca.Function("symquad_esc_kernel", [omega], [us], ["omega"], ["us"]))


def thrust_kernel(P) -> graph.Kernel:
    """q → U1 of allocation.collective_thrust."""
    q = ca.SX.sym("q", 4)
    u1 = allocation.collective_thrust(q, P.model_dict())
    return graph.optimise(ca.Function("symquad_thrust_kernel", [q], [u1], ["q"], ["u1"]))


def rc_kernel(P) -> graph.Kernel:
    """PPM (throttle, roll, pitch, yaw) → [φd, θd, ψd, Qd (2.27), U1]."""
    ppm = ca.SX.sym("ppm", 4)
    lo, hi = P.get("rc", "ppm_min"), P.get("rc", "ppm_max")
    a, ay = P.get("rc", "max_angle"), P.get("rc", "max_yaw_angle")
    thr = allocation.rc_throttle(ppm[0], lo, hi)
    eta = [a * allocation.rc_stick(ppm[1], lo, hi), a * allocation.rc_stick(ppm[2], lo, hi),
           ay * allocation.rc_stick(ppm[3], lo, hi)]
    q = att.euler_to_quaternion(eta[0], eta[1], eta[2], CASADI)
    out = ca.vertcat(*eta, q, thr * P.thrust_total)
    return graph.optimise(ca.Function("symquad_rc_kernel", [ppm], [out], ["ppm"], ["ref"]))


def law_meta(law: str, P, G) -> dict:
    """What the templates need of one law, from the registry and the ABI description."""
    spec = registry.get(law)
    x0 = laws_mod.initial_state(law, P, G)
    n = spec.n_state
    return {"name": law, "title": spec.title, "equations": spec.equations, "n_state": n,
            "state_doc": ", ".join(spec.state[:3]) + (" ..." if n > 3 else ""),
            "n_ref": len(spec.REF), "ref_kind": spec.ref_kind,
            "ref_fields": [(f, abi.REF.field(f).length) for f in abi.REF_KINDS[spec.ref_kind]],
            "struct": abi.state_struct(law, n, ", ".join(spec.state[:3]) + (" ..." if n > 3 else "")),
            "initial_nonzero": [(i, v) for i, v in enumerate(x0) if v != 0.0]}


def abi_context() -> dict:
    return {"meas_struct": abi.MEAS, "ref_struct": abi.REF, "status": abi.STATUS,
            "valid_max": abi.VALID_MAX}


def render(P: params_mod.Params, G: gains_mod.Gains, laws=None,
           example_law: str = EXAMPLE_LAW, target: str = targets_mod.DEFAULT) -> dict[str, str]:
    """Every file of the tree, as text (no I/O)."""
    laws = _laws(laws)
    desc = describe(P, G, laws, example_law, target)
    tgt = targets_mod.get(target)
    dh = description_hash(desc)
    env = template_env(tgt)
    version = symquad.__version__
    metas = [law_meta(law, P, G) for law in laws]
    consts = [(n, P.derived[n]) for n in ("mass", "g", "l", "b", "k", "Ixx", "Iyy", "Izz", "Jr",
                                          "omega_max", "omega_hover", "thrust_total")]
    gains_rows = []
    for law in laws:
        gains_rows.append((law, [(k, v if isinstance(v, tuple) else (v,))
                                 for k, v in G[law].items()]))
    gains_rows.append(("fuzzy", [(k, v) for k, v in G.fuzzy.items()]))
    ppm_lo, ppm_hi = P.get("rc", "ppm_min"), P.get("rc", "ppm_max")
    hover_ppm = int(round(ppm_lo + (ppm_hi - ppm_lo) * P.mass * P.g / P.thrust_total))
    common_ctx = dict(prelude=c_printer.PRELUDE, desc_hash=dh, version=version, laws=metas, rate_hz=int(G.rate_hz)
                      if float(G.rate_hz).is_integer() else G.rate_hz, example_law=example_law,
                      target=tgt, **abi_context())
    files: dict[str, str] = {}
    files["build.json"] = json.dumps(dict(desc, description_hash=dh), indent=2, sort_keys=True) + "\n"
    files[f"{SRC_DIR}/symquad_config.h"] = env.get_template("symquad_config.h.j2").render(
        **common_ctx, params_name=desc["params_file"], gains_name=desc["gains_file"],
        constants=consts, limits=list(LIMITS.items()), gains=gains_rows,
        esc_pulse=(P.get("esc", "pulse_min"), P.get("esc", "pulse_max")), ppm=(ppm_lo, ppm_hi))
    files[f"{SRC_DIR}/symquad.h"] = env.get_template("symquad.h.j2").render(**common_ctx)
    files[f"{SRC_DIR}/symquad_internal.h"] = env.get_template("symquad_internal.h.j2").render(**common_ctx)
    ek, rk, tk = esc_kernel(P), rc_kernel(P), thrust_kernel(P)
    files[f"{SRC_DIR}/symquad_io.c"] = env.get_template("symquad_io.c.j2").render(
        **common_ctx, io_header=["Input checks, ESC and RC mappings, collective thrust "
                                 "(symquad/laws/allocation.py, (2.27))."]
        + ops_lines(ek, tgt) + ops_lines(rk, tgt) + ops_lines(tk, tgt),
        esc_code=c_printer.kernel_function(ek), rc_code=c_printer.kernel_function(rk),
        thrust_code=c_printer.kernel_function(tk))
    law_t = env.get_template("law.c.j2")
    for meta in metas:
        k = law_kernel(meta["name"], P, G)
        files[f"{SRC_DIR}/symquad_{meta['name']}.c"] = law_t.render(
            **common_ctx, law=meta, kernel_name=k.name, kernel_code=fuzzy_rules.kernel_c(k),
            law_header=[f"{meta['name']}: {meta['title']}, thesis {meta['equations']}."]
            + ops_lines(k, tgt) + [wrapper_ops_line(meta)])
    centre_ppm = int(round(0.5 * (ppm_lo + ppm_hi)))
    outputs = esc_outputs(tgt)
    if tgt.family == "avr":
        files[tgt.firmware["main"]] = env.get_template("main.c.j2").render(
            **common_ctx, hover_ppm=hover_ppm, centre_ppm=centre_ppm,
            tick=tgt.timer_tick(G.rate_hz), outputs=outputs)
    files["Makefile"] = env.get_template("Makefile.j2").render(**common_ctx, src_dir=SRC_DIR)
    files["library.properties"] = env.get_template("library.properties.j2").render(
        **common_ctx, name=LIBRARY_NAME, sketch=SKETCH_NAME)
    if (tgt.templates / "sketch.ino.j2").is_file():
        period_us = 1e6 / float(G.rate_hz)
        if not period_us.is_integer():
            raise GenerateError(f"control rate {G.rate_hz} Hz: the sketch's micros() schedule needs a "
                                "whole number of microseconds per period")
        files[SKETCH] = env.get_template("sketch.ino.j2").render(
            **common_ctx, sketch=SKETCH_NAME, period_us=int(period_us), outputs=outputs,
            outputs_doc=[f"  {m:<6} {reg:<9} {pin:<8} {'D' + str(mp):<9} {apm}" for m, reg, pin, mp, apm in outputs],
            hover_ppm=hover_ppm, centre_ppm=centre_ppm)
    return dict(sorted(files.items()))


def template_env(tgt: targets_mod.Target | None = None) -> jinja2.Environment:
    """The jinja2 environment of every template (strict, float literals as ``lit``): the
    target's own templates first, then the shared ones."""
    paths = ([str(tgt.templates)] if tgt is not None and tgt.templates.is_dir() else []) + [str(TEMPLATES)]
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(paths),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             autoescape=False)
    env.globals["lit"] = c_printer.float_literal
    return env


def _is_generated_tree(out: Path) -> bool:
    return (out / "build.json").is_file() or not any(out.iterdir())


def generate(out_dir: str | Path = DEFAULT_OUT, params_path=None, gains_path=None,
             laws=None, example_law: str = EXAMPLE_LAW, target: str = targets_mod.DEFAULT,
             gains: gains_mod.Gains | None = None) -> dict[str, str]:
    """Render and write the tree; the target is replaced only once everything succeeded."""
    out = Path(out_dir).resolve()
    if out.exists() and (not out.is_dir() or not _is_generated_tree(out)):
        raise GenerateError(f"{out}: exists and is not a symquad firmware tree (no build.json); "
                            "refusing to replace it")
    P = params_mod.load(params_path)
    G = gains if gains is not None else gains_mod.load(gains_path)
    files = render(P, G, laws, example_law, target)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir()
        for name, text in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_text(text, encoding="utf-8", newline="\n")
        if out.exists():
            out.rename(old)
        tmp.rename(out)
    except BaseException:
        if old.exists() and not out.exists():
            old.rename(out)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return files


def stale_files(out_dir: str | Path = DEFAULT_OUT, params_path=None, gains_path=None,
                laws=None, example_law: str = EXAMPLE_LAW,
                target: str = targets_mod.DEFAULT) -> list[str]:
    """Files of the tree that differ from a fresh rendering (missing, changed or extra)."""
    out = Path(out_dir)
    files = render(params_mod.load(params_path), gains_mod.load(gains_path), laws, example_law,
                   target)
    bad = [n for n, text in files.items()
           if not (out / n).is_file() or (out / n).read_text(encoding="utf-8") != text]
    if out.is_dir():
        build = (out / "build").resolve()   # the Makefile's build folder is not part of the tree
        extra = [p.relative_to(out).as_posix() for p in out.rglob("*")
                 if p.is_file() and build not in p.resolve().parents
                 and p.relative_to(out).as_posix() not in files]
        bad += sorted(extra)
    return sorted(bad)
