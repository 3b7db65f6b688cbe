"""The bit-pattern helpers of the generated C (codegen/c_printer.py PRELUDE) against the float
operations they replace, on the host build: symquad_mul_2k (a multiply by ±2^k on the
exponent field) and symquad_clamp_abs (the centres' projection) must give the same bits as
`x * c` and `x < -b ? -b : (x > b ? b : x)` for every float, including zeros, subnormals,
values next to overflow, infinities and NaN."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

import casadi as ca

from symquad import compiled
from symquad.codegen import c_printer, graph
from symquad.codegen.graph import Operand

DRIVER = r"""
void mul_pow2(const float *x, float *out, long n, float c, int k)
{
  long i;
  for (i = 0; i < n; ++i) out[2 * i] = symquad_mul_2k(x[i], c, (int8_t)k), out[2 * i + 1] = x[i] * c;
}
void clamp_abs(const float *x, float *out, long n, float b)
{
  long i;
  int32_t bb = symquad_bits(b);
  for (i = 0; i < n; ++i) {
    float y = x[i];
    out[2 * i] = symquad_clamp_abs(y, bb, b);
    if (y < -b) y = -b;
    else if (y > b) y = b;
    out[2 * i + 1] = y;
  }
}
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return compiled.compile_c("#include <stdint.h>\n" + c_printer.PRELUDE + DRIVER,
                              tmp_path_factory.mktemp("bits"), "bits", ("-Wno-unused-function",))


def _inputs(rng) -> np.ndarray:
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1.0, -1.0,
                        np.finfo(np.float32).max, -np.finfo(np.float32).max,
                        np.finfo(np.float32).tiny, -np.finfo(np.float32).tiny,
                        np.finfo(np.float32).smallest_subnormal, 2.0 ** -126 * 1.5, 2.0 ** 127,
                        2.0 ** -118, 2.0 ** 120, 3.0e38, 1.0e-40], np.float32)
    bits = rng.integers(0, 2 ** 32, 400_000, dtype=np.uint64).astype(np.uint32).view(np.float32)
    # every exponent field near both ends, with random significands and signs
    e = np.r_[np.arange(0, 12), np.arange(244, 256)].astype(np.uint32)
    m = rng.integers(0, 2 ** 23, (len(e), 200), dtype=np.uint64).astype(np.uint32)
    s = rng.integers(0, 2, (len(e), 200), dtype=np.uint64).astype(np.uint32) << 31
    edges = (s | (e[:, None] << 23) | m).ravel().view(np.float32)
    return np.ascontiguousarray(np.r_[special, bits, edges], np.float32)


def _same_bits(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Equal bit patterns, any NaN equal to any NaN (the multiply's NaN payload is the CPU's)."""
    return (a.view(np.uint32) == b.view(np.uint32)) | (np.isnan(a) & np.isnan(b))


@pytest.mark.parametrize("k", [k for k in range(-8, 9) if k])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_mul_pow2_is_the_multiply(lib, k, sign):
    x = _inputs(np.random.default_rng(100 + k))
    out = np.empty(2 * len(x), np.float32)
    fp = ctypes.POINTER(ctypes.c_float)
    lib.mul_pow2(x.ctypes.data_as(fp), out.ctypes.data_as(fp), ctypes.c_long(len(x)),
                 ctypes.c_float(sign * 2.0 ** k), ctypes.c_int(k))
    got, want = out[0::2], out[1::2]
    bad = ~_same_bits(got, want)
    assert not bad.any(), (x[bad][:5], got[bad][:5], want[bad][:5])


@pytest.mark.parametrize("b", [50.0, 0.25, 1.0e-3, 3.0e38])
def test_clamp_abs_is_the_float_clamp(lib, b):
    x = _inputs(np.random.default_rng(7))
    out = np.empty(2 * len(x), np.float32)
    fp = ctypes.POINTER(ctypes.c_float)
    lib.clamp_abs(x.ctypes.data_as(fp), out.ctypes.data_as(fp), ctypes.c_long(len(x)),
                  ctypes.c_float(b))
    got, want = out[0::2], out[1::2]
    assert _same_bits(got, want).all()
    assert np.isnan(got[np.isnan(x)]).all()          # a NaN is kept, never clamped
    assert got[x == np.inf].tolist() == [np.float32(b)]


def test_pow2_exponent():
    c = lambda v: Operand("c", v)   # noqa: E731
    assert [graph.pow2_exponent(c(v)) for v in (2.0, -4.0, 0.5, -0.25, -0.125, 256.0, 2.0 ** -8)] == \
        [1, 2, -1, -2, -3, 8, -8]
    # not ±2^k with 0 < |k| <= 8: an ordinary multiply
    assert [graph.pow2_exponent(c(v)) for v in (1.0, -1.0, 0.0, 3.0, 512.0, 2.0 ** -9, 0.3,
                                                float("inf"))] == [0] * 8
    assert graph.pow2_exponent(Operand("w", 2)) == 0


def test_multiplications_by_powers_of_two_become_mulpow2():
    """Stage 2 turns x·(±2^k) into the exponent-field operation whichever side the constant is
    on; other constants stay multiplications."""
    x = ca.SX.sym("x", 2)
    k = graph.optimise(ca.Function("f", [x], [ca.vertcat(-2.0 * x[0], x[1] * 4.0, 0.25 * x[0] * x[1],
                                                        3.0 * x[1])]))
    ops = [i.op for i in k.body if i.op not in ("input", "output")]
    assert ops.count("mulpow2") == 3 and ops.count("mul") == 2, ops
