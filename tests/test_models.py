"""Dynamic models (chapter 3): each form against the others and against first principles."""
import numpy as np
import pytest

from symquad import attitude as att
from symquad import models, printed, sim
from symquad.ops import NUMPY


def rand_state(rng, tilt=0.6):
    eta = rng.uniform(-tilt, tilt, 3)
    eta[2] = rng.uniform(-np.pi, np.pi)
    return eta, rng.normal(size=3)


def rand_wrench(rng):
    return np.array([rng.uniform(5, 30), *rng.normal(scale=0.3, size=3), rng.normal(scale=200)])


def test_mixing_3_8_is_the_physics_of_the_plus_layout(P, rng):
    pd = P.model_dict()
    for _ in range(50):
        om = rng.uniform(0, P.omega_max, 4)
        thrust = pd["b"] * om**2
        torque = np.zeros(3)
        for (x, y), t, s, w in zip(models.ROTOR_POSITIONS, thrust, models.ROTOR_SPIN, om):
            r = np.array([x, y, 0.0]) * pd["l"]
            torque += np.cross(r, [0, 0, t])
            torque += -s * pd["k"] * w**2 * np.array([0, 0, 1.0])  # reaction to the drag torque
        u = models.mixing(om**2, pd, ops=NUMPY)
        assert u[0] == pytest.approx(thrust.sum())
        assert np.allclose(u[1:], torque, rtol=1e-12, atol=1e-15)


def test_exact_euler_lagrange_equals_newton_euler(P, rng):
    el = models.euler_lagrange(P, "exact")
    ne = models.newton_euler_euler(P)
    h = 1e-7
    for _ in range(100):
        eta, etad = rand_state(rng)
        u = rand_wrench(rng)
        x = np.r_[0, 0, 0, eta, rng.normal(size=3), etad]
        xd = np.array(el(x, u)).ravel()
        W = att.body_rate_matrix(eta[0], eta[1])
        w = W @ etad
        Wdot = (att.body_rate_matrix(*(eta[:2] + h * etad[:2])) -
                att.body_rate_matrix(*(eta[:2] - h * etad[:2]))) / (2 * h)
        wdot_el = W @ xd[9:12] + Wdot @ etad
        wdot_ne = np.array(ne(np.r_[eta, w], u)).ravel()[3:6]
        assert np.allclose(wdot_el, wdot_ne, rtol=1e-6, atol=1e-6)
        # translational part (3.10)/(3.11) against v' of (3.16)
        acc = models.translational_accel(att.euler_to_rotation(*eta), u[0], P.model_dict(), NUMPY)
        assert np.allclose(xd[6:9], acc, atol=1e-12)


def test_thesis_kinetic_energy_gives_decoupled_rotation(P, rng):
    """(3.3) with constant I: the Lagrangian yields I η̈ = τ − Ga(η̇), no coupling terms."""
    el = models.euler_lagrange(P, "thesis")
    pd = P.model_dict()
    for _ in range(20):
        eta, etad = rand_state(rng)
        u = rand_wrench(rng)
        xd = np.array(el(np.r_[0, 0, 0, eta, 0, 0, 0, etad], u)).ravel()
        ga = models.gyroscopic_torque(etad, u[4], pd, NUMPY)
        assert np.allclose(xd[9:12], (u[1:4] - ga) / [pd["Ixx"], pd["Iyy"], pd["Izz"]])


def test_printed_3_12_matches_newton_euler_only_at_level_attitude_with_l_removed(P, rng):
    pd = P.model_dict()
    ne = models.newton_euler_euler(P)
    for _ in range(20):
        w = rng.normal(size=3)
        u = rand_wrench(rng)
        wd = np.array(ne(np.r_[0, 0, 0, w], u)).ravel()[3:6]
        p1 = dict(pd, l=1.0)
        assert np.allclose(printed.eq_3_12(w, u[1:4], u[4], p1, NUMPY), wd, rtol=1e-12)
        # as printed (torques multiplied by l once more) it does not
        assert not np.allclose(printed.eq_3_12(w, u[1:4], u[4], pd, NUMPY), wd, rtol=1e-3)


