"""Parameter file: values of chapter 4 recomputed independently, validation, CLI."""
import json
import math
import subprocess
import sys

import pytest

from symquad import params

DEFAULT = params.DEFAULT_PATH.read_text()


def test_thrust_and_drag_factor_from_propeller_coefficients(P):
    # independent: T = C_T rho n^2 D^4 at some speed, n in rev/s, D = 2 r
    omega = 700.0
    n, D = omega / (2 * math.pi), 2 * 0.124
    thrust = 0.1225 * 1.225 * n**2 * D**4
    power = 0.051 * 1.225 * n**3 * D**5
    assert P.b == pytest.approx(thrust / omega**2, rel=1e-12)
    assert P.k == pytest.approx(power / omega / omega**2, rel=1e-12)
    assert P.b == pytest.approx(1.43787e-5, rel=1e-5)
    assert P.k == pytest.approx(2.36279e-7, rel=1e-5)


def test_printed_numbers_are_kept_beside_the_derived_ones(P):
    tp = P.raw["thesis_printed"]
    assert tp["b"].value == 1.347323e-5
    assert tp["k"].value == 2.1783e-7
    assert tp["omega_max"].value == 1065.6
    assert tp["thrust_total"].value == 49.96
    # (4.3) as printed (π⁴) is checked by the audit from the transcription (tests/test_audit.py)


def test_chapter_4_quantities(P):
    assert P.omega_max == pytest.approx(11.1 * 800 * 2 * math.pi / 60, rel=1e-12)
    assert P.omega_max == pytest.approx(929.911, rel=1e-6)
    assert P.thrust_total == pytest.approx(4 * P.b * P.omega_max**2, rel=1e-12)
    assert P.thrust_total == pytest.approx(49.735, rel=1e-4)
    assert P.battery_max_current == pytest.approx(99.0)
    assert 4 * P.b * P.omega_hover**2 == pytest.approx(P.mass * P.g, rel=1e-12)
    assert P.omega_hover < P.omega_max


def test_inertias_are_plausible_for_a_1p5_kg_600_size_frame(P):
    # published sets for 1.2-2 kg, 450-650 mm quadrotors: Ixx, Iyy 0.01-0.03, Izz 0.02-0.06
    assert 0.01 < P.Ixx < 0.03 and 0.01 < P.Iyy < 0.03 and 0.02 < P.Izz < 0.06
    # planar body: Izz close to Ixx + Iyy (perpendicular axis theorem), never above it
    assert P.Izz <= P.Ixx + P.Iyy
    assert P.Izz == pytest.approx(P.Ixx + P.Iyy, rel=0.05)
    assert 3e-5 < P.Jr < 2e-4
    assert P.hub_mass > 0


def test_lumped_inertia_of_point_masses_only():
    # four 1 kg motors at 1 m plus a 1 kg hub cylinder (r = 0.1, h = 0.1)
    comp = dict(mass=5.0, arm_length=1.0, motor_mass=1.0, prop_mass=0.0, esc_mass=0.0,
                arm_mass=0.0, battery_mass=0.0, battery_length=0.1, battery_width=0.1,
                battery_height=0.1, hub_radius=0.1, hub_height=0.1)
    (ixx, iyy, izz), parts = params.lumped_inertia(comp)
    hub_xy = (3 * 0.01 + 0.01) / 12
    assert (ixx, iyy, izz) == pytest.approx((2.0 + hub_xy, 2.0 + hub_xy, 4.0 + 0.005))


def test_json_keys(P):
    out = subprocess.run([sys.executable, "-m", "symquad.cli", "params", "--show", "--json"],
                         capture_output=True, text=True, check=True).stdout
    data = json.loads(out)
    for key in ("mass", "b", "k", "l", "Ixx", "Iyy", "Izz", "Jr", "omega_max", "omega_hover"):
        assert isinstance(data[key]["value"], float), key
        assert data[key]["source"]
    assert data["b"]["value"] == pytest.approx(P.b)


def write(tmp_path, text):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("old,new,words", [
    ('mass = { value = 1.535, unit = "kg"', 'mass = { value = -1.0, unit = "kg"',
     ["vehicle.mass", "> 0"]),
    ('mass = { value = 1.535, unit = "kg"', 'mass = { value = "heavy", unit = "kg"',
     ["vehicle.mass", "number"]),
    ('mass = { value = 1.535, unit = "kg"', 'mass = { value = 1.535, unit = "lb"',
     ["vehicle.mass", "'lb'"]),
    ('radius = { value = 0.124, unit = "m"', 'radius = { value = 0.124, unit = "kg"',
     ["propeller.radius", "'kg'"]),
    ('kv = { value = 800,', 'kvv = { value = 800,', ["motor.kvv"]),
    ('mass = { value = 1.535, unit = "kg"', 'mass = { value = 0.3, unit = "kg"',
     ["vehicle.mass", "hub"]),
])
def test_bad_input_names_file_and_key(tmp_path, old, new, words):
    assert old in DEFAULT
    f = write(tmp_path, DEFAULT.replace(old, new, 1))
    with pytest.raises(params.ParamError) as exc:
        params.load(f)
    msg = str(exc.value)
    assert str(f) in msg
    for w in words:
        assert w in msg


def test_missing_key(tmp_path):
    lines = [ln for ln in DEFAULT.splitlines() if not ln.startswith("gravity")]
    f = write(tmp_path, "\n".join(lines))
    with pytest.raises(params.ParamError, match="missing key vehicle.gravity"):
        params.load(f)


def test_unknown_section_and_bad_toml(tmp_path):
    with pytest.raises(params.ParamError, match=r"unknown section\(s\) \['extra'\]"):
        params.load(write(tmp_path, DEFAULT + '\n[extra]\nx = 1\n'))
    with pytest.raises(params.ParamError, match="not valid TOML"):
        params.load(write(tmp_path, DEFAULT + "\n[[[\n"))
    with pytest.raises(params.ParamError, match="cannot read"):
        params.load(tmp_path / "nope.toml")


def test_units_are_converted(tmp_path, P):
    f = write(tmp_path, DEFAULT.replace('arm_length = { value = 0.30, unit = "m"',
                                        'arm_length = { value = 300, unit = "mm"'))
    assert params.load(f).l == pytest.approx(P.l)


def test_cli_error_exit_code(tmp_path):
    f = write(tmp_path, DEFAULT.replace('value = 1.535, unit = "kg"', 'value = 0, unit = "kg"'))
    r = subprocess.run([sys.executable, "-m", "symquad.cli", "params", "--params", str(f)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "vehicle.mass" in r.stderr and str(f) in r.stderr
    assert r.stdout == ""
