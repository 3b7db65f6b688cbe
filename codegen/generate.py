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

import contextlib
import hashlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import casadi as ca
import jinja2
import numpy as np

import symquad
from symquad import laws as laws_mod
from symquad import params as params_mod
from symquad import attitude as att
from symquad.laws import allocation
from symquad.laws import gains as gains_mod
from symquad.ops import CASADI

from symquad import abi
from symquad.laws import registry

from symquad import estimators as est_mod

from . import c_printer, estimator_c, fixed_estimator, fixedpoint, fuzzy_rules, graph, mathlib
from . import targets as targets_mod

TEMPLATES = Path(__file__).resolve().parent / "templates"
DEFAULT_OUT = Path("firmware_out")   # relative: ./firmware_out of the current folder
EXAMPLE_LAW = "bs_quat"     # the fastest quaternion law: its loop fits 400 Hz with the board I/O ([timing])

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
    "pitch_max": 1.4835,         # rad: 85°, measured pitch beyond which the Euler laws reject
}                                # (gimbal lock at 90°, 3.1; SYMQUAD_ERR_PITCH)


# The tree is an Arduino library (1.5 format: library.properties, the sources under src/, an
# example sketch under examples/<name>/) with the bare-metal example build beside it
# (main_avr.c + Makefile, outside src/ so that the Arduino build does not compile its main()).
SRC_DIR = "src"
LIBRARY_NAME = "symquad"
SKETCH_NAME = "APM26Attitude"
SKETCH = f"examples/{SKETCH_NAME}/{SKETCH_NAME}.ino"
FILES = ("build.json", "library.properties", f"{SRC_DIR}/symquad_config.h", f"{SRC_DIR}/symquad.h",
         f"{SRC_DIR}/symquad_internal.h", f"{SRC_DIR}/symquad_io.c", f"{SRC_DIR}/symquad_board.h",
         f"{SRC_DIR}/symquad_board.c", f"{SRC_DIR}/symquad_apm26.c", SKETCH, "main_avr.c", "Makefile")
"""The ATmega2560 tree's files besides the per-law ``src/symquad_<law>.c``, as paths relative to
its root (a target without a ``sketch.ino.j2`` has no example sketch)."""


def esc_outputs(tgt) -> tuple[tuple, ...]:
    """The ESC outputs the target's example programs drive: (motor, compare register, AVR pin,
    Arduino pin, board output label), from its target.toml ([firmware] esc)."""
    return tuple(tuple(row) for row in tgt.firmware.get("esc", ()))


BOARD_FILES = {"board.h.j2": f"{SRC_DIR}/symquad_board.h", "board.c.j2": f"{SRC_DIR}/symquad_board.c",
               "board_avr.c.j2": f"{SRC_DIR}/symquad_apm26.c"}
"""The board support a target folder may have (templates/board*.j2, target.toml [board.*]): the
file each renders into."""

# the board's status codes (symquad_board.h SYMQUAD_EV_*), each a line on the serial port
BOARD_CODES = (
    (1, "WHO_AM_I", "IMU: WHO_AM_I is not 0x68 (no MPU-6000 answers): never arms"),
    (2, "CAL_MOVED", "gyro calibration refused: the vehicle moved; keep it still (starting again)"),
    (3, "CAL_DONE", "gyro calibrated"),
    (4, "ARMED", "armed"),
    (5, "DISARMED", "disarmed"),
    (6, "FS_RC", "failsafe: no valid PPM frame for 0.5 s"),
    (7, "FS_IMU", "failsafe: the IMU stopped answering (reset to fly again)"),
    (8, "FS_EST", "failsafe: the estimator reported errors"),
    (9, "FS_LAW", "failsafe: the control law reported errors"),
    (10, "FS_CLEARED", "failsafe cleared: disarmed, arm again"),
)
MPU_DLPF_INTERNAL_HZ = {0: 8000, 7: 8000, **{c: 1000 for c in range(1, 7)}}
"""The MPU-6000's gyro output rate for each CONFIG.DLPF_CFG (register map 4.3): the sample rate is
this / (1 + SMPLRT_DIV)."""


def has_board(tgt) -> bool:
    return tgt.family == "avr" and (tgt.templates / "board.h.j2").is_file()


def mpu_divider(tgt, rate_hz: float) -> tuple[int, int]:
    """(SMPLRT_DIV, internal rate) giving ``rate_hz`` with the target's DLPF, or GenerateError-free
    (-1, internal) when no whole divider 0..255 gives it."""
    internal = MPU_DLPF_INTERNAL_HZ[int(tgt.board["mpu6000"]["dlpf_cfg"])]
    div = internal / rate_hz - 1
    if float(div).is_integer() and 0 <= div <= 255:
        return int(div), internal
    return -1, internal


def board_context(tgt, P, G) -> dict:
    """What the board templates need: target.toml [board.*] and [firmware] esc, in C terms."""
    mpu, ppm, arm = tgt.board["mpu6000"], tgt.board["ppm"], tgt.board["arming"]
    rate = float(G.rate_hz)
    div, internal = mpu_divider(tgt, rate)
    axes = []
    for a in mpu["axes"]:
        axes.append(("-" if a[0] == "-" else "", "xyz".index(a[1])))
    outputs = esc_outputs(tgt)
    com, ddr = {}, {}
    for _m, reg, pin, _mp, _apm in outputs:
        timer, ch = reg[3], reg[4]
        com.setdefault(timer, []).append(f"(1 << COM{timer}{ch}1)")
        ddr.setdefault(pin[1], []).append(f"(1 << {pin})")
    baud = int(arm["serial_baud"])
    ubrr = round(tgt.f_cpu / (8 * baud)) - 1
    g = P.g
    return {
        "smplrt_div": div, "internal_hz": internal, "dlpf_cfg": int(mpu["dlpf_cfg"]),
        "gyro_lsb": mpu["gyro_lsb_per_dps"], "accel_lsb": mpu["accel_lsb_per_g"],
        "gyro_scale": math.pi / 180.0 / mpu["gyro_lsb_per_dps"], "accel_scale": g / mpu["accel_lsb_per_g"],
        "axes": axes, "axes_src": [f"{a[0]}sensor {a[1]}" for a in mpu["axes"]],
        "axes_doc": ", ".join(f"body {b} = {a[0]}sensor {a[1]}" for b, a in zip("xyz", mpu["axes"])),
        "imu_timeout_periods": int(mpu["timeout_periods"]),
        "imu_timeout_ticks": int(round(mpu["timeout_periods"] * 2e6 / rate)),
        "cal_samples": int(mpu["calibration_samples"]),
        "cal_gyro_spread_dps": mpu["calibration_max_spread_dps"],
        "cal_gyro_spread": int(round(mpu["calibration_max_spread_dps"] * mpu["gyro_lsb_per_dps"])),
        "cal_accel_spread_g": mpu["calibration_max_accel_spread_g"],
        "cal_accel_spread": int(round(mpu["calibration_max_accel_spread_g"] * mpu["accel_lsb_per_g"])),
        "cs": mpu["cs"], "drdy": mpu["drdy"],
        "ppm_sync_us": ppm["sync_us"], "ppm_sync_ticks": 2 * int(ppm["sync_us"]),
        "ppm_min_channels": int(ppm["min_channels"]), "ppm_max_channels": int(ppm["max_channels"]),
        "ppm_ch_min_us": ppm["channel_min_us"], "ppm_ch_max_us": ppm["channel_max_us"],
        "ppm_ch_min_ticks": 2 * int(ppm["channel_min_us"]), "ppm_ch_max_ticks": 2 * int(ppm["channel_max_us"]),
        "rc_timeout_us": 1000 * int(ppm["timeout_ms"]),
        "ch": {k: int(ppm[k]) for k in ("roll", "pitch", "throttle", "yaw")},
        "reversed": list(ppm["reversed"]), "reversed_doc": ", ".join(ppm["reversed"]) or "no stick",
        "throttle_low_us": int(arm["throttle_low_us"]), "yaw_right_us": int(arm["yaw_right_us"]),
        "yaw_left_us": int(arm["yaw_left_us"]), "arm_hold_us": 1000 * int(arm["arm_hold_ms"]),
        "disarm_hold_us": 1000 * int(arm["disarm_hold_ms"]),
        "error_steps": int(G.data["control"]["failsafe_error_steps"]),
        "codes": BOARD_CODES,
        "outputs": outputs, "esc_period_us": int(tgt.firmware["esc_period_us"]),
        "outputs_doc": [f"  {m:<6} {reg:<9} {pin:<8} {'D' + str(mp):<9} {apm}" for m, reg, pin, mp, apm in outputs],
        "com_bits": [(t, " | ".join(v)) for t, v in sorted(com.items())],
        "esc_ddr": [(p, " | ".join(v)) for p, v in sorted(ddr.items())],
        "baud": baud, "ubrr": ubrr, "baud_error_pct": 100 * (tgt.f_cpu / (8 * (ubrr + 1)) / baud - 1),
        "period_ticks": int(round(2e6 / rate)), "period_cycles": int(round(tgt.f_cpu / rate)),
    }


