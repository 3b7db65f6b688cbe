"""The IMU of the simulated plant: an MPU-6000 model (Python twin of ``codegen/sim/sim_imu.c``).

The C model (``sim_imu.h``) is the one the sweep loop, the compiled batch loop and a simavr
board model compile; this module is its twin for the CasADi/numpy simulation
(``closedloop.run``) and the tests, and the one place that turns the ``[imu]`` section of the
parameter file into the model's parameter array.  Both compute in double, round half up and
clip identically and draw their noise from the same xoshiro256** generator
(``codegen/sim/sim_rng.h``), so for one seed they give the same registers bit for bit
(tests/test_imu.py).

Truth: :func:`truth_expr` gives the body rate and the specific force ``f = Rᵀ (v̇ + g ẑ)``
of the Newton–Euler state under the rotor speeds acting (``models.ne_quat_rhs``: whatever
force the plant models, the accelerometer sees; with the thesis' thrust-only model that is
``(0, 0, U1/m)`` — an accelerometer on a rotor craft does not see its tilt, only a hovering
average does).  Noise: white, of the datasheet's density over the Nyquist band of the sample
rate (the control rate), σ = ND·√(f_s/2).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from . import attitude as att
from . import models

SIM_DIR = Path(__file__).resolve().parent.parent / "codegen" / "sim"
if not SIM_DIR.is_dir():   # installed: symquad/codegen is the codegen folder
    SIM_DIR = Path(__file__).resolve().parent / "codegen" / "sim"
HEADER = SIM_DIR / "sim_imu.h"
SOURCES = ("sim_rng.h", "sim_imu.h", "sim_imu.c")
"""The C of the model (codegen/sim/), compiled unchanged by every consumer."""


def _layout() -> dict[str, int]:
    """SIM_IMU_P_<NAME> = index of the header's enum (the one source of the array layout)."""
    found = dict((m[0].lower(), int(m[1])) for m in
                 re.findall(r"SIM_IMU_P_([A-Z_]+)\s*=\s*(\d+)", HEADER.read_text()))
    n = int(re.search(r"SIM_IMU_N_PARAMS\s*=\s*(\d+)", HEADER.read_text())[1])
    return {**found, "_n": n}


LAYOUT = _layout()
N_PARAMS = LAYOUT.pop("_n")
GYRO_CLIPPED, ACCEL_CLIPPED, NONFINITE = 1, 2, 4

SECTION_KEYS = {"gyro_lsb": "gyro_sensitivity", "gyro_full_scale": "gyro_full_scale",
                "gyro_nd": "gyro_noise_density", "accel_lsb": "accel_sensitivity",
                "accel_full_scale": "accel_full_scale", "accel_nd": "accel_noise_density",
                "temperature": "temperature", "mount_yaw": "mount_yaw"}
"""Scalar slots of the parameter array -> key of the parameter file's [imu] section."""
VECTOR_KEYS = {"gyro_bias": "gyro_bias", "gyro_scale": "gyro_scale_error",
               "accel_bias": "accel_bias", "accel_scale": "accel_scale_error"}
"""Three-axis slots -> key prefix (``_x``, ``_y``, ``_z``) of the [imu] section."""


def param_array(P, rate_hz: float, **overrides) -> np.ndarray:
    """The model's SIM_IMU_N_PARAMS doubles from a Params' [imu] section at ``rate_hz``;
    ``overrides``: slot name -> value (a 3-vector for the vector slots), e.g. the draws of
    a sweep run."""
    imu = P.raw["imu"]
    a = np.zeros(N_PARAMS)
    a[LAYOUT["rate_hz"]] = float(rate_hz)
    for slot, key in SECTION_KEYS.items():
        a[LAYOUT[slot]] = imu[key].value
    for slot, key in VECTOR_KEYS.items():
        a[LAYOUT[slot]:LAYOUT[slot] + 3] = [imu[f"{key}_{ax}"].value for ax in "xyz"]
    for slot, v in overrides.items():
        if slot not in LAYOUT:
            raise KeyError(f"unknown IMU parameter slot {slot!r}; expected one of {', '.join(LAYOUT)}")
        n = 3 if slot in VECTOR_KEYS else 1
        a[LAYOUT[slot]:LAYOUT[slot] + n] = v
    return a


