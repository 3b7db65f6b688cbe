"""Monte Carlo robustness sweeps of the compiled controllers (``symquad sweep``).

Each run is one vehicle of the C sweep loop (``codegen/templates/host_sweep.c.j2``): the
unchanged firmware step of the law, the double-precision RK4 plant of ``symquad.sim`` with
the run's own parameters, first-order motor lag, gyro noise and bias, attitude noise, its
own control rate and initial attitude.  The noise comes from generators seeded by the run's
seed alone, so a run's result is a function of (seed, parameters): chunking, worker count
and scheduler do not enter (tests/test_sweep.py checks it bit for bit), and every run is
reproduced alone by ``symquad simulate --compiled`` with the options of
:func:`simulate_command`, which goes through the same code (:func:`run_vehicles`).

The parameters of the runs are drawn on the client from ``--seed`` (one generator per
parameter, so changing one specification leaves the others' draws as they were), then the
runs are split into chunks executed on Dask (a ``LocalCluster`` of single-threaded worker
processes, or an existing scheduler).  Metrics per run and axis are those of
``symquad.closedloop.axes_metrics`` on the Euler error sampled at the control instants.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np

from . import closedloop as cl
from . import compiled
from . import params as params_mod
from . import sim

SETTLE_LIMIT_S = 3.0        # issue 13 / thesis 5.1.2: success = every axis settled within 3 s
DIVERGED_ERROR_RAD = math.pi / 2   # an axis error past 90 degrees (or its initial error) = lost
DEFAULT_DURATION_S = 5.0    # closedloop.run's default horizon
WORST = 5                   # worst runs listed in the summary
CONNECT_TIMEOUT = "20s"     # --scheduler: give up connecting after this long


class SpecError(params_mod.ParamError):
    """A bad --uncertainty specification (one line, naming the parameter and the value)."""


@dataclasses.dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    lo: float                 # domain: lo <= value <= hi (bounds included unless open_lo)
    hi: float
    default: str              # default specification ("gains" = the gains file's rate)
    source: str               # why the default
    open_lo: bool = False


_INERTIA_SRC = ("assumption: the inertias come from a lumped-mass model of assumed component "
                "masses and positions (default_params.toml), not from a measurement; ±20 % per axis")
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("inertia_x", "scale", 0.0, 10.0, "uniform:0.8,1.2", _INERTIA_SRC, open_lo=True),
    Parameter("inertia_y", "scale", 0.0, 10.0, "uniform:0.8,1.2", _INERTIA_SRC, open_lo=True),
    Parameter("inertia_z", "scale", 0.0, 10.0, "uniform:0.8,1.2", _INERTIA_SRC, open_lo=True),
    Parameter("mass", "scale", 0.0, 10.0, "uniform:0.95,1.05",
              "assumption: 1.535 kg is the weighed vehicle (thesis 4.4); ±5 % is a different "
              "battery pack, camera or wiring", open_lo=True),
    Parameter("arm", "scale", 0.0, 10.0, "uniform:0.97,1.03",
              "assumption: l = 0.30 m is inferred from the frame size (default_params.toml); "
              "±1 cm of motor mount position", open_lo=True),
    Parameter("thrust_coef", "scale", 0.0, 10.0, "uniform:0.9,1.1",
              "assumption: b comes from one tabulated C_T and sea-level rho (Table 4.3); "
              "±10 % covers propeller-to-propeller spread and air density (-9 % at 1000 m)", open_lo=True),
    Parameter("drag_coef", "scale", 0.0, 10.0, "uniform:0.85,1.15",
              "assumption: k comes from the tabulated C_P (Table 4.3), the less certain "
              "coefficient (rho as for b, plus the torque-to-power conversion); ±15 %", open_lo=True),
    Parameter("motor_tau", "s", 0.0, 1.0, "uniform:0.02,0.05",
              "assumption: rotor-speed time constant of a 10-inch propeller on a 2212-class "
              "outrunner with a hobby ESC, 20-50 ms (the range usually quoted for this class; "
              "not measured on this vehicle); the laws assume an instant rotor"),
    Parameter("gyro_noise", "rad/s", 0.0, 1.0, "uniform:0.0009,0.009",
              "MPU-6000 datasheet: total RMS rate noise 0.05 deg/s = 8.7e-4 rad/s; up to 10x "
              "that for frame vibration"),
    Parameter("gyro_bias_x", "rad/s", -1.0, 1.0, "uniform:-0.005,0.005",
              "assumption: residual bias after start-up calibration and the attitude "
              "estimator's bias tracking, ±0.3 deg/s (the raw MPU-6000 offset drifts about "
              "0.16 deg/s per deg C, datasheet ±20 deg/s over -40..85 C); with --estimator the "
              "chip's raw offset, which the simulated start-up calibration removes as the "
              "firmware's does"),
    Parameter("gyro_bias_y", "rad/s", -1.0, 1.0, "uniform:-0.005,0.005", "as gyro_bias_x"),
    Parameter("gyro_bias_z", "rad/s", -1.0, 1.0, "uniform:-0.005,0.005", "as gyro_bias_x"),
    Parameter("attitude_noise", "rad", 0.0, 0.5, "uniform:0,0.003",
              "assumption: white noise of the attitude estimate up to 0.17 deg RMS (a "
              "complementary/DCM filter's short-term jitter; its slow drift is not modelled)"),
    Parameter("roll0", "rad", -1.2, 1.2, "uniform:0.1,0.3",
              "thesis 5.1.2 initial roll 0.2 rad, ±50 %"),
    Parameter("pitch0", "rad", -1.2, 1.2, "uniform:0.05,0.15",
              "thesis 5.1.2 initial pitch 0.1 rad, ±50 %"),
    Parameter("yaw0", "rad", -3.1, 3.1, "uniform:0.15,0.45",
              "thesis 5.1.2 initial yaw 0.3 rad, ±50 %"),
    Parameter("rate", "Hz", 10.0, 10000.0, "gains",
              "the gains file's control.rate_hz (400 Hz), held: the firmware's tick is "
              "crystal-timed; sweep it to try a slower loop (e.g. rate=choice:200,250,400)"),
    # the IMU model's (sweep --estimator: the loop closes through the sensors, started as the
    # firmware with its gyro calibration at rest; the gyro biases above are the IMU's raw
    # offsets then, gyro_noise and attitude_noise are not used)
    *(Parameter(f"accel_bias_{a}", "m/s^2", -5.0, 5.0, "uniform:-0.02,0.02",
                "assumption: residual accelerometer offset after a six-position calibration, "
                "±2 mg (MPU-6000 datasheet table 6.2: zero-g initial tolerance ±50 mg x, y, "
                "±80 mg z uncalibrated)" if a == "x" else "as accel_bias_x") for a in "xyz"),
    *(Parameter(f"gyro_scale_{a}", "1", -0.5, 0.5, "uniform:-0.03,0.03",
                "MPU-6000 datasheet table 6.1: sensitivity scale factor tolerance ±3 %"
                if a == "x" else "as gyro_scale_x") for a in "xyz"),
    *(Parameter(f"accel_scale_{a}", "1", -0.5, 0.5, "uniform:-0.03,0.03",
                "MPU-6000 datasheet table 6.2: initial calibration tolerance ±3 %"
                if a == "x" else "as accel_scale_x") for a in "xyz"),
    Parameter("gyro_noise_density", "rad/s/sqrt(Hz)", 0.0, 0.1, "uniform:8.73e-5,8.73e-4",
              "MPU-6000 datasheet table 6.1: 0.005 deg/s/sqrt(Hz) = 8.73e-5 rad/s/sqrt(Hz); up "
              "to 10x that for frame vibration"),
    Parameter("accel_noise_density", "m/s^2/sqrt(Hz)", 0.0, 10.0, "uniform:0.00392,0.0392",
              "MPU-6000 datasheet table 6.2: 400 ug/sqrt(Hz) = 3.92e-3 m/s^2/sqrt(Hz); up to "
              "10x that for frame vibration"),
    # the simulated vehicle's (issue 21; last, so that every earlier parameter keeps its stream)
    Parameter("rotor_drag", "scale", 0.0, 10.0, "uniform:0.5,1.5",
              "assumption: the linear rotor drag aero.rotor_drag_x/_y is of the order reported for "
              "small quadrotors, not identified on this vehicle (default_params.toml); x0.5-1.5 "
              "(0 = the thesis' thrust-only plant)"),
)
BY_NAME = {p.name: p for p in PARAMETERS}
PLANT_SCALES = {"mass": "mass", "arm": "l", "thrust_coef": "b", "drag_coef": "k",
                "inertia_x": "Ixx", "inertia_y": "Iyy", "inertia_z": "Izz",
                "rotor_drag": ("drag_x", "drag_y")}
"""Uncertain parameter -> the plant parameter(s) (PLANT_PARAMS) it scales."""


def _scaled_keys(key) -> tuple[str, ...]:
    return key if isinstance(key, tuple) else (key,)

SIMULATE_OPTIONS = (
    ("--plant-inertia-scale", ("inertia_x", "inertia_y", "inertia_z")),
    ("--plant-mass-scale", ("mass",)),
    ("--plant-arm-scale", ("arm",)),
    ("--plant-thrust-scale", ("thrust_coef",)),
    ("--plant-drag-scale", ("drag_coef",)),
    ("--plant-rotor-drag-scale", ("rotor_drag",)),
    ("--motor-tau", ("motor_tau",)),
    ("--noise-gyro", ("gyro_noise",)),
    ("--gyro-bias", ("gyro_bias_x", "gyro_bias_y", "gyro_bias_z")),
    ("--noise-attitude", ("attitude_noise",)),
    ("--eta0", ("roll0", "pitch0", "yaw0")),
    ("--rate", ("rate",)),
    ("--accel-bias", ("accel_bias_x", "accel_bias_y", "accel_bias_z")),
    ("--gyro-scale-error", ("gyro_scale_x", "gyro_scale_y", "gyro_scale_z")),
    ("--accel-scale-error", ("accel_scale_x", "accel_scale_y", "accel_scale_z")),
    ("--noise-density-gyro", ("gyro_noise_density",)),
    ("--noise-density-accel", ("accel_noise_density",)),
)
"""``symquad simulate`` options that set each parameter of a run (one source for the CLI
and for the reproduction command of every worst run)."""


def parameters_markdown() -> str:
    """The README's table of the uncertain parameters and their defaults (a test keeps the
    README equal to it)."""
    rows = ["| parameter | unit | default | why |", "|---|---|---|---|"]
    for p in PARAMETERS:
        rows.append(f"| `{p.name}` | {p.unit} | `{p.default}` | {p.source} |")
    return "\n".join(rows)


IMU_FILE_KEYS = {**{f"{k}_{a}": f"{f}_{a}" for k, f in (("gyro_bias", "gyro_bias"),
                                                        ("accel_bias", "accel_bias"),
                                                        ("gyro_scale", "gyro_scale_error"),
                                                        ("accel_scale", "accel_scale_error"))
                    for a in "xyz"},
                 "gyro_noise_density": "gyro_noise_density",
                 "accel_noise_density": "accel_noise_density"}
"""IMU parameters of a run -> the parameter file's [imu] key that is their nominal value."""


