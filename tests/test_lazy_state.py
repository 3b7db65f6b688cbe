"""The scaled state of the laws with rule bases (registry Law.scaled; the lazy decay of
codegen/fuzzy_rules.py), through the compiled step of the host build:

* get_state/set_state: the law's state in and out unchanged (scale 1);
* state_ok: the scale within [1/2, 1], a stored centre within B'/scale (the kernel's clamp
  bound) accepted at the bound and rejected one float beyond it;
* a long unsaturated run: the scale renormalises (by exact doubling) and the decoded centres
  follow the dense update of the law (CasADi, the same inputs) closely."""
from __future__ import annotations


import numpy as np
import pytest

from symquad import abi, compiled, laws, params
from symquad.codegen import fuzzy_rules
from symquad.laws import gains as gains_mod

ERR_STATE = abi.STATUS_VALUE["ERR_STATE"]
F32 = np.float32
LAWS = ["afbs_quat", "afibs_euler"]


def _raw(c):
    return c._s.x                        # the struct's x: the law's state, then the scale


def _level(law):
    return np.r_[1.0, 0.0, 0.0, 0.0, 0.01, -0.006, 0.004], laws.reference(law, (0.0, 0.0, 0.0))


@pytest.mark.parametrize("law", LAWS)
def test_set_and_get_state_round_trip_with_scale_one(law, rng):
    c = compiled.load(law)
    n = laws.MODULES[law].N_STATE
    assert len(_raw(c)) == n + 1 and _raw(c)[n] == 1.0      # init: scale 1
    s = np.float32(laws.initial_state(law, params.load())) + rng.normal(0, 0.3, n).astype(F32)
    c.state = s
    assert np.array_equal(c.state, s) and _raw(c)[n] == 1.0
    with pytest.raises(ValueError):
        c.state = s[:-1]


@pytest.mark.parametrize("law", LAWS)
def test_the_scaled_box_is_the_kernels_clamp_bound(law):
    P, G = params.load(), gains_mod.load()
    c = compiled.load(law)
    n = laws.MODULES[law].N_STATE
    centre = laws.MODULES[law].bounded.centres_at + 4
    bound = F32(G[law]["eta_max"][0])
    meas, ref = _level(law)
    for scale, value, ok in ((1.0, bound, True), (1.0, np.nextafter(bound, F32(np.inf)), False),
                             (0.5, None, True), (0.5, "above", False), (0.75, None, True),
                             (0.4999, 0.0, False), (1.0001, 0.0, False), (-1.0, 0.0, False)):
        c.reset()
        x = _raw(c)
        m = F32(fuzzy_rules.bound_prime(bound)) * (F32(1) / F32(scale)) if scale > 0 else F32(0)
        v = m if value is None else (np.nextafter(m, F32(np.inf)) if value == "above" else value)
        x[n] = float(F32(scale))
        x[centre] = float(-F32(v))
        _, st = c.step(meas, ref, P.mass * P.g, 0.0025)
        assert (st != ERR_STATE) == ok, (scale, v, st)
        if ok:   # decoded within the box after the step
            assert np.abs(c.state[centre]) <= bound


@pytest.mark.parametrize("law", LAWS)
def test_a_long_run_renormalises_and_follows_the_dense_update(law):
    """30,000 unsaturated steps with the adaptation running (σ dt = 2.5e-5 per step: the
    scale halves in ~27,700 steps): the scale is renormalised once and the decoded centres
    stay within 2e-3 (relative to the largest) of the dense update in double precision — the
    float32 step's own accuracy: keep = fl(1 − σ dt) holds σ dt = 2.5e-5 to 1.2e-3 (half an
    ulp of 1), the same in the dense float32 form, over 0.75 decay lengths here.  The lazy
    form's own error per step is tests/test_fuzzy_rules.py's."""
    P, G = params.load(), gains_mod.load()
    c = compiled.load(law)
    n = laws.MODULES[law].N_STATE
    step = laws.build_step(law, P, G)
    meas, ref = _level(law)
    u1, dt = P.mass * P.g, 0.0025
    x = np.array(laws.initial_state(law, P, G), float)
    wl = np.zeros(4)
    scales = []
    for k in range(30_000):
        om, st = c.step(meas, ref, u1, dt)
        assert st == 0, (k, st)
        r = step(x, meas, ref, u1, wl, dt)
        wl = np.array(r[0]).ravel()
        x = np.array(r[1]).ravel()
        if k % 1000 == 999:
            scales.append(float(_raw(c)[n]))
    assert all(0.5 <= s <= 1.0 for s in scales)
    assert any(b > a for a, b in zip(scales, scales[1:]))           # doubled back once
    centres = [i for rb in fuzzy_rules.law_kernel(law, P, G).bases for i in range(rb.offset, rb.offset + 9)]
    got = c.state[centres].astype(float)
    want = x[centres]
    assert np.abs(want).max() > 0.005                                # the centres did move
    assert np.abs(got - want).max() <= 2e-3 * np.abs(want).max()
