"""The estimator registry, its generated C and host binding, and the gains checks of generate."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from symquad import abi, compiled
from symquad import estimators as est
from symquad.codegen import estimator_c, generate
from symquad.laws import gains as gains_mod

FW = Path(__file__).resolve().parent.parent / "firmware_out"


def test_registry_lists_both_estimators_with_the_shared_state():
    assert set(est.ESTIMATORS) == {"mahony", "madgwick"}
    for name, spec in est.ESTIMATORS.items():
        assert est.get(name) is spec
        assert spec.state == ("q0", "q1", "q2", "q3", "b1", "b2", "b3")
        assert spec.initial_state() == [1.0, 0, 0, 0, 0, 0, 0]
    with pytest.raises(ValueError, match="unknown estimator 'kalman'"):
        est.get("kalman")
    assert est.default_name() == "mahony"


def test_header_has_the_fixed_interface():
    h = (FW / "src" / "symquad.h").read_text()
    assert "float gyro[3];" in h and "float accel[3];" in h and "} symquad_imu;" in h
    for name in est.ESTIMATORS:
        assert f"float x[7];" in h and f"}} symquad_{name}_state;" in h
        assert f"void symquad_{name}_init(symquad_{name}_state *s);" in h
        assert (f"int  symquad_{name}_update(symquad_{name}_state *s, const symquad_imu *imu, float dt,"
                in h)
    assert "#define SYMQUAD_ACCEL_SKIPPED   1" in h


def _tilted(deg, axis=(1.0, 0.0, 0.0)):
    h = math.radians(deg) / 2
    a = np.asarray(axis) / np.linalg.norm(axis)
    return [math.cos(h), *(math.sin(h) * a)]


@pytest.mark.parametrize("name", ["mahony", "madgwick"])
def test_host_c_follows_the_double_update(name):
    """float32 C against the double update on a 2000-step noisy sequence from a 30° tilt:
    the quaternions stay within 2e-5 (float32 rounding of ~100 operations per step, contracted
    by the renormalisation and the correction) and the rates within 1e-5 rad/s."""
    c, ne = compiled.load_estimator(name), est.NumericEstimator(name)
    x0 = _tilted(30) + [0.01, -0.02, 0.0]
    c.state, ne.state = x0, np.array(x0)
    rng = np.random.default_rng(3)
    dq = dw = 0.0
    for _ in range(2000):
        gy = rng.normal(size=3) * 0.1
        ac = np.array([0, 0, 9.81]) + rng.normal(size=3) * 0.3
        q, w, s = c.update(gy, ac, 1 / 400)
        q2, w2, gate = ne.step(gy, ac, 1 / 400)
        assert s == 0 and gate == 1.0
        dq, dw = max(dq, np.abs(q - q2).max()), max(dw, np.abs(w - w2).max())
    assert dq < 2e-5 and dw < 1e-5
    assert dq > 0   # float32 against double: not the same arithmetic


@pytest.mark.parametrize("name", ["mahony", "madgwick"])
def test_status_bits_and_outputs_on_bad_input(name):
    c = compiled.load_estimator(name)
    g = 9.81
    c.reset()
    q, w, s = c.update([0.1, 0, 0], [0, 0, 0], 1 / 400)            # free fall: gyro only
    assert s == abi.EST_STATUS_VALUE["ACCEL_SKIPPED"]
    assert q[1] == pytest.approx(0.5 * 0.1 / 400, rel=1e-3)
    q, w, s = c.update([0.1, 0, 0], [0, 0, 8 * g], 1 / 400)        # beyond the gate
    assert s == abi.EST_STATUS_VALUE["ACCEL_SKIPPED"]
    before = c.state.copy()
    q, w, s = c.update([float("nan"), 0, 0], [0, 0, g], 1 / 400)
    assert s == abi.STATUS_VALUE["ERR_MEAS"] and np.all(w == 0) and np.all(c.state == before)
    assert np.array_equal(q, before[:4].astype(float))
    q, w, s = c.update([40.0, 0, 0], [0, 0, g], 1 / 400)           # beyond the gyro range
    assert s == abi.STATUS_VALUE["ERR_MEAS"]
    q, w, s = c.update([0, 0, 0], [0, 0, g], 0.0)
    assert s == abi.STATUS_VALUE["ERR_DT"]
    q, w, s = c.update([0, 0, 0], [0, 0, g], 0.2)
    assert s == abi.STATUS_VALUE["ERR_DT"]
    c.state = [0.9, 0.1, 0.0, 0.0, 0, 0, 0]                        # |q|² = 0.82: corrupt
    q, w, s = c.update([0, 0, 0], [0, 0, g], 1 / 400)
    assert s & abi.STATUS_VALUE["ERR_STATE"] and np.array_equal(q, [1, 0, 0, 0])
    c.state = [1.0, 0, 0, 0, 0.7, 0, 0]                            # bias beyond its bound
    q, w, s = c.update([0, 0, 0], [0, 0, g], 1 / 400)
    assert s == abi.STATUS_VALUE["ERR_STATE"] and np.all(c.state[4:] == 0)


def test_mahony_bias_loop_threshold_is_computed_from_the_rate(P):
    """The discrete loop at rest: eigenvalues of [[1 − dt k_P − dt² k_I, −dt], [dt k_I, 1]] per
    tilt axis, stable while k_I < (4 − 2 dt k_P)/dt² (Jury); the registry's update gives it."""
    G = gains_mod.load()
    for rate in (400.0, 100.0):
        dt = 1 / rate
        k_lim = (4 - 2 * dt * 1.0) / dt ** 2
        assert estimator_c.discrete_bias_loop("mahony", P, G.replace("mahony", k_P=1.0, k_I=0.999 * k_lim), rate)["stable"]
        assert not estimator_c.discrete_bias_loop("mahony", P, G.replace("mahony", k_P=1.0, k_I=1.001 * k_lim), rate)["stable"]