def nominal(name: str, rate_hz: float, P=None) -> float:
    """A parameter's value when it is not uncertain: scales 1, no lag/noise/bias, the
    thesis' initial attitude, the gains file's rate; with ``P`` the IMU's from the
    parameter file's [imu] section (the datasheet noise densities, its biases)."""
    if name == "rate":
        return float(rate_hz)
    if P is not None and name in IMU_FILE_KEYS and (name in ("gyro_noise_density", "accel_noise_density")
                                                    or not name.startswith("gyro_bias")):
        return float(P.raw["imu"][IMU_FILE_KEYS[name]].value)
    if name in PLANT_SCALES:
        return 1.0
    if name in ("roll0", "pitch0", "yaw0"):
        return float(cl.INITIAL_ETA[("roll0", "pitch0", "yaw0").index(name)])
    return 0.0


# -- specifications ---------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Spec:
    """fixed:V (or V), uniform:LO,HI, normal:MEAN,STD (clipped to ±3 STD), choice:A,B,..."""

    kind: str
    values: tuple[float, ...]

    def support(self) -> tuple[float, float]:
        if self.kind == "normal":
            return self.values[0] - 3 * self.values[1], self.values[0] + 3 * self.values[1]
        return min(self.values), max(self.values)

    def varies(self) -> bool:
        lo, hi = self.support()
        return hi > lo

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        v = self.values
        if self.kind == "fixed":
            return np.full(n, v[0])
        if self.kind == "uniform":
            return rng.uniform(v[0], v[1], n)
        if self.kind == "normal":
            return np.clip(rng.normal(v[0], v[1], n), *self.support())
        return np.asarray(v)[rng.integers(0, len(v), n)]

    def text(self) -> str:
        return f"{self.kind}:{','.join(repr(float(x)) for x in self.values)}"


