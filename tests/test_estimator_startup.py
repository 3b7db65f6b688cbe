"""The simulations' estimator chain starts as the firmware does (symquad_apm26.c): the board's
gyro offset calibration while the vehicle stands still (symquad_gyro_cal_*), the estimator at
the calibration's accelerometer tilt with yaw 0 (symquad_tilt_quaternion), the samples
converted with the offsets subtracted (symquad_mpu_convert), and the law's reference relative
to the heading at the start (closedloop.relative_to_heading)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from symquad import attitude as att
from symquad import closedloop as cl
from symquad import compiled, imu, laws, sweep
from symquad import params as params_mod


@pytest.fixture(scope="module")
def P():
    return params_mod.load()


@pytest.fixture(scope="module")
def ctl():
    return compiled.load("bs_quat")


def _run(ctl, P, values, seed=7, duration=1.0, est="mahony", scenario="regulate"):
    G = laws.load_gains()
    full = sweep.run_values_full(values, P, G, est)
    row, out, cfg = sweep.run_vehicles(ctl, P, {k: np.array([v]) for k, v in full.items()}, [seed],
                                       scenario, duration, trajectory=True, estimator=est)
    return {k: v[0] for k, v in row.items()}, out, full


def test_heading_is_the_twist_that_a_tilt_only_start_leaves_out():
    """attitude.heading: (cos a/2, 0, 0, −sin a/2) ⊙ Q has no vertical part and the Euler
    angles (φ, θ, ψ − a), for either sign of Q; relative_to_heading shifts the yaw only."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        eta = rng.uniform([-1.2, -1.2, -3.1], [1.2, 1.2, 3.1])
        q = np.asarray(att.euler_to_quaternion(*eta))
        for s in (1.0, -1.0):
            a = att.heading(s * q)
            assert -math.pi <= a <= math.pi
            sw = att.quaternion_multiply([math.cos(a / 2), 0, 0, -math.sin(a / 2)], s * q)
            assert abs(sw[3]) < 1e-12
            e = np.asarray(att.quaternion_to_euler(sw))
            assert np.allclose(e[:2], eta[:2], atol=1e-9)
            assert abs((e[2] - (eta[2] - a) + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    assert cl.relative_to_heading((0.1, 0.2, 0.3), 0.25) == (0.1, 0.2, 0.3 - 0.25)


@pytest.mark.parametrize("est", ["mahony", "madgwick"])
def test_the_estimate_starts_at_the_calibrations_tilt_with_yaw_zero(est, P, ctl):
    """The first estimate the law gets is the board's tilt quaternion of the calibration's
    mean accelerometer, one update on: roll and pitch within 2 mrad of the truth (an
    accelerometer bias of 0.01 m/s² is ~1 mrad), yaw the truth's less the heading (0.29 rad
    for the thesis' (0.2, 0.1, 0.3)), not the truth's — and that start comes from the C's
    calibration (the same in the Python loop)."""
    row, out, _ = _run(ctl, P, {"accel_bias_x": 0.01}, est=est)
    assert row["rejected_steps"] == 0
    q0 = att.euler_to_quaternion(*cl.INITIAL_ETA)
    e_est = np.asarray(att.quaternion_to_euler(out["est_q"][0, 0].astype(float)))
    e_true = np.asarray(cl.INITIAL_ETA)
    assert np.all(np.abs(e_est[:2] - e_true[:2]) < 2e-3), e_est
    a = att.heading(q0)
    assert a == pytest.approx(0.28996, abs=1e-4)
    assert abs(e_est[2] - (e_true[2] - a)) < 2e-3 and abs(e_est[2] - e_true[2]) > 0.25


def test_a_raw_gyro_offset_is_calibrated_out_at_start_up(P, ctl):
    """A raw zero-rate offset of 0.2 rad/s (11 °/s, inside the MPU-6000's ±20 °/s) on every
    axis: the start-up calibration removes it, so the closed loop settles every axis as it does
    without the offset (within 10 ms) — uncalibrated, the estimate's yaw would run away at the
    offset the bias integral cannot see (yaw unobservable)."""
    big = {f"gyro_bias_{a}": 0.2 for a in "xyz"}
    zero = {f"gyro_bias_{a}": 0.0 for a in "xyz"}
    r1, o1, _ = _run(ctl, P, big, duration=4.0)
    r0, o0, _ = _run(ctl, P, zero, duration=4.0)
    assert r1["rejected_steps"] == 0 and not r1["diverged"]
    for a in cl.AXES:
        assert r1[f"settle_s_{a}"] <= 3.0
        assert abs(r1[f"settle_s_{a}"] - r0[f"settle_s_{a}"]) <= 0.010, a
    # the yaw drift over 4 s: residual offset (noise mean of 400 samples) times 4 s, not 0.8 rad
    assert r1["final_error_rad_yaw"] < 0.01


def test_calibration_at_rest_sees_the_chips_noise_not_the_flights_vibration(P, ctl):
    """A flight noise density 10x the datasheet's (frame vibration, a sweep's upper draw)
    would span more than the calibration's spread limits (3 °/s, 0.1 g) and never calibrate;
    with the motors stopped the chip's own noise applies (imu.at_rest) and it calibrates."""
    vals = {"gyro_noise_density": 8.73e-4, "accel_noise_density": 0.0392}
    row, _, full = _run(ctl, P, vals)
    assert row["rejected_steps"] == 0
    p = sweep.imu_arrays(P, {k: [v] for k, v in full.items()})[0]
    r = imu.at_rest(p, P)
    assert r[imu.LAYOUT["accel_nd"]] == P.raw["imu"]["accel_noise_density"].value
    assert p[imu.LAYOUT["accel_nd"]] == 0.0392
    # the flight's noise through the calibration itself: refused (it moved), never done
    board = compiled.Board(P)
    m = imu.Model(p, 5)
    w, f = imu.rest(att.euler_to_quaternion(*cl.INITIAL_ETA), P.g)
    q, used = board.calibrate(lambda: m.sample(w, f)[0], 4 * board.cal_samples())
    assert q is None and used == 4 * board.cal_samples()


def test_a_calibration_that_never_finishes_rejects_every_step(P, ctl):
    """The sweep loop with a rest noise no calibration passes: every step rejected (the firmware
    never arms), the run diverged, not a success."""
    G = laws.load_gains()
    full = sweep.run_values_full({}, P, G, "mahony")
    vals = {k: np.array([v]) for k, v in full.items()}
    x0, plant, cfg = sweep.vehicle_arrays(P, vals, 0.5)
    ip = sweep.imu_arrays(P, vals)
    rest = ip.copy()
    rest[:, imu.LAYOUT["accel_nd"]] = 1.0      # ~0.1 g per sample at 250 Hz: it "moves"
    out = ctl.sweep(x0, plant, cfg, np.array([3], np.uint64), "regulate", estimator="mahony",
                    imu_params=ip, imu_rest_params=rest)
    m = int(cfg[0, compiled.SWEEP_CONFIG.index("n_steps")])
    assert out["rej_steps"][0] >= m
    row = sweep.metrics(out, cfg, "regulate")
    assert row["diverged"][0] and not row["success"][0]


def test_the_law_gets_the_reference_relative_to_the_start_heading(P, ctl):
    """Regulate to (0, 0, 0): the estimate's yaw goes to −a (the scenario's yaw relative to the
    heading a), so the true yaw goes to 0 — the error is inertial, the same bands as the
    attitude-noise model; the sine's yaw likewise follows the inertial reference."""
    for scenario in ("regulate", "sine"):
        row, out, _ = _run(ctl, P, {}, duration=4.0, scenario=scenario)
        a = att.heading(att.euler_to_quaternion(*cl.INITIAL_ETA))
        e_est = np.asarray(att.quaternion_to_euler(out["est_q"][0, -1].astype(float)))
        t_end = (out["est_q"].shape[1] - 1) / float(laws.load_gains().rate_hz)
        yd = cl.reference(scenario, t_end)[0][2]
        assert abs(e_est[2] - (yd - a)) < 0.02, (scenario, e_est)
        assert abs(out["err"][0, 2, -1]) < 0.02


def test_simulate_reports_the_start_heading(P, ctl):
    """`symquad simulate --compiled --estimator` reports the heading its law's reference is
    relative to (what a PIL comparison commands through the yaw stick); not without one."""
    from symquad import sweep as sw
    m, _ = sw.simulate_compiled("bs_quat", {}, 0, "regulate", 0.2, params=P, controller=ctl,
                                estimator="mahony")
    assert m["start_heading_rad"] == pytest.approx(att.heading(att.euler_to_quaternion(*cl.INITIAL_ETA)))
    m0, _ = sw.simulate_compiled("bs_quat", {}, 0, "regulate", 0.2, params=P, controller=ctl)
    assert "start_heading_rad" not in m0
