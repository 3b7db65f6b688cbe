"""Translational Euler–Lagrange dynamics (3.2)–(3.6) against Newton–Euler (3.15): hover, free
fall and tilted thrust (issue 15: the audit compares the rotational part only)."""
import numpy as np
import pytest

from symquad import attitude as att
from symquad import models


@pytest.mark.parametrize("form", ["exact", "thesis"])
def test_euler_lagrange_translation(P, form):
    f = models.euler_lagrange(P, form)
    m, g = P.mass, P.g
    x = np.zeros(12)
    x[2] = 3.0                                                      # height does not matter
    hover = np.array(f(x, [m * g, 0, 0, 0, 0])).ravel()
    assert np.allclose(hover, 0, atol=1e-12)
    fall = np.array(f(x, [0, 0, 0, 0, 0])).ravel()
    assert fall[8] == pytest.approx(-g) and np.allclose(np.delete(fall, 8), 0, atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(5):
        eta = rng.uniform(-0.6, 0.6, 3)
        x = np.r_[rng.normal(size=3), eta, rng.normal(size=3), np.zeros(3)]
        U1 = rng.uniform(5, 25)
        acc = np.array(f(x, [U1, 0, 0, 0, 0])).ravel()
        want = att.euler_to_rotation(*eta) @ [0, 0, U1 / m] - [0, 0, g]
        assert np.allclose(acc[6:9], want, rtol=1e-12, atol=1e-12)
        assert np.allclose(acc[:6], x[6:12])