_ARITY = {"fixed": (1, 1), "uniform": (2, 2), "normal": (2, 2), "choice": (1, 10_000)}


def parse_spec(name: str, text: str) -> Spec:
    """A specification of parameter ``name``; SpecError (one line) when it is not valid."""
    if name not in BY_NAME:
        raise SpecError(f"--uncertainty: unknown parameter {name!r}; expected one of "
                        f"{', '.join(BY_NAME)}")
    p = BY_NAME[name]
    kind, sep, rest = text.partition(":")
    if not sep:
        kind, rest = "fixed", text
    if kind not in _ARITY:
        raise SpecError(f"--uncertainty {name}={text}: unknown distribution {kind!r}; expected "
                        "fixed:V, uniform:LO,HI, normal:MEAN,STD or choice:A,B,...")
    try:
        values = tuple(float(x) for x in rest.split(","))
    except ValueError:
        raise SpecError(f"--uncertainty {name}={text}: {rest!r} is not a list of numbers") from None
    lo_n, hi_n = _ARITY[kind]
    if not lo_n <= len(values) <= hi_n:
        need = str(lo_n) if lo_n == hi_n else f"at least {lo_n}"
        raise SpecError(f"--uncertainty {name}={text}: {kind} takes {need} value(s), got {len(values)}")
    if not all(math.isfinite(x) for x in values):
        raise SpecError(f"--uncertainty {name}={text}: values must be finite")
    if kind == "uniform" and not values[1] > values[0]:
        raise SpecError(f"--uncertainty {name}={text}: uniform needs LO < HI")
    if kind == "normal" and not values[1] > 0:
        raise SpecError(f"--uncertainty {name}={text}: normal needs STD > 0")
    spec = Spec(kind, values)
    lo, hi = spec.support()
    if lo < p.lo or (p.open_lo and lo <= p.lo) or hi > p.hi:
        dom = f"{'(' if p.open_lo else '['}{p.lo:g}, {p.hi:g}]"
        raise SpecError(f"--uncertainty {name}={text}: values from {lo:g} to {hi:g} leave the "
                        f"domain {dom} {p.unit}")
    return spec


def parse_uncertainty(text: str) -> tuple[str, Spec]:
    name, sep, spec = text.partition("=")
    if not sep or not spec:
        raise SpecError(f"--uncertainty expects NAME=SPEC, e.g. mass=uniform:0.9,1.1; got {text!r}")
    return name.strip(), parse_spec(name.strip(), spec.strip())


def specifications(overrides=(), rate_hz: float = 400.0) -> dict[str, Spec]:
    """Every parameter's specification: the defaults, then ``overrides`` ((name, Spec) or
    "NAME=SPEC" strings) in order."""
    specs = {p.name: parse_spec(p.name, f"fixed:{float(rate_hz)!r}" if p.default == "gains" else p.default)
             for p in PARAMETERS}
    for o in overrides:
        name, spec = parse_uncertainty(o) if isinstance(o, str) else o
        specs[name] = spec
    return specs


SEED_STREAM = 28
"""The random stream of the run seeds: the number of parameters when it was fixed.  Parameters
added since (rotor_drag) draw from the streams after it, so a seed reproduces every earlier
sweep and ``symquad simulate`` command bit for bit."""