def library_sources(files: dict[str, str]) -> dict[str, str]:
    """The library's C sources and headers (src/) of a rendered tree, by file name: what a host
    build compiles (main_avr.c and the sketch are the AVR examples)."""
    return {Path(n).name: t for n, t in files.items()
            if Path(n).parent.as_posix() == SRC_DIR and n.endswith((".c", ".h"))}


def src(fw: str | Path) -> Path:
    """The folder of a tree's library sources (the C API and the laws)."""
    return Path(fw) / SRC_DIR


class GenerateError(RuntimeError):
    pass


# the code the generated tree is made from (a change to any of these makes it stale), as
# "package/pattern" under the installed package folders: the same names and bytes in a clone
# and in an installed wheel, so both render the same tree
SOURCES = ("symquad/__init__.py", "symquad/ops.py", "symquad/abi.py", "symquad/attitude.py",
           "symquad/models.py", "symquad/params.py", "symquad/laws/*.py", "symquad/estimators/*.py",
           "codegen/estimator_c.py", "codegen/generate.py",
           "codegen/graph.py", "codegen/c_printer.py", "codegen/fuzzy_rules.py", "codegen/mathlib.py",
           "codegen/fixedpoint.py", "codegen/intervals.py", "codegen/fixed_estimator.py",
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
             example_law: str = EXAMPLE_LAW, target: str = targets_mod.DEFAULT,
             budget: bool = True) -> dict:
    """The build description: everything the generated tree depends on."""
    laws = _laws(laws)
    validate(P, G, laws, example_law, target, budget=budget)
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
        "gains": _described_gains(G, laws),
        "limits": LIMITS,
        "abi": abi.describe([registry.get(law) for law in laws], list(est_mod.ESTIMATORS.values())),
        "estimators": {"names": list(est_mod.names()), "estimation": G.as_json()["estimation"],
                       "gains": {e: G.as_json()[e] for e in est_mod.names()}},
    }


def _described_gains(G, laws) -> dict:
    """The gains of the build description; [control] backend only when it is not the default
    float (a float tree's description, and so every file's hash, is the one it always was)."""
    out = {s: v for s, v in G.as_json().items() if s in gains_mod.COMMON or s in laws}
    if out["control"].get("backend", "float") == "float":
        out["control"] = {k: v for k, v in out["control"].items() if k != "backend"}
    return out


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
    pitch = ("; the pitch test in the kernel (one compare on its cos^2 theta, before it writes "
             "anything; 6 mul, 4 add in symquad_check_pitch when another check failed)"
             if meta["ref_kind"] == "euler" else "")
    sc = meta.get("scale")
    scaled = ("; the state check's box of the scaled rule centres: 1 mul (the scale times the largest |x|)"
              if sc and sc.get("bound_prime") is not None else "")
    return (f"symquad_{meta['name']}_step: the kernel plus input checks: {norms} quaternion "
            f"norm{'s' if norms > 1 else ''} on integers (no float operation; 4 16 x 16-bit squares "
            f"each only within 2^-{NORM_MARGIN_LOG2} of a limit){pitch}{scaled}; every other check is an integer "
            f"test on the float bit patterns; symquad_{meta['name']}_init: no float operation")


def kernel_guard(law: str) -> str | None:
    """The name of the kernel's guard output (the Euler laws' pitch test), or None."""
    return fuzzy_rules.GUARD if registry.get(law).ref_kind == "euler" else None


def pitch_cos2_min() -> float:
    """cos²(SYMQUAD_LIMIT_PITCH_MAX), the bound of the pitch test (the Euler kernels' guard and
    symquad_check_pitch, both :func:`fuzzy_rules.pitch_guard`)."""
    return math.cos(LIMITS["pitch_max"]) ** 2


def pitch_kernel() -> graph.Kernel:
    """q → 1 when |pitch| is beyond SYMQUAD_LIMIT_PITCH_MAX: symquad_check_pitch, the
    Euler steps' test when another check failed (their kernels test it themselves)."""
    q = ca.SX.sym("q", 4)
    bad = fuzzy_rules.pitch_guard(q, pitch_cos2_min())
    return graph.ssa(graph.optimise(ca.Function("symquad_pitch_kernel", [q], [bad], ["q"], ["bad"])))


def law_kernel(law: str, P, G) -> fuzzy_rules.LawKernel:
    """The law's step kernel (codegen/fuzzy_rules.py: rule bases evaluated sparsely); every
    constant must be a float32 the firmware can hold."""
    k = fuzzy_rules.law_kernel(law, P, G,
                               pitch_cos2_min=pitch_cos2_min() if kernel_guard(law) else None,
                               dt_max=LIMITS["dt_max"])   # lazy decay whenever possible
    for ins in k.body:
        for a in ins.args:
            if isinstance(a, graph.Operand) and a.is_const():
                why = graph.f32_problem(a.value)
                if why:
                    raise GenerateError(f"{P.path}, {G.path}: a constant of the {law} step, "
                                        f"{a.value!r}, {why} (a parameter or gain out of scale?)")
    return k


