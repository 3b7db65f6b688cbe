import re
"""Firmware generation: determinism, the stale check, atomic replacement, warning-free
AVR and host builds, bad-input behaviour of the generated C, and the AVR benchmark."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from symquad.codegen import avr, bench, c_printer, generate, harness
from symquad import laws, params
from symquad.laws import gains as gains_mod

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_PARAMS = params.DEFAULT_PATH.read_text()


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    out = tmp_path_factory.mktemp("fw") / "firmware_out"
    generate.generate(out)
    return out


def read_tree(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_generation_is_deterministic(tree, tmp_path):
    other = tmp_path / "again"
    generate.generate(other)
    assert read_tree(other) == read_tree(tree)
    generate.generate(other)  # regenerating in place changes no byte
    assert read_tree(other) == read_tree(tree)


def test_committed_firmware_out_is_current():
    stale = generate.stale_files(ROOT / "firmware_out")
    assert stale == [], f"firmware_out/ is stale ({stale}): run `symquad generate`"


def test_stale_check_detects_a_parameter_change(tree, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(DEFAULT_PARAMS.replace('arm_length = { value = 0.30,', 'arm_length = { value = 0.32,'))
    stale = generate.stale_files(tree, params_path=f)
    assert "build.json" in stale and "src/symquad_config.h" in stale and "src/symquad_bs_quat.c" in stale
    assert generate.stale_files(tree) == []
    r = subprocess.run([sys.executable, "-m", "symquad.cli", "generate", "--check", "--out",
                        str(tree), "--params", str(f)], capture_output=True, text=True)
    assert r.returncode == 1 and "stale" in r.stderr and "build.json" in r.stderr
    generated = read_tree(tree)
    (tree / "stray.c").write_text("int x;\n")
    (tree / "src" / "stray.h").write_text("int y;\n")
    try:   # files symquad does not write are the user's: kept, and not stale (README)
        assert generate.stale_files(tree) == []
        assert generate.user_files(tree, generated) == ["src/stray.h", "stray.c"]
    finally:
        (tree / "stray.c").unlink()
        (tree / "src" / "stray.h").unlink()


def test_description_records_inputs(tree):
    desc = json.loads((tree / "build.json").read_text())
    assert desc["laws"] == list(laws.LAWS)
    assert desc["control_rate_hz"] == 250          # the shipped rate: the firmware's loop fits it
    assert desc["params"]["b"]["value"] == pytest.approx(params.load().b)
    assert desc["gains"]["bs_euler"]["k"] == [2.0, 100.0, 2.0, 100.0, 2.0, 100.0]
    h = desc.pop("description_hash")
    assert h == generate.description_hash(desc)
    for name in read_tree(tree):   # every file of the tree, the Arduino library's included
        assert h in (tree / name).read_text(), name
    assert "/" not in desc["params_file"]  # no absolute paths: the tree is the same in any clone


def test_failed_generation_leaves_the_tree_as_it_was(tree, tmp_path, monkeypatch):
    target = tmp_path / "fw"
    shutil.copytree(tree, target)
    before = read_tree(target)
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_PARAMS.replace('value = 1.535, unit = "kg"', 'value = -2, unit = "kg"'))
    with pytest.raises(params.ParamError, match="vehicle.mass"):
        generate.generate(target, params_path=bad)
    assert read_tree(target) == before
    # a failure while writing (disk full, say) half-way through the files
    calls = {"n": 0}
    real = Path.write_text

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 4:
            raise OSError(28, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", flaky)
    with pytest.raises(OSError):
        generate.generate(target)
    monkeypatch.undo()
    assert read_tree(target) == before
    # no temp folders left (the lock file of concurrent runs stays)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".fw.lock", "bad.toml", "fw"]


def test_refuses_to_replace_a_foreign_folder(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep me")
    with pytest.raises(generate.GenerateError, match="not a symquad firmware tree"):
        generate.generate(d)
    assert (d / "notes.txt").read_text() == "keep me"


def test_c_is_float_only(tree):
    for f in [*tree.rglob("*.[ch]"), *tree.rglob("*.ino")]:
        text = f.read_text()
        assert not re.search(r"\bdouble\b", text), f      # the C type (fplib.S's comments may say "doubled")
        assert "long long" not in text, f
        assert "malloc" not in text, f
    law_c = (tree / "src" / "symquad_bs_euler.c").read_text()
    assert "symquad_bs_euler_kernel: " in law_c and " mul, " in law_c  # op counts in the header


def test_float_literals():
    assert c_printer.float_literal(2.0) == "2.0f"
    assert c_printer.float_literal(0.1) == "0.1f"
    assert c_printer.float_literal(1e-6) == "1.0e-06f"
    assert float(c_printer.float_literal(1 / 3)[:-1]) == pytest.approx(1 / 3, rel=1e-7)
    with pytest.raises(ValueError):
        c_printer.float_literal(float("inf"))


def test_divisions_by_constants_are_gone():
    P, G = params.load(), gains_mod.load()
    for law in laws.LAWS:
        k = generate.law_kernel(law, P, G)
        for ins in k.body:
            if ins.op == "div":
                assert not ins.args[1].is_const()
    # bs_quat has no division at all; the Euler laws one shared reciprocal of cos²θ
    assert generate.law_kernel("bs_quat", P, G).op_counts()["div"] == 0


def test_avr_build_has_no_warnings(tree, tmp_path):
    d = tmp_path / "build"
    shutil.copytree(tree, d)
    r = subprocess.run(["make", "-C", str(d)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "warning:" not in (r.stdout + r.stderr).lower()
    assert r.stderr == ""
    sizes = avr.section_sizes(d / "build" / "symquad.elf")
    assert sizes["text"] + sizes["data"] <= 32 * 1024
    assert sizes["data"] + sizes["bss"] <= 2 * 1024
    assert "avr-size" in r.stdout and "symquad.elf" in r.stdout


def test_example_firmware_runs_in_simavr_and_stops_the_motors_before_arming(tree, tmp_path):
    """The example main on a simulated ATmega2560 with no IMU on its bus (WHO_AM_I reads 0):
    stop pulses (1000 us, OCR + 1 = 2000 ticks) on the four ESC outputs before and after the IMU's start-up,
    the status line on the serial port (tests/test_board.py: the checks in full)."""
    from test_board import check_never_arms_without_imu, image_state
    d = tmp_path / "fw"
    shutil.copytree(tree, d)
    subprocess.run(["make", "-C", str(d)], capture_output=True, text=True, check=True)
    elf = d / "build" / "symquad.elf"
    assert image_state(elf, 20_000)["ocr"] == {"OCR1A": 1999, "OCR1B": 1999, "OCR4B": 1999, "OCR4C": 1999}
    check_never_arms_without_imu(image_state(elf, 3_200_000))


@pytest.fixture(scope="module")
def host_bad_input(tree, tmp_path_factory):
    d = tmp_path_factory.mktemp("host")
    exe = d / "bad_input"
    srcs = [ROOT / "tests" / "c" / "bad_input.c", tree / "src" / "symquad_io.c"] + \
        [tree / "src" / f"symquad_{law}.c" for law in laws.LAWS]
    r = subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion",
                        "-ffp-contract=off", f"-I{tree / 'src'}", "-o", str(exe), *map(str, srcs), "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return subprocess.run([str(exe)], capture_output=True, text=True)


def test_bad_input_gives_the_safe_command(host_bad_input):
    r = host_bad_input
    assert r.returncode == 0, r.stdout
    assert r.stdout.strip().endswith("0 failures")
    for law in laws.LAWS:
        assert f"{law} ok" in r.stdout


def test_bench_avr_matches_casadi_and_is_deterministic():
    res = bench.run_avr_bench(n_vectors=3, baseline=False)
    again = bench.run_avr_bench(laws=["bs_quat"], n_vectors=3, baseline=False)
    assert again["laws"]["bs_quat"]["cycles"] == res["laws"]["bs_quat"]["cycles"]
    assert set(res["laws"]) == set(laws.LAWS)
    for law, e in res["laws"].items():
        c = e["cycles"]
        assert 5000 < c["min"] <= c["median"] <= c["max"] < 200000
        # the input and state checks cost something (measured up to 6.6k: afibs_euler's 33
        # state bounds, the pitch check), but less than 20 % of the budget
        assert 0 < c["median"] - e["kernel_cycles"]["median"] < 8000
        assert e["stack_bytes"] > 0 and e["flash_bytes"] > 1000
        assert e["sram_bytes"] >= 4 * (laws.MODULES[law].N_STATE + 4)
    assert res["laws"]["bs_quat"]["cycles"]["median"] <= 40000
    assert res["laws"]["bs_euler"]["cycles"]["median"] <= 40000
    assert res["firmware"]["flash_bytes"] <= 32 * 1024


def test_avr_outputs_equal_casadi(tree, tmp_path):
    """The bench harness's outputs read back from simavr agree with the CasADi step."""
    P, G = params.load(), gains_mod.load()
    fw = tree
    for law in laws.LAWS:
        vecs = bench.input_vectors(law, P, G, 4)
        elf = bench.build_law_bench(law, fw, tmp_path, vecs, G)
        steps, _ = avr.simulate(elf)
        step = laws.build_step(law, P, G)
        lay = harness.layout(law)
        n = lay.n_state
        for v, s in zip(vecs, steps):
            out = harness.decode(s["out"], n)
            a = lay.split(v)
            ref = step(a["state"], a["meas"], a["ref"], a["U1"], a["omega_last"], a["dt"])
            assert np.allclose(out["omega"], np.array(ref[0]).ravel(), rtol=1e-4, atol=1e-2), law
            if n:
                assert np.allclose(out["state"], np.array(ref[1]).ravel(), rtol=1e-4, atol=1e-6), law