def _stream(i: int) -> int:
    return i if i < SEED_STREAM else i + 1


def sample(specs: dict[str, Spec], n: int, seed: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Run seeds (non-negative int64) and the parameters of ``n`` runs from ``seed``."""
    if n < 1:
        raise SpecError(f"--n must be at least 1, got {n}")
    if seed < 0:
        raise SpecError(f"--seed must be >= 0, got {seed}")
    seeds = np.random.default_rng([seed, SEED_STREAM]).integers(0, 2**63 - 1, n, dtype=np.int64)
    values = {p.name: specs[p.name].sample(np.random.default_rng([seed, _stream(i)]), n)
              for i, p in enumerate(PARAMETERS)}
    return seeds, values


# -- one or many vehicles in C -----------------------------------------------------------
def vehicle_arrays(P, values: dict[str, np.ndarray], duration: float):
    """x0 (N, 13), plant (N, 11) and cfg (N, len(SWEEP_CONFIG)) of the sweep loop for runs
    with these parameter values (arrays of one length, every parameter present)."""
    if not duration > 0:
        raise SpecError(f"--duration must be > 0, got {duration!r}")
    v = {k: np.asarray(values[k], float) for k in BY_NAME}
    n = len(v["rate"])
    pd = P.plant_dict()
    plant = np.empty((n, len(compiled.PLANT_PARAMS)))
    for j, key in enumerate(compiled.PLANT_PARAMS):
        plant[:, j] = pd[key]
    for name, key in PLANT_SCALES.items():
        for k in _scaled_keys(key):
            plant[:, compiled.PLANT_PARAMS.index(k)] *= v[name]
    col = {c: i for i, c in enumerate(compiled.SWEEP_CONFIG)}
    cfg = np.zeros((n, len(compiled.SWEEP_CONFIG)))
    x0 = np.empty((n, 13))
    for i in range(n):
        rate = float(v["rate"][i])
        T = 1.0 / rate
        n_sub = cl.plant_substeps(rate)
        h = T / n_sub
        tau = float(v["motor_tau"][i])
        m, g, b = (plant[i, compiled.PLANT_PARAMS.index(k)] for k in ("mass", "g", "b"))
        cfg[i, col["T"]] = T
        cfg[i, col["h"]] = h
        cfg[i, col["n_sub"]] = n_sub
        cfg[i, col["n_steps"]] = int(round(duration * rate))
        cfg[i, col["motor_lag"]] = math.exp(-h / tau) if tau > 0 else 0.0
        cfg[i, col["omega_init"]] = params_mod.hover_rotor_speed(m, g, b)
        x0[i] = sim.initial_state((v["roll0"][i], v["pitch0"][i], v["yaw0"][i]))
    cfg[:, col["gyro_sigma"]] = v["gyro_noise"]
    for axis in "xyz":
        cfg[:, col[f"gyro_bias_{axis}"]] = v[f"gyro_bias_{axis}"]
    cfg[:, col["att_sigma"]] = v["attitude_noise"]
    return x0, plant, cfg


METRIC_COLUMNS = tuple(
    [f"{m}_{a}" for a in cl.AXES for m in ("settle_s", "overshoot_rad", "final_error_rad",
                                            "max_error_rad")]
    + ["settle_s", "max_error_rad", "saturated_fraction", "saturation_end_s", "max_omega",
       "rejected_steps", "imu_flagged_steps", "estimator_flagged_steps", "diverged", "success"])


def metrics(out: dict, cfg: np.ndarray, scenario: str) -> dict[str, np.ndarray]:
    """Per-run metrics of a sweep-loop result (METRIC_COLUMNS): closedloop.axes_metrics of
    each axis on the Euler error at t = k T, k = 0..n_steps, for the runs of one (T,
    n_steps) at a time."""
    n = cfg.shape[0]
    col = {c: i for i, c in enumerate(compiled.SWEEP_CONFIG)}
    T = cfg[:, col["T"]]
    steps = cfg[:, col["n_steps"]].astype(int)
    res = {c: np.zeros(n) for c in METRIC_COLUMNS}
    for key in sorted(set(zip(T.tolist(), steps.tolist()))):
        idx = np.nonzero((T == key[0]) & (steps == key[1]))[0]
        t = np.arange(key[1] + 1) * key[0]
        for a, axis in enumerate(cl.AXES):
            e = out["err"][idx, a, :key[1] + 1]
            for name, val in cl.axes_metrics(t, e, scenario, iae=False).items():
                res[f"{name}_{axis}"][idx] = val
    res["settle_s"] = np.max([res[f"settle_s_{a}"] for a in cl.AXES], axis=0)
    res["max_error_rad"] = np.max([res[f"max_error_rad_{a}"] for a in cl.AXES], axis=0)
    res["saturated_fraction"] = out["sat_steps"] / steps
    last = out["last_sat"]
    res["saturation_end_s"] = np.where(last >= 0, last * T + T, 0.0)
    res["max_omega"] = out["max_omega"].copy()
    res["rejected_steps"] = out["rej_steps"].astype(np.int64)
    res["imu_flagged_steps"] = out["imu_clip"].astype(np.int64)
    res["estimator_flagged_steps"] = out["est_flag"].astype(np.int64)
    finite = np.all(np.isfinite(out["x_final"]), axis=1)
    lost = np.zeros(n, bool)
    for a, axis in enumerate(cl.AXES):
        lost |= ~(res[f"max_error_rad_{axis}"] <= np.maximum(DIVERGED_ERROR_RAD, np.abs(out["err"][:, a, 0])))
    res["diverged"] = ~finite | (out["rej_steps"] > 0) | lost
    res["success"] = ~res["diverged"] & (res["settle_s"] <= SETTLE_LIMIT_S)
    return res


def imu_arrays(P, values: dict[str, np.ndarray]) -> np.ndarray:
    """The IMU model's parameters (N, imu.N_PARAMS) of runs with these parameter values: the
    parameter file's [imu] section at each run's rate, with the run's biases, scale errors
    and noise densities."""
    from . import imu
    v = {k: np.asarray(values[k], float) for k in BY_NAME}
    rows = []
    for i in range(len(v["rate"])):
        vec = lambda name: [float(v[f"{name}_{a}"][i]) for a in "xyz"]  # noqa: E731
        rows.append(imu.param_array(P, float(v["rate"][i]), gyro_bias=vec("gyro_bias"),
                                    gyro_scale=vec("gyro_scale"), accel_bias=vec("accel_bias"),
                                    accel_scale=vec("accel_scale"),
                                    gyro_nd=float(v["gyro_noise_density"][i]),
                                    accel_nd=float(v["accel_noise_density"][i])))
    return np.array(rows).reshape(len(rows), imu.N_PARAMS)


def run_vehicles(controller, P, values, seeds, scenario: str, duration: float,
                 trajectory: bool = False, estimator: str | None = None, board: dict | None = None):
    """Runs with these parameters and seeds through the sweep loop: (metrics, raw output,
    cfg).  ``estimator``: None = the attitude-noise model; a name = through the IMU model and
    that estimator.  ``board`` (with an estimator): the board model of the sweep loop for
    every vehicle, {"config": {compiled.BOARD_CONFIG name: value}, "frames": (rows, channels)
    or None, "latency": (rows, 4) or None} (symquad.pil.board_inputs)."""
    x0, plant, cfg = vehicle_arrays(P, values, duration)
    imu_p = imu_arrays(P, values) if estimator is not None else None
    from . import imu
    bd = frames = lat = None
    if board is not None:
        n = len(x0)
        bd = np.tile([float(board["config"][c]) for c in compiled.BOARD_CONFIG], (n, 1))
        if board.get("frames") is not None:
            frames = np.broadcast_to(np.asarray(board["frames"], np.uint16),
                                     (n, *np.shape(board["frames"])))
        if board.get("latency") is not None:
            lat = np.broadcast_to(np.asarray(board["latency"], float), (n, *np.shape(board["latency"])))
    out = controller.sweep(x0, plant, cfg, np.asarray(seeds, np.int64).astype(np.uint64), scenario,
                           trajectory=trajectory, estimator=estimator, imu_params=imu_p,
                           imu_rest_params=imu.at_rest(imu_p, P) if imu_p is not None else None,
                           board=bd, board_ppm=frames, board_latency=lat)
    return metrics(out, cfg, scenario), out, cfg


def run_values_full(values: dict[str, float], P, G, estimator=None) -> dict[str, float]:
    """Every parameter of one run: ``values``, the rest nominal (with an estimator the
    IMU's from the parameter file's [imu] section, its gyro biases included)."""
    full = {p.name: float(values.get(p.name, nominal(p.name, G.rate_hz, P if estimator else None)))
            for p in PARAMETERS}
    if estimator:
        for a in "xyz":     # the gyro bias of the IMU: the file's unless given
            full[f"gyro_bias_{a}"] = float(values.get(f"gyro_bias_{a}", P.raw["imu"][f"gyro_bias_{a}"].value))
    return full


def simulate_compiled(law: str, values: dict[str, float], seed: int, scenario: str = "regulate",
                      duration: float = DEFAULT_DURATION_S, params=None, gains=None,
                      controller=None, estimator: str | None = None, board: dict | None = None):
    """One run of the compiled closed loop (``symquad simulate --compiled``): the metrics in
    the form of closedloop.Result.metrics plus the run's row, and a closedloop.Result (the
    states at the control instants) for plotting.  ``board``: the sweep loop's board model
    (run_vehicles; an estimator run)."""
    from . import attitude as att
    from . import laws as laws_mod
    P = params if params is not None else params_mod.load()
    G = gains if gains is not None else laws_mod.load_gains()
    full = run_values_full(values, P, G, estimator)
    check_values(full)
    ctl = controller if controller is not None else compiled.load(law, params=P, gains=G)
    row, out, cfg = run_vehicles(ctl, P, {k: np.array([v]) for k, v in full.items()}, [seed],
                                 scenario, duration, trajectory=True, estimator=estimator,
                                 board=board)
    row = {k: v[0].item() for k, v in row.items()}
    rate = full["rate"]
    col = {c: i for i, c in enumerate(compiled.SWEEP_CONFIG)}
    m = int(cfg[0, col["n_steps"]])
    t = np.arange(m + 1) * cfg[0, col["T"]]
    iae = {a: float(cl.axes_metrics(t, out["err"][0, i, :m + 1], scenario)["iae"])
           for i, a in enumerate(cl.AXES)}
    x = out["traj"][0, :m + 1]
    res = cl.Result(law, scenario, rate, duration, t, x,
                    np.array([att.quaternion_to_euler(q) for q in x[:, 6:10]]),
                    np.array([cl.reference(scenario, tt)[0] for tt in t]), t[:-1],
                    out["omega_cmd"][0, :m].astype(float), (out["status"][0, :m] == 1).astype(int))
    report = {"controller": law, "estimator": estimator, "scenario": scenario, "rate_hz": rate,
              "duration_s": duration,
              "axes": {a: {"settle_s": row[f"settle_s_{a}"], "overshoot_rad": row[f"overshoot_rad_{a}"],
                           "iae": iae[a], "final_error_rad": row[f"final_error_rad_{a}"],
                           "max_error_rad": row[f"max_error_rad_{a}"]} for a in cl.AXES},
              "saturated_fraction": row["saturated_fraction"],
              "saturation_end_s": row["saturation_end_s"], "max_omega": row["max_omega"],
              "seed": int(seed), "params": full, "run": row}
    if scenario == "sine":
        report["reference"] = {"amplitude_rad": list(cl.SINE_AMPLITUDE), "period_s": cl.SINE_PERIOD}
    if estimator is not None:
        # the heading the law's reference is relative to (the estimator's yaw 0: the firmware's
        # start-up; closedloop.relative_to_heading)
        report["start_heading_rad"] = float(att.heading(x[0, 6:10]))
    return report, res


def check_values(values: dict[str, float]) -> None:
    """The sweep's domain checks on the parameters of one run, naming the simulate option."""
    for opt, names in SIMULATE_OPTIONS:
        for name in names:
            if name not in values:
                continue
            try:
                parse_spec(name, repr(float(values[name])))
            except SpecError:
                p = BY_NAME[name]
                raise SpecError(f"{opt}: {name} = {values[name]!r} is outside "
                                f"{'(' if p.open_lo else '['}{p.lo:g}, {p.hi:g}] {p.unit}") from None