def test_quaternion_model_and_euler_rate_model_agree(P, rng):
    nq = models.newton_euler_quat(P, inputs="wrench")
    ne = models.newton_euler_euler(P)
    h = 1e-7
    for _ in range(50):
        eta, w = rand_state(rng)
        u = rand_wrench(rng)
        q = att.euler_to_quaternion(*eta)
        xq = np.array(nq(np.r_[0, 0, 0, 0, 0, 0, q, w], u)).ravel()
        xe = np.array(ne(np.r_[eta, w], u)).ravel()
        assert np.allclose(xq[10:13], xe[3:6], rtol=1e-12)
        etad = xe[0:3]
        qdot = (att.euler_to_quaternion(*(eta + h * etad)) -
                att.euler_to_quaternion(*(eta - h * etad))) / (2 * h)
        assert np.allclose(qdot, xq[6:10], atol=1e-6)


def test_rotor_input_equals_wrench_input(P, rng):
    nr = models.newton_euler_quat(P, inputs="rotor")
    nw = models.newton_euler_quat(P, inputs="wrench")
    for _ in range(20):
        x = sim.initial_state(rng.uniform(-1, 1, 3), rng.normal(size=3))
        om = rng.uniform(0, P.omega_max, 4)
        u = np.asarray(models.rotor_wrench(om, P.model_dict(), NUMPY))
        assert u[4] == pytest.approx(-om[0] + om[1] - om[2] + om[3])
        assert np.allclose(np.array(nr(x, om)), np.array(nw(x, u)))


def test_rotor_dynamics_equilibrium_3_21_3_22(P, rng):
    nd = models.newton_euler_quat(P, rotor_dynamics=True)
    nr = models.newton_euler_quat(P, inputs="rotor")
    for _ in range(20):
        x = sim.initial_state(rng.uniform(-1, 1, 3), rng.normal(size=3))
        om = rng.uniform(100, P.omega_max, 4)
        tau_m = P.k * om**2  # Q_i = k Omega_i^2 (3.22) balances the motor torque
        xd = np.array(nd(np.r_[x, om], tau_m)).ravel()
        assert np.allclose(xd[13:17], 0, atol=1e-9)
        assert np.allclose(xd[:13], np.array(nr(x, om)).ravel(), rtol=1e-12, atol=1e-12)
        # extra motor torque spins that rotor up at (tau - k w^2) / Jr
        tau2 = tau_m + np.array([1e-3, 0, 0, 0])
        xd2 = np.array(nd(np.r_[x, om], tau2)).ravel()
        assert xd2[13] == pytest.approx(1e-3 / P.Jr)


def test_gyroscopic_sign_conserves_total_angular_momentum(P):
    """First principles for (3.18)/(3.20): with drag-free props (k = 0) and balanced thrust,
    the body + rotor angular momentum R (I ω + Jr Ωr ẑ) is constant in the inertial frame."""
    pd = dict(P.model_dict(), k=0.0, g=0.0)
    om = np.array([0.0, 600.0, 0.0, 600.0])  # the counter-clockwise pair: Ωr = +1200
    x0 = sim.initial_state((0.1, -0.2, 0.3), (2.0, -1.0, 0.5))
    tr = sim.simulate(pd, x0, lambda t, x: om, 2.0, dt=1e-3)
    I = np.diag([pd["Ixx"], pd["Iyy"], pd["Izz"]])
    hr = pd["Jr"] * 1200.0 * np.array([0, 0, 1.0])
    H = np.array([att.quaternion_to_rotation(x[6:10]) @ (I @ x[10:13] + hr) for x in tr.x])
    assert np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]) < 1e-9
    # with the opposite gyroscopic sign the momentum would not be kept
    pd_wrong = dict(pd, Jr=-pd["Jr"])
    tr2 = sim.simulate(pd_wrong, x0, lambda t, x: om, 2.0, dt=1e-3)
    H2 = np.array([att.quaternion_to_rotation(x[6:10]) @ (I @ x[10:13] + hr) for x in tr2.x])
    assert np.max(np.linalg.norm(H2 - H2[0], axis=1)) / np.linalg.norm(H2[0]) > 1e-3


def test_bad_model_options(P):
    with pytest.raises(ValueError, match="form"):
        models.euler_lagrange(P, "approximate")
    with pytest.raises(ValueError, match="inputs"):
        models.newton_euler_quat(P, inputs="volts")
