"""Processor in the loop: the firmware image ``make`` builds, run cycle by cycle in simavr
against a model of the APM 2.6 board, closed through the plant (``symquad pil``).

The board model is C on libsimavr (``codegen/pil/``: one unit per peripheral, as MK404
models a printer board) — the MPU-6000 SPI slave and its data-ready line on INT6/PE6, the
receiver's PPM train on ICP5/PL1, the ESC pulse widths on the output pins, UART0 — linked
with the plant of the compiled closed loop (``compiled.plant_function``, CasADi C), the
truth of the IMU (``imu.truth_expr``) and the MPU-6000 model ``codegen/sim/sim_imu.c``
unchanged.  It is compiled with the host's cc against libsimavr on first use and cached by
the hash of its sources.

A run: power on with the vehicle held still on a stand at the scenario's initial attitude
(the firmware calibrates its gyros and its estimator converges), the sticks at throttle low
and centred; after the gyro calibration (``gesture_at``) the arming gesture (throttle low +
yaw right) until the firmware arms (its first ESC pulse above the minimum) or
``GESTURE_MAX_S`` has passed; then the flight sticks, and at the MPU-6000's first sample
instant ``RELEASE_AFTER_S`` later the vehicle is let go (just before that sample: the flight's
t = 0 is a sample instant, as in ``simulate``): the metrics of ``simulate`` are computed on the
plant from that instant,
at the control period's grid, for the flight's duration; the faults of a scenario count from
the release too.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np

from . import closedloop as cl
from . import compiled
from . import imu as imu_mod
from . import params as params_mod

PIL_DIR = Path(__file__).resolve().parent.parent / "codegen" / "pil"
if not PIL_DIR.is_dir():   # installed: symquad/codegen is the codegen folder
    PIL_DIR = Path(__file__).resolve().parent / "codegen" / "pil"
BOARD_SOURCES = ("board.h", "spi_clock.h", "spi_clock.c", "mpu6000.h", "mpu6000.c", "ppm.h",
                 "ppm.c", "esc.h", "esc.c", "serial.h", "serial.c", "pil_main.c")
"""The board model's C (codegen/pil/)."""
SIMAVR_INCLUDE = Path("/usr/include/simavr")
AVR_IO_HEADER = Path("/usr/lib/avr/include/avr/iom2560.h")
APT_HINT = "install the Debian packages as root: apt-get install -y simavr libsimavr-dev gcc-avr avr-libc"

STARTUP_S = 0.5           # power-on to the first samples, and a margin after the calibration


def gesture_at(tgt, rate_hz: float) -> float:
    """When the arming gesture starts: after the gyro calibration the target's board
    declares ([board.mpu6000] calibration_samples at the control rate) and STARTUP_S."""
    n = float(tgt.board.get("mpu6000", {}).get("calibration_samples", 0))
    return STARTUP_S + n / rate_hz
ARM_HOLD_S = 2.0          # the issue: throttle low + yaw right held 2 s
GESTURE_MAX_S = 3.0       # the gesture is held until the firmware arms, at most this long
RELEASE_AFTER_S = 0.05    # the flight sticks reach the firmware (two PPM frames) before release
PPM_FRAME_S = 0.0225      # 8 channels of at most 2.1 ms + a sync gap of at least 4 ms
PPM_CHANNELS = 8
RC_MAP = ("roll", "pitch", "throttle", "yaw")
"""PPM channels 1-4 as ArduCopter maps them (RCMAP_ROLL 1, PITCH 2, THROTTLE 3, YAW 4);
channels 5-8 sit at their minimum.  A target.toml [firmware] rc_map overrides it."""
SCENARIO_KEYS = {"initial_euler", "sticks", "ppm_stop_s", "imu_dead_s", "who_am_i", "duration_s"}


class PilError(RuntimeError):
    pass


def _cache() -> Path:
    d = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "symquad"
    d.mkdir(parents=True, exist_ok=True)
    return d


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise PilError(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stdout[-2000:]}{r.stderr[-4000:]}")
    return r


# -- the board model -----------------------------------------------------------------------
def plant_c() -> str:
    """plant_rk4 (the compiled closed loop's plant), plant_truth(x, Omega, p) -> (omega_b,
    f_b) of imu.truth_expr and plant_rest(x, p) -> f_b at rest (R^T g z), one CasADi file."""
    import casadi as ca
    from . import attitude as att
    x = ca.SX.sym("x", 13)
    om = ca.SX.sym("Omega", 4)
    p = ca.SX.sym("p", len(compiled.PLANT_PARAMS))
    P = {n: p[i] for i, n in enumerate(compiled.PLANT_PARAMS)}
    w_b, f_b = imu_mod.truth_expr(x, om, P)
    from .ops import CASADI
    R = att.quaternion_to_rotation(x[6:10], CASADI)
    rest = R.T @ ca.vertcat(0, 0, P["g"])
    fns = [compiled.plant_function(), ca.Function("plant_truth", [x, om, p], [w_b, f_b]),
           ca.Function("plant_rest", [x, p], [rest])]
    main = (PIL_DIR / "pil_main.c").read_text()
    w = int(re.search(r"#define PIL_PLANT_W (\d+)", main)[1])
    iw = int(re.search(r"#define PIL_PLANT_IW (\d+)", main)[1])
    n_p = int(re.search(r"#define N_PARAMS (\d+)", main)[1])
    if n_p != len(compiled.PLANT_PARAMS):
        raise PilError(f"pil_main.c's N_PARAMS {n_p} is not len(compiled.PLANT_PARAMS) = "
                       f"{len(compiled.PLANT_PARAMS)}")
    for fn in fns:
        if fn.sz_w() > w or fn.sz_iw() > iw:
            raise PilError(f"{fn.name()}: work sizes {fn.sz_w()}, {fn.sz_iw()} exceed pil_main.c's "
                           f"PIL_PLANT_W {w}, PIL_PLANT_IW {iw}")
    return compiled.casadi_source("pil_plant.c", fns)


def board_executable() -> Path:
    """Build (once per source hash) the board model runner ``pil_board``."""
    if not (SIMAVR_INCLUDE / "sim_avr.h").is_file():
        raise PilError(f"libsimavr headers not found: {APT_HINT}")
    srcs = {n: (PIL_DIR / n).read_text() for n in BOARD_SOURCES}
    srcs.update({n: (imu_mod.SIM_DIR / n).read_text() for n in imu_mod.SOURCES})
    srcs["pil_plant.c"] = plant_c()
    flags = ["-std=gnu99", "-O2", "-Wall", "-Wextra", "-ffp-contract=off"]
    key = compiled.source_key(flags, srcs)
    exe = _cache() / f"pil_board-{key}"
    if exe.is_file():
        return exe
    import tempfile
    with tempfile.TemporaryDirectory(prefix="symquad-pil-") as d:
        for n, t in srcs.items():
            (Path(d) / n).write_text(t)
        tmp = exe.with_suffix(f".tmp{os.getpid()}")
        # the CasADi plant is generated double code: compiled without the warning flags
        plant_o = str(Path(d) / "pil_plant.o")
        _run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-c", "-o", plant_o, str(Path(d) / "pil_plant.c")])
        cfiles = [str(Path(d) / n) for n in sorted(srcs) if n.endswith(".c") and n != "pil_plant.c"]
        _run(["cc", *flags, f"-I{SIMAVR_INCLUDE}", f"-I{d}", "-o", str(tmp), *cfiles, plant_o,
              "-lsimavr", "-lm"])
        tmp.replace(exe)
    return exe


