"""The IMU model of the plant (issue 21 item 4): codegen/sim/sim_imu.c and its Python twin."""
import ctypes
import math

import numpy as np
import pytest

from symquad import compiled, imu, params as params_mod, sim

HARNESS = r"""
#include "sim_imu.c"
/* n samples of one model: raw n x 7, si n x 6 (gyro, accel), status n, bytes n x 14 */
int harness(const double *p, uint64_t seed, int n, const double *w, const double *f,
            int16_t *raw, float *si, int *status, uint8_t *bytes)
{
  sim_imu m;
  sim_imu_raw r;
  int k;
  if (sim_imu_init(&m, p, seed) != 0) return -1;
  for (k = 0; k < n; ++k) {
    status[k] = sim_imu_sample(&m, w + 3 * k, f + 3 * k, &r);
    memcpy(raw + 7 * k, r.accel, 3 * sizeof(int16_t));
    raw[7 * k + 3] = r.temp;
    memcpy(raw + 7 * k + 4, r.gyro, 3 * sizeof(int16_t));
    sim_imu_raw_to_si(&m, &r, si + 6 * k, si + 6 * k + 3);
    sim_imu_raw_bytes(&r, bytes + 14 * k);
  }
  return n;
}
"""


@pytest.fixture(scope="module")
def c_imu(tmp_path_factory):
    lib = compiled.compile_c(HARNESS, tmp_path_factory.mktemp("imu"), "imu_harness",
                             [f"-I{imu.SIM_DIR}", "-shared", "-fPIC"])
    fn = lib.harness
    fn.restype = ctypes.c_int

    def run(p, seed, w, f):
        w = np.ascontiguousarray(w, float)
        f = np.ascontiguousarray(f, float)
        n = len(w)
        raw = np.zeros((n, 7), np.int16)
        si = np.zeros((n, 6), np.float32)
        st = np.zeros(n, np.int32)
        by = np.zeros((n, 14), np.uint8)
        p = np.ascontiguousarray(p, float)
        rc = fn(p.ctypes.data_as(ctypes.c_void_p), ctypes.c_uint64(seed), n,
                w.ctypes.data_as(ctypes.c_void_p), f.ctypes.data_as(ctypes.c_void_p),
                raw.ctypes.data_as(ctypes.c_void_p), si.ctypes.data_as(ctypes.c_void_p),
                st.ctypes.data_as(ctypes.c_void_p), by.ctypes.data_as(ctypes.c_void_p))
        return rc, raw, si, st, by
    return run


def _python(p, seed, w, f):
    m = imu.Model(p, seed)
    out = [m.sample(wi, fi) for wi, fi in zip(w, f)]
    raw = np.array([o[0] for o in out])
    si = np.array([np.r_[m.to_si(r)] for r in raw])
    return raw, si, np.array([o[1] for o in out]), np.array([list(imu.raw_bytes(r)) for r in raw])


def _inputs(n, seed=3):
    g = np.random.default_rng(seed)
    w = g.normal(scale=2.0, size=(n, 3))
    f = g.normal(scale=15.0, size=(n, 3)) + [0, 0, 9.81]
    w[::97] *= 30.0           # beyond ±2000 deg/s now and then
    f[::89] *= 8.0            # beyond ±8 g
    return w, f


@pytest.mark.parametrize("mount_deg", [-90.0, 0.0, 90.0, 180.0])
def test_c_and_python_give_the_same_registers_bit_for_bit(P, c_imu, mount_deg):
    """The twin agrees with the C on every register, status bit, SI value and byte, with
    bias, scale error and noise in play, including clipped samples, for every mounting."""
    p = imu.param_array(P, 400.0, gyro_bias=[0.01, -0.02, 0.003], gyro_scale=[0.02, -0.03, 0.01],
                        accel_bias=[0.2, -0.1, 0.3], accel_scale=[-0.02, 0.03, 0.01],
                        mount_yaw=math.radians(mount_deg))
    w, f = _inputs(3000)
    rc, raw, si, st, by = c_imu(p, 0xC0FFEE, w, f)
    assert rc == 3000
    praw, psi, pst, pby = _python(p, 0xC0FFEE, w, f)
    assert np.array_equal(raw, praw)
    assert np.array_equal(si.view(np.uint32), psi.astype(np.float32).view(np.uint32))
    assert np.array_equal(st, pst)
    assert np.array_equal(by, pby)
    assert (st & imu.GYRO_CLIPPED).any() and (st & imu.ACCEL_CLIPPED).any()
    assert (st == 0).mean() > 0.9
    # the mounting: chip axes from body axes by a quarter-turn yaw (tests below: -90 deg)
    c, s = round(math.cos(math.radians(mount_deg))), round(math.sin(math.radians(mount_deg)))
    nf = imu.param_array(P, 400.0, gyro_nd=0.0, accel_nd=0.0, mount_yaw=math.radians(mount_deg))
    r = c_imu(nf, 1, [[0.5, -0.25, 0.125]], [[1.0, 2.0, 9.0]])[1][0]
    lsb = 16.4 * 180 / math.pi
    assert r[4:6].tolist() == [math.floor((c * 0.5 - s * 0.25) * lsb + 0.5),
                               math.floor((-c * 0.25 - s * 0.5) * lsb + 0.5)]


