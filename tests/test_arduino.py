"""The generated tree as an Arduino library: its layout, the example sketch built with the
Arduino AVR core (warnings counted, run in simavr), the ESC pin map checked against the
core's Mega variant, and the Makefile's Intel HEX and flash command."""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import symquad
from symquad import params
from symquad.codegen import arduino, avr, generate, targets

ROOT = Path(__file__).resolve().parent.parent
VARIANT = arduino.HARDWARE / "variants" / "mega" / "pins_arduino.h"


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    out = tmp_path_factory.mktemp("lib") / "symquad"
    generate.generate(out)
    return out


def properties(tree):
    return arduino.read_properties(tree / "library.properties")


def test_library_layout(tree):
    p = properties(tree)
    assert p["name"] == generate.LIBRARY_NAME and p["version"] == symquad.__version__
    assert p["architectures"] == "avr"
    for key in ("author", "maintainer", "sentence", "paragraph", "category"):
        assert p[key], key
    for h in p["includes"].split(","):
        assert (tree / "src" / h.strip()).is_file(), h
    # examples/<Name>/<Name>.ino: the IDE opens a sketch only in a folder of its name
    sketches = sorted(tree.glob("examples/*/*.ino"))
    assert [s.relative_to(tree).as_posix() for s in sketches] == [generate.SKETCH]
    assert sketches[0].parent.name == sketches[0].stem
    # the library compiles every file under src/: no main() and no ISR there (they would
    # clash with the core's main() and its timer interrupts); the bare-metal example is outside
    for f in (tree / "src").iterdir():
        text = f.read_text()
        assert not re.search(r"\bint\s+main\s*\(", text), f.name
        # the board file's interrupts are ones the core leaves free (Timer5, INT6: no Servo, no
        # attachInterrupt in the sketch; USART0's: the sketch does not use Serial, so the core's
        # HardwareSerial0 is not linked -- test_sketch_builds_with_the_arduino_core_without_warnings links it)
        assert set(re.findall(r"ISR\((\w+)\)", text)) <= {"TIMER5_OVF_vect", "TIMER5_CAPT_vect", "INT6_vect",
                                                           "USART0_UDRE_vect"}, f.name
    assert re.search(r"\bint\s+main\s*\(", (tree / "main_avr.c").read_text())
    ino = sketches[0].read_text()
    assert "ISR(" not in ino and not re.search(r"\bint\s+main\s*\(", ino)
    # the sketch and main_avr.c run the same board code (src/symquad_apm26.c), no twin
    assert "symquad_board_setup();" in ino and "symquad_board_loop();" in ino
    assert "symquad_board_loop();" in (tree / "main_avr.c").read_text()
    assert f"symquad_{generate.EXAMPLE_LAW}_step(" in (tree / "src" / "symquad_apm26.c").read_text()


def _esc_registers(c_text: str) -> list[str]:
    body = re.search(r"static void esc_write\(const uint16_t us\[4\]\)\s*\{(.*?)\n\}", c_text, re.S).group(1)
    return re.findall(r"(OCR\d[ABC])\s*=\s*us\[(\d)\]", body)


def test_the_board_code_drives_the_outputs_of_target_toml(tree):
    """One ESC table (target.toml [firmware] esc): the board file's esc_write() writes each motor's
    pulse to its register, APM outputs 1-4 as ArduCopter wires a '+' quad."""
    regs = _esc_registers((tree / "src" / "symquad_apm26.c").read_text())
    esc = generate.esc_outputs(targets.get("atmega2560"))
    assert regs == [(reg, str(m - 1)) for m, reg, *_ in esc]
    assert [(apm, reg, m) for m, reg, _p, _mp, apm in esc] == [(1, "OCR1B", 4), (2, "OCR1A", 2),
                                                               (3, "OCR4C", 3), (4, "OCR4B", 1)]


def _variant_table(text: str, name: str) -> list[str]:
    body = re.search(name + r"\[\]\s*=\s*\{(.*?)\};", text, re.S).group(1)
    body = re.sub(r"//[^\n]*", "", body)
    return [t.strip() for t in body.split(",") if t.strip()]


@pytest.mark.skipif(not VARIANT.is_file(), reason=arduino.APT_HINT)
def test_esc_pin_map_agrees_with_the_cores_mega_variant():
    """Each output's Arduino pin number is, in the core's own tables, that AVR pin and that
    timer channel (so pinMode() in the sketch sets the pin the compare unit drives)."""
    text = VARIANT.read_text()
    port = _variant_table(text, "digital_pin_to_port_PGM")
    bit = _variant_table(text, "digital_pin_to_bit_mask_PGM")
    timer = _variant_table(text, "digital_pin_to_timer_PGM")
    for motor, reg, avr_pin, mega_pin, _apm in generate.esc_outputs(targets.get("atmega2560")):
        assert port[mega_pin] == avr_pin[:2], (motor, port[mega_pin])
        assert bit[mega_pin].replace(" ", "") == f"_BV({avr_pin[2]})", (motor, bit[mega_pin])
        assert timer[mega_pin] == "TIMER" + reg[3:], (motor, timer[mega_pin])