def scaled_params(P, values: dict[str, float]):
    """The plant of one run as a Params (for the CasADi path of ``symquad simulate``): the
    PLANT_SCALES factors applied, hover speed recomputed."""
    d = dict(P.derived)
    for name, key in PLANT_SCALES.items():
        f = float(values.get(name, 1.0))
        if f != 1.0:
            for k in _scaled_keys(key):
                d[k] = dataclasses.replace(d[k], value=d[k].value * f,
                                           source=f"{d[k].source}; scaled by {f!r}")
    d["omega_hover"] = dataclasses.replace(
        d["omega_hover"], value=params_mod.hover_rotor_speed(d["mass"].value, d["g"].value, d["b"].value))
    return params_mod.Params(P.path, P.raw, d)


def simulate_command(law: str, scenario: str, duration: float, seed: int, params: dict,
                     params_path=None, gains_path=None, estimator: str | None = None) -> str:
    """The ``symquad simulate --compiled`` command line that reproduces one run."""
    parts = ["symquad", "simulate", "--compiled", "--controller", law, "--scenario", scenario,
             "--duration", repr(float(duration)), "--seed", str(int(seed))]
    if estimator is not None:
        parts += ["--estimator", estimator]
    for opt, names in SIMULATE_OPTIONS:      # OPT=V: a value may start with '-'
        parts.append(f"{opt}=" + ",".join(repr(float(params[n])) for n in names))
    if params_path:
        parts += ["--params", str(params_path)]
    if gains_path:
        parts += ["--gains", str(gains_path)]
    return " ".join(parts)