def test_level_at_rest_reads_one_g_up_in_chip_axes(P, c_imu):
    """Noise-free, level, still: accel z = g·4096/9.80665 LSB, x and y 0; a roll rate of
    1 rad/s shows on the chip's y axis (the APM 2.6 mounting, chip y = body forward)
    at 16.4·180/π LSB; the temperature register holds (25 - 36.53)·340."""
    p = imu.param_array(P, 400.0, gyro_nd=0.0, accel_nd=0.0)
    rc, raw, si, st, by = c_imu(p, 1, [[1.0, 0.0, 0.0]], [[0.0, 0.0, 9.81]])
    assert raw[0].tolist() == [0, 0, round(9.81 * 4096 / 9.80665), -3920, 0,
                               round(16.4 * 180 / math.pi), 0]
    assert by[0, 4:6].tolist() == [0x10, 0x01]           # 4097 big-endian
    assert si[0, 0] == pytest.approx(1.0, abs=1 / 939.6) and si[0, 5] == pytest.approx(9.81, abs=3e-3)


def test_noise_has_the_datasheet_density_over_the_nyquist_band(P):
    """σ per sample = ND·√(f_s/2): 0.005 °/s/√Hz and 400 µg/√Hz at 400 Hz, measured on the
    quantised registers of 20,000 samples (within 3 %; the quantisation adds 1/12 LSB²)."""
    p = imu.param_array(P, 400.0)
    m = imu.Model(p, 7)
    raw = np.array([m.sample([0.0, 0.0, 0.0], [0.0, 0.0, 9.81])[0] for _ in range(20000)], float)
    gyro_lsb = math.sqrt((0.005 * 16.4) ** 2 * 200 + 1 / 12)
    acc_lsb = math.sqrt((400e-6 * 4096) ** 2 * 200 + 1 / 12)
    assert np.std(raw[:, 4:7], axis=0) == pytest.approx([gyro_lsb] * 3, rel=0.03)
    assert np.std(raw[:, 0:3], axis=0) == pytest.approx([acc_lsb] * 3, rel=0.03)


def test_bias_and_scale_error_enter_per_body_axis(P):
    """Noise-free: (1 + s)·truth + b on each body axis, then the mounting."""
    p = imu.param_array(P, 400.0, gyro_nd=0.0, accel_nd=0.0, gyro_bias=[0.01, 0.0, 0.0],
                        gyro_scale=[0.0, 0.03, 0.0], accel_bias=[0.0, 0.5, 0.0])
    m = imu.Model(p, 0)
    raw, _ = m.sample([0.0, 1.0, 0.0], [0.0, 0.0, 9.81])
    g_lsb = 16.4 * 180 / math.pi
    # chip x = -body y, chip y = body x
    assert raw[4] == math.floor(-1.03 * g_lsb + 0.5) and raw[5] == math.floor(0.01 * g_lsb + 0.5)
    assert raw[0] == math.floor(-0.5 * 4096 / 9.80665 + 0.5)


def test_truth_is_the_specific_force_of_the_plant(P):
    """Hover: f = (0, 0, U1/m) = (0, 0, g) in body axes, whatever the tilt (thrust-only
    plant); the body rate is the state's."""
    x = sim.initial_state((0.3, -0.2, 1.0), omega=(0.1, 0.2, -0.3))
    w, f = imu.truth(x, [P.omega_hover] * 4, P)
    assert w.tolist() == [0.1, 0.2, -0.3]
    assert f == pytest.approx([0.0, 0.0, P.g], abs=1e-12)
    w, f = imu.truth(x, [0.0] * 4, P)      # free fall: the accelerometer reads 0
    assert f == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_generator_is_the_sweep_generator(P):
    """imu.Rng is the sweep loop's generator (sim_rng.h): stream 0 of the sweep for a seed."""
    r = imu.Rng(12345)
    z = compiled.sweep_normals(12345, 0, 50)
    assert [r.normal() for _ in range(50)] == z.tolist()