def io_address(name: str) -> int:
    """The data-space address of an ATmega2560 I/O register (avr-libc's iom2560.h)."""
    if not AVR_IO_HEADER.is_file():
        raise PilError(f"{AVR_IO_HEADER} not found: {APT_HINT}")
    m = re.search(rf"#define\s+{re.escape(name)}\s+_SFR_(MEM|IO)(8|16)\s*\((0x[0-9A-Fa-f]+)\)",
                  AVR_IO_HEADER.read_text())
    if not m:
        raise PilError(f"{AVR_IO_HEADER}: no register {name}")
    return int(m[3], 16) + (0x20 if m[1] == "IO" else 0)


# -- the firmware image --------------------------------------------------------------------
def firmware_elf(fw: Path | str = "firmware_out") -> Path:
    """``make -C fw`` into a build folder of the cache keyed by the tree's sources: the
    unmodified image of the committed (or any generated) firmware tree."""
    fw = Path(fw).resolve()
    if not (fw / "Makefile").is_file():
        raise PilError(f"{fw}: no Makefile (a firmware tree of `symquad generate` expected)")
    h = hashlib.sha256()
    for f in sorted(fw.rglob("*")):
        if f.is_file() and "build" not in f.relative_to(fw).parts and f.suffix in (".c", ".h", "") \
                or f.name == "Makefile":
            h.update(str(f.relative_to(fw)).encode() + b"\0" + f.read_bytes())
    build = _cache() / f"fw-{h.hexdigest()[:16]}"
    elf = build / "symquad.elf"
    if not elf.is_file():
        _run(["make", "-s", "-C", str(fw), f"BUILD={build}", str(elf)])
    return elf


def elf_sizes(elf: Path) -> dict[str, int]:
    from .codegen import avr
    s = avr.section_sizes(elf)
    return {"flash_bytes": s["text"] + s["data"], "sram_bytes": s["data"] + s["bss"]}


# -- scenarios -----------------------------------------------------------------------------
@dataclasses.dataclass
class Scenario:
    """What the pilot and the world do: the initial attitude the vehicle is held at, the
    flight sticks (t after release, throttle 0..1 or None for hover, roll, pitch, yaw in
    -1..1 from the channel's shortest to its longest pulse: yaw +1 is the pilot's right),
    faults (times from the release)."""
    name: str
    initial_euler: tuple
    sticks: list
    reference: str | None          # closedloop scenario the metrics compare with
    ppm_stop_s: float = -1.0
    imu_dead_s: float = -1.0
    who_am_i: int = 0x68
    duration_s: float | None = None


def builtin_scenario(name: str, duration: float, P, tgt=None) -> Scenario:
    """regulate: held at the thesis' initial attitude, sticks centred; sine: level, the sine
    references of closedloop as stick inputs (the RC map's angles, reversed sticks
    reversed), every millisecond.  The stick yaw is the reference's relative to the heading
    the vehicle stands at while the firmware calibrates (closedloop.relative_to_heading): the
    image's estimator starts there with yaw 0, as `simulate --estimator`'s does, so both fly
    the same inertial reference and the metrics compare."""
    from . import attitude as att
    from .codegen import targets
    rev = _rc_map(tgt or targets.get("atmega2560"))[1]
    a = P.get("rc", "max_angle"), P.get("rc", "max_angle"), P.get("rc", "max_yaw_angle")
    sign = [-1.0 if n in rev else 1.0 for n in ("roll", "pitch", "yaw")]

    def stick(eta, x0):
        rel = cl.relative_to_heading(eta, float(att.heading(att.euler_to_quaternion(*x0))))
        return [sign[i] * float(rel[i]) / a[i] for i in range(3)]
    if name == "regulate":
        x0 = tuple(cl.INITIAL_ETA)
        return Scenario("regulate", x0, [(0.0, None, *stick((0.0, 0.0, 0.0), x0))], "regulate")
    if name == "sine":
        x0 = (0.0, 0.0, 0.0)
        sticks = []
        for t in np.arange(0.0, duration + 1e-9, 1e-3):
            sticks.append((float(t), None, *stick(cl.reference("sine", float(t))[0], x0)))
        return Scenario("sine", x0, sticks, "sine")
    raise PilError(f"unknown scenario {name!r}")


def load_scenario(path: str) -> Scenario:
    """A scenario file (TOML or JSON): initial_euler = [r, p, y] (rad), sticks = [[t, throttle
    (0..1, or "hover"), roll, pitch, yaw (-1..1: shortest to longest pulse, yaw +1 = right)],
    ...] from the release, and optional faults
    ppm_stop_s, imu_dead_s (s of flight time, from the release), who_am_i, duration_s."""
    p = Path(path)
    if not p.is_file():
        raise PilError(f"--scenario: {path}: no such file (or one of regulate, sine)")
    try:
        if p.suffix == ".json":
            d = json.loads(p.read_text())
        else:
            import tomllib
            d = tomllib.loads(p.read_text())
    except (ValueError, OSError) as e:
        raise PilError(f"{path}: {e}") from None
    for k in d:
        if k not in SCENARIO_KEYS:
            raise PilError(f"{path}: unknown key {k!r}; expected one of {', '.join(sorted(SCENARIO_KEYS))}")
    eta = d.get("initial_euler", [0.0, 0.0, 0.0])
    if not (isinstance(eta, list) and len(eta) == 3 and all(_finite(v) and abs(v) < 1.2 for v in eta)):
        raise PilError(f"{path}: initial_euler must be 3 angles of magnitude below 1.2 rad, got {eta!r}")
    sticks = []
    for i, row in enumerate(d.get("sticks", [[0.0, "hover", 0.0, 0.0, 0.0]])):
        if not (isinstance(row, list) and len(row) == 5):
            raise PilError(f"{path}: sticks[{i}] must be [t, throttle, roll, pitch, yaw], got {row!r}")
        t, thr, *axes = row
        if not (_finite(t) and t >= 0 and (not sticks or t >= sticks[-1][0])):
            raise PilError(f"{path}: sticks[{i}]: t must be >= 0 and not decrease, got {t!r}")
        if thr != "hover" and not (_finite(thr) and 0 <= thr <= 1):
            raise PilError(f"{path}: sticks[{i}]: throttle must be in [0, 1] or \"hover\", got {thr!r}")
        if not all(_finite(v) and -1 <= v <= 1 for v in axes):
            raise PilError(f"{path}: sticks[{i}]: roll, pitch, yaw must be in [-1, 1], got {axes!r}")
        sticks.append((float(t), None if thr == "hover" else float(thr), *map(float, axes)))
    faults = {}
    for k in ("ppm_stop_s", "imu_dead_s"):
        v = d.get(k, -1.0)
        if not (_finite(v) and (v >= 0 or v == -1.0)):
            raise PilError(f"{path}: {k} must be a time >= 0 s, got {v!r}")
        faults[k] = float(v)
    who = d.get("who_am_i", 0x68)
    if not (isinstance(who, int) and 0 <= who <= 255):
        raise PilError(f"{path}: who_am_i must be a byte, got {who!r}")
    dur = d.get("duration_s")
    if dur is not None and not (_finite(dur) and dur > 0):
        raise PilError(f"{path}: duration_s must be > 0, got {dur!r}")
    return Scenario(p.stem, tuple(map(float, eta)), sticks, None, faults["ppm_stop_s"],
                    faults["imu_dead_s"], who, dur)


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# -- a run ---------------------------------------------------------------------------------
def _rc_map(tgt) -> tuple[dict, set]:
    """stick -> PPM channel (0-based) and the reversed sticks, from the target's [board.ppm]
    (ArduCopter's RCMAP default when the target has none)."""
    ppm = tgt.board.get("ppm", {})
    m = {c: int(ppm.get(c, RC_MAP.index(c) + 1)) - 1 for c in RC_MAP}
    if sorted(m.values()) != sorted(set(m.values())) or not all(0 <= v < PPM_CHANNELS for v in m.values()):
        raise PilError(f"target {tgt.name}: [board.ppm] must give {', '.join(RC_MAP)} distinct channels "
                       f"1..{PPM_CHANNELS}, got {m!r}")
    return m, set(ppm.get("reversed", ()))