def _gen(tmp_path, text):
    gf = tmp_path / "gains.toml"
    gf.write_text(text)
    out = tmp_path / "fw"
    return subprocess.run([sys.executable, "-m", "symquad.cli", "generate", "--gains", str(gf), "--out",
                           str(out)], capture_output=True, text=True), gf, out


@pytest.mark.parametrize("text, key, why", [
    ("[control]\nfailsafe_error_steps = 10\nrate_hz = 400\n[mahony]\nk_P = 0.0\n", "mahony.k_P", "must be > 0"),
    ("[control]\nfailsafe_error_steps = 10\nrate_hz = 400\n[madgwick]\nbeta = -0.1\n", "madgwick.beta", "must be > 0"),
    ("[control]\nfailsafe_error_steps = 10\nrate_hz = 100\n[mahony]\nk_I = 50000.0\n", "mahony.k_I", "discrete bias loop unstable at 100 Hz"),
    ("[control]\nfailsafe_error_steps = 10\nrate_hz = 100\n[madgwick]\nbeta = 0.5\n", "madgwick.beta", "step bound"),
    ("[control]\nfailsafe_error_steps = 10\nrate_hz = 400\n[estimation]\ndefault = \"kalman\"\n", "estimation.default", "expected one of"),
    ("[control]\nfailsafe_error_steps = 10\nrate_hz = 400\n[estimation]\naccel_gate = [1.1, 1.5]\n", "estimation.accel_gate", "0 < lo < 1 < hi"),
])
def test_generate_refuses_bad_estimator_gains_and_keeps_the_tree(tmp_path, text, key, why):
    fuzzy = "[fuzzy]\nN = [-1000.0, -999.0, -1.5, 0.0]\nZ = [-1.5, 0.0, 0.0, 1.5]\nP = [0.0, 1.5, 999.0, 1000.0]\n"
    r, gf, out = _gen(tmp_path, text + fuzzy)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert str(gf) in line and key in line and why in line
    assert not out.exists()


def test_generate_accepts_k_i_below_the_bound_at_100_hz(tmp_path):
    fuzzy = "[fuzzy]\nN = [-1000.0, -999.0, -1.5, 0.0]\nZ = [-1.5, 0.0, 0.0, 1.5]\nP = [0.0, 1.5, 999.0, 1000.0]\n"
    r, gf, out = _gen(tmp_path, "[control]\nfailsafe_error_steps = 10\nrate_hz = 100\n[mahony]\nk_I = 39000.0\n" + fuzzy)
    assert r.returncode == 0, r.stderr
    assert (out / "src" / "symquad_mahony.c").is_file()


