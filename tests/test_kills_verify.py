"""Known arrays through the reductions of ``symquad verify-firmware`` (symquad/verify.py) and
the closed-loop metrics (symquad/closedloop.py), with every figure worked out by hand
(issue 15: a wrong reduction would report a passing verification)."""
import math

import numpy as np
import pytest

from symquad import closedloop, verify

F = np.float32


def steps(x, k):
    """x moved by k float32 ulps (k may be negative)."""
    x = F(x)
    for _ in range(abs(k)):
        x = np.nextafter(x, F(np.inf) if k > 0 else F(-np.inf))
    return x


def test_ulp_distance_known_pairs():
    one = F(1.0)
    tiny = np.nextafter(F(0), F(1))                                # smallest subnormal
    a = np.array([one, F(-0.0), -tiny, F(1.0), F(-1.0), F(2.0), F(-3.5), steps(-3.5, -7)])
    b = np.array([steps(1, 1), F(0.0), tiny, F(2.0), F(1.0), F(1.0), steps(-3.5, -7), F(-3.5)])
    want = [1, 0, 2, 1 << 23, 2 * 0x3F800000, 1 << 23, 7, 7]
    assert verify.ulp_distance(a, b).tolist() == want
    assert verify.ulp_distance(b, a).tolist() == want              # symmetric
    # element-wise on 2-D arrays, int64 (no overflow across the whole range)
    m = verify.ulp_distance(np.array([[F(3.0e38), F(-3.0e38)]]), np.array([[F(-3.0e38), F(3.0e38)]]))
    assert m.shape == (1, 2) and m.dtype == np.int64
    assert m[0, 0] == m[0, 1] == 2 * int(F(3.0e38).view(np.int32))


def test_diff_known_arrays():
    names = ["w1", "w2", "w3"]
    b = np.array([[1.0, 100.0, 0.0],
                  [2.0, -100.0, 1e-6],
                  [4.0, 50.0, 10.0]])
    a = np.array([[1.1, 100.0, 0.005],      # rel 0.1 in w1; w3's 0.005 is below 1e-3 of its range
                  [2.0, -75.0, 1e-6],       # |d| = 25, rel 0.25 in w2
                  [4.0, 50.0, 10.5]])       # rel 0.05 in w3
    r = verify._diff(a, b, names)
    assert r["outputs"]["w1"] == pytest.approx({"max_abs": 0.1, "max_rel": 0.1})
    assert r["outputs"]["w2"] == pytest.approx({"max_abs": 25.0, "max_rel": 0.25})
    assert r["outputs"]["w3"] == pytest.approx({"max_abs": 0.5, "max_rel": 0.05})
    assert r["max_abs"] == pytest.approx(25.0) and r["max_rel"] == pytest.approx(0.25)
    assert r["worst_rel_output"] == "w2"
    assert "max_ulp" not in r and "ulp_le_4_fraction" not in r
    # the reference is b: swapping the arguments changes the relative errors
    assert verify._diff(b, a, names)["outputs"]["w2"]["max_rel"] == pytest.approx(25 / 75)
    # one row: no range; only values above 1e-33 (1e-3 of the 1e-30 floor) count
    one = verify._diff(np.array([[2.2, 2e-35, 3e-20]]), np.array([[2.0, 1e-35, 1e-20]]), ["x", "y", "z"])
    assert one["outputs"]["x"]["max_rel"] == pytest.approx(0.1)
    assert one["outputs"]["y"]["max_rel"] == 0.0 and one["outputs"]["y"]["max_abs"] == pytest.approx(1e-35)
    assert one["outputs"]["z"]["max_rel"] == pytest.approx(2.0)
    assert one["worst_rel_output"] == "z"


def test_diff_ulp_figures():
    b = np.array([[1.0, -1.0], [2.0, 3.0]], dtype=F)
    a = np.array([[steps(1, 1), steps(-1, -3)], [F(2.0), steps(3, 5)]])
    r = verify._diff(a, b, ["x", "y"], ulp=True)
    assert r["outputs"]["x"]["max_ulp"] == 1 and r["outputs"]["y"]["max_ulp"] == 5
    assert r["max_ulp"] == 5
    assert r["ulp_le_4_fraction"] == 0.75                          # ulps 1, 3, 0, 5
    assert r["worst_rel_output"] == "y"


def test_settle_time_and_overshoot_known_signals():
    t = np.arange(8) * 0.5
    e = np.array([1.0, 0.5, -0.3, 0.2, 0.04, -0.06, 0.01, 0.0])
    # band 0.1 (10 % of e0): last sample outside is index 3 (0.2) -> settled at t[4] = 2.0
    assert closedloop.settle_time(t, e, 0.1) == 2.0
    # a sample exactly at the band counts as outside
    assert closedloop.settle_time(t, np.array([1.0, 0.1, 0, 0, 0, 0, 0, 0]), 0.1) == 1.0
    assert closedloop.settle_time(t, np.zeros(8), 0.1) == 0.0
    assert closedloop.settle_time(t, np.r_[np.zeros(7), 1.0], 0.1) == math.inf
    m = closedloop.axis_metrics(t, e, "regulate")
    assert m["settle_s"] == 3.0                                    # band 2 % of e0: -0.06 is outside
    assert m["overshoot_rad"] == pytest.approx(0.3)                # the largest excursion past 0
    assert m["final_error_rad"] == 0.0
    assert m["iae"] == pytest.approx(np.trapezoid(np.abs(e), t))
    # a negative start: the overshoot is the largest positive excursion
    m = closedloop.axis_metrics(t, -e, "regulate")
    assert m["overshoot_rad"] == pytest.approx(0.3) and m["settle_s"] == 3.0
    # sine: a fixed 0.02 rad band instead of 2 % of the first error
    assert closedloop.axis_metrics(t, 0.25 * e, "sine")["settle_s"] == 2.0
    assert closedloop.axis_metrics(t, 0.25 * e, "regulate")["settle_s"] == 3.0
    # no overshoot at all
    assert closedloop.axis_metrics(t, np.abs(e), "regulate")["overshoot_rad"] == 0.0