def _esc_pins(tgt) -> tuple[list[str], list[str], list[int]]:
    """Per motor of the mixing (3.8): the output pin, its compare unit ("1B" of OCR1B) and
    the compare register's low-byte address, from the target's [firmware] esc table."""
    from .codegen import generate
    rows = sorted(generate.esc_outputs(tgt), key=lambda r: r[0])
    if [r[0] for r in rows] != [1, 2, 3, 4]:
        raise PilError(f"target {tgt.name}: [firmware] esc must list motors 1-4, got {[r[0] for r in rows]}")
    for r in rows:
        if not re.fullmatch(r"OCR[1345][ABC]", str(r[1])):
            raise PilError(f"target {tgt.name}: [firmware] esc: {r[1]!r} is not a 16-bit timer's compare register")
    return [str(r[2]) for r in rows], [str(r[1])[3:] for r in rows], [io_address(f"{r[1]}L") for r in rows]


def _ppm_us(P, throttle: float, roll: float, pitch: float, yaw: float, rc_map) -> list[float]:
    """The 8 PPM channels (us) of stick positions (throttle 0..1, the others -1..1 from the
    shortest to the longest pulse); unmapped channels at the minimum.  Whole microseconds (a
    receiver's resolution, rounded half up): Timer5 measures each as exactly twice as many
    0.5 us ticks, and the decoder's frame holds it unchanged (board_frames)."""
    chan, _ = rc_map
    lo, hi = P.get("rc", "ppm_min"), P.get("rc", "ppm_max")
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    v = {"throttle": lo + throttle * (hi - lo)}
    for name, s in (("roll", roll), ("pitch", pitch), ("yaw", yaw)):
        v[name] = mid + s * half
    out = [float(math.floor(lo + 0.5))] * PPM_CHANNELS
    for name, c in chan.items():
        out[c] = float(math.floor(v[name] + 0.5))
    return out


def hover_throttle(P) -> float:
    """The throttle stick that asks for the hover thrust m g (the RC map's U1 = throttle x
    thrust_total, generate.rc_kernel)."""
    pd = P.model_dict()
    return pd["mass"] * pd["g"] / P.derived["thrust_total"].value


def config_text(*, elf, scenario: Scenario, duration, rate_hz, seed, P, tgt, motor_tau=0.0,
                plant=None, gesture: bool = True) -> str:
    """The board model's configuration file for one run."""
    pd = P.plant_dict()
    plant = plant if plant is not None else [pd[k] for k in compiled.PLANT_PARAMS]
    pins, oc, ocr = _esc_pins(tgt)
    T = 1.0 / rate_hz
    h = T / cl.plant_substeps(rate_hz)
    from . import sim
    x0 = sim.initial_state(scenario.initial_euler)
    t_g = gesture_at(tgt, rate_hz)
    # the release waits for the next sample instant: at most a period more
    total = (t_g + GESTURE_MAX_S + RELEASE_AFTER_S + T + duration) if gesture else duration
    lines = [f"elf {elf}", f"mcu {tgt.simulator['mcu']}", f"f_cpu {tgt.f_cpu}",
             f"duration_s {total!r}", f"flight_s {float(duration)!r}", f"plant_h_s {h!r}",
             f"motor_tau_s {float(motor_tau)!r}",
             f"omega_max {pd['omega_max']!r}", "omega0 0.0",
             f"esc_pulse_us {P.get('esc', 'pulse_min')!r} {P.get('esc', 'pulse_max')!r}",
             f"record_T_s {T!r}", f"who_am_i {scenario.who_am_i}",
             f"imu_dead_at_s {scenario.imu_dead_s!r}", f"ppm_stop_at_s {scenario.ppm_stop_s!r}",
             f"gesture_at_s {t_g if gesture else -1.0!r}", f"gesture_max_s {GESTURE_MAX_S!r}",
             f"release_after_s {RELEASE_AFTER_S!r}", f"ppm_frame_s {PPM_FRAME_S!r}",
             f"ppm_channels {PPM_CHANNELS}", "ppm_pin PL1", "esc_pins " + " ".join(pins),
             "esc_oc " + " ".join(oc),
             "esc_ocr " + " ".join(hex(a) for a in ocr),
             "plant_params " + " ".join(repr(float(v)) for v in plant),
             "x0 " + " ".join(repr(float(v)) for v in x0),
             "imu_params " + " ".join(repr(float(v)) for v in imu_mod.param_array(P, rate_hz)),
             f"imu_seed {int(seed)}"]
    pre, flight = stick_segments(scenario, P, tgt, rate_hz)
    for t, us in pre:
        lines.append(f"pre {t!r} " + " ".join(f"{v:.3f}" for v in us))
    for t, us in flight:
        lines.append(f"flight {t!r} " + " ".join(f"{v:.3f}" for v in us))
    return "\n".join(lines) + "\n"


def stick_segments(scenario: Scenario, P, tgt, rate_hz: float) -> tuple[list, list]:
    """The receiver's channels (us) over time: before the switch (absolute t: sticks low and
    centred, from gesture_at the arming gesture, throttle low + yaw right, the longest yaw
    pulse) and after it (flight t from the release: the scenario's sticks, "hover" the hover
    throttle)."""
    rc_map = _rc_map(tgt)
    hov = hover_throttle(P)
    pre = [(0.0, _ppm_us(P, 0.0, 0.0, 0.0, 0.0, rc_map)),
           (gesture_at(tgt, rate_hz), _ppm_us(P, 0.0, 0.0, 0.0, 1.0, rc_map))]
    flight = [(t, _ppm_us(P, hov if thr is None else thr, r, p_, y, rc_map))
              for t, thr, r, p_, y in scenario.sticks]
    return pre, flight


PPM_FIRST_FRAME_S = 1e-3
"""The receiver's first frame after power-on (codegen/pil/ppm.c)."""


