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
