"""The bounded adaptation's state box covers every entry of the state (issue 15: the mutant
symquad/laws/bounded.py::state_bounds::num2, rule-base groups at 10·i instead of 9·i, survived:
with equal bounds on the three axes it only left centres 9 and 19 unchecked).

Through the compiled step: each entry of the adaptive state just outside its box (from the
gains' eta_max, integral_max, xi_bounds × the inertias) is a corrupt state — exactly
SYMQUAD_ERR_STATE, state re-initialised — and at its bound it is accepted."""
import numpy as np
import pytest

from symquad import abi, compiled, laws, params
from symquad.laws import gains as gains_mod, registry

ERR_STATE = abi.STATUS_VALUE["ERR_STATE"]
LEVEL = np.r_[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def boxes(law, P, G):
    """(index, lo, hi) of every state entry, from the layout and the gains alone."""
    lay, g = registry.get(law).bounded, G[law]
    out = []
    if lay.integrals_at is not None:
        out += [(lay.integrals_at + i, -g["integral_max"][i], g["integral_max"][i]) for i in range(3)]
    out += [(lay.centres_at + k, -g["eta_max"][k // 9], g["eta_max"][k // 9]) for k in range(27)]
    lo, hi = g["xi_bounds"]
    out += [(lay.xi_at + i, lo * I, hi * I) for i, I in enumerate((P.Ixx, P.Iyy, P.Izz))]
    return out


@pytest.mark.parametrize("law", ["afibs_euler", "afbs_quat"])
def test_state_box_covers_every_entry_once(law):
    P, G = params.load(), gains_mod.load()
    n = laws.MODULES[law].N_STATE
    seen = np.zeros(n, int)
    for off, cnt, lo, hi in laws.state_bounds(law, P, G):
        seen[off:off + cnt] += 1
    assert seen.tolist() == [1] * n
    assert sorted(i for i, _, _ in boxes(law, P, G)) == list(range(n))


@pytest.mark.parametrize("law", ["afibs_euler", "afbs_quat"])
def test_each_state_entry_outside_its_box_is_a_corrupt_state(law):
    P, G = params.load(), gains_mod.load()
    c = compiled.load(law)
    ref = laws.reference(law, (0.0, 0.0, 0.0))
    init = np.float32(laws.initial_state(law, P))
    for i, lo, hi in boxes(law, P, G):
        for value, bad in ((hi, False), (lo, False), (hi * 1.01 + 1e-3, True), (lo - abs(lo) * 0.01 - 1e-3, True)):
            c.reset()
            s = c.state.copy()
            s[i] = value
            c.state = s
            _, st = c.step(LEVEL, ref, P.mass * P.g, 0.0025)
            if bad:
                assert st == ERR_STATE, (i, value, st)
                assert np.array_equal(c.state, init), i
            else:
                assert st in (0, 1), (i, value, st)
