"""Vehicle parameters (thesis chapter 4): loading, validation, derived quantities.

``load(path=None)`` reads a TOML parameter file (default: the thesis platform shipped in
``symquad/data/default_params.toml``), checks every key against :data:`SCHEMA` (section,
key, physical dimension, sign), converts to SI and computes the derived quantities:

* thrust factor ``b`` and drag factor ``k`` from Table 4.3 with the standard propeller
  coefficients ``T = C_T ρ n² D⁴``, ``P = C_P ρ n³ D⁵`` (n in rev/s, D = 2r), see
  :func:`thrust_factor`, :func:`drag_factor` (thesis 4.1–4.4);
* ``omega_max`` (4.7), maximum total thrust (4.8), battery maximum current (4.5–4.6),
  hover rotor speed;
* inertias ``Ixx, Iyy, Izz`` from a lumped-mass model of the listed components
  (:func:`lumped_inertia`) and the rotor inertia ``Jr`` (:func:`rotor_inertia`).

Bad input raises :class:`ParamError` naming the file and the key; nothing else happens.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

DEFAULT_PATH = Path(__file__).parent / "data" / "default_params.toml"


class ParamError(ValueError):
    """A parameter file is invalid; the message names the file and the key."""


STANDARD_GRAVITY = 9.80665   # m/s^2: the "g" of sensor datasheets (CGPM 1901), not vehicle.gravity

# dimension -> {unit spelling: factor to the SI (or stated base) unit}
UNITS: dict[str, dict[str, float]] = {
    "mass": {"kg": 1.0, "g": 1e-3},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "acceleration": {"m/s^2": 1.0, "g": STANDARD_GRAVITY},
    "density": {"kg/m^3": 1.0},
    "kv": {"rpm/V": 1.0},
    "current": {"A": 1.0},
    "power": {"W": 1.0},
    "frequency": {"Hz": 1.0},
    "time_us": {"us": 1.0},
    "voltage": {"V": 1.0},
    "crate": {"C": 1.0},
    "charge": {"Ah": 1.0, "mAh": 1e-3},
    "count": {"1": 1.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "thrust_factor": {"N*s^2": 1.0},
    "drag_factor": {"N*m*s^2": 1.0},
    "angular_rate": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "fraction": {"1": 1.0, "%": 0.01},
    "temperature": {"degC": 1.0},
    "gyro_sensitivity": {"LSB/(rad/s)": 1.0, "LSB/(deg/s)": 180.0 / math.pi},
    "accel_sensitivity": {"LSB/(m/s^2)": 1.0, "LSB/g": 1.0 / STANDARD_GRAVITY},
    "rate_noise_density": {"rad/s/sqrt(Hz)": 1.0, "deg/s/sqrt(Hz)": math.pi / 180.0},
    "accel_noise_density": {"m/s^2/sqrt(Hz)": 1.0, "ug/sqrt(Hz)": 1e-6 * STANDARD_GRAVITY},
    "force": {"N": 1.0},
    "linear_drag": {"N*s/m": 1.0, "kg/s": 1.0},
}

# section -> key -> (dimension, must be > 0)
SCHEMA: dict[str, dict[str, tuple[str, bool]]] = {
    "vehicle": {"mass": ("mass", True), "gravity": ("acceleration", True),
                "arm_length": ("length", True)},
    "motor": {"kv": ("kv", True), "max_current": ("current", True), "max_power": ("power", True),
              "cells": ("count", True), "mass": ("mass", True), "rotor_mass": ("mass", True),
              "rotor_radius": ("length", True)},
    "esc": {"max_current": ("current", True), "frequency": ("frequency", True),
            "mass": ("mass", True), "pulse_min": ("time_us", True), "pulse_max": ("time_us", True)},
    "propeller": {"thrust_coefficient": ("count", True), "power_coefficient": ("count", True),
                  "air_density": ("density", True), "radius": ("length", True),
                  "mass": ("mass", True)},
    "battery": {"capacity": ("charge", True), "cells": ("count", True), "voltage": ("voltage", True),
                "discharge_rate": ("crate", True), "mass": ("mass", True),
                "length": ("length", True), "width": ("length", True), "height": ("length", True)},
    "frame": {"arm_mass": ("mass", True), "hub_radius": ("length", True),
              "hub_height": ("length", True)},
    "rc": {"ppm_min": ("time_us", True), "ppm_max": ("time_us", True),
           "max_angle": ("angle", True), "max_yaw_angle": ("angle", True)},
    "imu": {"gyro_sensitivity": ("gyro_sensitivity", True), "gyro_full_scale": ("angular_rate", True),
            "gyro_noise_density": ("rate_noise_density", True),
            **{f"gyro_bias_{a}": ("angular_rate", False) for a in "xyz"},
            **{f"gyro_scale_error_{a}": ("fraction", False) for a in "xyz"},
            "accel_sensitivity": ("accel_sensitivity", True), "accel_full_scale": ("acceleration", True),
            "accel_noise_density": ("accel_noise_density", True),
            **{f"accel_bias_{a}": ("acceleration", False) for a in "xyz"},
            **{f"accel_scale_error_{a}": ("fraction", False) for a in "xyz"},
            "temperature": ("temperature", False), "mount_yaw": ("angle", False)},
    "aero": {"rotor_drag_x": ("linear_drag", False), "rotor_drag_y": ("linear_drag", False)},
    "thesis_printed": {"b": ("thrust_factor", True), "k": ("drag_factor", True),
                       "omega_max": ("angular_rate", True), "thrust_total": ("force", True),
                       "thrust_total_kg": ("mass", True), "battery_max_current": ("current", True)},
}

FLOAT32_MAX = 3.4028234663852886e38
FLOAT32_MIN_NORMAL = 1.1754943508222875e-38
SI_UNIT = {dim: next(iter(units)) for dim, units in UNITS.items()}


@dataclasses.dataclass(frozen=True)
class Quantity:
    value: float
    unit: str
    source: str

    def as_dict(self) -> dict[str, Any]:
        return {"value": self.value, "unit": self.unit, "source": self.source}


# ----------------------------------------------------------------------------------------
# Derived quantities: each formula once, with its thesis number.
# ----------------------------------------------------------------------------------------
def thrust_factor(c_t: float, rho: float, r: float) -> float:
    """b of T = b Ω² (2.1, 4.1): T = C_T ρ n² D⁴ with n = Ω/2π, D = 2r gives
    b = 4 C_T ρ r⁴ / π².  (The thesis prints π⁴ in (4.1) and 1.347323e-5 in (4.3).)"""
    return 4.0 * c_t * rho * r**4 / math.pi**2


def drag_factor(c_p: float, rho: float, r: float) -> float:
    """k of Q = k Ω² (3.22, 4.2): Q = P/Ω, P = C_P ρ n³ D⁵ gives k = 4 C_P ρ r⁵ / π³."""
    return 4.0 * c_p * rho * r**5 / math.pi**3


def max_rotor_speed(voltage: float, kv_rpm_per_volt: float) -> float:
    """Ω_max = V · KV · 2π/60 (4.7), rad/s."""
    return voltage * kv_rpm_per_volt * 2.0 * math.pi / 60.0


def max_total_thrust(b: float, omega_max: float) -> float:
    """T_total = 4 b Ω_max² (4.8), N."""
    return 4.0 * b * omega_max**2


def battery_max_current(discharge_rate_c: float, capacity_ah: float) -> float:
    """MaxSource = DischargeRate × Capacity (4.5, 4.6), A."""
    return discharge_rate_c * capacity_ah


def hover_rotor_speed(mass: float, gravity: float, b: float) -> float:
    """Ω_h with 4 b Ω_h² = m g (2.2 at hover), rad/s."""
    return math.sqrt(mass * gravity / (4.0 * b))


def rotor_inertia(prop_mass: float, prop_radius: float, bell_mass: float,
                  bell_radius: float) -> float:
    """J_r about the shaft: the propeller as a thin rod of length 2r (m (2r)²/12) plus the
    motor bell as a thin-walled cylinder (m r_b²)."""
    return prop_mass * (2.0 * prop_radius) ** 2 / 12.0 + bell_mass * bell_radius**2


def lumped_inertia(p: dict[str, float]) -> tuple[tuple[float, float, float], dict[str, tuple]]:
    """Body inertia (Ixx, Iyy, Izz) about the centre of mass from a lumped-mass model.

    '+' layout of (3.8): rotors on the body axes at distance l.  Motors and propellers are
    point masses at the arm ends, ESCs point masses at mid-arm, arms thin rods from the
    centre, the battery a solid cuboid (length along x) and the hub (frame plates,
    electronics, wiring: the remainder of the total mass) a solid cylinder, all centred in
    the rotor plane.  Returns the three inertias and a per-component breakdown."""
    l = p["arm_length"]
    parts: dict[str, tuple] = {}
    # two of the four arm-end masses lie on the y axis (count for Ixx), two on x (for Iyy)
    for name, m, r in (("motors", p["motor_mass"], l), ("propellers", p["prop_mass"], l),
                       ("escs", p["esc_mass"], l / 2)):
        parts[name] = (4 * m, (2 * m * r * r, 2 * m * r * r, 4 * m * r * r))
    ma = p["arm_mass"]
    rod = ma * l * l / 3.0
    parts["arms"] = (4 * ma, (2 * rod, 2 * rod, 4 * rod))
    mb, bl, bw, bh = p["battery_mass"], p["battery_length"], p["battery_width"], p["battery_height"]
    parts["battery"] = (mb, (mb * (bw**2 + bh**2) / 12, mb * (bl**2 + bh**2) / 12,
                             mb * (bl**2 + bw**2) / 12))
    used = sum(v[0] for v in parts.values())
    mh = p["mass"] - used
    if mh <= 0:
        raise ParamError(
            f"vehicle.mass = {p['mass']} kg is not more than the listed components "
            f"({used:.4f} kg): no mass is left for the hub")
    rh, hh = p["hub_radius"], p["hub_height"]
    parts["hub"] = (mh, (mh * (3 * rh**2 + hh**2) / 12, mh * (3 * rh**2 + hh**2) / 12,
                         mh * rh**2 / 2))
    inertia = tuple(sum(v[1][i] for v in parts.values()) for i in range(3))
    return inertia, parts


@dataclasses.dataclass(frozen=True)
class Params:
    """Validated parameters in SI units plus derived quantities (all :class:`Quantity`)."""

    path: str
    raw: dict[str, dict[str, Quantity]]
    derived: dict[str, Quantity]

    # -- the quantities the models use, as plain floats --------------------------------
    def __getattr__(self, name: str) -> float:  # only called for missing attributes
        derived = object.__getattribute__(self, "derived")
        if name in derived:
            return derived[name].value
        raise AttributeError(name)

    def get(self, section: str, key: str) -> float:
        return self.raw[section][key].value

    def model_dict(self) -> dict[str, float]:
        """The numbers the dynamic models and laws need, by their symbol names."""
        return {n: self.derived[n].value for n in
                ("mass", "g", "l", "b", "k", "Ixx", "Iyy", "Izz", "Jr", "omega_max")}

    def plant_dict(self) -> dict[str, float]:
        """:meth:`model_dict` plus what the simulated vehicle has and the thesis' model has not:
        the linear rotor drag ``drag_x``, ``drag_y`` (N·s/m, models.rotor_drag_accel)."""
        return dict(self.model_dict(), drag_x=self.derived["drag_x"].value,
                    drag_y=self.derived["drag_y"].value)

    def with_inertia_scale(self, factor: float) -> "Params":
        """A copy whose inertias Ixx, Iyy, Izz are ``factor`` times these (a plant that differs
        from the controller's model)."""
        if not factor > 0:
            raise ParamError(f"inertia scale must be > 0, got {factor!r}")
        d = dict(self.derived)
        for n in ("Ixx", "Iyy", "Izz"):
            d[n] = dataclasses.replace(d[n], value=d[n].value * factor,
                                       source=f"{d[n].source}; scaled by {factor}")
        return Params(self.path, self.raw, d)

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"file": self.path}
        out.update({n: q.as_dict() for n, q in self.derived.items()})
        out["inputs"] = {s: {k: q.as_dict() for k, q in sec.items()} for s, sec in self.raw.items()}
        return out