def at_rest(params, P) -> np.ndarray:
    """The parameters ``params`` of a vehicle's IMU as it stands still with its motors stopped
    (the start-up calibration): the noise densities the parameter file's [imu] section gives
    the chip itself (the datasheet's), not a flight's (a sweep draws those up to 10x for frame
    vibration, which the rotors make)."""
    a = np.array(params, float)
    imu = P.raw["imu"]
    for slot in ("gyro_nd", "accel_nd"):
        a[..., LAYOUT[slot]] = imu[SECTION_KEYS[slot]].value
    return a


# -- the generator of sim_rng.h --------------------------------------------------------
_M64 = (1 << 64) - 1


def splitmix64(state: int) -> tuple[int, int]:
    """(new state, output) of splitmix64."""
    state = (state + 0x9E3779B97F4A7C15) & _M64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return state, z ^ (z >> 31)


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _M64


class Rng:
    """xoshiro256** seeded by four splitmix64 outputs, normals by Box–Muller (sim_rng.h)."""

    def __init__(self, sm: int):
        self.s = []
        for _ in range(4):
            sm, z = splitmix64(sm)
            self.s.append(z)
        self.sm = sm              # the running splitmix state after seeding
        self.spare = None

    def next(self) -> int:
        s = self.s
        result = (_rotl((s[1] * 5) & _M64, 7) * 9) & _M64
        t = (s[1] << 17) & _M64
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        return result

    def normal(self) -> float:
        if self.spare is not None:
            v, self.spare = self.spare, None
            return v
        u1 = float((self.next() >> 11) + 1) * 2.0**-53
        u2 = float(self.next() >> 11) * 2.0**-53
        r = math.sqrt(-2.0 * math.log(u1))
        self.spare = r * math.sin(6.283185307179586 * u2)
        return r * math.cos(6.283185307179586 * u2)


def sweep_seed(seed: int) -> int:
    """The IMU model's seed in the sweep loop for a run's ``seed``: the running splitmix64
    state after the loop's two noise streams are seeded from it (eight outputs)."""
    return (int(seed) + 8 * 0x9E3779B97F4A7C15) & _M64


# -- the model ---------------------------------------------------------------------------
def _limits(full_scale_counts: float) -> tuple[int, int]:
    c = math.floor(full_scale_counts)
    return max(-c, -32768), min(c, 32767)


class Model:
    """sim_imu: ``sample(omega_b, f_b) -> (raw, status)`` with ``raw`` the seven register
    values (accel x y z, temperature, gyro x y z; chip axes) as int16; ``to_si(raw)`` the
    driver's float32 conversion to body axes (gyro rad/s, specific force m/s²)."""

    def __init__(self, params, seed: int):
        p = np.asarray(params, float)
        if p.shape != (N_PARAMS,):
            raise ValueError(f"IMU parameters: {N_PARAMS} values expected, got shape {p.shape}")
        L = LAYOUT
        turns = p[L["mount_yaw"]] / (math.pi / 2)
        if not (p[L["rate_hz"]] > 0 and p[L["gyro_lsb"]] > 0 and p[L["accel_lsb"]] > 0
                and p[L["gyro_nd"]] >= 0 and p[L["accel_nd"]] >= 0 and p[L["gyro_full_scale"]] > 0
                and p[L["accel_full_scale"]] > 0 and np.all(np.isfinite(p))
                and abs(turns - math.floor(turns + 0.5)) <= 1e-9):
            raise ValueError("IMU parameters not usable (sim_imu_init would return -1)")
        self.p = p
        self.c, self.s = ((1, 0), (0, 1), (-1, 0), (0, -1))[int(math.floor(turns + 0.5)) % 4]
        self.gyro_sigma = p[L["gyro_nd"]] * math.sqrt(0.5 * p[L["rate_hz"]])
        self.accel_sigma = p[L["accel_nd"]] * math.sqrt(0.5 * p[L["rate_hz"]])
        self.gyro_lim = _limits(p[L["gyro_full_scale"]] * p[L["gyro_lsb"]])
        self.accel_lim = _limits(p[L["accel_full_scale"]] * p[L["accel_lsb"]])
        t = math.floor((p[L["temperature"]] - 36.53) * 340.0 + 0.5)
        self.temp_raw = int(min(max(t, -32768), 32767))
        self.rng = Rng(int(seed) & _M64)

    @staticmethod
    def _quantise(counts: float, lim) -> tuple[int, bool, bool]:
        if not math.isfinite(counts):
            return 0, False, True
        r = math.floor(counts + 0.5)
        if r > lim[1]:
            return lim[1], True, False
        if r < lim[0]:
            return lim[0], True, False
        return int(r), False, False

    def sample(self, omega_b, f_b) -> tuple[np.ndarray, int]:
        p, L = self.p, LAYOUT
        g = [(1.0 + p[L["gyro_scale"] + i]) * float(omega_b[i]) + p[L["gyro_bias"] + i]
             + self.gyro_sigma * self.rng.normal() for i in range(3)]
        a = [(1.0 + p[L["accel_scale"] + i]) * float(f_b[i]) + p[L["accel_bias"] + i]
             + self.accel_sigma * self.rng.normal() for i in range(3)]
        c, s = float(self.c), float(self.s)
        gc = (c * g[0] + s * g[1], c * g[1] - s * g[0], g[2])
        ac = (c * a[0] + s * a[1], c * a[1] - s * a[0], a[2])
        raw = np.zeros(7, np.int16)
        status = 0
        for i in range(3):
            v, clip, bad = self._quantise(gc[i] * p[L["gyro_lsb"]], self.gyro_lim)
            raw[4 + i] = v
            status |= (GYRO_CLIPPED if clip else 0) | (NONFINITE if bad else 0)
            v, clip, bad = self._quantise(ac[i] * p[L["accel_lsb"]], self.accel_lim)
            raw[i] = v
            status |= (ACCEL_CLIPPED if clip else 0) | (NONFINITE if bad else 0)
        raw[3] = self.temp_raw
        return raw, status

    def to_si(self, raw) -> tuple[np.ndarray, np.ndarray]:
        f = np.float32
        kg = f(1.0 / self.p[LAYOUT["gyro_lsb"]])
        ka = f(1.0 / self.p[LAYOUT["accel_lsb"]])
        c, s = f(self.c), f(self.s)
        raw = np.asarray(raw)
        g = raw[4:7].astype(f) * kg
        a = raw[0:3].astype(f) * ka
        rot = lambda v: np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]], f)  # noqa: E731
        return rot(g), rot(a)


