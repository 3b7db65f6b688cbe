"""Dynamic models (chapter 3): each form against the others.

The first-principles checks of the models — (3.8) against Σ r × T, Euler–Lagrange (exact)
against Newton–Euler, the gyroscopic sign against angular-momentum conservation, the
thesis-form Lagrangian (3.3) and the l-scaling of (3.12) — are
audit checks (symquad/audit.py: mixing-3.8, el-exact-vs-ne, gyroscopic-3.18-3.20,
lagrangian-thesis-3.2-3.12, input-scaling-3.12), pinned
and mutation-tested in tests/test_audit.py; they are not repeated here."""
import numpy as np
import pytest

from symquad import attitude as att
from symquad import models, sim
from symquad.ops import NUMPY


def rand_state(rng, tilt=0.6):
    eta = rng.uniform(-tilt, tilt, 3)
    eta[2] = rng.uniform(-np.pi, np.pi)
    return eta, rng.normal(size=3)


def rand_wrench(rng):
    return np.array([rng.uniform(5, 30), *rng.normal(scale=0.3, size=3), rng.normal(scale=200)])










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




def test_bad_model_options(P):
    with pytest.raises(ValueError, match="form"):
        models.euler_lagrange(P, "approximate")
    with pytest.raises(ValueError, match="inputs"):
        models.newton_euler_quat(P, inputs="volts")