def read_toml(path: Path, what: str = "parameter file") -> dict[str, Any]:
    """A TOML file as a dict; unreadable or invalid files raise ParamError naming the file."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParamError(f"{path}: cannot read {what} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ParamError(f"{path}: {what} is not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{path}: not valid TOML ({exc})") from None


def _entry(path: Path, section: str, key: str, entry: Any, dim: str, positive: bool) -> Quantity:
    where = f"{path}: {section}.{key}"
    if not isinstance(entry, dict):
        raise ParamError(f"{where}: expected a table {{ value = ..., unit = ..., source = ... }}, "
                         f"got {entry!r}")
    extra = set(entry) - {"value", "unit", "source"}
    if extra:
        raise ParamError(f"{where}: unknown field(s) {sorted(extra)}")
    for field in ("value", "unit", "source"):
        if field not in entry:
            raise ParamError(f"{where}: missing field '{field}'")
    value, unit, source = entry["value"], entry["unit"], entry["source"]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamError(f"{where}: value must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParamError(f"{where}: value must be finite, got {value!r}")
    if not isinstance(unit, str) or unit not in UNITS[dim]:
        raise ParamError(f"{where}: unit {unit!r} is not a unit of {dim} "
                         f"(expected one of {sorted(UNITS[dim])})")
    if not isinstance(source, str) or not source.strip():
        raise ParamError(f"{where}: source must be a non-empty string")
    if positive and value <= 0:
        raise ParamError(f"{where}: must be > 0, got {value!r}")
    if value != 0 and not FLOAT32_MIN_NORMAL <= abs(value) <= FLOAT32_MAX:
        raise ParamError(f"{where}: {value!r} is outside the float32 range of the firmware "
                         f"({FLOAT32_MIN_NORMAL:.6g} .. {FLOAT32_MAX:.6g})")
    return Quantity(float(value) * UNITS[dim][unit], SI_UNIT[dim], source)


def load(path: str | Path | None = None) -> Params:
    """Load and validate a parameter file (default: the thesis platform)."""
    path = Path(path) if path is not None else DEFAULT_PATH
    data = read_toml(path)
    unknown = set(data) - set(SCHEMA)
    if unknown:
        raise ParamError(f"{path}: unknown section(s) {sorted(unknown)}")
    raw: dict[str, dict[str, Quantity]] = {}
    for section, keys in SCHEMA.items():
        if section not in data:
            raise ParamError(f"{path}: missing section [{section}]")
        table = data[section]
        if not isinstance(table, dict):
            raise ParamError(f"{path}: [{section}] must be a table")
        extra = set(table) - set(keys)
        if extra:
            raise ParamError(f"{path}: unknown key(s) {', '.join(f'{section}.{k}' for k in sorted(extra))}")
        raw[section] = {}
        for key, (dim, positive) in keys.items():
            if key not in table:
                raise ParamError(f"{path}: missing key {section}.{key}")
            raw[section][key] = _entry(path, section, key, table[key], dim, positive)
    if raw["rc"]["ppm_max"].value <= raw["rc"]["ppm_min"].value:
        raise ParamError(f"{path}: rc.ppm_max must be greater than rc.ppm_min")
    if raw["esc"]["pulse_max"].value <= raw["esc"]["pulse_min"].value:
        raise ParamError(f"{path}: esc.pulse_max must be greater than esc.pulse_min")
    turns = raw["imu"]["mount_yaw"].value / (math.pi / 2)
    if abs(turns - round(turns)) > 1e-6:
        raise ParamError(f"{path}: imu.mount_yaw must be a multiple of 90 deg (a board mounting), "
                         f"got {math.degrees(raw['imu']['mount_yaw'].value):g} deg")
    for key in ("gyro_scale_error", "accel_scale_error"):
        for a in "xyz":
            if not -0.5 < raw["imu"][f"{key}_{a}"].value < 0.5:
                raise ParamError(f"{path}: imu.{key}_{a} must be within (-0.5, 0.5), got "
                                 f"{raw['imu'][f'{key}_{a}'].value!r}")
    for a in "xy":
        if raw["aero"][f"rotor_drag_{a}"].value < 0:
            raise ParamError(f"{path}: aero.rotor_drag_{a} must be >= 0 (0 = the thesis' plant, "
                             f"thrust only), got {raw['aero'][f'rotor_drag_{a}'].value!r}")
    return Params(str(path), raw, _derive(path, raw))


def _derive(path: Path, raw: dict[str, dict[str, Quantity]]) -> dict[str, Quantity]:
    v = lambda s, k: raw[s][k].value  # noqa: E731
    d: dict[str, Quantity] = {}
    d["mass"] = Quantity(v("vehicle", "mass"), "kg", raw["vehicle"]["mass"].source)
    d["g"] = Quantity(v("vehicle", "gravity"), "m/s^2", raw["vehicle"]["gravity"].source)
    d["l"] = Quantity(v("vehicle", "arm_length"), "m", raw["vehicle"]["arm_length"].source)
    b = thrust_factor(v("propeller", "thrust_coefficient"), v("propeller", "air_density"),
                      v("propeller", "radius"))
    d["b"] = Quantity(b, "N*s^2", "derived: 4 C_T rho r^4 / pi^2 from T = C_T rho n^2 D^4 "
                      "(Table 4.3; thesis (4.3) prints 1.347323e-5 with pi^4 in (4.1))")
    k = drag_factor(v("propeller", "power_coefficient"), v("propeller", "air_density"),
                    v("propeller", "radius"))
    d["k"] = Quantity(k, "N*m*s^2", "derived: 4 C_P rho r^5 / pi^3 from P = C_P rho n^3 D^5, "
                      "Q = P/Omega (Table 4.3; thesis (4.4) prints 2.1783e-7)")
    wmax = max_rotor_speed(v("battery", "voltage"), v("motor", "kv"))
    d["omega_max"] = Quantity(wmax, "rad/s", "derived (4.7): V * KV * 2 pi / 60 "
                              "(thesis prints 1065.6)")
    d["thrust_total"] = Quantity(max_total_thrust(b, wmax), "N", "derived (4.8): 4 b Omega_max^2 "
                                 "(thesis prints 49.96 N)")
    d["battery_max_current"] = Quantity(
        battery_max_current(v("battery", "discharge_rate"), v("battery", "capacity")), "A",
        "derived (4.5)-(4.6): discharge rate * capacity")
    d["omega_hover"] = Quantity(hover_rotor_speed(d["mass"].value, d["g"].value, b), "rad/s",
                                "derived: 4 b Omega_h^2 = m g")
    comp = {"mass": d["mass"].value, "arm_length": d["l"].value,
            "motor_mass": v("motor", "mass"), "prop_mass": v("propeller", "mass"),
            "esc_mass": v("esc", "mass"), "arm_mass": v("frame", "arm_mass"),
            "battery_mass": v("battery", "mass"), "battery_length": v("battery", "length"),
            "battery_width": v("battery", "width"), "battery_height": v("battery", "height"),
            "hub_radius": v("frame", "hub_radius"), "hub_height": v("frame", "hub_height")}
    try:
        (ixx, iyy, izz), parts = lumped_inertia(comp)
    except ParamError as exc:
        raise ParamError(f"{path}: {exc}") from None
    note = ("derived: lumped-mass model (motors+props at l, ESCs at l/2, arm rods, battery "
            "cuboid, hub cylinder of mass " + f"{parts['hub'][0]:.4f} kg = remainder)")
    d["Ixx"] = Quantity(ixx, "kg*m^2", note)
    d["Iyy"] = Quantity(iyy, "kg*m^2", note)
    d["Izz"] = Quantity(izz, "kg*m^2", note)
    d["hub_mass"] = Quantity(parts["hub"][0], "kg", "derived: vehicle.mass minus listed components")
    d["Jr"] = Quantity(rotor_inertia(v("propeller", "mass"), v("propeller", "radius"),
                                     v("motor", "rotor_mass"), v("motor", "rotor_radius")),
                       "kg*m^2", "derived: propeller as thin rod of length 2r + motor bell as "
                       "thin-walled cylinder")
    for a in "xy":
        q = raw["aero"][f"rotor_drag_{a}"]
        d[f"drag_{a}"] = Quantity(q.value, "N*s/m", q.source)
    hover_thrust = d["mass"].value * d["g"].value
    d["tau_psi_max_hover"] = Quantity(yaw_torque_authority(hover_thrust, b, k, wmax), "N*m",
                                      "derived: largest yaw torque at hover thrust, "
                                      "k min(U1/b, 4 Omega_max^2 - U1/b) (k U1 / b: rotors 2 and 4 "
                                      "stopped, 1 and 3 carrying the thrust)")
    check_physical(path, raw, d)
    return d


# ----------------------------------------------------------------------------------------
# Physical sense: a vehicle that can hover and steer (docs/guides/models.md "Parameters", "Physical checks").
# ----------------------------------------------------------------------------------------
SETTLE_CLAIM_S = 3.0     # the regulate claim (symquad.closedloop.SETTLE_LIMIT_S)


def yaw_torque_authority(thrust: float, b: float, k: float, omega_max: float) -> float:
    """The largest |τψ| = k |−Ω1² + Ω2² − Ω3² + Ω4²| with b ΣΩᵢ² = thrust and every
    Ωᵢ² in [0, Ω_max²] (3.8): the thrust on one rotor pair as far as it goes, the rest on
    the other pair."""
    s = thrust / b
    return k * max(0.0, min(s, 4.0 * omega_max**2 - s))


def tilt_torque_authority(thrust: float, b: float, l: float, omega_max: float) -> float:
    """The largest |τφ| = l b |Ω4² − Ω2²| (= |τθ|) with b ΣΩᵢ² = thrust and every Ωᵢ² in
    [0, Ω_max²] (3.8): one rotor of the axis at min(Ω_max², thrust/b), the other pair carrying
    the rest up to 2 Ω_max², and what is left on the axis' other rotor."""
    s, m = thrust / b, omega_max**2
    return l * b * max(0.0, min(m, s) - max(0.0, s - 3.0 * m))