def raw_bytes(raw) -> bytes:
    """Registers 0x3B..0x48 as the 14 bytes of a burst read (big-endian int16)."""
    return np.asarray(raw, np.int16).astype(">i2").tobytes()


# -- truth from the plant ----------------------------------------------------------------
def truth_expr(x, omega, P, ops=None):
    """(body rate, specific force) of the Newton–Euler state ``x`` (NE_QUAT_STATE) under the
    rotor speeds ``omega``: ω from the state, f = Rᵀ (v̇ + g ẑ) with v̇ of models.ne_quat_rhs
    (body axes; level at rest (0, 0, +g))."""
    from .ops import CASADI
    ops = ops if ops is not None else CASADI
    xd = models.ne_quat_rhs(x, models.rotor_wrench(omega, P, ops), P, ops)
    R = att.quaternion_to_rotation(ops.vector([x[6], x[7], x[8], x[9]]), ops)
    acc = ops.vector([xd[3], xd[4], xd[5] + P["g"]])
    f = R.T @ acc
    return ops.vector([x[10], x[11], x[12]]), ops.vector([f[0], f[1], f[2]])


def rest_expr(q, g, ops):
    """(body rate, specific force) of the vehicle standing still at attitude ``q`` (the
    start-up calibration, before release): ω = 0 and f = R(q)ᵀ g ẑ, the ground's reaction
    (the third row of R(Q) (2.20) times g); ``ops`` a backend of symquad.ops."""
    R = att.quaternion_to_rotation(q, ops)
    return ops.vector([0.0, 0.0, 0.0]), ops.vector([g * R[2, 0], g * R[2, 1], g * R[2, 2]])


def rest(q, g: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rest_expr` in numpy."""
    from .ops import NUMPY
    w, f = rest_expr(np.asarray(q, float), float(g), NUMPY)
    return np.asarray(w, float).ravel(), np.asarray(f, float).ravel()


def truth(x, omega, P) -> tuple[np.ndarray, np.ndarray]:
    """:func:`truth_expr` in numpy, for a state and rotor speeds (floats)."""
    from .ops import NUMPY
    pd = P.plant_dict() if hasattr(P, "plant_dict") else dict(P)
    w, f = truth_expr(np.asarray(x, float), np.asarray(omega, float), pd, NUMPY)
    return np.asarray(w, float).ravel(), np.asarray(f, float).ravel()
