"""Attitude algebra (thesis chapter 2) against scipy's Rotation as an independent oracle."""
import numpy as np
from scipy.spatial.transform import Rotation

from symquad import attitude as att

N = 1000


def random_euler(rng, n=N, pitch_margin=1e-3):
    phi = rng.uniform(-np.pi, np.pi, n)
    theta = rng.uniform(-np.pi / 2 + pitch_margin, np.pi / 2 - pitch_margin, n)
    psi = rng.uniform(-np.pi, np.pi, n)
    return np.stack([phi, theta, psi], axis=1)


def random_quat(rng, n=N):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def scipy_quat(q):  # scalar-first -> scipy's scalar-last
    return np.array([q[1], q[2], q[3], q[0]])


def test_euler_to_rotation_matches_scipy_zyx(rng):
    for phi, theta, psi in random_euler(rng):
        ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
        assert np.allclose(att.euler_to_rotation(phi, theta, psi), ref, atol=1e-12)


def test_elementary_rotations_match_scipy(rng):
    for a in rng.uniform(-np.pi, np.pi, 50):
        assert np.allclose(att.rot_x(a), Rotation.from_euler("x", a).as_matrix(), atol=1e-14)
        assert np.allclose(att.rot_y(a), Rotation.from_euler("y", a).as_matrix(), atol=1e-14)
        assert np.allclose(att.rot_z(a), Rotation.from_euler("z", a).as_matrix(), atol=1e-14)


def test_euler_to_quaternion_matches_scipy(rng):
    for phi, theta, psi in random_euler(rng):
        q = att.euler_to_quaternion(phi, theta, psi)
        ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()  # x, y, z, w
        ref = np.array([ref[3], ref[0], ref[1], ref[2]])
        assert np.allclose(q, ref, atol=1e-12) or np.allclose(q, -ref, atol=1e-12)


def test_quaternion_to_euler_matches_scipy(rng):
    for q in random_quat(rng):
        eta = att.quaternion_to_euler(q)
        psi, theta, phi = Rotation.from_quat(scipy_quat(q)).as_euler("ZYX")
        # compare rotations (angle wrap-around and the pitch singularity make raw angles fragile)
        assert np.allclose(att.euler_to_rotation(*eta),
                           att.euler_to_rotation(phi, theta, psi), atol=1e-9)
        assert abs(eta[1] - theta) < 1e-6


def test_euler_quaternion_round_trip(rng):
    for eta in random_euler(rng):
        back = att.quaternion_to_euler(att.euler_to_quaternion(*eta))
        assert np.allclose(back, eta, atol=1e-9)


def test_quaternion_to_rotation_matches_scipy(rng):
    for q in random_quat(rng):
        ref = Rotation.from_quat(scipy_quat(q)).as_matrix()
        assert np.allclose(att.quaternion_to_rotation(q), ref, atol=1e-12)


def test_quaternion_multiply_composes_rotations(rng):
    qs, ps = random_quat(rng), random_quat(rng)
    for q, p in zip(qs, ps):
        prod = att.quaternion_multiply(q, p)
        ref = (Rotation.from_quat(scipy_quat(q)) * Rotation.from_quat(scipy_quat(p))).as_quat()
        ref = np.array([ref[3], ref[0], ref[1], ref[2]])
        assert np.allclose(prod, ref, atol=1e-12) or np.allclose(prod, -ref, atol=1e-12)
        # R(Q1 ⊙ Q2) = R(Q1) R(Q2)
        assert np.allclose(att.quaternion_to_rotation(prod),
                           att.quaternion_to_rotation(q) @ att.quaternion_to_rotation(p),
                           atol=1e-12)


def test_quaternion_inverse_matches_scipy(rng):
    for q in random_quat(rng):
        ref = Rotation.from_quat(scipy_quat(q)).inv().as_matrix()
        assert np.allclose(att.quaternion_to_rotation(att.quaternion_inverse(q)), ref, atol=1e-12)


def test_identities_2_6_2_7(rng):
    for phi, theta, psi in random_euler(rng, 200):
        R = att.euler_to_rotation(phi, theta, psi)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-13)          # (2.6)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-13)          # (2.6)
        assert abs(np.linalg.det(R) - 1.0) < 1e-12                  # (2.7), proper rotation