@pytest.fixture(scope="module")
def sketch_build(tree, tmp_path_factory):
    if not (arduino.HARDWARE / "platform.txt").is_file():
        pytest.skip(arduino.APT_HINT)
    return arduino.build(tree, tmp_path_factory.mktemp("arduino"))


def test_sketch_builds_with_the_arduino_core_without_warnings(sketch_build):
    r = sketch_build
    assert r["warning_flags"] == "-Wall -Wextra"
    assert r["symquad_warnings"] == []
    assert 8000 < r["flash_bytes"] <= r["flash_max"] and 0 < r["sram_bytes"] <= r["sram_max"]
    assert Path(r["hex"]).stat().st_size == r["hex_bytes"] > 2 * r["flash_bytes"]


def test_a_warning_in_the_sketch_is_counted(tree, tmp_path, sketch_build):
    lib = tmp_path / "symquad"
    shutil.copytree(tree, lib)
    ino = lib / generate.SKETCH
    ino.write_text(ino.read_text().replace("void setup()\n{\n", "void setup()\n{\n  int unused_here;\n"))
    r = arduino.build(lib)
    assert len(r["symquad_warnings"]) == 1 and "unused_here" in r["symquad_warnings"][0]


def test_sketch_runs_the_board_code_in_simavr(sketch_build):
    """The Arduino build on a simulated ATmega2560 with no IMU on the bus: the same as main_avr.c
    (stop pulses, 400 Hz frames, chip selects, the WHO_AM_I status line)."""
    from test_board import check_never_arms_without_imu, image_state
    check_never_arms_without_imu(image_state(Path(sketch_build["elf"]), 3_200_000))


def parse_ihex(path: Path) -> dict[int, int]:
    """address -> byte of an Intel HEX file (types 00, 01, 02, 04; checksums verified)."""
    mem, base, ended = {}, 0, False
    for n, line in enumerate(path.read_text().splitlines(), 1):
        assert line.startswith(":") and not ended, n
        rec = bytes.fromhex(line[1:])
        assert sum(rec) % 256 == 0, f"line {n}: checksum"
        count, addr, typ, data = rec[0], int.from_bytes(rec[1:3], "big"), rec[3], rec[4:-1]
        assert len(data) == count, n
        if typ == 0:
            for i, b in enumerate(data):
                mem[base + addr + i] = b
        elif typ == 1:
            ended = True
        elif typ == 2:
            base = int.from_bytes(data, "big") << 4
        elif typ == 4:
            base = int.from_bytes(data, "big") << 16
    assert ended, "no end-of-file record"
    return mem


def test_make_hex_is_the_elf_image(tree, tmp_path):
    d = tmp_path / "fw"
    shutil.copytree(tree, d)
    r = subprocess.run(["make", "-C", str(d), "hex"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == "", r.stdout + r.stderr
    mem = parse_ihex(d / "build" / "symquad.hex")
    binary = tmp_path / "image.bin"
    subprocess.run(["avr-objcopy", "-O", "binary", "-R", ".eeprom", str(d / "build" / "symquad.elf"),
                    str(binary)], check=True)
    image = binary.read_bytes()
    assert sorted(mem) == list(range(len(image)))      # contiguous from 0: vectors, code, .data
    assert bytes(mem[a] for a in range(len(image))) == image
    sizes = avr.section_sizes(d / "build" / "symquad.elf")
    assert len(image) == sizes["text"] + sizes["data"]


def test_flash_dry_run(tree):
    def flash_cmd(*args):
        r = subprocess.run(["make", "-s", "-n", "-C", str(tree), "flash", *args],
                           capture_output=True, text=True, check=True)
        return [ln for ln in r.stdout.splitlines() if ln.startswith("avrdude")]
    assert flash_cmd() == ["avrdude -p atmega2560 -c wiring -P /dev/ttyACM0 -b 115200 -D "
                           "-U flash:w:build/symquad.hex:i"]
    assert flash_cmd("PORT=/dev/ttyUSB1", "PROGRAMMER=stk500v2")[0].startswith(
        "avrdude -p atmega2560 -c stk500v2 -P /dev/ttyUSB1 -b 115200 -D")
    # the dry run builds the HEX first (the recipe runs avr-objcopy before avrdude)
    r = subprocess.run(["make", "-n", "-C", str(tree), "flash"], capture_output=True, text=True, check=True)
    assert r.stdout.index("avr-objcopy -O ihex") < r.stdout.index("avrdude")
