"""A sweep parameter's nominal value (issue 29, a survivor of the recorded mutation run): with a
parameter file the IMU's error terms are the file's [imu] values -- except the gyro biases,
which the nominal run takes as calibrated away (0; a run with an estimator sets them itself,
sweep.run_values_full) -- and without one every error term is 0."""
from __future__ import annotations

import pytest

from symquad import params, sweep
from test_kills_units import _write


@pytest.fixture(scope="module")
def P(tmp_path_factory):
    d = tmp_path_factory.mktemp("p")
    f = _write(d, "imu", "gyro_bias_x", 0.0125, "rad/s")
    text = f.read_text()
    for key, val in (("accel_bias_y", 0.25), ("gyro_scale_error_z", 0.015), ("accel_scale_error_x", -0.02)):
        lines = [ln for ln in text.splitlines() if ln.startswith(f"{key} = ")]
        assert len(lines) == 1, key
        text = text.replace(lines[0], f'{key} = {{ value = {val!r}, unit = "{lines[0].split("unit = ")[1].split(",")[0].strip(chr(34))}", source = "test" }}')
    f.write_text(text)
    return params.load(f)


def test_with_a_file_the_imu_terms_are_the_files_but_the_gyro_bias(P):
    imu = P.raw["imu"]
    assert imu["gyro_bias_x"].value == 0.0125 and imu["accel_bias_y"].value == 0.25
    for a in "xyz":
        assert sweep.nominal(f"gyro_bias_{a}", 400.0, P) == 0.0
        assert sweep.nominal(f"accel_bias_{a}", 400.0, P) == imu[f"accel_bias_{a}"].value
        assert sweep.nominal(f"gyro_scale_{a}", 400.0, P) == imu[f"gyro_scale_error_{a}"].value
        assert sweep.nominal(f"accel_scale_{a}", 400.0, P) == imu[f"accel_scale_error_{a}"].value
    assert sweep.nominal("accel_bias_y", 400.0, P) == 0.25
    assert sweep.nominal("gyro_scale_z", 400.0, P) == 0.015
    assert sweep.nominal("gyro_noise_density", 400.0, P) == imu["gyro_noise_density"].value > 0
    assert sweep.nominal("accel_noise_density", 400.0, P) == imu["accel_noise_density"].value > 0


def test_without_a_file_every_error_term_is_zero_and_the_scales_one():
    for name in sweep.IMU_FILE_KEYS:
        assert sweep.nominal(name, 400.0) == 0.0, name
    for name in sweep.PLANT_SCALES:
        assert sweep.nominal(name, 400.0) == 1.0, name
    assert sweep.nominal("rate", 250.0) == 250.0


@pytest.mark.parametrize("text,ok", [("normal:1,0.05", True), ("normal:1,1e-9", True),
                                     ("normal:1,0", False), ("normal:1,-0.05", False)])
def test_a_normal_spec_needs_a_positive_standard_deviation(text, ok):
    if ok:
        assert sweep.parse_spec("mass", text).values == (1.0, float(text.split(",")[1]))
    else:
        with pytest.raises(sweep.SpecError, match="normal needs STD > 0"):
            sweep.parse_spec("mass", text)


def test_one_compiled_run_flies_the_parameters_it_is_given(tmp_path):
    """simulate_compiled(params=P) flies P, not the default file: a vehicle 20 % heavier (the
    same gains) gives another trajectory; params=None is the default file."""
    default = params.load()
    heavy = params.load(_write(tmp_path, "vehicle", "mass", 1.2 * default.get("vehicle", "mass"), "kg"))
    runs = {k: sweep.simulate_compiled("bs_quat", {}, 0, duration=0.3, params=p)
            for k, p in (("none", None), ("default", default), ("heavy", heavy))}
    assert runs["none"][0] == runs["default"][0]
    assert runs["heavy"][0] != runs["default"][0]