def state_in_place(kernel: graph.Kernel) -> bool:
    """True when the kernel reads every element of its state input (input 0) before it
    writes any of its next state (output 1): the step can then let it write the state in
    place (no copy; on a non-finite result the step resets the state anyway).  A kernel with
    sparse rule bases updates its centres in its own C, outside the IR, each centre read in the
    statement that writes it, after the estimates read them, and the IR writes no centre: the
    condition is the IR's."""
    reads = [i for i, ins in enumerate(kernel.body) if ins.op == "input" and ins.args[0] == 0]
    writes = [i for i, ins in enumerate(kernel.body) if ins.op == "output" and ins.out[0] == 1]
    return bool(writes) and (not reads or max(reads) < min(writes))


NORM_MARGIN_LOG2 = 10     # the quaternion norm's integer fast path decides 2^-10 from a limit


def norm_fast_bounds() -> tuple[int, int, int, int]:
    """(accept from, accept to, reject below, reject above) of the fast path of quat_norm_ok
    in units of 2^-10 of |Q|^2 (the squares of 5-bit fractions): the limits moved inward
    (accept) and outward (reject) by 2^-NORM_MARGIN_LOG2, far more than the three float32
    roundings of the computed norm."""
    lo, hi = LIMITS["quat_norm2_min"], LIMITS["quat_norm2_max"]
    d = 2.0 ** -NORM_MARGIN_LOG2
    s = 2.0 ** 10
    return (math.ceil((lo + d) * s), math.floor((hi - d) * s), math.floor((lo - d) * s),
            math.ceil((hi + d) * s))


NORM_EXACT_BITS = 14      # the exact decision: floor(|qi| 2^14), summed squares in 2^-28


def norm_exact_bounds() -> tuple[int, int]:
    """(lowest, highest) accepted L = sum floor(|qi| 2^14)^2 of quat_norm_ok: the float32
    limits of |Q|^2 in units of 2^-28, rounded inward (exact rational arithmetic).  L 2^-28
    lies within 6.7e-4 below |Q|^2 for |qi| < 1.375, inside the fast path's margin, so the
    check accepts exactly the quaternions with L in these bounds."""
    from fractions import Fraction
    import numpy as np
    s = 2 ** (2 * NORM_EXACT_BITS)
    lo = Fraction(float(np.float32(LIMITS["quat_norm2_min"]))) * s
    hi = Fraction(float(np.float32(LIMITS["quat_norm2_max"]))) * s
    return math.ceil(lo), math.floor(hi)


def esc_kernel(P) -> graph.Kernel:
    """omega → the pulse widths of allocation.esc_pulse_us plus 1/2 (symquad_esc_pulses
    truncates: the nearest microsecond), the half folded into pulse_min: one multiplication and
    one addition a motor."""
    omega = ca.SX.sym("omega", 4)
    lo, hi = P.get("esc", "pulse_min"), P.get("esc", "pulse_max")
    us = ca.vertcat(*[allocation.esc_pulse_us(omega[i], P.model_dict(), lo + 0.5, hi + 0.5)
                      for i in range(4)])
    return graph.optimise(ca.Function("symquad_esc_kernel", [omega], [us], ["omega"], ["us"]))


def thrust_kernel(P) -> graph.Kernel:
    """q → U1 of allocation.collective_thrust."""
    q = ca.SX.sym("q", 4)
    u1 = allocation.collective_thrust(q, P.model_dict())
    return graph.optimise(ca.Function("symquad_thrust_kernel", [q], [u1], ["q"], ["u1"]))


def rc_kernel(P) -> graph.Kernel:
    """[cos, sin of φd/2, θd/2, ψd/2 (rc_tables), throttle PPM] → [Qd (2.27), U1]."""
    rc = ca.SX.sym("rc", 7)
    lo, hi = P.get("rc", "ppm_min"), P.get("rc", "ppm_max")
    q = att.quaternion_from_half_angles(*[rc[i] for i in range(6)], CASADI)
    out = ca.vertcat(q, allocation.rc_throttle(rc[6], lo, hi, CASADI, P.thrust_total))
    return graph.optimise(ca.Function("symquad_rc_kernel", [rc], [out], ["rc"], ["ref"]))


RC_TABLES = (("tilt", "max_angle"), ("yaw", "max_yaw_angle"))
"""The RC reference's tables: roll and pitch share max_angle's, yaw has its own."""


def rc_tables(P) -> dict:
    """The stick angles of every integer PPM width and the cosines and sines of their halves,
    each correctly rounded to float32 from the exact value (float64 of the rational stick
    allocation.rc_stick): the reference the step gets from a receiver, without a sine or cosine
    on the target.  A width p (clamped to [ppm_min, ppm_max]) is d = 2 p − (ppm_min + ppm_max)
    half-microseconds from the centre; entry i holds |d| = 2 i + parity, the sign of d that of
    the angle and the sine."""
    from symquad.ops import NUMPY
    lo, hi = int(P.get("rc", "ppm_min")), int(P.get("rc", "ppm_max"))
    if lo != P.get("rc", "ppm_min") or hi != P.get("rc", "ppm_max") or not 0 < lo < hi <= 16383:
        raise GenerateError(f"rc.ppm_min, rc.ppm_max = {lo}, {hi}: the RC tables need integer "
                            "widths 0 < ppm_min < ppm_max <= 16383 us")
    parity = (hi - lo) % 2
    d = np.arange(parity, hi - lo + 1, 2)
    p = 0.5 * (lo + hi + d)
    out = {"lo": lo, "hi": hi, "n": len(d), "parity": parity, "tables": []}
    for name, key in RC_TABLES:
        ang = P.get("rc", key) * np.asarray(allocation.rc_stick(p, lo, hi, NUMPY), float)
        rows = np.stack([ang, np.cos(0.5 * ang), np.sin(0.5 * ang)], axis=1).astype(np.float32)
        out["tables"].append({"name": name, "key": key, "rows": rows})
    return out


FLT_MAX_BITS = 0x7F7FFFFF


def state_groups(law: str, P, G) -> list[dict]:
    """The state check of the generated step: the projection box of the law's state, or
    'finite' for the thesis-exact law, as bit-pattern bounds."""
    mod = laws_mod.MODULES[law]
    if not mod.N_STATE:
        return []
    groups = laws_mod.state_bounds(law, P, G)
    if not groups:
        return [{"off": 0, "n": mod.N_STATE, "symmetric": True, "hi_bits": FLT_MAX_BITS,
                 "hi_doc": "FLT_MAX", "scaled": False}]
    merged: list[list] = []
    for off, n, lo, hi in groups:          # neighbours with equal bounds: one loop
        if merged and merged[-1][0] + merged[-1][1] == off and merged[-1][2:] == [lo, hi]:
            merged[-1][1] += n
        else:
            merged.append([off, n, lo, hi])
    out = []
    for off, n, lo, hi in merged:
        lo32, hi32 = float(np.float32(lo)), float(np.float32(hi))
        if lo32 == -hi32:
            out.append({"off": off, "n": n, "symmetric": True, "hi_bits": c_printer.f32_bits(hi32),
                        "hi_doc": c_printer.float_literal(hi32), "scaled": False})
        else:
            if lo32 <= 0:
                raise GenerateError(f"{law}: a state box [{lo}, {hi}] must be symmetric or positive")
            out.append({"off": off, "n": n, "symmetric": False, "lo_bits": c_printer.f32_bits(lo32),
                        "hi_bits": c_printer.f32_bits(hi32), "lo_doc": c_printer.float_literal(lo32),
                        "hi_doc": c_printer.float_literal(hi32), "scaled": False})
    return out