def board_timeline(tr: "Trace", rate_hz: float, P, tgt) -> dict:
    """The board's timeline of one PIL run, in the sweep loop's board model's terms
    (compiled.BOARD_CONFIG): the MPU-6000 samples before the firmware's first burst read,
    the samples it read on the stand before the release and the last of them it ran the law
    on, the ESC's frame, the phase of its BOTTOMs against the release (the flight's t = 0, a
    sample instant), the mean time from a sample to the loop's last compare write and each
    step's time from its sample to each motor's own compare write (the board code stores the
    four one after another: a timer's BOTTOM may fall between them); plus the cycles
    board_frames needs."""
    f = tr.f_cpu
    pc = int(round(f / rate_hz))
    s0 = int(tr.ctl[0, 1])                         # the first sample the firmware read
    rel = int(tr.events["release_cycle"])
    idx = lambda c: int(round((c - s0) / pc))      # noqa: E731  (the sample grid from it)
    if (rel - s0) % pc:
        raise PilError(f"the release at cycle {rel} is not a sample instant of the grid from {s0}")
    first = int(tr.events["samples_at_first_burst"]) - 1
    n_read = idx(rel)
    # the first step the law ran on: its first compare write off the stop pulse
    law_at = tr.events.get("law_write_cycle")
    n_armed = 0 if law_at is None else idx(rel) - int((law_at - s0) // pc)
    frame = tgt.firmware["esc_period_us"] * 1e-6
    fc = int(round(frame * f))
    phase = {}
    for ch in range(4):              # motor ch + 1's timer: its pulses start at its BOTTOMs
        p0 = tr.pulses[(tr.pulses[:, 0] == ch) & (tr.pulses[:, 1] >= rel)]
        phase[f"esc_phase_{ch + 1}"] = float(((int(p0[0, 1]) - rel) % fc) / f) if len(p0) else 0.0
    c = tr.ctl
    after = c[:-1, 1] >= rel
    loop = (c[1:, 3] - c[:-1, 1])[after]
    # each step's compare write of each motor after its sample, from the first armed step
    k_of = np.rint((c[:-1, 1] - rel) / pc).astype(np.int64)
    steps = {int(k): [float((w - d) / f) for w in ws] for k, ws, d in zip(k_of, c[1:, 4:8], c[:-1, 1])}
    mean = [float(loop.mean() / f) if len(loop) else 0.0] * 4
    latency = [steps.get(k, mean) for k in range(-n_armed, int(k_of.max()) + 1)] if len(k_of) else []
    return {"n_skip": first, "n_read": n_read, "n_armed": n_armed, "pil_seed": 1,
            "step_latency": latency,
            "esc_omega_max": float(P.model_dict()["omega_max"]), "esc_period": frame,
            **phase, "esc_latency": float(loop.mean() / f) if len(loop) else 0.0,
            "rc": 1, "f_cpu": f, "rate_hz": rate_hz, "release_cycle": rel,
            "switch_cycle": int(tr.events["switch_cycle"]),
            "release_nominal_cycle": int(round((tr.events["switch_cycle"] / f + RELEASE_AFTER_S) * f))}


def board_inputs(timeline: dict, scenario, duration: float, P=None, tgt=None, **off) -> dict:
    """The board model of `simulate --compiled --estimator` (sweep.simulate_compiled's
    ``board``) that sees what the PIL run of ``timeline`` saw; ``off``: effects left out
    (stand, esc_quant, esc_timing, rc, pil_seed, step_latency = True), for the
    decomposition."""
    from .codegen import targets
    P = P if P is not None else params_mod.load()
    tgt = tgt or targets.get("atmega2560")
    sc = scenario if isinstance(scenario, Scenario) else builtin_scenario(scenario, duration, P, tgt)
    cfg = {k: timeline[k] for k in compiled.BOARD_CONFIG}
    if off.get("stand"):
        cfg.update(n_skip=0, n_read=0, n_armed=0)
    if off.get("esc_quant"):
        cfg["esc_omega_max"] = 0.0
    if off.get("esc_timing"):
        cfg["esc_period"] = 0.0
    if off.get("rc"):
        cfg["rc"] = 0
    if off.get("pil_seed"):
        cfg["pil_seed"] = 0
    n = int(round(duration * timeline["rate_hz"]))
    frames = board_frames(dict(timeline, n_armed=cfg["n_armed"]), sc, n, P, tgt) if cfg["rc"] else None
    lat = None if off.get("step_latency") or off.get("stand") else timeline.get("step_latency")
    return {"config": cfg, "frames": frames, "latency": lat}


def board_frames(timeline: dict, scenario: Scenario, n_steps: int, P, tgt) -> np.ndarray:
    """The receiver's frame (us, compiled.board_ppm_channels() wide) the firmware holds at each
    step from the first armed one (flight steps -n_armed .. n_steps - 1): the frame whose
    sync (the next frame's first rising edge) came before the step's sample.  A frame's
    channels are the sticks at its start (codegen/pil/ppm.c): the gesture's before the switch,
    the scenario's after it at the frame's time from the release (the nominal release until it
    happened, as the board model)."""
    from . import compiled
    f = timeline["f_cpu"]
    pc = int(round(f / timeline["rate_hz"]))
    a0 = int(round(PPM_FIRST_FRAME_S * f))
    fc = int(round(PPM_FRAME_S * f))
    rel, sw = timeline["release_cycle"], timeline["switch_cycle"]
    pre, flight = stick_segments(scenario, P, tgt, timeline["rate_hz"])
    width = compiled.board_ppm_channels()

    def seg_at(seg, t):
        cur = seg[0][1]
        for ts, us in seg[1:]:
            if ts <= t:
                cur = us
        return cur
    rows = []
    for k in range(-timeline["n_armed"], n_steps):
        sample = rel + k * pc
        j = (sample - a0) // fc - 1          # the last frame whose next frame began by the sample
        start = a0 + j * fc
        if j < 0:
            us = [0.0] * PPM_CHANNELS
        elif start < sw:
            us = seg_at(pre, start / f)
        else:
            r = rel if start >= rel else timeline["release_nominal_cycle"]
            us = seg_at(flight, (start - r) / f)
        rows.append([int(v) for v in us] + [0] * (width - PPM_CHANNELS))
    return np.array(rows, np.uint16)


@dataclasses.dataclass
class Trace:
    """What the board model saw: see codegen/pil/pil_main.c for the records."""
    f_cpu: int
    serial: list
    events: dict
    rec: np.ndarray            # (N, 1 + 13 + 4 + 4): t, x, rotor speeds, ESC widths
    ctl: np.ndarray            # (M, 8) cycles: burst, sample, awake, last ESC write, each ESC's last write
    pulses: np.ndarray         # (K, 3): channel, rise cycle, width cycles
    lost: np.ndarray           # cycles of the samples overwritten before a burst read
    end: dict
    wall_s: float
    cpu_s: float = 0.0         # the board model's CPU time (user + system)


def parse(text: str, f_cpu: int, wall_s: float) -> Trace:
    serial, events, rec, ctl, pulses, lost, end = [], {}, [], [], [], [], {}
    for line in text.splitlines():
        tag, _, rest = line.partition(" ")
        if tag == "p":
            pulses.append(rest.split())
        elif tag == "rec":
            rec.append(rest.split())
        elif tag == "lost":
            lost.append(int(rest))
        elif tag == "ctl":
            ctl.append(rest.split())
        elif tag == "serial":
            t, _, txt = rest.partition(" ")
            serial.append((float(t), txt))
        elif tag in ("arm", "switch", "release", "gesture_frame", "arm_write", "samples_at_first_burst", "law_write_cycle",
                     "switch_cycle", "release_cycle"):
            events[tag] = float(rest)
        elif tag == "end":
            v = [int(x) for x in rest.split()]
            end = dict(zip(("cycles", "samples", "bursts", "lost", "spi_divider_min", "ppm_frames",
                            "gyro_fs_sel", "accel_afs_sel", "imu_status", "config_writes",
                            "esc_rearmed", "esc_edges_dropped", "serial_bytes"), v))
    return Trace(f_cpu, serial, events, np.array(rec, float).reshape(-1, 22),
                 np.array(ctl, np.int64).reshape(-1, 8), np.array(pulses, np.int64).reshape(-1, 3),
                 np.array(lost, np.int64), end, wall_s)


def run_board(config: str, f_cpu: int, timeout: float | None = None) -> Trace:
    """Run the board model on a configuration text; the parsed trace."""
    import tempfile
    exe = board_executable()
    with tempfile.NamedTemporaryFile("w", suffix=".cfg", delete=False) as f:
        f.write(config)
        path = f.name
    import resource
    try:
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run([str(exe), path], capture_output=True, text=True, timeout=timeout)
        wall = time.perf_counter() - t0
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    finally:
        os.unlink(path)
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
    if r.returncode != 0:
        raise PilError(f"pil_board failed ({r.returncode}): {r.stderr.strip()}")
    tr = parse(r.stdout, f_cpu, wall)
    tr.cpu_s = cpu
    return tr


# -- figures -------------------------------------------------------------------------------
def timing(tr: Trace, rate_hz: float, t_from: float = 0.0) -> dict:
    """Control period and jitter (burst read to burst read), sample-to-read latency, loop
    time (sample instant to the last ESC compare-register write), CPU load and overruns,
    over the bursts after ``t_from`` (s)."""
    f = tr.f_cpu
    c = tr.ctl[tr.ctl[:, 0] >= t_from * f] if len(tr.ctl) else tr.ctl
    out = {"bursts": int(len(c)), "samples_lost": int((tr.lost >= t_from * f).sum())}
    if len(c) < 3:
        return out
    period = np.diff(c[:, 0]) / f
    nominal = 1.0 / rate_hz
    # the loop of sample k ends at the last ESC write before burst k + 1
    loop = (c[1:, 3] - c[:-1, 1]).astype(float)
    wrote = c[1:, 3] > c[:-1, 0]
    awake = c[1:, 2].astype(float)
    cycles_per_period = f * nominal
    out.update({
        "period_s": {"mean": float(period.mean()), "min": float(period.min()), "max": float(period.max())},
        "jitter_s": float(np.max(np.abs(period - nominal))),
        "jitter_std_s": float(period.std()),
        "latency_s": float(np.max(c[:, 0] - c[:, 1]) / f),
        "loop_cycles": {"mean": float(loop[wrote].mean()) if wrote.any() else None,
                        "max": int(loop[wrote].max()) if wrote.any() else None},
        "awake_cycles": {"mean": float(awake.mean()), "max": int(awake.max())},
        "cpu_load": float(loop[wrote].max() / cycles_per_period) if wrote.any() else None,
        "cpu_awake_fraction": float(awake.max() / (period.max() * f)),
        "periods_without_esc_write": int((~wrote).sum()),
        "overruns": int((~wrote).sum()) + out["samples_lost"],
    })
    return out


def esc_stats(tr: Trace, t_from: float) -> dict:
    f = tr.f_cpu
    out = {}
    for ch in range(4):
        p = tr.pulses[(tr.pulses[:, 0] == ch) & (tr.pulses[:, 1] >= t_from * f)]
        if not len(p):
            out[f"esc{ch + 1}"] = None
            continue
        w = p[:, 2] * 1e6 / f
        per = np.diff(p[:, 1]) * 1e6 / f
        out[f"esc{ch + 1}"] = {"pulses": int(len(p)), "min_us": float(w.min()), "max_us": float(w.max()),
                               "mean_us": float(w.mean()),
                               "period_us": float(np.median(per)) if len(per) else None}
    return out


ESC_MIN_TOL_US = 1.0
"""A pulse within this of pulse_min is "at the minimum": the 1 us command resolution (the
compare unit's pulse is OCR + 1 ticks of 0.5 us, and simavr's edges land within a cycle)."""


def all_min_since(tr: Trace, pulse_min: float, t_from: float, tol_us: float = ESC_MIN_TOL_US) -> float | None:
    """The first time after ``t_from`` from which every ESC pulse of every output is at the
    minimum (None: never)."""
    f = tr.f_cpu
    p = tr.pulses[tr.pulses[:, 1] >= t_from * f]
    if not len(p):
        return None
    above = p[p[:, 2] * 1e6 / f > pulse_min + tol_us]
    if not len(above):
        return t_from
    last = int(above[:, 1].max())
    later = p[p[:, 1] > last]
    if not len(later) or not all((later[:, 0] == ch).any() for ch in range(4)):
        return None
    return float((last + above[above[:, 1] == last][0, 2]) / f)


def flight_metrics(tr: Trace, scenario: Scenario, rate_hz: float) -> tuple[dict, np.ndarray, np.ndarray]:
    """simulate's axis metrics on the plant from the release, at t = k T."""
    from . import attitude as att
    if not len(tr.rec):
        return {}, np.zeros(0), np.zeros((0, 3))
    t = tr.rec[:, 0]
    eta = np.array([att.quaternion_to_euler(q) for q in tr.rec[:, 7:11]])
    ref = scenario.reference or "regulate"
    if scenario.reference == "sine":
        eta_d = np.array([cl.reference("sine", float(tt))[0] for tt in t])
    else:
        eta_d = np.zeros_like(eta)
    e = eta - eta_d
    e = e - 2 * np.pi * np.floor((e + np.pi) / (2 * np.pi))
    axes = {}
    for i, a in enumerate(cl.AXES):
        m = cl.axes_metrics(t, e[:, i], ref)
        axes[a] = {k: (None if isinstance(v, float) and not math.isfinite(v) else float(v))
                   for k, v in m.items()}
    return axes, t, e


def law_tree(law: str, params_path=None, gains_path=None) -> Path:
    """A firmware tree whose example firmware flies ``law``, generated (once per law,
    parameter and gains file, keyed by every source of the generator: its Python, templates,
    target descriptions, runtime assembly and cost tables) into the cache by ``symquad
    generate``'s own code: what a user gets with ``symquad generate`` for that law.  The generator's loop-budget check refuses
    a law whose loop does not fit the control period, naming the rate it allows."""
    from .codegen import generate
    h = hashlib.sha256(law.encode())
    for f in (params_path, gains_path):
        h.update(b"\0" + (Path(f).read_bytes() if f else b"default"))
    import symquad
    h.update(symquad.__version__.encode())
    for f in sorted((Path(generate.__file__).parent).rglob("*")):
        if f.is_file() and f.suffix in (".py", ".j2", ".toml", ".S", ".json", ".c", ".h"):
            h.update(f.read_bytes())
    out = _cache() / f"tree-{law}-{h.hexdigest()[:16]}"
    if not (out / "build.json").is_file():
        generate.generate(out, params_path, gains_path, example_law=law)
    return out


def image_tree(law: str, fw=None, params_path=None, gains_path=None) -> Path:
    """The tree to fly: ``fw`` if given; else firmware_out when it flies ``law`` from the
    default files; else a generated tree (law_tree)."""
    if fw is not None:
        return Path(fw)
    default = Path("firmware_out")
    if params_path is None and gains_path is None and firmware_law(default) == law:
        return default
    return law_tree(law, params_path, gains_path)


def run(law: str, scenario="regulate", duration: float = 5.0, seed: int = 0, fw="firmware_out",
        params=None, gains=None, target="atmega2560", motor_tau: float = 0.0) -> tuple[dict, Trace]:
    """One PIL run of the image of ``fw`` (built by its Makefile): the report and the trace."""
    from . import laws as laws_mod
    from .codegen import targets
    P = params if isinstance(params, params_mod.Params) else params_mod.load(params)
    G = gains if isinstance(gains, laws_mod.gains.Gains) else laws_mod.load_gains(gains)
    tgt = targets.get(target)
    sc = scenario if isinstance(scenario, Scenario) else (
        builtin_scenario(scenario, duration, P, tgt) if scenario in cl.SCENARIOS else load_scenario(scenario))
    if sc.duration_s:
        duration = sc.duration_s
    check_inputs(law, sc, duration, seed, fw)
    elf = firmware_elf(fw)
    rate = G.rate_hz
    cfg = config_text(elf=elf, scenario=sc, duration=duration, rate_hz=rate, seed=seed, P=P, tgt=tgt,
                      motor_tau=motor_tau)
    tr = run_board(cfg, tgt.f_cpu)
    t_g = gesture_at(tgt, rate)
    rel = tr.events.get("release")
    axes, t, e = flight_metrics(tr, sc, rate)
    pulse_min = P.get("esc", "pulse_min")
    report = {
        "controller": law, "scenario": sc.name, "duration_s": duration, "seed": seed, "rate_hz": rate,
        "image": {"elf": str(elf), **elf_sizes(elf)},
        "axes": axes,
        "arming": {"gesture_at_s": t_g, "gesture_frame_s": tr.events.get("gesture_frame"),
                   "armed_at_s": tr.events.get("arm_write"),
                   "first_pulse_above_min_s": tr.events.get("arm"),
                   # from the first frame a decoder has with the gesture to the first ESC
                   # command above the minimum
                   "arming_time_s": (tr.events["arm_write"] - tr.events["gesture_frame"])
                   if "arm_write" in tr.events and "gesture_frame" in tr.events else None,
                   "released_at_s": rel},
        "timing": timing(tr, rate, rel if rel is not None else 0.0),
        "esc": esc_stats(tr, rel if rel is not None else 0.0),
        "imu": {k: tr.end.get(k) for k in ("samples", "bursts", "lost", "gyro_fs_sel", "accel_afs_sel",
                                           "imu_status", "config_writes", "spi_divider_min")},
        "ppm_frames": tr.end.get("ppm_frames"),
        "simavr_esc_rearmed": tr.end.get("esc_rearmed"),
        "serial": [{"t_s": t_, "text": s} for t_, s in tr.serial],
        "simulated_s": tr.end.get("cycles", 0) / tgt.f_cpu,
        "wall_s": tr.wall_s,
        "wall_per_simulated_s": tr.wall_s / max(tr.end.get("cycles", 1) / tgt.f_cpu, 1e-9),
        "cpu_s": tr.cpu_s,
        "cpu_per_simulated_s": tr.cpu_s / max(tr.end.get("cycles", 1) / tgt.f_cpu, 1e-9),
    }
    if rel is not None and "samples_at_first_burst" in tr.events and len(tr.ctl):
        try:        # the board model's view of the flight (simulate --board)
            report["board_timeline"] = board_timeline(tr, rate, P, tgt)
        except PilError:        # released off the firmware's sample grid (a fault scenario)
            pass
    for key, t_f in (("ppm_stop_s", sc.ppm_stop_s), ("imu_dead_s", sc.imu_dead_s)):
        if t_f >= 0 and rel is not None:
            t_abs = rel + t_f
            t_min = all_min_since(tr, pulse_min, t_abs)
            report.setdefault("failsafe", {})[key.split("_")[0]] = {
                "at_s": t_abs, "all_min_at_s": t_min,
                "latency_s": None if t_min is None else t_min - t_abs}
    return report, tr


def firmware_law(fw) -> str | None:
    """The law the tree's example firmware flies (the symquad_<law>_step its board code or
    main_avr.c calls), or None."""
    from .laws import LAWS
    for f in (Path(fw) / "src" / "symquad_apm26.c", Path(fw) / "main_avr.c"):
        if f.is_file():
            found = [law for law in LAWS if f"symquad_{law}_step(" in f.read_text()]
            if found:
                return found[0]
    return None


def image_estimator(fw) -> str | None:
    """The attitude estimator the tree's board code runs (symquad_<est>_update), or None."""
    for f in sorted((Path(fw) / "src").glob("symquad_apm26.c")) + [Path(fw) / "main_avr.c"]:
        if f.is_file():
            m = re.search(r"symquad_([a-z0-9_]+)_update\(", f.read_text())
            if m:
                return m[1]
    return None


def result(report: dict, tr: Trace, scenario: Scenario):
    """The flight as a closedloop.Result (for closedloop.plot): the plant at t = k T from the
    release, the rotor speeds of the motor model."""
    from . import attitude as att
    t = tr.rec[:, 0]
    x = tr.rec[:, 1:14]
    eta = np.array([att.quaternion_to_euler(q) for q in x[:, 6:10]]).reshape(-1, 3)
    if scenario.reference == "sine":
        ref = np.array([cl.reference("sine", float(tt))[0] for tt in t]).reshape(-1, 3)
    else:
        ref = np.zeros_like(eta)
    om = tr.rec[:-1, 14:18] if len(t) > 1 else np.zeros((0, 4))
    return cl.Result(report["controller"], scenario.reference or "regulate", report["rate_hz"],
                     report["duration_s"], t, x, eta, ref, t[:-1], om, np.zeros(max(len(t) - 1, 0), int))


def check_inputs(law: str, scenario: str, duration: float, seed: int, fw, estimator=None) -> None:
    """Everything the run needs, checked before it starts (one-line errors); ``fw`` None:
    only what does not need the tree."""
    if not (_finite(duration) and 0 < duration <= MAX_DURATION_S):
        raise PilError(f"--duration {duration!r}: expected (0, {MAX_DURATION_S:g}] s")
    if not 0 <= seed < 2**64:
        raise PilError(f"--seed {seed}: expected an integer in [0, 2^64)")
    if not isinstance(scenario, Scenario) and scenario not in cl.SCENARIOS:
        load_scenario(scenario)
    if fw is None:
        return
    fw = Path(fw)
    if not (fw / "Makefile").is_file():
        raise PilError(f"--firmware {fw}: no Makefile (a firmware tree of `symquad generate` expected)")
    built = firmware_law(fw)
    if built is not None and built != law:
        raise PilError(f"--controller {law}: the image of {fw} flies {built} (regenerate with "
                       f"{law} as the example's law, or pick --controller {built})")
    est = image_estimator(fw)
    if estimator is not None and estimator != est:
        raise PilError(f"--estimator {estimator}: the image of {fw} runs "
                       f"{est if est else 'no attitude estimator'}")


MAX_DURATION_S = 60.0


FAILSAFE_AT_S = 2.0
"""The issue's failsafe scenario: PPM (or the IMU) stops at t = 2 s of flight."""


def _first(tr: Trace, prefix: str, after: float = 0.0) -> float | None:
    return next((t for t, s in tr.serial if s.startswith(prefix) and t >= after), None)


def failsafe(law: str, key: str, fw, seed: int = 0, at_s: float = FAILSAFE_AT_S, gains=None) -> dict:
    """One failsafe flight of the image of ``fw``: ``key`` "ppm" (the PPM train stops) or
    "imu" (the MPU-6000 stops answering) ``at_s`` after the release, the regulate sticks held
    otherwise, 0.6 s more of flight.  Whether it armed, the arming time, the times after the
    fault at which the image reported it (E6 / E7 on the serial line) and at which every ESC
    reached its minimum pulse (all_min_since)."""
    field = {"ppm": "ppm_stop_s", "imu": "imu_dead_s"}[key]
    sc = Scenario(f"{key}_lost", tuple(cl.INITIAL_ETA), [(0.0, None, 0.0, 0.0, 0.0)], None,
                  duration_s=at_s + 0.6, **{field: at_s})
    r, t = run(law, sc, sc.duration_s, seed, fw, gains=gains)
    fs = r.get("failsafe", {}).get(key)
    code = "symquad E6" if key == "ppm" else "symquad E7"
    t_e = _first(t, code, fs["at_s"]) if fs else None
    return {"armed": r["arming"]["armed_at_s"] is not None,
            "arming_time_s": r["arming"]["arming_time_s"],
            "reported_after_s": None if t_e is None else t_e - fs["at_s"],
            "all_esc_min_after_s": fs["latency_s"] if fs else None}


def figures(law: str, fw, seed: int = 0, duration: float = 3.0, gains=None) -> dict:
    """The PIL figures of one image (the README's ``pil`` section; per law ``pil_laws``): its
    size, a regulate flight's metrics and timing, the failsafes (PPM lost and IMU dead at 2 s
    of flight, a wrong WHO_AM_I) with the times the image reported them and every ESC reached
    its minimum, and the wall time per simulated s.  ``gains``: the gains file the image was
    generated from (its control rate), default the shipped one."""
    rep, tr = run(law, "regulate", duration, seed, fw, gains=gains)
    out = {"law": law, "rate_hz": rep["rate_hz"], "image": rep["image"], "arming": rep["arming"],
           "axes": rep["axes"], "timing": rep["timing"], "esc": rep["esc"],
           "wall_per_simulated_s": rep["wall_per_simulated_s"]}
    for key in ("ppm", "imu"):
        out[f"{key}_lost"] = failsafe(law, key, fw, seed, gains=gains)
    who = Scenario("who_am_i", (0.0, 0.0, 0.0), [(0.0, None, 0.0, 0.0, 0.0)], None, who_am_i=0x70,
                   duration_s=0.1)
    r4, t4 = run(law, who, 0.1, seed, fw, gains=gains)
    out["wrong_who_am_i"] = {"armed": r4["arming"]["armed_at_s"] is not None,
                             "reported_at_s": _first(t4, "symquad E1")}
    return out


LAW_RATE_HZ = {"bs_euler": 250, "bs_quat": 250, "afbs_quat": 250, "afibs_euler": 200}
"""A control rate each law's whole loop (law + estimator + board I/O) fits on the APM 2.6 --
the generator refuses the shipped 250 Hz for afibs_euler and names the rate it allows (230 Hz,
README loop_budget) -- that the MPU-6000 makes exactly (8 kHz / an integer): the per-law
flights of the tests and of the README."""


def gains_at(rate_hz: float, folder: Path, gains_path=None) -> Path:
    """A copy of the gains file with [control] rate_hz replaced (the per-law flights)."""
    src = Path(gains_path) if gains_path else Path(__file__).parent / "data" / "default_gains.toml"
    text = src.read_text()
    if not re.search(r"(?m)^rate_hz\s*=", text):
        raise PilError(f"{src}: no rate_hz line to replace")
    out = Path(folder) / f"gains_{rate_hz:g}hz.toml"
    out.write_text(re.sub(r"(?m)^rate_hz\s*=.*$", f"rate_hz = {rate_hz!r}", text))
    return out


def law_image(law: str) -> tuple[Path, Path | None]:
    """``law``'s image at LAW_RATE_HZ[law]: its tree (image_tree) and the gains file it was
    generated from (None: the shipped one)."""
    from .laws import load_gains
    rate = LAW_RATE_HZ[law]
    gains = None
    if rate != load_gains().rate_hz:
        gains = gains_at(rate, _cache())
    return image_tree(law, None, None, gains), gains


def law_flight(law: str, duration: float = 3.0, seed: int = 0) -> tuple[dict, Trace]:
    """One regulate flight of ``law``'s image at LAW_RATE_HZ[law] (its generated tree)."""
    tree, gains = law_image(law)
    return run(law, "regulate", duration, seed, tree, gains=gains)


def law_figures(law: str, duration: float = 3.0, seed: int = 0) -> dict:
    """figures() of ``law``'s image at LAW_RATE_HZ[law] (README pil_laws)."""
    tree, gains = law_image(law)
    return figures(law, tree, seed, duration, gains=gains)


def _status_max(tr: Trace, field: str) -> int:
    """The largest figure ``field`` of the image's once-a-second status lines."""
    best = 0
    for _, s in tr.serial:
        w = s.split()
        if s.startswith("symquad S ") and field in w:
            best = max(best, int(w[w.index(field) + 1]))
    return best


def io_scenarios(n: int, seed: int, duration: float = 2.2) -> list[Scenario]:
    """The flights of the I/O search: regulate, sine, the status paths (PPM loss and the
    failsafe line, the IMU lost, the disarm gesture and its line), and ``n`` flights whose
    sticks jump every 20 ms (about each PPM frame) to the ends of their range or anywhere in
    it, so every table entry, throttle and ESC pulse width the image can meet may come up."""
    rng = np.random.default_rng(seed)
    x0 = tuple(cl.INITIAL_ETA)
    out = [Scenario("ppm_loss", x0, [(0.0, None, 0.0, 0.0, 0.0)], None, ppm_stop_s=1.2,
                    duration_s=duration),
           Scenario("imu_dead", x0, [(0.0, None, 0.0, 0.0, 0.0)], None, imu_dead_s=1.2,
                    duration_s=duration),
           Scenario("disarm", x0, [(0.0, None, 0.0, 0.0, 0.0), (0.3, 0.0, 0.0, 0.0, -1.0)], None,
                    duration_s=duration + 0.5)]
    for k in range(n):
        sticks = []
        for t in np.arange(0.0, duration, 0.02):
            pick = lambda: float(rng.choice([-1.0, 1.0])) if rng.random() < 0.4 else float(rng.uniform(-1, 1))
            sticks.append((float(t), float(rng.choice([0.0, 1.0])) if rng.random() < 0.3
                           else float(rng.uniform(0.0, 1.0)), pick(), pick(), pick()))
        out.append(Scenario(f"sticks{k}", x0, sticks, None, duration_s=duration))
    return out


def search_board_io(law: str, n: int = 8, seed: int = 0, fw="firmware_out", **kw) -> dict:
    """The board's I/O in a step that ran the law (the image's own 'io' figure: the loop less
    estimator and law, its status lines included), the worst over regulate, sine, the status
    paths and ``n`` random-stick flights (io_scenarios); also the worst loop ('busy').  A
    measured worst over these inputs, the figure target.toml [timing] board_io_max takes."""
    runs = []
    flights = [("regulate", 2.2), ("sine", 2.2)] + [(sc, None) for sc in io_scenarios(n, seed)]
    for sc, dur in flights:
        rep, tr = run(law, sc, dur or 2.2, seed, fw, **kw)
        runs.append({"scenario": rep["scenario"], "io_cycles": _status_max(tr, "io"),
                     "busy_cycles": _status_max(tr, "busy"),
                     "loop_cycles_max": rep["timing"]["loop_cycles"]["max"],
                     "armed": rep["arming"]["armed_at_s"] is not None})
    worst = max(runs, key=lambda r: r["io_cycles"])
    return {"controller": law, "flights": len(runs), "seed": seed, "board_io_max": worst["io_cycles"],
            "worst_scenario": worst["scenario"],
            "busy_max": max(r["busy_cycles"] for r in runs), "runs": runs}


# -- PIL against `simulate --compiled --estimator` ---------------------------------------------
BOARD_EFFECTS = (("stand", "the stand: start-up samples, calibration, estimator and armed law at rest "
                  "(off: the vehicle flies from the calibration, rotors at hover)"),
                 ("pil_seed", "the IMU's noise stream seeded as the PIL's MPU-6000 (off: the sweep's)"),
                 ("rc", "the reference from the receiver's frames and the firmware's tables "
                  "(off: the exact one, the tilt-compensated thrust)"),
                 ("esc_quant", "whole-us ESC pulses, 0.93 rad/s (off: the law's command)"),
                 ("esc_timing", "the ESC frames: the command at the pulse's falling edge "
                  "(off: at the sample)"),
                 ("step_latency", "each step's own compare-write time of each motor "
                  "(off: the mean of the last write)"))
"""The board model's effects (board_inputs' ``off`` keys), each left out alone in the
decomposition of compare_simulate."""


def compare_simulate(law: str, scenario: str = "regulate", duration: float = 3.0, seed: int = 0,
                     effects: bool = False) -> dict:
    """One PIL flight of ``law``'s image (law_flight) and `simulate --compiled --estimator`
    with the same seed, sensor model, initial attitude and control rate: plain (the exact
    reference, commands at the sample), and with the sweep loop's board model fed the PIL
    run's timeline (board_inputs); ``effects``: also the board model with each effect of
    BOARD_EFFECTS left out.  Per variant the axes' settle times and IAE."""
    from . import sweep
    from .laws import load_gains
    rate = LAW_RATE_HZ[law]
    gains = gains_at(rate, _cache()) if rate != load_gains().rate_hz else None
    tree = image_tree(law, None, None, gains)
    P = params_mod.load()
    G = load_gains(gains)
    rep, tr = run(law, scenario, duration, seed, tree, gains=G)
    if "board_timeline" not in rep:
        raise PilError(f"{law}: the PIL flight was never released (no timeline to compare)")
    est = image_estimator(tree)
    sc = builtin_scenario(scenario, duration, P)
    values = dict(zip(("roll0", "pitch0", "yaw0"), sc.initial_euler))

    def axes(r):
        return {a: {"settle_s": r["axes"][a]["settle_s"], "iae": r["axes"][a]["iae"]} for a in cl.AXES}

    def simulate(board):
        r, _ = sweep.simulate_compiled(law, values, seed, scenario, duration, params=P, gains=G,
                                       estimator=est, board=board)
        return axes(r)
    tl = rep["board_timeline"]
    out = {"law": law, "scenario": scenario, "duration_s": duration, "seed": seed, "rate_hz": rate,
           "estimator": est, "pil": axes(rep), "simulate": simulate(None),
           "board": simulate(board_inputs(tl, sc, duration, P)),
           "timeline": {k: tl[k] for k in ("n_skip", "n_read", "n_armed", "esc_latency")}}
    if effects:
        out["without"] = {name: simulate(board_inputs(tl, sc, duration, P, **{name: True}))
                          for name, _ in BOARD_EFFECTS}
    return out


def settle_agrees(a, b, rel: float = 0.02, floor_s: float = 0.010) -> bool:
    """The issue's agreement of two settle times: within 2 % or 10 ms; a settle time that never
    comes (None) agrees only with another that never comes."""
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return (a is None or not math.isfinite(a)) == (b is None or not math.isfinite(b))
    return abs(a - b) <= max(rel * b, floor_s)


def board_from_report(path, args, rate_hz: float, P) -> tuple[dict, tuple]:
    """`simulate --board PIL_JSON`: the board model (board_inputs) of the PIL flight whose
    ``symquad pil --json`` report is the file, and the flight's initial attitude; checked
    against the simulate run first (one-line errors)."""
    p = Path(path)
    try:
        rep = json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise PilError(f"--board {path}: {e}") from None
    if not isinstance(rep, dict) or not isinstance(rep.get("board_timeline"), dict):
        raise PilError(f"--board {path}: no board_timeline (the JSON of a released `symquad pil --json` flight)")
    tl = rep["board_timeline"]
    missing = [k for k in (*compiled.BOARD_CONFIG, "f_cpu", "rate_hz", "release_cycle", "switch_cycle",
                           "release_nominal_cycle") if k not in tl]
    if missing:
        raise PilError(f"--board {path}: board_timeline lacks {', '.join(missing)}")
    lat = tl.get("step_latency")
    per_motor = lambda r: isinstance(r, list) and len(r) == 4 and all(      # noqa: E731
        isinstance(v, (int, float)) for v in r)
    if lat is not None and not (isinstance(lat, list) and all(per_motor(r) for r in lat)):
        raise PilError(f"--board {path}: board_timeline step_latency is not 4 write times (one per motor) "
                       f"per step (the JSON of an older `symquad pil`: fly it again)")
    if not (args.compiled and args.estimator):
        raise PilError("--board: needs --compiled and --estimator (the sweep loop's board model)")
    if args.estimator != rep.get("estimator"):
        raise PilError(f"--board {path}: the flight ran estimator {rep.get('estimator')}, not "
                       f"--estimator {args.estimator}")
    if rep.get("controller") != args.controller:
        raise PilError(f"--board {path}: the flight flew {rep.get('controller')}, not --controller {args.controller}")
    if rep.get("scenario") != args.scenario:
        raise PilError(f"--board {path}: the flight flew scenario {rep.get('scenario')}, not --scenario {args.scenario}")
    if float(tl["rate_hz"]) != float(rate_hz):
        raise PilError(f"--board {path}: the flight ran at {tl['rate_hz']:g} Hz, simulate at {rate_hz:g} Hz")
    if args.duration > float(rep.get("duration_s", 0.0)) + 1e-9:
        raise PilError(f"--board {path}: --duration {args.duration:g} s is longer than the flight's "
                       f"{rep.get('duration_s')} s")
    sc = builtin_scenario(args.scenario, args.duration, P)
    return board_inputs(tl, sc, args.duration, P), tuple(sc.initial_euler)
