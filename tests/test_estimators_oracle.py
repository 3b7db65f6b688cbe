"""The estimators against an independent implementation, the ahrs package's Mahony and
Madgwick filters, and the generated float32 C against the double update, on 10,000-step IMU
sequences recorded from symquad's plant: symquad.audit.estimator_oracle (the sequences, the
frames, where the discretisations differ and the bound that follows)."""

import pytest

pytest.importorskip("ahrs")

from symquad.audit import estimator_oracle as oracle  # noqa: E402


@pytest.mark.parametrize("kind", oracle.SEQUENCES)
@pytest.mark.parametrize("name", ["mahony", "madgwick"])
def test_agrees_with_ahrs(kind, name, P):
    """symquad's double update and ahrs' filter on the same sequence: their largest quaternion
    difference within the derived bound (the renormalisation's (5/16)|e|³ per step and float64
    rounding), and not 0 (two implementations, not one)."""
    r = oracle.agreement(name, kind, P)
    assert r["max_diff"] <= r["bound"], (kind, r)
    assert r["max_e"] < 1e-3          # far inside the clamps' range
    assert r["max_diff"] > 0


@pytest.mark.parametrize("kind", oracle.SEQUENCES)
@pytest.mark.parametrize("name", ["mahony", "madgwick"])
def test_float32_c_follows_the_double_update(kind, name, P):
    """The generated C (host build, float32) against the double update over the 10,000 steps:
    |q_C − q| <= 1e-4 (oracle.C_BOUND).  Bound: each update rounds ~100 float32 operations
    (relative 6e-8 each, so <= 6e-6 per step); the tilt loop forgets an error at the rate
    k_P dt (Mahony; Madgwick: its step β dt against an error that does not grow), i.e. over
    1/(k_P dt) = 400 steps — 6e-6 × 400 = 2.4e-3 at the very worst, and with rounding errors of
    random sign √400 × 6e-6 = 1.2e-4; the yaw, which nothing corrects, accumulates at most
    6e-6 per step as a random walk, √10⁴ × 6e-8 × 100 ... held by the same 1e-4 (measured
    below ~1e-5).  Every update accepted (status 0)."""
    r = oracle.c_agreement(name, kind, P)
    assert r["statuses"] == [0]
    assert 0 < r["max_diff"] <= oracle.C_BOUND, (kind, name, r)