def law_meta(law: str, P, G) -> dict:
    """What the templates need of one law, from the registry and the ABI description."""
    spec = registry.get(law)
    x0 = list(laws_mod.initial_state(law, P, G)) + ([1.0] if spec.scaled else [])
    n = spec.n_state
    groups = state_groups(law, P, G)
    if not n:
        rule = "no adaptive state"
    elif len(groups) == 1 and groups[0]["hi_bits"] == FLT_MAX_BITS:
        rule = "every element finite (thesis-exact law, projection = false)"
    else:
        rule = "every element within its projection box (gains file, README \"Bounded adaptation\")"
    doc = ", ".join(spec.state[:3]) + (" ..." if n > 3 else "")
    if spec.scaled:
        doc += f"; x[{n}]: the rule centres' common scale (centre = scale * x, _get_state)"
    return {"name": law, "title": spec.title, "equations": spec.equations, "n_state": spec.x_len,
            "n_law": n, "state_doc": doc,
            "n_ref": len(spec.REF), "ref_kind": spec.ref_kind,
            "ref_fields": [(f, abi.REF.field(f).length) for f in abi.REF_KINDS[spec.ref_kind]],
            "struct": abi.state_struct(law, spec.x_len, doc),
            "initial_nonzero": [(i, v) for i, v in enumerate(x0) if v != 0.0],
            "state_groups": groups, "state_rule": rule, "ref_offset": ref_offset(spec.ref_kind)}


def scale_meta(k: fuzzy_rules.LawKernel, meta: dict) -> dict:
    """The state check and accessors of a law whose rule centres are stored scaled (registry
    Law.scaled): the scale's index and range ([1/2, 1] with the lazy decay, exactly 1 without),
    the centres' index ranges, and the state groups of the centres checked against the scaled
    bound B'/scale (fuzzy_rules.bound_prime: the kernel's clamp bound, the same expression)."""
    n = meta["n_state"]
    if k.scale is None:
        return {"scale": None, "finite_runs": [(0, n)] if n else []}
    ranges = fuzzy_rules.ranges(k.centres)
    centres = set(k.centres)
    # the step's finite check of the next state: with the lazy decay the kernel flags a
    # non-finite centre through the scale (fuzzy_rules._lazy_update_block), the centres
    # themselves are not read again
    others = [i for i in range(n) if not (k.lazy and i in centres)]
    finite_runs = [(a, b - a) for a, b in fuzzy_rules.ranges(others)]
    bound = k.bases[0].bound
    lo = 0.5 if k.lazy else 1.0
    scaled_bound = k.lazy and bound is not None
    x_max = float(np.float32(bound) / np.float32(lo)) if bound is not None else None
    groups = []
    for g in meta["state_groups"]:          # split where the centres begin and end
        i, end = g["off"], g["off"] + g["n"]
        while i < end:
            c = i in centres
            j = i
            while j < end and (j in centres) == c:
                j += 1
            if c and scaled_bound and not g["symmetric"]:
                raise GenerateError(f"{meta['name']}: the rule centres' box must be symmetric")
            groups.append(dict(g, off=i, n=j - i, scaled=bool(c and scaled_bound)))
            i = j
    return {"scale": {"index": k.scale, "lazy": k.lazy, "lo_bits": c_printer.f32_bits(lo),
                      "hi_bits": c_printer.f32_bits(1.0), "lo_doc": c_printer.float_literal(lo),
                      "ranges": ranges,
                      "bound_prime": fuzzy_rules.bound_prime(bound) if scaled_bound else None,
                      "bound_doc": c_printer.float_literal(bound) if bound is not None else None,
                      "bound_bits": c_printer.f32_bits(float(np.float32(bound))) if bound is not None else None,
                      # |x| above bound / lo decodes above the bound at every scale >= lo
                      "x_max_bits": c_printer.f32_bits(x_max) if bound is not None else None,
                      "x_max_doc": c_printer.float_literal(x_max) if bound is not None else None},
            "state_groups": groups, "finite_runs": finite_runs}


def ref_offset(kind: str) -> int | None:
    """Where the fields of a reference kind start in symquad_ref, in floats, when they lie
    there contiguously in the kind's order (the step then passes the struct itself to the
    kernel instead of a copy); else None."""
    offs, fields = abi.REF.offsets(), abi.REF_KINDS[kind]
    start = offs[fields[0]]
    o = start
    for f in fields:
        if offs[f] != o:
            return None
        o += abi.REF.field(f).length
    return start


def abi_context() -> dict:
    return {"meas_struct": abi.MEAS, "ref_struct": abi.REF, "status": abi.STATUS,
            "valid_max": abi.VALID_MAX, "imu_struct": abi.IMU,
            "est_status": [(n, v, d) for n, v, d in abi.EST_STATUS if n not in abi.STATUS_VALUE]}


