"""The subnormal flush of the laws' inputs (issue 27, "timing that does not depend on data"):
``symquad_ftz`` (how a law's kernel reads each input and each rule centre; symquad_halve, the
lazy decay's renormalisation, flushes too) turns a subnormal into a zero of its sign and leave every other float as it is —
on the host build (the C union) and on the AVR (the inline assembly on the float's
registers), bit for bit; and a law's step given a subnormal input commands what it commands
given the zero, its timing that of the zero."""
from __future__ import annotations

import numpy as np
import pytest

from symquad import compiled
from symquad import laws as laws_mod
from symquad.codegen import avr, c_printer, harness
from symquad.codegen import search as search_mod

DRIVER = r"""
void apply(const float *x, float *out, long n)
{
  long i;
  for (i = 0; i < n; ++i) {
    out[2 * i] = symquad_ftz(x[i]);
    out[2 * i + 1] = symquad_ftz(-x[i]);
  }
}
"""


def expected(x: np.ndarray) -> np.ndarray:
    b = x.view(np.uint32)
    sub = (b & 0x7F800000) == 0
    return np.where(sub, b & 0x80000000, b).astype(np.uint32)


def patterns(rng, n_random: int) -> np.ndarray:
    """Every exponent field 0..3 and 252..255 with random significands and signs, the
    boundaries of the subnormal range, and random bit patterns."""
    e = np.r_[np.arange(0, 4), np.arange(252, 256)].astype(np.uint32)
    m = rng.integers(0, 2 ** 23, (len(e), 64), dtype=np.uint64).astype(np.uint32)
    s = rng.integers(0, 2, (len(e), 64), dtype=np.uint64).astype(np.uint32) << 31
    edges = (s | (e[:, None] << 23) | m).ravel()
    special = np.array([0, 0x80000000, 1, 0x80000001, 0x007FFFFF, 0x807FFFFF, 0x00800000,
                        0x80800000, 0x00400000, 0x3F800000, 0x7F800000, 0x7FC00000, 0xFFFFFFFF,
                        0x01000000, 0x00FFFFFF], np.uint32)
    rand = rng.integers(0, 2 ** 32, n_random, dtype=np.uint64).astype(np.uint32)
    return np.r_[special, edges, rand].astype(np.uint32)


def test_host_flush_is_the_definition(tmp_path):
    lib = compiled.compile_c("#include <stdint.h>\n" + c_printer.PRELUDE + DRIVER, tmp_path,
                             "flush", ("-Wno-unused-function",))
    import ctypes
    x = patterns(np.random.default_rng(1), 200_000).view(np.float32)
    out = np.empty(2 * x.size, np.float32)
    p = ctypes.POINTER(ctypes.c_float)
    lib.apply(x.ctypes.data_as(p), out.ctypes.data_as(p), ctypes.c_long(x.size))
    want = expected(x)
    assert np.array_equal(out[0::2].view(np.uint32), want)
    assert np.array_equal(out[1::2].view(np.uint32), expected(-x))
    # the test set holds subnormals of both signs, zeros and the smallest normals
    assert ((want != x.view(np.uint32)).sum() > 100) and (want == 0x80000000).any()


AVR_MAIN = r"""
#include <stdint.h>
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
%s
volatile uint32_t in_v[%d] = {%s};
volatile float out_v[%d];
int main(void)
{
  uint16_t i;
  for (i = 0; i < %d; ++i) {
    float y = symquad_float(in_v[i]);
    out_v[2 * i] = symquad_ftz(y);
    out_v[2 * i + 1] = symquad_ftz(-y);
  }
  cli();
  sleep_cpu();
  return 0;
}
"""


def test_avr_flush_is_the_host_flush(tmp_path):
    """The inline assembly of symquad_ftz (avr-gcc) against the definition, in simavr."""
    x = patterns(np.random.default_rng(2), 100)
    lits = ", ".join(f"0x{int(b):08X}UL" for b in x)
    src = tmp_path / "flush_avr.c"
    src.write_text(AVR_MAIN % (c_printer.PRELUDE, x.size, lits, 2 * x.size, x.size))
    elf = tmp_path / "flush.elf"
    avr.compile_elf([src], elf, werror=False)
    addr, size, _ = avr.symbols(elf)["out_v"]
    raw = avr.run_for(elf, 2_000_000, addr - 0x800000, size)
    out = np.frombuffer(raw, np.uint32)
    want = expected(x.view(np.float32))
    assert np.array_equal(out[0::2], want)
    assert np.array_equal(out[1::2], expected(-x.view(np.float32)))


@pytest.mark.parametrize("law", ["bs_quat", "afbs_quat"])
def test_step_reads_a_subnormal_as_zero(law):
    """The host step with a body rate (and, adaptive, a rule centre) subnormal commands
    exactly what it commands with them zero, and keeps the same next state."""
    from symquad import params as params_mod
    from symquad.laws import gains as gains_mod
    P, G = params_mod.load(None), gains_mod.load(None)
    rng = np.random.default_rng(5)
    lay = harness.layout(law)
    g = search_mod.seeds(law, lay.n_state, rng)[0]
    v = np.array(search_mod.encode(law, g, P, G), np.float32)

    def run(vec):
        c = compiled.load(law)
        parts = lay.split(vec)
        if lay.n_state:
            c.state = np.array(parts["state"], np.float32)
        c.omega_last = np.array(parts["omega_last"], np.float32)
        omega, status = c.step(np.array(parts["meas"], np.float32),
                               np.array(parts["ref"], np.float32), float(parts["U1"]),
                               float(parts["dt"]))
        return (np.asarray(omega, np.float32).view(np.uint32), status,
                np.asarray(c.state, np.float32).view(np.uint32) if lay.n_state else None)

    sub, zero = v.copy(), v.copy()
    w = lay.o_meas + 4 + 1                        # a body rate
    sub[w], zero[w] = np.float32(-3e-39), np.float32(-0.0)
    if lay.n_state:                               # a stored rule centre
        sub[2], zero[2] = np.float32(1e-40), np.float32(0.0)
    a, b = run(sub), run(zero)
    assert a[1] == b[1] and a[1] in (0, 1)
    assert np.array_equal(a[0], b[0])
    if lay.n_state:        # the next state too, a centre the step did not update read as zero
        assert np.array_equal(expected(a[2].view(np.float32)), expected(b[2].view(np.float32)))