# -- chunks on Dask ----------------------------------------------------------------------
_WORKER: dict = {}


def check_estimator(estimator) -> None:
    """--estimator: None or a name the sweep loop was built with (one line otherwise)."""
    if estimator is None:
        return
    names = compiled.estimator_names()
    if estimator not in names:
        raise SpecError(f"--estimator {estimator}: unknown estimator; expected one of "
                        f"{', '.join(names) or '(none built)'}")


def _controller(law, params_path, gains_path):
    key = (law, params_path, gains_path)
    if key not in _WORKER:
        _WORKER[key] = (compiled.load(law, params_path, gains_path), params_mod.load(params_path))
    return _WORKER[key]


def run_chunk(law, params_path, gains_path, scenario, duration, values, seeds, estimator=None):
    """One chunk on a worker: the metrics of its runs (dict of arrays) and the CPU time the
    worker spent on them (``_cpu_s``; the per-core figure, insensitive to other load)."""
    c0 = time.process_time()
    ctl, P = _controller(law, params_path, gains_path)
    res, _, _ = run_vehicles(ctl, P, values, seeds, scenario, duration, estimator=estimator)
    res["_cpu_s"] = time.process_time() - c0
    return res


def _warm(law, params_path, gains_path):
    _controller(law, params_path, gains_path)
    return True


class _Progress:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, total: int, enabled=None):
        self.total = total
        self.on = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()

    def update(self, done: int):
        if not self.on:
            return
        frac = done / self.total
        rate = done / max(time.perf_counter() - self.t0, 1e-9)
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\rsweep [{bar:<30}] {done}/{self.total} runs, {rate:,.0f} runs/s")
        sys.stderr.flush()

    def close(self):
        if self.on:
            sys.stderr.write("\n")


def _client(workers: int, scheduler: str | None):
    import logging
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SpecError("symquad sweep runs on dask.distributed, which is not installed: "
                        "pip install 'symquad[sweep]' (or --workers 0)") from None
    if scheduler:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SpecError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def default_chunk(n: int, workers: int) -> int:
    """Runs per chunk: eight chunks per worker for the balance, at most 500 runs (memory)."""
    return max(1, min(500, math.ceil(n / (8 * max(workers, 1)))))


