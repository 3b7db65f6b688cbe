"""Every unit a parameter file may use converts to SI by its physical definition (issue 29: the
recorded mutation run found the non-SI factors untested: a deg -> rad factor computed the wrong
way round loaded silently).  The factors below are written from their definitions, not read from
symquad.params.UNITS."""
from __future__ import annotations

import json
import math
import tomllib

import pytest

from symquad import params

G0 = 9.80665                       # standard gravity (CGPM 1901), m/s^2
DEG = math.pi / 180.0              # one degree in radians
# (dimension, unit) -> SI value of one such unit
DEFINITIONS = {
    ("mass", "kg"): 1.0, ("mass", "g"): 1e-3,
    ("length", "m"): 1.0, ("length", "cm"): 0.01, ("length", "mm"): 0.001,
    ("acceleration", "m/s^2"): 1.0, ("acceleration", "g"): G0,
    ("charge", "Ah"): 1.0, ("charge", "mAh"): 0.001,
    ("angle", "rad"): 1.0, ("angle", "deg"): DEG,
    ("angular_rate", "rad/s"): 1.0, ("angular_rate", "deg/s"): DEG,
    ("fraction", "1"): 1.0, ("fraction", "%"): 0.01,
    # LSB per (deg/s): a deg/s is DEG rad/s, so one LSB/(deg/s) is 1/DEG LSB/(rad/s)
    ("gyro_sensitivity", "LSB/(rad/s)"): 1.0, ("gyro_sensitivity", "LSB/(deg/s)"): 1.0 / DEG,
    ("accel_sensitivity", "LSB/(m/s^2)"): 1.0, ("accel_sensitivity", "LSB/g"): 1.0 / G0,
    ("rate_noise_density", "rad/s/sqrt(Hz)"): 1.0, ("rate_noise_density", "deg/s/sqrt(Hz)"): DEG,
    ("accel_noise_density", "m/s^2/sqrt(Hz)"): 1.0, ("accel_noise_density", "ug/sqrt(Hz)"): 1e-6 * G0,
    ("linear_drag", "N*s/m"): 1.0, ("linear_drag", "kg/s"): 1.0,
}
DEFAULT = tomllib.loads(params.DEFAULT_PATH.read_text())


def _keys_of(dim):
    return [(s, k) for s, keys in params.SCHEMA.items() for k, (d, _) in keys.items() if d == dim]


def _write(tmp_path, section, key, value, unit):
    data = json.loads(json.dumps(DEFAULT))
    data[section][key].update(value=value, unit=unit)
    lines = []
    for sec, table in data.items():
        lines.append(f"[{sec}]")
        for k, e in table.items():
            lines.append(f"{k} = {{ value = {e['value']!r}, unit = {json.dumps(e['unit'])}, "
                         f"source = {json.dumps(e['source'])} }}")
    f = tmp_path / "p.toml"
    f.write_text("\n".join(lines) + "\n")
    return f


def test_every_unit_of_the_schema_has_a_definition_here():
    """A unit added to symquad.params must get its definition in this test too."""
    used = {d for keys in params.SCHEMA.values() for d, _ in keys.values()}
    for dim in used:
        for unit in params.UNITS[dim]:
            if (dim, unit) not in DEFINITIONS:
                assert params.UNITS[dim][unit] == 1.0 and unit == params.SI_UNIT[dim], (dim, unit)


@pytest.mark.parametrize("dim,unit", sorted(DEFINITIONS))
def test_a_value_in_any_unit_loads_as_its_si_value(tmp_path, dim, unit):
    """Every key of the dimension (one file per key), written in ``unit``, loads as the same SI
    value as the default file's; the unit recorded is the SI one."""
    keys = _keys_of(dim)
    assert keys, dim
    base = params.load()
    for section, key in keys:
        si = base.get(section, key)
        if si == 0:
            si = 0.25                       # a signed key at 0 by default: a value that shows a factor
        p = params.load(_write(tmp_path, section, key, si / DEFINITIONS[(dim, unit)], unit))
        assert p.get(section, key) == pytest.approx(si, rel=1e-12), (section, key, unit)
        assert p.raw[section][key].unit == params.SI_UNIT[dim]


# ------------------------------------------------------------------ the float32 range edges
@pytest.mark.parametrize("value,ok", [
    (params.FLOAT32_MAX, True), (-params.FLOAT32_MAX, True),
    (math.nextafter(params.FLOAT32_MAX, math.inf), False),
    (params.FLOAT32_MIN_NORMAL, True), (-params.FLOAT32_MIN_NORMAL, True),
    (math.nextafter(params.FLOAT32_MIN_NORMAL, 0.0), False), (0.0, True)])
def test_the_float32_range_is_closed_at_both_ends(value, ok):
    """A value the firmware's float32 holds as a normal number (both ends included, and 0) is
    accepted; one beyond either end is refused with its key named."""
    entry = {"value": value, "unit": "rad/s", "source": "test"}
    if ok:
        assert params._entry("p.toml", "imu", "gyro_bias_x", entry, "angular_rate", False).value == value
    else:
        with pytest.raises(params.ParamError, match="imu.gyro_bias_x.*float32"):
            params._entry("p.toml", "imu", "gyro_bias_x", entry, "angular_rate", False)


# ------------------------------------------------------------------ the lumped inertia model
PARTS = {"arm_length": 0.25, "motor_mass": 0.0625, "prop_mass": 0.03125, "esc_mass": 0.015625,
         "arm_mass": 0.0625, "battery_mass": 0.25, "battery_length": 0.15, "battery_width": 0.05,
         "battery_height": 0.03, "hub_radius": 0.06, "hub_height": 0.04}