@pytest.fixture(scope="module")
def est_audit():
    from symquad.audit import estimators as audit_est
    return {(c["estimator"], c["id"]): c for c in audit_est.run()}


def test_estimator_audit_verdicts_are_computed(est_audit):
    assert all(c["status"] == "pass" for c in est_audit.values()), est_audit
    assert set(est_audit) == {("mahony", "stationary"), ("mahony", "tilt_convergence"),
                              ("mahony", "bias_estimation"), ("mahony", "yaw_unobservable"),
                              ("mahony", "bias_loop"), ("madgwick", "stationary"),
                              ("madgwick", "madgwick_gradient"), ("madgwick", "tilt_convergence"),
                              ("madgwick", "yaw_unobservable")}
    # the figures are the runs' (default gains, the control rate), within the horizon; the defaults are
    # slow by design (default_gains.toml): Mahony's tilt decays no faster than exp(-k_P t),
    # so 30 -> 0.5 deg takes more than ln(60)/k_P; Madgwick's normalised step turns the
    # estimate at 2 beta: (30 - 0.5) deg / (2 beta)
    from symquad.audit import estimators as audit_est
    G = gains_mod.load().data
    k_p, beta = G["mahony"]["k_P"], G["madgwick"]["beta"]
    assert math.log(60) / k_p < est_audit[("mahony", "tilt_convergence")]["worst"] < audit_est.HORIZON_S
    assert est_audit[("madgwick", "tilt_convergence")]["worst"] == pytest.approx(
        math.radians(30 - 0.5) / (2 * beta), rel=0.01)
    assert 1 / k_p < est_audit[("mahony", "bias_estimation")]["worst"] < audit_est.HORIZON_S
    assert est_audit[("mahony", "stationary")]["worst"] < 1e-12
    rate = G["control"]["rate_hz"]
    assert str(int((4 - 2 * k_p / rate) * rate ** 2)) in est_audit[("mahony", "bias_loop")]["detail"]


def test_a_wrong_madgwick_gradient_fails_the_audit(monkeypatch):
    from symquad.audit import estimators as audit_est
    from symquad.estimators import madgwick
    right = madgwick.gradient

    def wrong(q, a):
        g = right(q, a)
        return [g[0], g[1], g[2], g[3] + q[3] * a[2]]
    monkeypatch.setattr(madgwick, "gradient", wrong)
    ok, detail, _ = audit_est.check_madgwick_gradient()
    assert not ok and "differences" in detail


def test_a_wrong_correction_sign_fails_tilt_convergence(monkeypatch, P):
    """ω_mes = v̂ × v (the other order) turns the estimate away from the measurement."""
    from symquad.audit import estimators as audit_est
    from symquad.estimators import mahony
    real = mahony.update

    def flipped(state, gyro, accel, dt, G, ops):
        return real(state, gyro, [-accel[0], -accel[1], -accel[2]], dt, G, ops)
    import dataclasses
    monkeypatch.setitem(est.ESTIMATORS, "mahony", dataclasses.replace(mahony.ESTIMATOR, update=flipped))
    ok, detail, _ = audit_est.check_tilt("mahony", P, gains_mod.load(), 400.0)
    assert not ok and "still above" in detail


def test_fuzz_estimators_keep_the_quaternion_unit_and_finite():
    from symquad import fuzz
    res = fuzz.run_estimators(200_000, seed=5)
    assert fuzz.estimators_passed(res), res
    for e in res.values():
        assert e["cases"] == 200_000
        assert e["rejected"] > 0 and e["accel_skipped"] > 0 and e["state_resets"] > 0 and e["updated"] > 0
        assert 0 < e["max_norm_deviation"] < 1e-5
        assert e["max_abs_bias"] <= 0.5