def test_bad_parameters_are_refused(P, c_imu):
    for slot, v in (("rate_hz", 0.0), ("gyro_lsb", -1.0), ("mount_yaw", 0.3), ("accel_nd", -1e-3)):
        p = imu.param_array(P, 400.0)
        p[imu.LAYOUT[slot]] = v
        assert c_imu(p, 1, [[0.0] * 3], [[0.0] * 3])[0] == -1
        with pytest.raises(ValueError):
            imu.Model(p, 1)


def test_parameter_file_imu_section_is_validated(tmp_path):
    text = params_mod.DEFAULT_PATH.read_text()
    bad = tmp_path / "p.toml"
    bad.write_text(text.replace('mount_yaw = { value = -90', 'mount_yaw = { value = -45'))
    with pytest.raises(params_mod.ParamError, match="imu.mount_yaw"):
        params_mod.load(bad)
    bad.write_text(text.replace('gyro_scale_error_y = { value = 0,', 'gyro_scale_error_y = { value = 0.7,'))
    with pytest.raises(params_mod.ParamError, match="imu.gyro_scale_error_y"):
        params_mod.load(bad)


def test_batch_loop_records_the_imu_model_of_its_plant(P):
    """compiled.batch with IMU parameters records, at every control instant, what
    sim_imu.c makes of the plant: the gyro registers equal the Python twin's on the recorded
    body rates for the same seed (all 400 steps), the accelerometer's at t = 0 (hover rotors)
    too, and the law's run is unchanged by the recording."""
    from symquad import laws
    ctl = compiled.load("bs_quat")
    x0 = np.array([sim.initial_state((0.2, 0.1, 0.3))])
    ref = laws.reference("bs_quat", (0, 0, 0))
    p = imu.param_array(P, 400.0, gyro_bias=[0.01, 0.0, -0.01])
    b = ctl.batch(x0, ref, 400, trajectory=True, imu_params=p, imu_seeds=[99])
    plain = ctl.batch(x0, ref, 400, trajectory=True)
    assert np.array_equal(b["traj"], plain["traj"])
    m = imu.Model(p, 99)
    for k in range(400):
        x = b["traj"][0, k]
        _, f = imu.truth(x, [P.omega_hover] * 4, P)
        raw, _ = m.sample(x[10:13], f)
        assert np.array_equal(b["imu_raw"][0, k, 3:], raw[3:]), k
        if k == 0:
            assert np.array_equal(b["imu_raw"][0, 0], raw)
    # settled and level over the last quarter: the accelerometer reads g up
    assert np.mean(b["imu_raw"][0, 300:, 2]) == pytest.approx(P.g * 4096 / 9.80665, rel=0.01)


