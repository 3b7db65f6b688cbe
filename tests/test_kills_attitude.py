"""Attitude conversions at and near the singular pitch (±90°) and at extreme attitudes, in the
three backends (issue 15: these attitudes were never exercised)."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from symquad import attitude as att
from symquad.ops import CASADI, NUMPY


@pytest.mark.parametrize("sign", [1, -1])
def test_quaternion_to_euler_at_exactly_90_degrees_pitch(sign):
    """At ±90° pitch rounding can push 2(q0 q2 − q3 q1) past ±1: the clamp gives ±π/2, not NaN;
    a slightly over-long quaternion (|Q| = 1 + 1e-9) does the same."""
    for psi in (0.0, 0.7, -2.5):
        q = att.euler_to_quaternion(0.0, sign * math.pi / 2, psi) * (1 + 1e-9)
        eta = att.quaternion_to_euler(q)
        assert np.all(np.isfinite(eta))
        assert eta[1] == sign * math.pi / 2
    q = np.array([math.sqrt(0.5), 0.0, sign * math.sqrt(0.5), 0.0]) * 1.000001
    assert float(att.quaternion_to_euler(q)[1]) == sign * math.pi / 2


@pytest.mark.parametrize("theta_deg", [89.0, 89.9, -89.9, -89.0, 80.0])
def test_round_trip_near_the_singular_pitch(theta_deg):
    theta = math.radians(theta_deg)
    for phi, psi in ((0.3, -1.2), (-2.9, 3.0), (1.0, 0.0)):
        q = att.euler_to_quaternion(phi, theta, psi)
        eta = att.quaternion_to_euler(q)
        assert np.allclose(eta, [phi, theta, psi], atol=1e-6)
        want = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
        assert np.allclose(att.euler_to_rotation(*eta), want, atol=1e-9)
        assert np.allclose(att.quaternion_to_rotation(q), want, atol=1e-12)


def test_extreme_attitudes_upside_down_and_yaw_wrap():
    for phi, theta, psi in ((math.pi, 0.0, 0.0), (0.0, 0.0, math.pi), (-math.pi, 0.4, -math.pi),
                            (3.1, -1.5, 3.1), (-3.1, 1.5, -3.1)):
        q = att.euler_to_quaternion(phi, theta, psi)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        want = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
        assert np.allclose(att.quaternion_to_rotation(q), want, atol=1e-12)
        eta = att.quaternion_to_euler(q)
        assert np.allclose(att.euler_to_rotation(*eta), want, atol=1e-9)
        # upside down: R33 = cos phi cos theta < 0
    assert att.quaternion_to_rotation(att.euler_to_quaternion(math.pi, 0, 0))[2, 2] == pytest.approx(-1.0)


def test_euler_rates_near_the_singularity_and_the_trig_free_form():
    """W(η)⁻¹ grows like 1/cos θ near 90°: compared with the inverse of W(η) and with the
    trig-free form read off R(Q), at 85° and 89.5° pitch, in numpy and CasADi."""
    rng = np.random.default_rng(5)
    import casadi as ca
    for theta_deg in (85.0, 89.5, -89.5):
        eta = np.array([0.4, math.radians(theta_deg), -1.1])
        w = rng.normal(size=3)
        Winv = att.euler_rate_matrix(eta[0], eta[1])
        assert np.allclose(Winv @ att.body_rate_matrix(eta[0], eta[1]), np.eye(3), atol=1e-9)
        rates = att.euler_rates(eta, w)
        q = att.euler_to_quaternion(*eta)
        assert np.allclose(att.euler_rates_from_quaternion(q, w), rates, rtol=1e-7, atol=1e-7)
        ce = ca.DM(eta)
        cw = ca.DM(w)
        got = np.array(ca.evalf(att.euler_rates(ce, cw, CASADI))).ravel()
        assert np.allclose(got, rates, rtol=1e-12, atol=1e-12)
        # the yaw rate at 89.5° is about 1/cos θ ≈ 115 times the body rates
        if abs(theta_deg) > 89:
            assert np.max(np.abs(rates)) > 20 * np.max(np.abs(w))


def test_quaternion_error_and_inverse_at_antipodes():
    q = att.euler_to_quaternion(0.2, -0.4, 2.0)
    for qq in (q, -q):                                             # Q and -Q: the same attitude
        e = att.quaternion_error(qq, q)
        assert abs(abs(e[0]) - 1.0) < 1e-12 and np.allclose(e[1:], 0, atol=1e-12)
    p = att.euler_to_quaternion(math.pi, 0, 0)                     # 180° about x
    e = att.quaternion_error(p, att.quaternion_identity())
    assert np.allclose(np.abs(e), [0, 1, 0, 0], atol=1e-12)
    assert np.allclose(att.quaternion_multiply(q, att.quaternion_inverse(q)), [1, 0, 0, 0], atol=1e-12)
    assert np.allclose(att.quaternion_multiply(att.quaternion_inverse(q), q), [1, 0, 0, 0], atol=1e-12)