def test_identity_2_17(rng):
    for q in random_quat(rng, 200):
        qi = att.quaternion_identity()
        assert np.allclose(att.quaternion_multiply(q, att.quaternion_inverse(q)), qi, atol=1e-14)
        assert np.allclose(att.quaternion_multiply(att.quaternion_inverse(q), q), qi, atol=1e-14)
        assert abs(att.quaternion_norm(q) - 1.0) < 1e-14            # (2.10), (2.12)


def test_skew_identities_2_22_to_2_25(rng):
    for _ in range(200):
        x, y = rng.normal(size=3), rng.normal(size=3)
        R = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
        S = att.skew
        assert np.allclose(S(x).T, -S(x))                              # skew symmetry
        assert np.allclose(S(x) @ y, np.cross(x, y), atol=1e-13)       # (2.22)
        assert np.allclose(-S(y) @ x, np.cross(x, y), atol=1e-13)      # (2.22)
        assert np.allclose(S(x) @ x, 0, atol=1e-13)                    # (2.23)
        lhs = S(S(x) @ y)
        assert np.allclose(lhs, S(x) @ S(y) - S(y) @ S(x), atol=1e-12)  # (2.24)
        assert np.allclose(lhs, np.outer(y, x) - np.outer(x, y), atol=1e-12)
        assert np.allclose(S(R @ y), R @ S(y) @ R.T, atol=1e-12)       # (2.25)


def test_identity_2_26(rng):
    for q in random_quat(rng, 200):
        assert np.allclose(att.quaternion_to_rotation(q), att.quaternion_to_rotation(-q))


def test_quaternion_kinematics_3_23_against_scipy(rng):
    h = 1e-6
    for q in random_quat(rng, 200):
        w = rng.normal(size=3)
        # body rates: R(t+h) = R(t) exp(S(w) h)
        r_next = Rotation.from_quat(scipy_quat(q)) * Rotation.from_rotvec(w * h)
        qn = r_next.as_quat()
        qn = np.array([qn[3], qn[0], qn[1], qn[2]])
        if np.dot(qn, q) < 0:
            qn = -qn
        assert np.allclose((qn - q) / h, att.quaternion_derivative(q, w), atol=1e-5)


def test_euler_rates_3_24_against_scipy(rng):
    h = 1e-6
    for eta in random_euler(rng, 200, pitch_margin=0.2):
        w = rng.normal(size=3)
        r = Rotation.from_euler("ZYX", eta[::-1]) * Rotation.from_rotvec(w * h)
        eta_next = r.as_euler("ZYX")[::-1]
        d = eta_next - eta
        d = (d + np.pi) % (2 * np.pi) - np.pi
        assert np.allclose(d / h, att.euler_rates(eta, w), atol=1e-4)
        # W(η) inverts W(η)⁻¹
        assert np.allclose(att.body_rate_matrix(eta[0], eta[1]) @ att.euler_rate_matrix(eta[0], eta[1]),
                           np.eye(3), atol=1e-12)


def test_quaternion_error_is_identity_at_target(rng):
    for q in random_quat(rng, 50):
        assert np.allclose(att.quaternion_error(q, q), [1, 0, 0, 0], atol=1e-14)


def test_backends_agree_casadi_numpy_sympy(rng):
    import casadi as ca
    import sympy as sp
    from symquad.ops import CASADI, SYMPY
    eta = (0.3, -0.4, 1.1)
    ref = att.euler_to_rotation(*eta)
    x = ca.SX.sym("x", 3)
    f = ca.Function("R", [x], [att.euler_to_rotation(x[0], x[1], x[2], ops=CASADI)])
    assert np.allclose(np.array(f(eta)), ref, atol=1e-14)
    a, b, c = sp.symbols("a b c")
    Rs = att.euler_to_rotation(a, b, c, ops=SYMPY).subs({a: eta[0], b: eta[1], c: eta[2]})
    assert np.allclose(np.array(Rs.evalf(), dtype=float), ref, atol=1e-14)


def test_trig_free_euler_rates_equal_3_24(rng):
    for eta in random_euler(rng, 300, pitch_margin=0.05):
        q = att.euler_to_quaternion(*eta)
        w = rng.normal(size=3)
        assert np.allclose(att.euler_rates_from_quaternion(q, w), att.euler_rates(eta, w),
                           rtol=1e-10, atol=1e-10)