def test_unknown_estimator_is_a_one_line_error_before_the_work(capsys):
    from symquad import cli
    for argv in (["simulate", "--controller", "bs_quat", "--compiled", "--estimator", "nope"],
                 ["sweep", "--controller", "bs_quat", "--n", "2", "--workers", "0", "--estimator", "nope"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "--estimator nope: unknown estimator" in err and "\n" not in err


def test_attitude_noise_runs_ignore_the_imu_parameters(P):
    """Without an estimator the sweep loop is the attitude-noise model: the IMU parameters of
    a run change nothing (the existing sweeps' results stand)."""
    from symquad import sweep
    ctl = compiled.load("bs_quat")
    vals = {p.name: np.full(2, sweep.nominal(p.name, 400.0)) for p in sweep.PARAMETERS}
    vals["attitude_noise"][:] = 0.003
    a, oa, _ = sweep.run_vehicles(ctl, P, vals, [1, 2], "regulate", 0.5)
    vals.update(accel_bias_x=np.full(2, 0.3), gyro_scale_y=np.full(2, 0.02),
                accel_noise_density=np.full(2, 0.03))
    b, ob, _ = sweep.run_vehicles(ctl, P, vals, [1, 2], "regulate", 0.5)
    assert np.array_equal(oa["err"], ob["err"]) and np.array_equal(oa["x_final"], ob["x_final"])


@pytest.mark.parametrize("est", ["mahony", "madgwick"])
def test_sweep_loop_through_the_estimator_is_the_python_loop(est, P):
    """The C loop (sim_imu.c -> symquad_<est>_update -> law) and closedloop.run with the
    Python twin of the IMU, the same compiled estimator and law: the same IMU noise stream
    (imu.sweep_seed), the same trajectory up to the float32 thrust rounding; both start as
    the firmware (the board's gyro calibration at rest, the estimator at the accelerometer's
    tilt with yaw 0)."""
    from symquad import closedloop as cl, sweep
    ctl = compiled.load("bs_quat")
    rate = float(laws_gains().data["control"]["rate_hz"])     # the build's rate: the loop runs at it
    values = {"gyro_bias_x": 0.01, "accel_bias_y": 0.05, "gyro_scale_z": 0.02, "rate": rate}
    rep, res = sweep.simulate_compiled("bs_quat", values, 11, "regulate", 2.0, params=P,
                                       controller=ctl, estimator=est)
    full = sweep.run_values_full(values, P, laws_gains(), est)
    ip = sweep.imu_arrays(P, {k: [v] for k, v in full.items()})[0]
    r = cl.run("bs_quat", "regulate", 2.0, rate_hz=rate, params=P, controller=ctl, seed=11,
               estimator=compiled.load_estimator(est), imu_params=ip)
    xs = r.x[::cl.plant_substeps(rate)]
    assert xs.shape == res.x.shape == (int(2.0 * rate) + 1, 13)
    # the two plants differ from 1e-13 on (CasADi's VM vs its generated C), and a register
    # then moves by one LSB (1.1e-3 rad/s, 2.4e-3 m/s^2) now and then: attitude within 1e-4,
    # body rates within 1e-3 (one gyro LSB), the velocity of the drifting vehicle (~1 m/s
    # after 2 s) within 1e-3 relative
    assert np.max(np.abs(xs[:, 6:10] - res.x[:, 6:10])) < 1e-4
    assert np.max(np.abs(xs[:, 10:13] - res.x[:, 10:13])) < 1e-3
    assert np.max(np.abs(xs[:, 3:6] - res.x[:, 3:6])) < 1e-3 * max(1.0, np.max(np.abs(res.x[:, 3:6])))
    # and the loop did go through the sensors: not the truth-fed run
    truth = sweep.simulate_compiled("bs_quat", {}, 11, "regulate", 2.0, params=P, controller=ctl)[1]
    assert np.max(np.abs(truth.x[:, 6:10] - res.x[:, 6:10])) > 1e-3


def laws_gains():
    from symquad import laws
    return laws.load_gains()


@pytest.mark.parametrize("est", ["mahony", "madgwick"])
def test_python_simulation_through_the_twin_follows_the_c_loop(est, P):
    """closedloop.run(estimator=NAME): the CasADi law, the estimator's double update and the
    IMU's Python twin, against the C loop (float32 firmware law and estimator, sim_imu.c):
    the same sensor noise; the attitude within 1e-5 rad and the rates within one gyro LSB
    over 1 s (float32 vs double, and the registers they move by an LSB now and then)."""
    from symquad import closedloop as cl, sweep
    ctl = compiled.load("bs_quat")
    _, res = sweep.simulate_compiled("bs_quat", {}, 3, "regulate", 1.0, params=P, controller=ctl,
                                     estimator=est)
    r = cl.run("bs_quat", "regulate", 1.0, params=P, seed=3, estimator=est)
    xs = r.x[::cl.plant_substeps(float(laws_gains().data["control"]["rate_hz"]))]
    assert np.max(np.abs(xs[:, 6:10] - res.x[:, 6:10])) < 1e-5
    assert np.max(np.abs(xs[:, 10:13] - res.x[:, 10:13])) < 1.0 / (16.4 * 180 / math.pi)


def test_sweep_through_an_estimator_reports_and_reproduces_its_worst_run(P):
    """sweep --estimator: the IMU's parameters are drawn (they vary over the runs), the worst
    run's command carries --estimator and the IMU options, and running it gives that run."""
    import shlex
    from symquad import cli, sweep
    table, summ = sweep.run("bs_quat", 4, workers=0, duration=1.0, estimator="mahony", seed=5)
    assert summ["estimator"] == "mahony"
    for name in ("accel_bias_x", "gyro_scale_z", "gyro_noise_density", "accel_noise_density"):
        assert np.ptp(table[name]) > 0
    w = summ["worst"][0]
    argv = shlex.split(w["command"])
    assert "--estimator" in argv and any(a.startswith("--accel-bias=") for a in argv)
    values = cli._run_values(cli.build_parser().parse_args(argv[1:]))
    m, _ = sweep.simulate_compiled("bs_quat", values, w["seed"], "regulate", 1.0, params=P,
                                   estimator="mahony")
    final = lambda m: max(m["run"][f"final_error_rad_{a}"] for a in ("roll", "pitch", "yaw"))  # noqa: E731
    assert m["run"]["max_error_rad"] == w["max_error_rad"] and final(m) == w["final_error_rad"]
    # the same parameters through the attitude-noise model are another run
    m0, _ = sweep.simulate_compiled("bs_quat", values, w["seed"], "regulate", 1.0, params=P)
    assert final(m0) != w["final_error_rad"]
