"""The four laws: closed-form properties, reductions, and the closed-loop error dynamics."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from symquad import attitude as att
from symquad import laws, models
from symquad.laws import allocation, fuzzy
from symquad.ops import NUMPY


@pytest.fixture(scope="module")
def G():
    return laws.load_gains()


def frozen(G, law, **extra):
    """Adaptation frozen: Γ⁻¹ = λ⁻¹ = 0, σ = ϱ = 0."""
    g = laws.law_gains(law, G)
    g.update(gamma=(math.inf,) * 3, sigma=(0.0,) * 3, rho=(0.0,) * 3)
    g["lambda"] = (math.inf,) * 3
    g.update(extra)
    return g


def meas_from_euler(eta, eta_dot):
    q = att.euler_to_quaternion(*eta)
    w = att.body_rate_matrix(eta[0], eta[1]) @ np.asarray(eta_dot)
    return np.r_[q, w]


def rk4(f, y, h):
    k1 = f(y)
    k2 = f(y + h / 2 * k1)
    k3 = f(y + h / 2 * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_bs_euler_closed_loop_equals_linear_error_dynamics(P, G):
    """On its design model (3.12 corrected: η̈ = drift(η̇) + I⁻¹τ) bs_euler gives
    e1' = −k1 e1 + ē2, ē2' = −e1 − k2 ē2 (5.3)–(5.11); compared with the matrix exponential."""
    ctl = laws.build_control("bs_euler", P, G)
    pd = P.model_dict()
    k = G["bs_euler"]["k"]
    omega_r = 150.0
    ref = np.zeros(9)

    def f(y):
        eta, etad = y[:3], y[3:]
        tau = np.array(ctl([], meas_from_euler(eta, etad), ref, omega_r)[0]).ravel()
        acc = np.asarray(models.angular_accel(etad, tau, omega_r, pd, NUMPY))
        return np.r_[etad, acc]

    y = np.array([0.2, 0.1, 0.3, 0.0, 0.0, 0.0])
    h, n = 1e-3, 1500
    for _ in range(n):
        y = rk4(f, y, h)
    t = n * h
    for i in range(3):
        k1, k2 = k[2 * i], k[2 * i + 1]
        A = np.array([[-k1, 1.0], [-1.0, -k2]])
        z0 = np.array([[0.2, 0.1, 0.3][i], k1 * [0.2, 0.1, 0.3][i]])  # ē2(0) = e2 + k1 e1
        z = expm(A * t) @ z0
        assert y[i] == pytest.approx(z[0], abs=1e-9)
        assert y[3 + i] == pytest.approx(z[1] - k1 * z[0], abs=1e-8)
    assert abs(y[0]) > 1e-3  # not yet converged: the comparison is not of two zeros


def test_afibs_frozen_exact_closed_loop_is_linear(P, G):
    """Adaptation frozen, ξ̂ = I and the exact coupling in place of η̂ᵀS: (5.38)–(5.72) give
    ėa = −ka ea + ē1, ē1' = −ea − k1 ē1 + ē2, ē2' = −ē1 − (k2 + ½) ē2."""
    g = frozen(G, "afibs_euler")
    ctl = laws.build_control("afibs_euler", P, g, exact_estimator=True)
    pd = P.model_dict()
    s0 = np.array(laws.initial_state("afibs_euler", P, G))
    ref = np.zeros(9)
    omega_r = -80.0

    def f(y):
        eta, etad, s = y[:3], y[3:6], y[6:]
        tau, sd = ctl(s, meas_from_euler(eta, etad), ref, omega_r)
        acc = np.asarray(models.angular_accel(etad, np.array(tau).ravel(), omega_r, pd, NUMPY))
        return np.r_[etad, acc, np.array(sd).ravel()]

    y = np.r_[0.2, 0.1, 0.3, 0.0, 0.0, 0.0, s0]
    h, n = 5e-4, 1000
    for _ in range(n):
        y = rk4(f, y, h)
    assert np.allclose(y[36:39], s0[30:33])          # inertia estimates frozen
    ka, k = g["ka"], g["k"]
    for i in range(3):
        kai, k1, k2 = ka[i], k[2 * i], k[2 * i + 1]
        A = np.array([[-kai, 1.0, 0.0], [-1.0, -k1, 1.0], [0.0, -1.0, -(k2 + 0.5)]])
        e1 = [0.2, 0.1, 0.3][i]
        z0 = np.array([0.0, e1, (kai + k1) * e1])
        z = expm(A * n * h) @ z0
        ea = y[6 + i]
        assert ea == pytest.approx(z[0], abs=1e-9)
        assert y[i] == pytest.approx(z[1] - kai * z[0], abs=1e-9)


def test_afbs_quat_frozen_exact_reduces_to_bs_quat(P, G, rng):
    """ξ̂ = I, η̂ᵀS = the true coupling, adaptation frozen: rebuilt (5.143)–(5.146) equal
    bs_quat (5.104) with k4..k6 raised by ½ (the Young term of (5.135))."""
    g = frozen(G, "afbs_quat")
    af = laws.build_control("afbs_quat", P, g, exact_estimator=True)
    kq = list(G["afbs_quat"]["k"])
    bs = laws.build_control("bs_quat", P, {"k": kq[:3] + [x + 0.5 for x in kq[3:]]})
    s0 = laws.initial_state("afbs_quat", P, G)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        qd = rng.normal(size=4)
        qd /= np.linalg.norm(qd)
        meas = np.r_[q, rng.normal(size=3)]
        ref = np.r_[qd, rng.normal(scale=0.2, size=3)]
        om = rng.normal(scale=300)
        ta, sd = af(s0, meas, ref, om)
        tb, _ = bs([], meas, ref, om)
        assert np.allclose(np.array(ta), np.array(tb), rtol=1e-12, atol=1e-12)
        assert np.allclose(np.array(sd), 0.0)


def test_inertia_estimate_grows_while_the_error_is_large(P, G, rng):
    """(5.61), (5.132 corrected): ξ̂̇ = −λ⁻¹ ū s with ū ≈ −(k + ½) s away from the origin, so
    the estimate rises with the error energy whatever the true inertia (see the 30 % test)."""
    for law, state_slice in (("afbs_quat", slice(0, 9)), ("afibs_euler", slice(3, 12))):
        g = laws.law_gains(law, G)
        g.update(sigma=(0.0,) * 3, rho=(0.0,) * 3)
        ctl = laws.build_control(law, P, g)
        s = np.array(laws.initial_state(law, P, G)) + rng.normal(scale=0.01, size=len(laws.MODULES[law].STATE))
        meas = np.r_[att.euler_to_quaternion(0.1, -0.2, 0.3), 0.5, -0.4, 0.3]
        ref = laws.reference(law, (0.0, 0.0, 0.0))
        tau, sd = ctl(s, meas, ref, 0.0)
        sd = np.array(sd).ravel()
        # ξ̂̇1 has the sign of −ū1 s1; ū1 s1 < 0 near the origin (ū ≈ −k s) so ξ̂ grows
        assert sd[-3] > 0


def test_fuzzy_partition_of_unity(G, rng):
    fz = G.fuzzy
    for x in rng.uniform(-30, 30, 200):
        m = [float(v) for v in fuzzy.memberships(x, fz, NUMPY)]
        assert sum(m) == pytest.approx(1.0, abs=1e-12)
        assert all(0 <= v <= 1 for v in m)
    S = np.asarray(fuzzy.basis(0.7, -0.2, fz, NUMPY))
    assert S.sum() == pytest.approx(1.0)
    assert S.shape == (9,)
    # rule 6 = (Z, P): (x1 = 0.7 in Z with 1 - 0.7/1.5) * (x2 = -0.2 in N with 0.2/1.5)
    assert S[3] == pytest.approx((1 - 0.7 / 1.5) * (0.2 / 1.5))






def test_allocation_saturates(P):
    pd = P.model_dict()
    om, nsat = allocation.allocate(P.mass * P.g, np.array([0.0, 0.0, 0.3]), pd, NUMPY)
    om = np.asarray(om)
    assert om[1] == 0.0 and om[3] == 0.0          # 0.3 N m of yaw at hover: rotors 2, 4 stop
    assert 0 < om[0] < P.omega_max
    assert float(nsat) == 2
    om, nsat = allocation.allocate(80.0, np.zeros(3), pd, NUMPY)
    assert np.allclose(np.asarray(om), P.omega_max) and float(nsat) == 4


def test_esc_and_rc_mappings(P):
    pd = P.model_dict()
    assert allocation.esc_pulse_us(0.0, pd, 1000, 2000, NUMPY) == 1000
    assert allocation.esc_pulse_us(P.omega_max, pd, 1000, 2000, NUMPY) == 2000
    assert allocation.esc_pulse_us(P.omega_max / 2, pd, 1000, 2000, NUMPY) == pytest.approx(1500)
    assert allocation.esc_pulse_us(2 * P.omega_max, pd, 1000, 2000, NUMPY) == 2000
    assert allocation.rc_stick(1502, 1001, 2003, NUMPY) == pytest.approx(0.0)
    assert allocation.rc_stick(2003, 1001, 2003, NUMPY) == pytest.approx(1.0)
    assert allocation.rc_stick(900, 1001, 2003, NUMPY) == pytest.approx(-1.0)
    assert allocation.rc_throttle(1001, 1001, 2003, NUMPY) == 0.0
    assert allocation.rc_throttle(1752.5, 1001, 2003, NUMPY) == pytest.approx(0.75)


def test_step_discretisation_is_explicit_euler(P, G, rng):
    """Thesis-exact (projection off): s + dt ṡ; bounded adaptation (the default): the same
    step clipped to the box of the gains file."""
    exact = G.replace("afibs_euler", projection=False)
    step = laws.build_step("afibs_euler", P, exact)
    ctl = laws.build_control("afibs_euler", P, exact)
    s = np.array(laws.initial_state("afibs_euler", P, G))
    meas = np.r_[att.euler_to_quaternion(0.2, 0.1, 0.3), 0.1, 0.2, -0.3]
    ref = np.zeros(9)
    wl = np.array([500.0, 520.0, 510.0, 505.0])
    om, sn, tau, nsat = step(s, meas, ref, 15.0, wl, 0.0025)
    tau2, sd = ctl(s, meas, ref, -500 + 520 - 510 + 505)
    euler = s + 0.0025 * np.array(sd).ravel()
    assert np.allclose(np.array(sn).ravel(), euler)
    assert np.allclose(np.array(tau), np.array(tau2))
    # one step from the nominal inertias at this error leaves the box: ξ̂ ends on its bound
    lo = np.zeros(33) - np.inf
    hi = np.zeros(33) + np.inf
    for off, n, a, b in laws.state_bounds("afibs_euler", P, G):
        lo[off:off + n], hi[off:off + n] = a, b
    assert np.any(euler > hi)
    boxed = G.replace("afibs_euler", freeze_on_saturation=False)
    projected = laws.build_step("afibs_euler", P, boxed)(s, meas, ref, 15.0, wl, 0.0025)[1]
    assert np.allclose(np.array(projected).ravel(), np.clip(euler, lo, hi))
    # the default also freezes the state on a step that clips a rotor (this one does)
    assert float(nsat) > 0
    frozen = laws.build_step("afibs_euler", P, G)(s, meas, ref, 15.0, wl, 0.0025)[1]
    assert np.array_equal(np.array(frozen).ravel(), s)
    xi = np.array(projected).ravel()[30:]
    nominal = np.array([P.Ixx, P.Iyy, P.Izz])
    assert xi[0] == pytest.approx(5.0 * nominal[0]) and xi[2] == pytest.approx(5.0 * nominal[2])


def test_gains_file_validation(tmp_path):
    from symquad.laws import gains as gm
    from symquad.params import ParamError
    text = gm.DEFAULT_PATH.read_text()
    bad = tmp_path / "g.toml"
    bad.write_text(text + "\n[bs_euler]\nk = [2.0, 100.0]\n")
    with pytest.raises(ParamError, match=r"bs_euler\.k.*6 numbers"):
        gm.load(bad)
    bad.write_text(text + "\n[afibs_euler]\nsigma = [-1.0, 0.01, 0.01]\n")
    with pytest.raises(ParamError, match=r"afibs_euler\.sigma: must be >= 0"):
        gm.load(bad)
    bad.write_text(text + "\n[afibs_euler]\nlambda = [0.0, 1.0, 1.0]\n")
    with pytest.raises(ParamError, match=r"afibs_euler\.lambda: must be > 0"):
        gm.load(bad)
    bad.write_text(text + "\n[afibs_euler]\nkappa = [1.0]\n")
    with pytest.raises(ParamError, match=r"unknown key.*afibs_euler\.kappa"):
        gm.load(bad)
    # a section overrides only the keys it names; the rest are the registry's defaults
    bad.write_text(text + "\n[afibs_euler]\nlambda = [1e4, 2e4, 3e4]\n")
    g = gm.load(bad)
    assert g["afibs_euler"]["lambda"] == (1e4, 2e4, 3e4)
    assert g["afibs_euler"]["gamma"] == laws.MODULES["afibs_euler"].defaults()["gamma"] == (50.0,) * 3
    bad.write_text(text.replace("Z = [-1.5, 0.0, 0.0, 1.5]", "Z = [1.5, 0.0, 0.0, 1.5]"))
    with pytest.raises(ParamError, match=r"fuzzy\.Z.*a < b <= c < d"):
        gm.load(bad)
    with pytest.raises(ValueError, match="unknown law"):
        laws.build_step("pid", {}, gm.load())


@pytest.mark.parametrize("law", laws.LAWS)
def test_optimised_forms_equal_the_printed_forms(law, P, G, rng):
    """Partition-of-unity fuzzy basis, trig-free Euler rates and the factored Euler update
    (the firmware's forms) against the printed forms (``naive=True``) at random inputs."""
    a = laws.build_step(law, P, G)
    b = laws.build_step(law, P, G, naive=True)
    s0 = np.array(laws.initial_state(law, P, G))
    for _ in range(50):
        eta = np.r_[rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3)]
        meas = np.r_[att.euler_to_quaternion(*eta), rng.uniform(-5, 5, 3)]
        ref = laws.reference(law, rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3))
        s = s0 + (rng.normal(scale=0.1, size=s0.size) if s0.size else 0)
        wl = rng.uniform(0, P.omega_max, 4)
        oa = a(s, meas, ref, 15.0, wl, 0.0025)
        ob = b(s, meas, ref, 15.0, wl, 0.0025)
        for x, y in zip(oa, ob):
            assert np.allclose(np.array(x), np.array(y), rtol=1e-9, atol=1e-9)