def render(P: params_mod.Params, G: gains_mod.Gains, laws=None,
           example_law: str = EXAMPLE_LAW, target: str = targets_mod.DEFAULT,
           budget: bool = True) -> dict[str, str]:
    """Every file of the tree, as text (no I/O).  ``budget=False`` skips the check of the example
    firmware's loop against the control period (a tree built to measure the laws, not to fly)."""
    laws = _laws(laws)
    desc = describe(P, G, laws, example_law, target, budget=budget)
    tgt = targets_mod.get(target)
    dh = description_hash(desc)
    env = template_env(tgt)
    version = symquad.__version__
    metas = [law_meta(law, P, G) for law in laws]
    est_metas = [estimator_c.meta(e, P, G, LIMITS) for e in est_mod.names()]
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
                      target=tgt, **abi_context(), estimators=est_metas,
                      omega_last_bits=c_printer.f32_bits(float(np.float32(P.omega_max)) * (1 + 1e-6)))
    files: dict[str, str] = {}
    files["build.json"] = json.dumps(dict(desc, description_hash=dh), indent=2, sort_keys=True) + "\n"
    files[f"{SRC_DIR}/symquad_config.h"] = env.get_template("symquad_config.h.j2").render(
        **common_ctx, params_name=desc["params_file"], gains_name=desc["gains_file"],
        constants=consts, limits=list(LIMITS.items()), gains=gains_rows,
        esc_pulse=(P.get("esc", "pulse_min"), P.get("esc", "pulse_max")), ppm=(ppm_lo, ppm_hi))
    files[f"{SRC_DIR}/symquad.h"] = env.get_template("symquad.h.j2").render(**common_ctx)
    kernels = {meta["name"]: law_kernel(meta["name"], P, G) for meta in metas}
    # the math library (codegen/mathlib.py) once, in symquad_io.c, for every law that calls it
    math_ops = {ins.op for k in kernels.values() for ins in k.body}
    files[f"{SRC_DIR}/symquad_internal.h"] = env.get_template("symquad_internal.h.j2").render(
        **common_ctx, math_decls=mathlib.declarations(math_ops))
    ek, rk, tk = esc_kernel(P), rc_kernel(P), thrust_kernel(P)
    files[f"{SRC_DIR}/symquad_io.c"] = env.get_template("symquad_io.c.j2").render(
        **common_ctx, io_header=["Input checks, ESC and RC mappings, collective thrust "
                                 "(symquad/laws/allocation.py, (2.27))."]
        + ops_lines(ek, tgt) + ops_lines(rk, tgt) + ops_lines(tk, tgt),
        norm_fast=norm_fast_bounds(), norm_margin_doc=f"2^-{NORM_MARGIN_LOG2} in |Q|^2",
        norm_exact=norm_exact_bounds(),
        pitch_code=c_printer.kernel_function(pitch_kernel(), out_types={"bad": "uint8_t"},
                                             flush_inputs=True),
        safe_k=0.25 / P.b, omega_max2=P.omega_max ** 2,
        esc_code=c_printer.kernel_function(ek), rc_code=c_printer.kernel_function(rk),
        rc=rc_tables(P),
        thrust_code=c_printer.kernel_function(tk), math_code=mathlib.source_for(math_ops, shared=True),
        runtime_code=runtime_source(tgt))
    law_t = env.get_template("law.c.j2")
    for meta in metas:
        k = kernels[meta["name"]]
        meta = dict(meta, **scale_meta(k, meta))
        code, extra = fuzzy_rules.kernel_c(k, with_library=False), []
        meta["omega_finite"] = False
        if G.backend == "fixed" and fixedpoint.supports(k):
            try:
                code, extra = fixedpoint.law_code(meta["name"], k, P, G, LIMITS, meta["ref_kind"])
            except fixedpoint.FixedError as exc:
                raise GenerateError(f"{G.path}: control.backend = fixed: {meta['name']}: {exc}") from None
            meta["omega_finite"] = fixedpoint.OMEGA_FINITE   # Ω from the √ table's bits
        files[f"{SRC_DIR}/symquad_{meta['name']}.c"] = law_t.render(
            **common_ctx, law=meta, kernel_name=k.name, kernel_code=code,
            state_in_place=state_in_place(k), guard=kernel_guard(meta["name"]),
            law_header=[f"{meta['name']}: {meta['title']}, thesis {meta['equations']}."]
            + ops_lines(k, tgt) + [wrapper_ops_line(meta)] + extra
            + ([f"symquad_{meta['name']}_step: {WCET_MARK}"] if tgt.family == "avr" else []))
    est_t = env.get_template("estimator.c.j2")
    for em in est_metas:
        k = estimator_c.kernel(em["name"], P, G)
        kcode, fx_header, fx = estimator_c.kernel_code(k), [], None
        if G.backend == "fixed" and fixed_estimator.supports(k):
            try:
                kcode, fx_header, _ = fixed_estimator.code(em["name"], P, G, LIMITS, tgt.costs)
            except fixedpoint.FixedError as exc:
                raise GenerateError(f"{G.path}: control.backend = fixed: {em['name']}: {exc}") from None
            fx = fixed_estimator.template_meta(em["name"], P, G)
        files[f"{SRC_DIR}/symquad_{em['name']}.c"] = est_t.render(
            **common_ctx, est=em, kernel_name=k.name, kernel_code=kcode, fixed=fx,
            in_place=estimator_c.writes_after_reads(k),
            est_header=[f"{em['name']}: {em['title']} ({em['references']}); symquad/estimators/"
                        f"{em['name']}.py."] + ops_lines(k, tgt) + fx_header
            + [f"symquad_{em['name']}_update: the kernel plus input checks on the bit patterns; "
               "|q|^2 in float (4 mul, 3 add) only on the error path"])
    centre_ppm = int(round(0.5 * (ppm_lo + ppm_hi)))
    outputs = esc_outputs(tgt)
    board = board_context(tgt, P, G) if has_board(tgt) else None
    if board is not None:
        for tpl, name in BOARD_FILES.items():
            files[name] = env.get_template(tpl).render(**common_ctx, b=board, estimator=G.estimation["default"])
    if tgt.family == "avr":
        files[tgt.firmware["main"]] = env.get_template("main.c.j2").render(
            **common_ctx, hover_ppm=hover_ppm, centre_ppm=centre_ppm, b=board, estimator=G.estimation["default"],
            tick=None if board is not None else tgt.timer_tick(G.rate_hz), outputs=outputs)
    files["Makefile"] = env.get_template("Makefile.j2").render(
        **common_ctx, src_dir=SRC_DIR,
        board_sources=[n for n in BOARD_FILES.values() if n.endswith(".c")] if board is not None else [])
    files["library.properties"] = env.get_template("library.properties.j2").render(
        **common_ctx, name=LIBRARY_NAME, sketch=SKETCH_NAME)
    if (tgt.templates / "sketch.ino.j2").is_file():
        period_us = 1e6 / float(G.rate_hz)
        if not period_us.is_integer():
            raise GenerateError(f"control rate {G.rate_hz} Hz: the sketch's micros() schedule needs a "
                                "whole number of microseconds per period")
        files[SKETCH] = env.get_template("sketch.ino.j2").render(
            **common_ctx, sketch=SKETCH_NAME, b=board, estimator=G.estimation["default"])
    if tgt.family == "avr":
        lines = wcet_lines(files, P, G, laws, tgt)
        for law in laws:
            name = f"{SRC_DIR}/symquad_{law}.c"
            files[name] = files[name].replace(WCET_MARK, lines[law])
    return dict(sorted(files.items()))


WCET_MARK = "@wcet_cycles@"        # where the bound goes in a law file's header (a comment)
_WCET: dict[str, dict] = {}