COMPONENTS = 4 * (0.0625 + 0.03125 + 0.015625 + 0.0625) + 0.25      # = 0.9375 exactly


def _inertia_by_hand(p):
    """The lumped model written out term by term: point masses (motor + propeller at l, ESC at
    l/2) on the +-arms, thin rods m l^2/3 about their end, the battery a cuboid m(a^2+b^2)/12
    with its length along x, the hub a solid cylinder (m(3r^2+h^2)/12 about x and y, m r^2/2
    about z) of the remaining mass."""
    l = p["arm_length"]
    point = 2 * (p["motor_mass"] + p["prop_mass"]) * l**2 + 2 * p["esc_mass"] * (l / 2) ** 2
    rods = 2 * p["arm_mass"] * l**2 / 3
    mb, L, W, H = p["battery_mass"], p["battery_length"], p["battery_width"], p["battery_height"]
    mh = p["mass"] - COMPONENTS
    r, h = p["hub_radius"], p["hub_height"]
    ixx = point + rods + mb * (W**2 + H**2) / 12 + mh * (3 * r**2 + h**2) / 12
    iyy = point + rods + mb * (L**2 + H**2) / 12 + mh * (3 * r**2 + h**2) / 12
    izz = 2 * point + 2 * rods + mb * (L**2 + W**2) / 12 + mh * r**2 / 2
    return ixx, iyy, izz


def test_the_lumped_inertia_is_the_sum_of_its_parts():
    p = dict(PARTS, mass=1.2)
    (ixx, iyy, izz), parts = params.lumped_inertia(p)
    assert (ixx, iyy, izz) == pytest.approx(_inertia_by_hand(p), rel=1e-12)
    # the battery's length lies along x: its Ixx does not contain its length, its Iyy does
    mb, L, W, H = 0.25, 0.15, 0.05, 0.03
    assert parts["battery"][1] == pytest.approx((mb * (W**2 + H**2) / 12, mb * (L**2 + H**2) / 12,
                                                 mb * (L**2 + W**2) / 12), rel=1e-12)
    assert parts["hub"][0] == pytest.approx(1.2 - COMPONENTS, rel=1e-12)


def test_no_mass_left_for_the_hub_is_refused_even_at_exactly_zero():
    """The hub (frame, electronics, wiring) gets what the listed components leave: a vehicle
    mass equal to their sum (exactly, in binary fractions) leaves none and is refused, as is one
    below; the next float above is accepted."""
    for mass in (COMPONENTS, COMPONENTS - 0.125):
        with pytest.raises(params.ParamError, match="no mass is left for the hub"):
            params.lumped_inertia(dict(PARTS, mass=mass))
    (ixx, _, _), parts = params.lumped_inertia(dict(PARTS, mass=math.nextafter(COMPONENTS, 2.0)))
    assert parts["hub"][0] > 0


# ------------------------------------------------------------------ the plant's inertia scale
def test_the_inertia_scale_multiplies_the_three_inertias_and_nothing_else():
    base = params.load()
    p = base.with_inertia_scale(2.5)
    for n in ("Ixx", "Iyy", "Izz"):
        assert getattr(p, n) == pytest.approx(2.5 * getattr(base, n), rel=1e-15)
        assert "scaled by 2.5" in p.derived[n].source
    assert {k: v for k, v in p.model_dict().items() if not k.startswith("I")} == \
        {k: v for k, v in base.model_dict().items() if not k.startswith("I")}
    assert p.raw is base.raw


@pytest.mark.parametrize("factor", [0.0, -1.0, -0.0, math.nan])
def test_an_inertia_scale_that_is_not_positive_is_refused(factor):
    with pytest.raises(params.ParamError, match="inertia scale must be > 0"):
        params.load().with_inertia_scale(factor)


# ------------------------------------------------------------------ the settle claim's edge
def _yaw_angle_at(claim):
    """The largest full-stick yaw angle whose rest-to-rest bang-bang time 2 sqrt(angle Izz /
    tau) at the hover yaw-torque authority is exactly ``claim`` (searched among the floats)."""
    p = params.load()
    izz, tau = p.Izz, p.derived["tau_psi_max_hover"].value
    t = lambda a: 2.0 * math.sqrt(a * izz / tau)          # noqa: E731 - the definition
    a = (claim / 2.0) ** 2 * tau / izz
    for _ in range(200):
        if t(a) > claim:
            a = math.nextafter(a, 0.0)
        elif t(math.nextafter(a, math.inf)) <= claim:
            a = math.nextafter(a, math.inf)
        else:
            break
    return a, t


def test_a_manoeuvre_exactly_at_the_settle_claim_is_accepted(tmp_path):
    """check_physical: the full-stick yaw manoeuvre must take *at most* SETTLE_CLAIM_S: an angle
    whose time is exactly the claim loads, the next float above it is refused naming the key."""
    a, t = _yaw_angle_at(params.SETTLE_CLAIM_S)
    if t(a) != params.SETTLE_CLAIM_S:
        pytest.skip("no float angle reaches the claim exactly with this vehicle")
    p = params.load(_write(tmp_path, "rc", "max_yaw_angle", a, "rad"))
    assert p.get("rc", "max_yaw_angle") == a
    above = math.nextafter(a, math.inf)
    assert t(above) > params.SETTLE_CLAIM_S
    with pytest.raises(params.ParamError, match="rc.max_yaw_angle"):
        params.load(_write(tmp_path, "rc", "max_yaw_angle", above, "rad"))
