"""Targets as folders (codegen/targets/<name>/): the registry of targets, the ATmega328P as the
proof that a new MCU is one folder, and the timer arithmetic the example firmware relies on."""
import json
import subprocess

import pytest

from symquad import params
from symquad.codegen import avr, generate, targets


def test_targets_are_the_folders():
    ts = targets.all_targets()
    assert set(ts) == {"atmega2560", "atmega328p", "host"}
    assert targets.get("avr").name == "atmega2560"           # the README's alias
    assert targets.get("uno").mcu == "atmega328p"
    with pytest.raises(targets.TargetError, match="unknown target 'pic16'"):
        targets.get("pic16")
    for t in ts.values():
        if t.family == "avr":
            assert set(t.costs) == set(targets.COST_KEYS) and t.simulator["name"] == "simavr"


def test_timer_tick_of_the_control_rate():
    t = targets.get("atmega2560")
    tick = t.timer_tick(400.0)
    assert tick["counts"] == 5000 and tick["top"] == 4999 and tick["rel_error"] == 0.0
    tick = t.timer_tick(333.0)                                # 6006.006 counts -> 6006
    assert tick["counts"] == 6006 and abs(tick["rate_hz"] - 2e6 / 6006) < 1e-9


def test_the_build_description_names_the_target(tmp_path):
    files = generate.generate(tmp_path / "fw", target="atmega328p")
    desc = json.loads(files["build.json"])
    assert desc["target"]["mcu"] == "atmega328p" and desc["target"]["sram_bytes"] == 2048
    mk = (tmp_path / "fw" / "Makefile").read_text()
    assert "MCU ?= atmega328p" in mk and "PROGRAMMER ?= arduino" in mk
    # no Arduino Mega sketch for the Uno: that example is the APM 2.6's
    assert generate.SKETCH not in files
    # the same laws, the same C: only the example firmware, the build files, the cost
    # comments (each target's own cost table) and the runtime routines of a target that has its
    # own (the ATmega2560's fplib.S, in symquad_io.c) differ
    other = generate.render(params.load(), __import__("symquad").laws.load_gains())
    runtime = generate.runtime_source(targets.get("atmega2560"))
    assert runtime and runtime in other["src/symquad_io.c"] and not generate.runtime_source(
        targets.get("atmega328p"))
    same = [n for n in files if n.startswith("src/") and n != "src/symquad_config.h"]
    for n in same:
        body = lambda t: "\n".join(l for l in t.replace(runtime, "").splitlines()
                                    if "build description" not in l and "cycles" not in l)
        assert body(files[n]) == body(other[n]), n


def test_atmega328p_example_firmware_times_four_pulses_in_simavr(tmp_path):
    """The Uno example on a simulated ATmega328P: Timer1 ticks the loop and, after 30 ms, the
    four falling edges of the ESC pulses sit at the hover pulse, one per PD4..PD7."""
    fw = tmp_path / "fw"
    generate.generate(fw, target="atmega328p")
    subprocess.run(["make", "-C", str(fw)], capture_output=True, text=True, check=True)
    elf = fw / "build" / "symquad.elf"
    syms = avr.symbols(elf)
    at, _, _ = syms["edge_at"]
    mask, _, _ = syms["edge_mask"]
    mem = avr.run_for(elf, 480_000, at - 0x800000, 8, target="atmega328p")
    edges = [int.from_bytes(mem[i:i + 2], "little") for i in range(0, 8, 2)]
    P = params.load()
    expect = 2 * (1000 + 1000 * P.omega_hover / P.omega_max)
    assert all(abs(e - expect) <= 4 for e in edges), edges
    masks = avr.run_for(elf, 480_000, mask - 0x800000, 4, target="atmega328p")
    assert sorted(masks) == [0x10, 0x20, 0x40, 0x80]         # every rotor's pin, once
    pend, _, _ = syms["pend_at"]
    early = avr.run_for(elf, 20_000, pend - 0x800000, 2, target="atmega328p")
    assert int.from_bytes(early, "little") == 2000            # 1000 us: stopped before the first step