def wcet_lines(files: dict[str, str], P, G, laws, tgt) -> dict[str, str]:
    """Per law, the header line of its computed timing guarantee: ``wcet_cycles`` of the public
    step (:mod:`symquad.codegen.wcet`) on the law's object as this tree's Makefile compiles it,
    linked as the firmware links it; what it means at the target's clock.  The tree's files are
    compiled with the placeholder in the comment (the same machine code).  Cached per tree, cost
    table and analysis source, in the process and on disk (the user's cache folder); without
    the AVR toolchain or the target's cost table, or where the analysis finds no bound, the line
    says why there is no figure (generation does not fail for it)."""
    from . import avr, costtable, wcet
    if not costtable.path(tgt).is_file():
        return {law: f"wcet_cycles not computed (no cost table for the {tgt.name})" for law in laws}
    try:
        for tool in (tgt.cc, "avr-objdump", "avr-nm", "make"):
            avr.require(tool)
        cc = avr.run([tgt.cc, "--version"]).stdout.splitlines()[0]
    except avr.ToolchainError:
        return {law: "wcet_cycles not computed (the AVR toolchain is not installed: "
                     "`symquad bench --target avr --json` gives it)" for law in laws}
    h = hashlib.sha256()
    for part in (json.dumps(sorted(files.items())), costtable.path(tgt).read_text(encoding="utf-8"),
                 Path(wcet.__file__).read_text(encoding="utf-8"), cc, json.dumps(list(laws))):
        h.update(part.encode())
        h.update(b"\0")
    key = h.hexdigest()[:24]
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "symquad" / "wcet"
    got = _WCET.get(key)
    if got is None and (cache / f"{key}.json").is_file():
        got = json.loads((cache / f"{key}.json").read_text(encoding="utf-8"))
    if got is None:
        try:
            got = _compute_bounds(files, P, G, laws, tgt)
        except avr.ToolchainError:
            return {law: "wcet_cycles not computed (the AVR build of this tree failed)" for law in laws}
        except wcet.WcetError as exc:       # no static bound for this code: said, not guessed
            why = str(exc).split(": ", 1)[-1].splitlines()[0]
            return {law: f"wcet_cycles not computed (no static bound: {why})" for law in laws}
        try:
            cache.mkdir(parents=True, exist_ok=True)
            tmpf = cache / f"{key}.json.tmp{os.getpid()}"
            tmpf.write_text(json.dumps(got), encoding="utf-8")
            tmpf.replace(cache / f"{key}.json")
        except OSError:
            pass                        # a read-only cache folder: computed again next time
    _WCET[key] = got
    out = {}
    for law in laws:
        c = got[law]
        us = c / tgt.f_cpu * 1e6
        out[law] = (f"wcet_cycles {c} (the static bound over every input: symquad.codegen.wcet on this "
                    f"object, the {tgt.name}'s cost table of its soft-float routines; {us:,.0f} us at "
                    f"{tgt.f_cpu / 1e6:g} MHz, {100 * c * float(G.rate_hz) / tgt.f_cpu:.0f} % of the "
                    f"{G.rate_hz:g} Hz period, the step alone allows {int(tgt.f_cpu // c)} Hz)")
    return out


def _compute_bounds(files: dict[str, str], P, G, laws, tgt) -> dict[str, int]:
    """wcet_cycles of each law's step: the tree written to a scratch folder, its objects built by
    its Makefile, each law linked into the bench harness (one vector) and analysed."""
    from . import bench
    got = {}
    with tempfile.TemporaryDirectory(prefix="symquad-wcet-") as tmp:
        work = Path(tmp)
        fw = work / "fw"
        for name, text in files.items():
            (fw / name).parent.mkdir(parents=True, exist_ok=True)
            (fw / name).write_text(text, encoding="utf-8", newline="\n")
        objs = bench.firmware_objects(fw, work, laws, tgt)
        for law in laws:
            sub = work / law
            sub.mkdir()
            elf = bench.build_law_bench(law, fw, sub, bench.input_vectors(law, P, G, 1), G,
                                        target=tgt, objects=objs)
            got[law] = bench.wcet_bound(elf, f"symquad_{law}_step", tgt).cycles
    return got


RUNTIME_ASM = "fplib.S"      # a target's own soft-float routines (templates/), replacing avr-libc's


def runtime_source(tgt: targets_mod.Target) -> str:
    """The target's runtime routines (``templates/fplib.S``: IEEE-754 binary32 add,
    subtract, multiply, divide and square root bit-exact with the host's, worst case near the typical one) as C, a top-level
    ``__asm__`` block for the AVR compiler only: the block is emitted into symquad_io.c, so every
    image that links the library calls these routines instead of avr-libc's (the linker takes
    a symbol from an object before it searches libm); empty for a target without the file."""
    f = tgt.templates / RUNTIME_ASM
    if not f.is_file():
        return ""
    lines = f.read_text().splitlines()
    doc = [ln[1:].strip() for ln in lines if ln.startswith(";")]
    code = [ln for ln in lines if ln.strip() and not ln.startswith(";")]

    def lit(ln: str) -> str:
        return '"' + ln.replace("\\", "\\\\").replace('"', '\\"').replace("\t", "\\t") + '\\n"'
    return ("/* " + "\n * ".join(doc) + "\n * (codegen/targets/" + tgt.name + "/templates/" + RUNTIME_ASM
            + ") */\n#if defined(__AVR__)\n__asm__(\n" + "\n".join(lit(ln) for ln in code)
            + "\n);\n#endif\n")


def template_env(tgt: targets_mod.Target | None = None) -> jinja2.Environment:
    """The jinja2 environment of every template (strict, float literals as ``lit``): the
    target's own templates first, then the shared ones."""
    paths = ([str(tgt.templates)] if tgt is not None and tgt.templates.is_dir() else []) + [str(TEMPLATES)]
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(paths),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             autoescape=False)
    env.globals["lit"] = c_printer.float_literal
    return env