def manoeuvre_time(angle: float, torque: float, inertia: float) -> float:
    """Rest-to-rest bang-bang time over ``angle`` at ±torque: 2 √(angle I / τ) (s)."""
    return math.inf if not torque > 0 else 2.0 * math.sqrt(angle * inertia / torque)


def check_physical(path, raw: dict[str, dict[str, Quantity]], d: dict[str, Quantity]) -> None:
    """The derived vehicle must be able to fly: hover within the rotors' range, an inertia
    tensor of a real body (positive, each principal moment at most the sum of the other two),
    and at hover a torque authority that brings the full-stick references (rc.max_angle,
    rc.max_yaw_angle) within the regulate claim of SETTLE_CLAIM_S by a bang-bang manoeuvre."""
    wh, wmax = d["omega_hover"].value, d["omega_max"].value
    if not wh < wmax:
        raise ParamError(f"{path}: vehicle.mass = {d['mass'].value!r} kg: the hover speed "
                         f"sqrt(m g / 4 b) = {wh:.6g} rad/s is not below Omega_max = {wmax:.6g} rad/s "
                         "(battery.voltage * motor.kv): the vehicle cannot hover")
    inertia = [d[n].value for n in ("Ixx", "Iyy", "Izz")]
    for i, n in enumerate(("Ixx", "Iyy", "Izz")):
        others = sum(inertia) - inertia[i]
        if not (inertia[i] > 0 and inertia[i] <= others * (1 + 1e-12)):
            raise ParamError(f"{path}: derived {n} = {inertia[i]!r} kg m^2 is not the inertia of a "
                             f"real body (needs 0 < {n} <= the sum of the other two, {others:.6g})")
    rc = raw["rc"]
    tilt = tilt_torque_authority(d["mass"].value * d["g"].value, d["b"].value, d["l"].value, wmax)
    for axis, key, torque, inertia_i in (
            ("roll", "max_angle", tilt, d["Ixx"].value),
            ("pitch", "max_angle", tilt, d["Iyy"].value),
            ("yaw", "max_yaw_angle", d["tau_psi_max_hover"].value, d["Izz"].value)):
        t = manoeuvre_time(rc[key].value, torque, inertia_i)
        if not t <= SETTLE_CLAIM_S:
            what = ("vehicle.arm_length = " f"{d['l'].value!r} m" if axis != "yaw"
                    else "propeller.power_coefficient = " f"{raw['propeller']['power_coefficient'].value!r}")
            raise ParamError(
                f"{path}: {what}: the {axis} torque authority at hover ({torque:.4g} N m) turns the "
                f"vehicle through rc.{key} = {rc[key].value:g} rad in {t:.3g} s at best, more than the "
                f"{SETTLE_CLAIM_S:g} s the controllers are to settle in")
