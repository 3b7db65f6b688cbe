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
