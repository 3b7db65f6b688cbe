"""The example firmware (bare metal and Arduino sketch) on a simulated ATmega2560 with RC sticks
off centre, so that the four rotors run at distinct speeds: each ESC compare register must
hold exactly its own rotor's pulse (2 ticks/µs), as the host build of the same C computes it
(issue 15: with the hover stubs every rotor is equal and swapped outputs pass)."""
import ctypes
import re
import shutil
import subprocess

import numpy as np
import pytest

from symquad import compiled, laws
from symquad.codegen import arduino, avr, generate

PPM = (1560, 1542, 1462, 1503)          # throttle, roll, pitch, yaw (µs): four distinct speeds, none clipped
REGS = (("OCR3A", 0), ("OCR3B", 2), ("OCR3C", 4), ("OCR4A", 0x10))   # motor 1..4 (target.toml)


def _stick(text: str) -> str:
    out, n = re.subn(r"ppm\[(\d)\] = \d+u;", lambda m: f"ppm[{m[1]}] = {PPM[int(m[1])]}u;", text)
    assert n == 4, "the RC stub no longer sets ppm[0..3]"
    return out


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    out = tmp_path_factory.mktemp("fw_sticks") / "symquad"
    generate.generate(out)
    for f in (out / "main_avr.c", out / generate.SKETCH):
        f.write_text(_stick(f.read_text()))
    return out


@pytest.fixture(scope="module")
def host_pulses():
    """OCR values after k = 1..40 control steps of the example law on the host build."""
    law = generate.EXAMPLE_LAW
    c = compiled.load(law)
    lib = c.lib
    r = compiled.Ref()
    lib.symquad_rc_to_ref((ctypes.c_uint16 * 4)(*PPM), ctypes.byref(r))
    kind = laws.MODULES[law].ref_kind
    from symquad import abi
    ref = [v for f in abi.REF_KINDS[kind] for v in getattr(r, f)[:]]
    meas = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    dt = float(np.float32(1.0 / laws.load_gains().rate_hz))
    out = []
    us = (ctypes.c_uint16 * 4)()
    for _ in range(40):
        om, st = c.step(meas, ref, r.thrust, dt)
        assert st in (0, 1)
        lib.symquad_esc_pulses((ctypes.c_float * 4)(*om), us)
        out.append([2 * u for u in us])
    return np.array(out)


def _check(mem: bytes, host: np.ndarray):
    ocr = np.array([int.from_bytes(mem[o:o + 2], "little") for _, o in REGS])
    # the sticks make four distinct rotor speeds (else a swapped output would pass)
    last = host[-1]
    assert min(abs(int(a) - int(b)) for i, a in enumerate(last) for b in last[i + 1:]) >= 20, last
    # the AVR ran some number of steps: its four registers equal the host's after that many
    # (within one pulse µs = 2 ticks: float32 host vs AVR rounding)
    err = np.abs(host - ocr).max(axis=1)
    assert err.min() <= 2, (ocr, host[np.argmin(err)])
    assert np.all(ocr > 2 * 1000 + 100)                          # the loop ran: no stop pulse


def test_bare_metal_example_drives_each_rotor_on_its_own_pin(tree, tmp_path, host_pulses):
    d = tmp_path / "fw"
    shutil.copytree(tree, d)
    subprocess.run(["make", "-C", str(d)], capture_output=True, text=True, check=True)
    mem = avr.run_for(d / "build" / "symquad.elf", 480_000, 0x98, 0x12)
    _check(mem, host_pulses)
    # the pins are outputs: DDRE bits 3..5 (OC3A..C) and DDRH bit 3 (OC4A)
    ddre = avr.run_for(d / "build" / "symquad.elf", 60_000, 0x2D, 1)[0]
    ddrh = avr.run_for(d / "build" / "symquad.elf", 60_000, 0x101, 1)[0]
    assert ddre & 0x38 == 0x38 and ddrh & 0x08 == 0x08, (hex(ddre), hex(ddrh))
    # both timers run the same 400 Hz ESC period: ICR3 = ICR4 = 2500 µs × 2
    icr3 = avr.run_for(d / "build" / "symquad.elf", 60_000, 0x96, 2)
    icr4 = avr.run_for(d / "build" / "symquad.elf", 60_000, 0xA6, 2)
    assert int.from_bytes(icr3, "little") == int.from_bytes(icr4, "little") == 5000


def test_sketch_drives_each_rotor_on_its_own_pin(tree, tmp_path, host_pulses):
    if not (arduino.HARDWARE / "platform.txt").is_file():
        pytest.skip(arduino.APT_HINT)
    r = arduino.build(tree, tmp_path / "arduino")
    mem = avr.run_for(arduino_elf(r), 480_000, 0x98, 0x12)
    _check(mem, host_pulses)


def arduino_elf(r):
    from pathlib import Path
    return Path(r["elf"])