@pytest.mark.parametrize("name", ["mahony", "madgwick"])
def test_verify_firmware_host_and_avr_bit_for_bit(name, P):
    """verify-firmware's estimator part: the AVR build in simavr and the host build give the
    same bits and status on every vector (hover, envelope, edges, rejected inputs), and the host
    stays within float32 rounding of the double update."""
    from symquad import verify
    G = gains_mod.load()
    r = verify.verify_estimator(name, P, G, 120)
    assert r["n"] == 120 and r["rejected_by_firmware"] >= 2      # the error class
    a = r["avr_vs_host"]
    assert a["max_ulp"] == 0 and a["status_mismatches"] == 0
    assert 0 < r["host_vs_double"]["max_abs"] < 1e-5


def test_bench_reports_the_worst_case_search_and_the_hover_class(P):
    from symquad.codegen import est_bench
    r = est_bench.run(n=60, rounds=1)
    for name, e in r["estimators"].items():
        s = e["search"]
        assert set(s) == {"hover", "envelope"}
        assert s["hover"]["max"] >= s["hover"]["sampled_max"] and s["hover"]["evaluated"] == 400
        assert e["worst_cycles"] >= max(e["classes"][c]["cycles"]["max"] for c in ("hover", "envelope", "edge"))
        assert e["hover_cycles"] == max(s["hover"]["max"], e["classes"]["hover"]["cycles"]["max"])
        # a rejected input costs a fraction of an update, and is not part of the figure
        assert e["classes"]["error"]["cycles"]["max"] < e["cycles"]["min"]
        assert e["budget_cycles"] == {"mahony": 12_000, "madgwick": 19_000}[name]
        assert e["within_budget"] == (e["worst_cycles"] <= e["budget_cycles"])
        assert 0 < e["flash_bytes"] < 10_000 and e["sram_bytes"] == 28 and 0 < e["stack_bytes"] < 400
        assert sorted(e["statuses"]) == [0, 1, 2, 32]


def test_a_wrong_madgwick_decomposition_fails_the_audit(monkeypatch):
    """The update's cheaper form of the step is checked against J_g^T f_g, not trusted."""
    from symquad.audit import estimators as audit_est
    from symquad.estimators import madgwick
    right = madgwick.decomposition

    def wrong(q, a, ops, a_norm=1):
        alpha, w = right(q, a, ops, a_norm)
        return alpha, [w[0], w[1], -w[2]]
    monkeypatch.setattr(madgwick, "decomposition", wrong)
    ok, detail, _ = audit_est.check_madgwick_gradient()
    assert not ok and "on the sphere" in detail


def test_half_gravity_direction_is_half_the_third_row_of_r_bit_for_bit():
    """The updates' v̂/2 (the 2 of v̂ carried by their gains) is R(q)ᵀ ẑ halved, exactly in
    float32: 2 · half = the third row of (2.20) evaluated in float32, on random quaternions."""
    import numpy as np
    from symquad import attitude as att
    from symquad.estimators import common
    rng = np.random.default_rng(4)
    for _ in range(2000):
        q = [np.float32(x) for x in rng.normal(size=4)]
        R = att.quaternion_to_rotation(q)
        half = common.half_gravity_direction(q, None)
        for i in range(3):
            assert np.float32(half[i]).dtype == np.float32
            assert np.float32(2) * half[i] == np.float32(R[2, i])


def test_a_newton_renormalisation_would_leave_its_interval_within_the_gyro_range():
    """Why the updates renormalise with the Taylor factor and not the cheaper Newton step
    q̃ (3 − n)/2: at the shipped control rate a rotation at the gyro's full range on every axis
    gives e = |dt ω/2|² beyond the interval where the Newton step keeps |q|² within the
    tolerance, and inside the Taylor factor's (computed, common.py)."""
    from symquad.codegen import generate
    from symquad.estimators import common
    G = gains_mod.load()
    dt = 1.0 / G.rate_hz
    e = 3 * (dt * generate.LIMITS["rate_max"] / 2) ** 2
    assert common.VALID_E[0] < -e and e < common.VALID_E[1]
    assert e > common.NEWTON_VALID_E[1] and -e < common.NEWTON_VALID_E[0]
    lo, hi = common.NEWTON_VALID_E
    assert abs(common.newton_norm_error(hi)) == pytest.approx(common.NORM_TOLERANCE, rel=1e-9)
    assert hi == pytest.approx(math.sqrt(4 * common.NORM_TOLERANCE / 3), rel=0.01)
    assert common.NEWTON_VALID_E[1] < common.VALID_E[1] / 5