def run(law: str, n: int, scenario: str = "regulate", uncertainty=(), seed: int = 0,
        workers: int = 2, scheduler: str | None = None, duration: float = DEFAULT_DURATION_S,
        chunk: int | None = None, params_path=None, gains_path=None, progress=None,
        estimator: str | None = None, client=None):
    """A sweep: (table: dict of per-run columns, summary dict).  ``workers`` = 0 runs the
    chunks in this process, without Dask.  ``estimator``: close the loop through the IMU
    model and this estimator (None: the attitude-noise model).  ``client``: a Dask client
    to run on, kept open (``symquad tune`` runs every trial's sweep on one cluster)."""
    from . import laws as laws_mod
    if law not in laws_mod.MODULES:
        raise SpecError(f"unknown controller {law!r}; expected one of {', '.join(laws_mod.LAWS)}")
    if scenario not in cl.SCENARIOS:
        raise SpecError(f"unknown scenario {scenario!r}; expected one of {', '.join(cl.SCENARIOS)}")
    if workers < 0:
        raise SpecError(f"--workers must be >= 0, got {workers}")
    if chunk is not None and chunk < 1:
        raise SpecError(f"--chunk must be >= 1, got {chunk}")
    check_estimator(estimator)
    G = laws_mod.load_gains(gains_path)
    P = params_mod.load(params_path)
    specs = specifications(uncertainty, G.rate_hz)
    from . import options
    try:
        seed = options.seed("--seed", seed)
    except params_mod.ParamError as exc:
        raise SpecError(str(exc)) from None
    seeds, values = sample(specs, n, seed)
    try:
        for r in np.unique(values["rate"]):      # every run's duration at its own rate
            options.duration("--duration", duration, float(r))
    except params_mod.ParamError as exc:
        raise SpecError(str(exc)) from None
    vehicle_arrays(P, {k: v[:1] for k, v in values.items()}, duration)   # argument checks
    pp = str(params_path) if params_path else None
    gp = str(gains_path) if gains_path else None
    compiled.build_library(pp, gp)       # once, before the workers load it
    cluster = None
    own = client is None
    if client is not None:
        n_workers = len(client.scheduler_info()["workers"])
    elif scheduler or workers > 0:
        client, cluster = _client(workers, scheduler)
        n_workers = len(client.scheduler_info()["workers"])
    else:
        n_workers = 0
    size = chunk or default_chunk(n, max(n_workers, 1))
    bounds = [(a, min(a + size, n)) for a in range(0, n, size)]
    bar = _Progress(n, progress)
    parts: dict[int, dict] = {}
    try:
        if client is not None:
            client.run(_warm, law, pp, gp)
            from dask.distributed import as_completed
            t0 = time.perf_counter()
            futs = {}
            for i, (a, b) in enumerate(bounds):
                f = client.submit(run_chunk, law, pp, gp, scenario, duration,
                                  {k: v[a:b] for k, v in values.items()}, seeds[a:b], estimator,
                                  key=f"symquad-sweep-{law}-{seed}-{n}-{a}-{time.time_ns()}")
                futs[f] = i
            done = 0
            for f in as_completed(futs):
                i = futs[f]
                parts[i] = f.result()
                done += bounds[i][1] - bounds[i][0]
                bar.update(done)
        else:
            _warm(law, pp, gp)
            t0 = time.perf_counter()
            for i, (a, b) in enumerate(bounds):
                parts[i] = run_chunk(law, pp, gp, scenario, duration,
                                     {k: v[a:b] for k, v in values.items()}, seeds[a:b], estimator)
                bar.update(b)
        wall = time.perf_counter() - t0
    finally:
        bar.close()
        if client is not None and own:
            client.close()
        if cluster is not None:
            cluster.close()
    cpu = sum(parts[i].pop("_cpu_s") for i in range(len(bounds)))
    table = {"run": np.arange(n), "seed": seeds}
    table.update(values)
    for c in METRIC_COLUMNS:
        table[c] = np.concatenate([parts[i][c] for i in range(len(bounds))])
    steps = int(sum(round(duration * r) for r in values["rate"]))
    summary = summarise(table, law, scenario, n, duration, seed, specs, params_path, gains_path,
                        estimator)
    summary.update(runs_per_s=n / wall, steps_per_s=steps / wall, wall_s=wall,
                   worker_cpu_s=cpu, steps_per_cpu_s=steps / cpu, workers=n_workers,
                   chunks=len(bounds), chunk_runs=size)
    return table, summary


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None