RATE_TOLERANCE = 1e-3       # the tick's period within 0.1 % of the dt the step is given
ESC_PERIOD_US = 2500        # main_avr.c.j2: ESC frame (pulse_max must fit in it)
def validate(P: params_mod.Params, G: gains_mod.Gains, laws=None,
             example_law: str = EXAMPLE_LAW, target: str = targets_mod.DEFAULT,
             budget: bool = True) -> None:
    """Every check of a build before anything is rendered or written; the first failure
    raises GenerateError with one line naming file, key and value."""
    pf, gf = P.path, G.path
    laws = _laws(laws)
    tgt = targets_mod.get(target)
    for law in laws:
        if law not in laws_mod.MODULES:
            raise GenerateError(f"unknown law {law!r}; expected one of {', '.join(laws_mod.LAWS)}")
    if example_law not in laws:
        raise GenerateError(f"example law {example_law!r} is not among the generated laws")
    for section, entries in P.raw.items():
        for key, q in entries.items():
            why = graph.f32_problem(q.value)
            if why:
                raise GenerateError(f"{pf}: {section}.{key} = {q.value!r} {why}")
    for name, q in P.derived.items():
        why = graph.f32_problem(q.value)
        if why:
            raise GenerateError(f"{pf}: derived {name} = {q.value!r} {why} (from the parameter file)")
    for section, entries in G.data.items():
        for key, val in entries.items():
            for v in (val if isinstance(val, tuple) else (val,)):
                if isinstance(v, str):
                    continue
                why = graph.f32_problem(v)
                if why:
                    raise GenerateError(f"{gf}: {section}.{key} = {v!r} {why}")
    # a vehicle that cannot hover or steer is refused by params.load (params.check_physical)
    rate = G.rate_hz
    where = f"{gf}: control.rate_hz = {rate!r}"
    if not float(rate).is_integer():
        raise GenerateError(f"{where}: must be a whole number of Hz (the firmware's timer constant "
                            f"and the sketch's period are integers)")
    dt = 1.0 / rate
    if not dt <= LIMITS["dt_max"]:
        raise GenerateError(f"{where}: dt = 1/rate_hz = {dt:g} s is above the step's limit "
                            f"dt_max = {LIMITS['dt_max']} s (every step would be rejected)")
    if has_board(tgt):
        div, internal = mpu_divider(tgt, rate)
        if div < 0:
            cfg = tgt.board["mpu6000"]["dlpf_cfg"]
            ok = sorted({internal // d for d in range(1, 257) if internal % d == 0 and internal // d >= 31})
            raise GenerateError(f"{where}: the MPU-6000 cannot sample at this rate with DLPF_CFG = {cfg} "
                                f"({internal} Hz / (1 + SMPLRT_DIV), SMPLRT_DIV 0..255; "
                                f"{tgt.folder.name}/target.toml [board.mpu6000]); rates: "
                                f"{', '.join(str(r) for r in ok if r <= 2000)} Hz")
        if budget:
            check_loop_budget(tgt, P, G, example_law, where)
    elif tgt.family == "avr":
        fw = tgt.firmware
        tick = tgt.timer_tick(rate)
        if not 2 <= tick["counts"] <= tick["max_counts"]:
            lo = tgt.f_cpu // fw["timer_prescaler"] // tick["max_counts"] + 1
            raise GenerateError(f"{where}: {fw['tick_timer']} of the {tgt.name} cannot tick at this "
                                f"rate (compare value {tick['top']} is outside 1..{tick['max_counts'] - 1}; "
                                f"rates from {lo} Hz)")
        if tick["rel_error"] > RATE_TOLERANCE:
            raise GenerateError(f"{where}: {fw['tick_timer']} ticks every {1e6 / tick['rate_hz']:.1f} us, "
                                f"not the step's dt = {dt * 1e6:.1f} us (more than {RATE_TOLERANCE:.1%} apart)")
    for key, limit, name in (("max_angle", LIMITS["tilt_max"], "tilt_max"),
                             ("max_yaw_angle", LIMITS["yaw_max"], "yaw_max")):
        v = P.get("rc", key)
        if not v <= limit:
            raise GenerateError(f"{pf}: rc.{key} = {v!r} rad: full stick would be a reference the "
                                f"step rejects (reference limit {name} = {limit} rad)")
    for section, key, why in estimator_c.check_gains(P, G, float(rate)):
        raise GenerateError(f"{gf}: {section}.{key} = {G[section][key]!r}: {why}")
    pmax = P.get("esc", "pulse_max")
    frame = tgt.firmware.get("esc_period_us", ESC_PERIOD_US)    # target.toml, where it says
    if not pmax < frame:
        raise GenerateError(f"{pf}: esc.pulse_max = {pmax!r} us does not fit in the ESC frame of "
                            f"{frame} us")


def loop_cycles(tgt, P, G, law: str) -> dict:
    """The worst case of one control step of the example firmware on the target, in cycles:
    the law's whole step, the estimator's update and the board's I/O (SPI burst read, sample
    conversion, PPM copy and stick mapping, the RC reference, arming, ESC pulses, the interrupts
    of one period), from target.toml [timing] (the maxima measured by `symquad bench` and the
    board's I/O bench) until a computed bound exists; a law or estimator without a measured
    figure counts with the operation-cost estimate of its kernel."""
    t = tgt.timing
    laws_max = t.get("law_step_max", {})
    if law in laws_max:
        lc, lsrc = int(laws_max[law]), "measured"
    else:
        lc, lsrc = law_kernel(law, P, G).estimated_cycles(tgt.costs), "estimated"
    est = G.estimation["default"]
    ests = t.get("estimator_update_max", {})
    if est in ests:
        ec, esrc = int(ests[est]), "measured"
    else:
        ec, esrc = estimator_c.kernel(est, P, G).estimated_cycles(tgt.costs), "estimated"
    io = int(t["board_io_max"])
    return {"law": lc, "law_source": lsrc, "estimator_name": est, "estimator": ec,
            "estimator_source": esrc, "io": io, "total": lc + ec + io}


def check_loop_budget(tgt, P, G, law: str, where: str) -> None:
    """Refuse a control rate whose period is shorter than the loop's worst case (loop_cycles)."""
    c = loop_cycles(tgt, P, G, law)
    period = tgt.f_cpu / float(G.rate_hz)
    if c["total"] > period:
        allowed = int(tgt.f_cpu // c["total"])
        est = f" + {c['estimator_name']} {c['estimator']:,} ({c['estimator_source']})"
        raise GenerateError(f"{where}: the example firmware's worst step ({law} {c['law']:,} ({c['law_source']})"
                            f"{est} + board I/O {c['io']:,} = {c['total']:,} cycles) does not fit the "
                            f"{period:,.0f} cycles of a period on the {tgt.name}; this loop allows at "
                            f"most {allowed} Hz")


def _is_symquad_description(path: Path) -> bool:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (isinstance(d, dict) and isinstance(d.get("generator"), dict)
            and d["generator"].get("name") == "symquad" and "description_hash" in d
            and "laws" in d)


def _is_generated_tree(out: Path) -> bool:
    """A folder generate() may replace: empty, or holding a symquad build description."""
    return not any(out.iterdir()) or _is_symquad_description(out / "build.json")


def _renameat2_exchange():
    """The Linux renameat2(RENAME_EXCHANGE) call (atomic swap of two folders), or None."""
    import ctypes
    import ctypes.util
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]

    def exchange(a: Path, b: Path) -> bool:
        AT_FDCWD, RENAME_EXCHANGE = -100, 2
        if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
            return True
        return False   # not supported by this file system: the caller falls back
    return exchange


LOCK_TIMEOUT_S = 120.0


class _Lock:
    """An exclusive fcntl lock on ``.NAME.lock`` beside the output folder: concurrent runs
    on one folder wait for each other (GenerateError after LOCK_TIMEOUT_S).  ``release(remove=
    True)`` unlinks the lock file while still holding it (a refused run leaves nothing beside
    the folder); a waiter that then gets the lock of the unlinked file sees that the path no
    longer names it and takes the lock again on the path's current file."""

    def __init__(self, out: Path):
        self.path = out.parent / f".{out.name}.lock"
        self.created = False

    def __enter__(self):
        import fcntl
        import time
        t0 = time.monotonic()
        while True:
            existed = self.path.exists()
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            while True:
                try:
                    fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() - t0 > LOCK_TIMEOUT_S:
                        os.close(self.fd)
                        raise GenerateError(f"{self.path}: another `symquad generate` has held this "
                                            f"lock for {LOCK_TIMEOUT_S:.0f} s; giving up") from None
                    time.sleep(0.05)
            try:
                same = os.stat(self.path).st_ino == os.fstat(self.fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.created = not existed
                return self
            os.close(self.fd)            # removed by the run that held it: lock the new one

    def release(self, remove: bool = False) -> None:
        import fcntl
        if remove:
            with contextlib.suppress(OSError):
                self.path.unlink()
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)

    def __exit__(self, *exc):
        self.release()


def _recover(out: Path, new: Path, old: Path) -> None:
    """Leftovers of a run killed part-way: put the old tree back if the folder is missing,
    then remove every leftover (also the per-process names of earlier versions)."""
    if not out.exists() and old.is_dir() and _is_generated_tree(old):
        old.rename(out)
    leftovers = [new, old] + sorted(out.parent.glob(f".{out.name}.tmp-*")) + \
        sorted(out.parent.glob(f".{out.name}.old-*"))
    for d in leftovers:
        if d.is_dir() and not d.is_symlink() and _is_generated_tree(d):
            shutil.rmtree(d)
        elif d.is_dir() and not d.is_symlink():
            # a partly written tree has no build.json yet (written last): only our file names
            if all(p.name in _tree_names() for p in d.iterdir()):
                shutil.rmtree(d)


def user_files(out: Path, files) -> list[str]:
    """What the folder holds that this generation does not write (README "Files symquad did
    not write"): a user's notes, ``make``'s ``build/``, files of other tools.  Relative POSIX
    paths of files and symbolic links (and of empty folders), sorted; generate() carries them
    into the new tree unchanged, ``--check`` does not count them as stale."""
    out = Path(out)
    if not out.is_dir():
        return []
    names = set(files)
    dirs = {"/".join(n.split("/")[:i]) for n in names for i in range(1, n.count("/") + 1)}
    found = []
    for root, subdirs, filenames in os.walk(out):
        rel_root = Path(root).relative_to(out).as_posix()
        rel = (lambda n: n) if rel_root == "." else (lambda n: f"{rel_root}/{n}")
        for d in list(subdirs):
            p = Path(root) / d
            if p.is_symlink():                       # not followed: carried as a link
                subdirs.remove(d)
                found.append(rel(d))
            elif not any(p.iterdir()) and rel(d) not in dirs:
                found.append(rel(d) + "/")
        found += [rel(f) for f in filenames if rel(f) not in names]
    return sorted(found)


def _carry_user_files(out: Path, new: Path, kept: list[str], files) -> None:
    """Copy the user's files of ``out`` into the new tree ``new`` (metadata and links kept)."""
    names = set(files)
    dirs = {"/".join(n.split("/")[:i]) for n in names for i in range(1, n.count("/") + 1)}
    clash = [k for k in kept if k.rstrip("/") in dirs or k.rstrip("/") in names]
    if clash:
        raise GenerateError(f"{out}: {', '.join(clash)} stand(s) where the generated tree needs "
                            "a folder; move it away and run again")
    for k in kept:
        src_p, dst_p = out / k.rstrip("/"), new / k.rstrip("/")
        dst_p.parent.mkdir(parents=True, exist_ok=True)
        if k.endswith("/"):
            dst_p.mkdir(exist_ok=True)
        elif src_p.is_symlink():
            os.symlink(os.readlink(src_p), dst_p)
        else:
            shutil.copy2(src_p, dst_p)


def _tree_names() -> set[str]:
    """The top-level names of a generated tree (files and folders)."""
    return {n.split("/")[0] for n in FILES}


def generate(out_dir: str | Path = DEFAULT_OUT, params_path=None, gains_path=None,
             laws=None, example_law: str = EXAMPLE_LAW, target: str = targets_mod.DEFAULT,
             gains: gains_mod.Gains | None = None, budget: bool = True) -> dict[str, str]:
    """Validate, render and write the tree.  The new tree is written beside the target
    (``.NAME.new``) and swapped in; a run killed at any point leaves the old or the new
    tree in place (the next run cleans up); concurrent runs are serialised by a lock."""
    out = Path(out_dir).resolve()
    P = params_mod.load(params_path)
    G = gains if gains is not None else gains_mod.load(gains_path)
    laws = _laws(laws)
    validate(P, G, laws, example_law, target, budget=budget)
    files = render(P, G, laws, example_law, target, budget=budget)
    if not out.parent.is_dir():
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise GenerateError(f"{out.parent}: cannot create the output's parent folder "
                                f"({exc.strerror})") from None
    new = out.parent / f".{out.name}.new"
    old = out.parent / f".{out.name}.old"
    try:
        lock = _Lock(out)
        lock.__enter__()
    except OSError as exc:
        raise GenerateError(f"{out.parent}: cannot create the lock file ({exc.strerror})") from None
    wrote = False
    try:
        _recover(out, new, old)
        if out.exists() and (out.is_symlink() or not out.is_dir() or not _is_generated_tree(out)):
            raise GenerateError(f"{out}: exists and is not a symquad firmware tree (no symquad "
                                "build.json); refusing to replace it")
        kept = user_files(out, files)
        wrote = True
        try:
            new.mkdir()
            _carry_user_files(out, new, kept, files)
            # build.json last: a folder with it is complete
            for name in sorted(files, key=lambda n: n == "build.json"):
                (new / name).parent.mkdir(parents=True, exist_ok=True)
                (new / name).write_text(files[name], encoding="utf-8", newline="\n")
            exchange = _renameat2_exchange() if out.exists() else None
            if exchange is not None and exchange(new, out):
                shutil.rmtree(new)          # now the old tree
            else:
                if out.exists():
                    out.rename(old)
                new.rename(out)
                shutil.rmtree(old, ignore_errors=True)
        except BaseException:
            if old.exists() and not out.exists():
                old.rename(out)
            shutil.rmtree(new, ignore_errors=True)
            raise
    finally:
        # a refused run leaves nothing beside the folder (not even the lock file it created)
        lock.release(remove=not wrote and lock.created)
    return files


def stale_files(out_dir: str | Path = DEFAULT_OUT, params_path=None, gains_path=None,
                laws=None, example_law: str = EXAMPLE_LAW,
                target: str = targets_mod.DEFAULT, gains: gains_mod.Gains | None = None) -> list[str]:
    """Files of the tree that differ from a fresh rendering (missing or changed).  Files
    symquad does not write (:func:`user_files`) are not part of the tree and are not stale.
    A folder that is not a symquad tree (missing, or without a symquad ``build.json``) raises
    GenerateError: it is not stale, it is something else."""
    out = Path(out_dir)
    files = render(params_mod.load(params_path), gains if gains is not None else gains_mod.load(gains_path),
                   laws, example_law, target)
    if not out.is_dir():
        raise GenerateError(f"{out}: {'is not a folder' if out.exists() else 'does not exist'}; "
                            "nothing to check (run `symquad generate`)")
    if not _is_symquad_description(out / "build.json"):
        raise GenerateError(f"{out}: is not a symquad firmware tree (no symquad build.json); "
                            "nothing to check")
    return sorted(n for n, text in files.items()
                  if not (out / n).is_file() or (out / n).read_text(encoding="utf-8") != text)
