"""The host build's float mode (issue 27): the AVR's runtime flushes tiny results to zero
(codegen/targets/atmega2560/templates/fplib.S), so the host build of the same C runs every
public function with x86's MXCSR.FTZ set (codegen/c_printer.FP_MODE):
each public function of the library is defined through SYMQUAD_FP_ENTRY (the body a function of its
own, the public name a wrapper that sets the mode around the call), it flushes tiny results whatever the
caller's mode (DAZ, rounding, FTZ of the caller's), keeps subnormal operands exact, and leaves
the caller's mode as it was (the bindings' double plant and numpy keep gradual underflow)."""
from __future__ import annotations

import ctypes
import re
import struct

import numpy as np
import pytest

from symquad import compiled
from symquad.codegen import c_printer, generate

pytestmark = pytest.mark.skipif(not __import__("platform").machine().lower() in ("x86_64", "amd64"),
                                reason="the host float mode is x86's MXCSR")

CSR = r"""
#include <stdint.h>
#include <string.h>
#include <xmmintrin.h>
unsigned int get_csr(void) { return _mm_getcsr(); }
void set_csr(unsigned int c) { _mm_setcsr(c); }
/* a * b under the firmware's mode (defined as each public function is), the MXCSR inside the
 * function: register-only float operations, the case a compiler could move across a mode
 * change in one function */
SYMQUAD_FP_ENTRY(uint32_t, fw_mul, (uint32_t a, uint32_t b, unsigned int *inside), (a, b, inside))
{
  float x, y, r;
  uint32_t out;
  memcpy(&x, &a, 4);
  memcpy(&y, &b, 4);
  r = *(volatile float *)&x * *(volatile float *)&y;
  memcpy(&out, &r, 4);
  *inside = _mm_getcsr();
  return out;
}
uint32_t plain_mul(uint32_t a, uint32_t b)
{
  float x, y, r;
  uint32_t out;
  memcpy(&x, &a, 4);
  memcpy(&y, &b, 4);
  r = *(volatile float *)&x * *(volatile float *)&y;
  memcpy(&out, &r, 4);
  return out;
}
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    lib = compiled.compile_c(c_printer.FP_MODE + CSR, tmp_path_factory.mktemp("fpmode"), "fpmode")
    lib.get_csr.restype = ctypes.c_uint
    lib.set_csr.argtypes = [ctypes.c_uint]
    lib.fw_mul.restype = ctypes.c_uint32
    lib.fw_mul.argtypes = [ctypes.c_uint32, ctypes.c_uint32, ctypes.POINTER(ctypes.c_uint)]
    lib.plain_mul.restype = ctypes.c_uint32
    lib.plain_mul.argtypes = [ctypes.c_uint32, ctypes.c_uint32]
    return lib


def test_the_mode_flushes_whatever_the_callers_and_restores_it(lib):
    """2^-126 * 0.5 (exact, tiny) is +0 under the mode and 2^-127 outside it; a subnormal
    operand stays exact (2^-149 * 2^24 = 2^-125, no DAZ); inside, FTZ on, DAZ off, round to
    nearest, every exception masked, whatever the caller set; after the return the caller's
    MXCSR unchanged, gradual underflow again."""
    saved = lib.get_csr()
    try:
        for caller in (0x1F80, 0x1F80 | 0x8040, 0x1F80 | 0x6000, 0x1F80 | 0x2000 | 0x0040, 0x0000):
            lib.set_csr(caller)
            inside = ctypes.c_uint()
            assert lib.fw_mul(0x00800000, 0x3F000000, ctypes.byref(inside)) == 0
            assert lib.fw_mul(0x80800000, 0x3F000000, ctypes.byref(inside)) == 0x80000000
            assert lib.fw_mul(0x00000001, 0x4B800000, ctypes.byref(inside)) == 0x01000000
            assert inside.value & 0xFFC0 == 0x9F80, hex(inside.value)       # FTZ, masks; no DAZ, RC 0
            assert lib.get_csr() & 0xFFC0 == caller & 0xFFC0, (hex(caller), hex(lib.get_csr()))
        lib.set_csr(0x1F80)
        assert lib.plain_mul(0x00800000, 0x3F000000) == 0x00400000          # gradual outside
    finally:
        lib.set_csr(saved)


def test_every_public_function_is_defined_in_the_mode():
    """Each function symquad.h and symquad_board.h declare is defined through SYMQUAD_FP_ENTRY
    (in the generated tree, firmware_out/), none by a plain definition; the mode's text is the
    internal header's."""
    src = generate.src(generate.DEFAULT_OUT)
    public = set()
    for h in ("symquad.h", "symquad_board.h"):
        public |= set(re.findall(r"\b(symquad_\w+)\s*\(", (src / h).read_text()))
    entries, plain = set(), set()
    for c in src.glob("*.c"):
        t = c.read_text()
        entries |= set(re.findall(r"^SYMQUAD_FP_ENTRY\(\w+, (symquad_\w+),", t, re.M))
        entries |= set(re.findall(r"^SYMQUAD_FP_ENTRY_VOID\((symquad_\w+),", t, re.M))
        plain |= set(re.findall(r"^(?:int|void|float|uint8_t|uint16_t|int8_t)\s+(symquad_\w+)\([^;]*?\)\s*\n\{",
                                t, re.M))
    api = public & (entries | plain)
    assert len(api) >= 30, sorted(api)
    # the board's own entry points (its interrupts and loop, AVR only) are the exception
    assert sorted(api & plain) == ["symquad_board_loop", "symquad_board_setup"]
    assert c_printer.FP_MODE in (src / "symquad_internal.h").read_text()


def test_a_step_computes_the_same_under_any_callers_mode(P, rng, lib):
    """A law's step through the bindings gives the same bits with the caller in the default
    mode and in DAZ + round-down mode (the step sets its own), and the caller's mode survives;
    tiny inputs included (a body rate of 1e-39: flushed by the kernel's reads)."""
    from symquad import attitude as att
    from symquad import laws
    G = laws.load_gains()
    c = compiled.load("afbs_quat")
    cases = []
    for k in range(20):
        eta = rng.uniform(-0.4, 0.4, 3)
        rate = rng.uniform(-1, 1, 3) if k % 2 else np.array([1e-39, -3e-39, 0.5])
        meas = np.r_[att.euler_to_quaternion(*eta), rate].astype(np.float32)
        ref = np.array(laws.reference("afbs_quat", rng.uniform(-0.2, 0.2, 3)), np.float32)
        cases.append((meas, ref, np.float32(P.mass * P.g)))
    saved = lib.get_csr()
    out = {}
    try:
        for mode in (0x1F80, 0x1F80 | 0x2000 | 0x0040):
            c.reset()
            lib.set_csr(mode)
            res = [c.step(m, r, u, 0.0025) for m, r, u in cases]
            assert lib.get_csr() & 0xFFC0 == mode & 0xFFC0
            out[mode] = [(tuple(np.float32(om).view(np.uint32)), st) for om, st in res]
            out[mode].append(tuple(np.float32(c.state).view(np.uint32)))
    finally:
        lib.set_csr(saved)
    assert out[0x1F80] == out[0x1F80 | 0x2000 | 0x0040]