def summarise(table, law, scenario, n, duration, seed, specs, params_path=None, gains_path=None,
              estimator=None) -> dict:
    settle = np.asarray(table["settle_s"], float)
    q = lambda p: _finite_or_none(np.quantile(settle, p, method="inverted_cdf"))  # noqa: E731
    # worst first: diverged, then the slowest to settle, then (never settled) the furthest
    # from the reference at the end
    final = np.nan_to_num(np.max([table[f"final_error_rad_{a}"] for a in cl.AXES], axis=0), nan=np.inf)
    order = sorted(range(n), key=lambda i: (not table["diverged"][i], -settle[i], -final[i], i))
    worst = []
    for i in order[:min(WORST, n)]:
        p = {name: float(table[name][i]) for name in BY_NAME}
        worst.append({"run": int(i), "seed": int(table["seed"][i]), "params": p,
                      "settle_s": _finite_or_none(settle[i]),
                      "settle_axes_s": {a: _finite_or_none(table[f"settle_s_{a}"][i]) for a in cl.AXES},
                      "max_error_rad": _finite_or_none(table["max_error_rad"][i]),
                      "final_error_rad": _finite_or_none(final[i]),
                      "diverged": bool(table["diverged"][i]),
                      "command": simulate_command(law, scenario, duration, table["seed"][i], p,
                                                  params_path, gains_path, estimator)})
    return {"controller": law, "estimator": estimator, "scenario": scenario, "n": n,
            "runs": int(len(settle)),
            "duration_s": duration, "seed": seed,
            "success_rate": float(np.mean(table["success"])),
            "success_definition": f"every axis settled within {SETTLE_LIMIT_S:g} s (closedloop "
                                  "settle definition) and not diverged",
            "diverged": int(np.sum(table["diverged"])),
            "settle_s": {"p50": q(0.5), "p95": q(0.95), "max": _finite_or_none(float(np.max(settle)))},
            "final_error_rad": {"p50": _finite_or_none(np.quantile(final, 0.5, method="inverted_cdf")),
                                "p95": _finite_or_none(np.quantile(final, 0.95, method="inverted_cdf")),
                                "max": _finite_or_none(float(np.max(final)))},
            "uncertainty": {k: s.text() for k, s in specs.items()},
            "worst": worst}


def check_out_path(path) -> None:
    """--out before the sweep runs: a .parquet or .csv name in a writable folder, pyarrow
    installed (symquad.options)."""
    from . import options
    try:
        options.out_file("--out", path, (".parquet", ".csv"))
        options.extra("sweep", "--out")
    except params_mod.ParamError as exc:
        raise SpecError(str(exc)) from None


def write_table(table: dict, path: str) -> None:
    """Per-run results as Parquet (``.parquet``) or CSV (``.csv``), through pyarrow."""
    check_out_path(path)
    try:
        import pyarrow as pa
    except ImportError:
        raise SpecError("--out needs pyarrow, which is not installed: pip install 'symquad[sweep]'") from None
    t = pa.table({k: np.asarray(v) for k, v in table.items()})
    try:
        if str(path).endswith(".parquet"):
            import pyarrow.parquet as pq
            pq.write_table(t, path)
        else:
            import pyarrow.csv as pcsv
            pcsv.write_csv(t, path)
    except OSError as exc:
        raise SpecError(f"--out {path}: cannot write ({exc})") from None


def plot(table: dict, summary: dict, path: str) -> None:
    """Settle-time distribution and success rate against each parameter that varies."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    varying = [p for p in PARAMETERS if np.ptp(table[p.name]) > 0]
    ncols = 4
    nrows = 1 + math.ceil(len(varying) / ncols)
    fig = plt.figure(figsize=(3.6 * ncols, 2.6 * nrows + 0.6))
    gs = fig.add_gridspec(nrows, ncols)
    ax = fig.add_subplot(gs[0, :2])
    settle = np.asarray(table["settle_s"], float)
    fin = settle[np.isfinite(settle)]
    if fin.size:
        ax.hist(fin, bins=60, color="C0")
    ax.axvline(SETTLE_LIMIT_S, color="C3", ls="--", lw=1, label=f"{SETTLE_LIMIT_S:g} s limit")
    ax.set_xlabel("settle time, slowest axis (s)")
    ax.set_ylabel("runs")
    ax.set_title(f"settle-time distribution ({np.sum(~np.isfinite(settle))} runs never settled)",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax2 = fig.add_subplot(gs[0, 2:])
    for i, axis in enumerate(cl.AXES):
        s = np.asarray(table[f"settle_s_{axis}"], float)
        s = np.sort(np.where(np.isfinite(s), s, np.inf))
        ax2.step(s, np.arange(1, len(s) + 1) / len(s), where="post", label=axis, color=f"C{i}")
    ax2.axvline(SETTLE_LIMIT_S, color="C3", ls="--", lw=1)
    ax2.set_xlabel("settle time (s)")
    ax2.set_ylabel("fraction of runs settled")
    ax2.set_xlim(0, summary["duration_s"])
    ax2.legend(fontsize=8)
    ax2.grid(True, alpha=0.3)
    success = np.asarray(table["success"], float)
    for j, p in enumerate(varying):
        a = fig.add_subplot(gs[1 + j // ncols, j % ncols])
        x = np.asarray(table[p.name], float)
        edges = np.unique(np.quantile(x, np.linspace(0, 1, 11)))
        if len(edges) < 3:
            vals = np.unique(x)
            rates = [success[x == v].mean() for v in vals]
            a.plot(vals, rates, "o-")
        else:
            k = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            centres = 0.5 * (edges[:-1] + edges[1:])
            rates = [success[k == i].mean() if np.any(k == i) else np.nan for i in range(len(centres))]
            a.plot(centres, rates, "o-", ms=3)
        a.set_ylim(-0.02, 1.02)
        a.set_xlabel(f"{p.name} ({p.unit})", fontsize=8)
        a.set_ylabel("success rate", fontsize=8)
        a.tick_params(labelsize=7)
        a.grid(True, alpha=0.3)
    fig.suptitle(f"{summary['controller']}, {summary['scenario']}: {summary['runs']} runs, "
                 f"success {100 * summary['success_rate']:.1f} % (settled ≤ {SETTLE_LIMIT_S:g} s, "
                 "not diverged)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
