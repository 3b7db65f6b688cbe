"""Closed-loop simulation: double-precision plant (symquad.sim) + a discrete controller.

The controller runs at ``rate_hz`` with zero-order hold; the plant integrates with RK4 at
``plant_steps`` sub-steps per control period (the smallest number that keeps the plant at
≥ 1 kHz).  Any object with ``reset()`` and ``step(meas, ref, U1, dt) -> (omega_cmd, n_sat)``
can be the controller: :class:`CasadiController` evaluates a law's CasADi step; the
compiled-C controllers of the bindings plug into the same loop.

Collective thrust: ``allocation.collective_thrust`` of the measured attitude (the same
function the firmware's ``symquad_collective_thrust`` is generated from).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import attitude as att
from . import laws as laws_mod
from . import sim
from .laws import allocation
from .ops import NUMPY

SCENARIOS = ("regulate", "sine")
INITIAL_ETA = (0.2, 0.1, 0.3)          # thesis 5.1.2 / 5.2.2: initial Euler angles (rad)
SINE_AMPLITUDE = (0.2, 0.2, 0.2)       # rad, on roll, pitch, yaw
SINE_PERIOD = 4.0                      # s
SINE_SETTLE_BAND = 0.02                # rad (settle definition for `sine`)
REGULATE_SETTLE_FRACTION = 0.02        # 2 % of the initial error (settle for `regulate`)
AXES = ("roll", "pitch", "yaw")
NEVER = "never"                        # a settle time that never comes, in text (JSON: null)


class CasadiController:
    """A law's CasADi step with its state and the last rotor command."""

    def __init__(self, law, params, gains=None, **options):
        self.spec = laws_mod.resolve(law)          # a name or the registry entry
        self.law = self.spec.name
        self.params = params
        self.gains = gains if gains is not None else laws_mod.load_gains()
        self.fn = laws_mod.build_step(self.spec, params, self.gains, **options)
        self.reset()

    def reset(self):
        self.state = np.array(laws_mod.initial_state(self.spec, self.params, self.gains), float)
        self.omega_last = np.zeros(4)   # as the firmware's init: no gyroscopic term at step 1

    def step(self, meas, ref, U1, dt):
        out = self.fn(self.state, meas, ref, U1, self.omega_last, dt)
        omega = np.asarray(out[0]).ravel()
        self.state = np.asarray(out[1]).ravel()
        self.omega_last = omega
        return omega, int(float(out[3]))


def reference(scenario: str, t: float, ops=None):
    """(ηd, η̇d, η̈d) of a scenario at time t (``ops``: a backend of symquad.ops for a
    symbolic ``t``, e.g. the C of the sweep loop; default plain floats)."""
    if scenario == "regulate":
        z = (0.0, 0.0, 0.0)
        return z, z, z
    if scenario == "sine":
        sin, cos = (ops.sin, ops.cos) if ops is not None else (math.sin, math.cos)
        w = 2 * math.pi / SINE_PERIOD
        a = SINE_AMPLITUDE
        return (tuple(ai * sin(w * t) for ai in a), tuple(ai * w * cos(w * t) for ai in a),
                tuple(-ai * w * w * sin(w * t) for ai in a))
    raise ValueError(f"unknown scenario {scenario!r}; expected one of {', '.join(SCENARIOS)}")


def relative_to_heading(eta_d, psi_h):
    """A reference (roll, pitch, yaw) in the frame whose yaw 0 is the heading ``psi_h``: the
    yaw less ``psi_h``, roll and pitch unchanged (Z-Y-X: R_z(−ψ_h) R(η) = R(φ, θ, ψ − ψ_h);
    rates and accelerations unchanged).  With an estimator in the loop the law gets the
    scenario's reference so: the estimator starts from the accelerometer's tilt with yaw 0 (the
    firmware's start-up), so its frame is the inertial one turned by the heading at the start
    (attitude.heading of the true attitude), and the stick yaw of the firmware is relative to
    it, as ArduCopter's yaw target is relative to the heading at arming.  The metrics stay in
    the inertial frame: the same scenario and bands as the attitude-noise model."""
    return (eta_d[0], eta_d[1], eta_d[2] - psi_h)


@dataclasses.dataclass
class Result:
    law: str
    scenario: str
    rate_hz: float
    duration_s: float
    t: np.ndarray               # plant samples
    x: np.ndarray
    euler: np.ndarray
    euler_ref: np.ndarray
    t_ctrl: np.ndarray          # control samples
    omega_cmd: np.ndarray
    n_sat: np.ndarray

    def errors(self) -> np.ndarray:
        e = self.euler - self.euler_ref
        return (e + np.pi) % (2 * np.pi) - np.pi

    def metrics(self) -> dict:
        e = self.errors()
        axes = {}
        for i, name in enumerate(AXES):
            axes[name] = axis_metrics(self.t, e[:, i], self.scenario)
        sat = self.n_sat > 0
        out = {"controller": self.law, "scenario": self.scenario, "rate_hz": self.rate_hz,
               "duration_s": self.duration_s, "axes": axes,
               "saturated_fraction": float(np.mean(sat)),
               "saturation_end_s": float(self.t_ctrl[np.nonzero(sat)[0][-1]] + 1.0 / self.rate_hz)
               if sat.any() else 0.0,
               "max_omega": float(np.max(self.omega_cmd))}
        if self.scenario == "sine":
            out["reference"] = {"amplitude_rad": list(SINE_AMPLITUDE), "period_s": SINE_PERIOD}
        return out


def settle_times(t, e, band, abs_e=None):
    """First time after which |e| stays below ``band`` (inf if it never does), for each row
    of ``e`` (..., T) sampled at ``t`` (T,), ``band`` one per row.  A NaN sample is outside
    the band.  ``abs_e``: |e| when the caller has it already."""
    ae = np.abs(np.asarray(e, float)) if abs_e is None else abs_e
    band = np.asarray(band, float)
    outside = ~(ae < band[..., None])
    last = ae.shape[-1] - 1 - np.argmax(outside[..., ::-1], axis=-1)
    after = np.append(np.asarray(t, float), math.inf)      # t[last + 1]; inf past the end
    return np.where(outside.any(axis=-1), after[last + 1], 0.0)


def settle_time(t, e, band) -> float:
    """:func:`settle_times` of one signal."""
    return float(settle_times(t, e, band))


def axes_metrics(t, e, scenario, iae: bool = True) -> dict:
    """Settle time, overshoot, IAE, final and largest error of each row of ``e`` (..., T),
    the error of one axis sampled at ``t`` (T,).  ``regulate``: settled within 2 % of the
    initial error (an axis that starts at zero error: within SINE_SETTLE_BAND, a relative band
    of 0 cannot be met); ``sine``: within SINE_SETTLE_BAND; overshoot: the largest excursion
    past zero against the initial error's sign."""
    e = np.asarray(e, float)
    ae = np.abs(e)
    e0 = e[..., 0]
    band = (np.where(e0 != 0, REGULATE_SETTLE_FRACTION * ae[..., 0], SINE_SETTLE_BAND)
            if scenario == "regulate" else np.full(e0.shape, SINE_SETTLE_BAND))
    sign = np.where(e0 != 0, np.sign(e0), 1.0)
    out = {"settle_s": settle_times(t, e, band, abs_e=ae),
           "overshoot_rad": np.maximum(0.0, np.max(-sign[..., None] * e, axis=-1))}
    if iae:
        out["iae"] = np.trapezoid(ae, t, axis=-1)
    out["final_error_rad"] = ae[..., -1]
    out["max_error_rad"] = np.max(ae, axis=-1)
    return out


def axis_metrics(t, e, scenario) -> dict:
    """:func:`axes_metrics` of one signal, as floats."""
    return {k: float(v) for k, v in axes_metrics(t, e, scenario).items()}


def plant_substeps(rate_hz: float, plant_min_hz: float = 1000.0) -> int:
    """Plant RK4 steps per control period: the fewest that keep the plant at ≥ plant_min_hz."""
    return max(1, math.ceil(1.0 / rate_hz * plant_min_hz - 1e-9))


def thrust_command(q, P) -> float:
    """The collective thrust of symquad.laws.allocation.collective_thrust (numpy)."""
    return float(allocation.collective_thrust(q, P.model_dict(), NUMPY))


def run(law, scenario: str = "regulate", duration: float = 5.0, rate_hz: float | None = None,
        params=None, plant_params=None, gains=None, controller=None, eta0=INITIAL_ETA,
        noise_gyro: float = 0.0, noise_attitude: float = 0.0, motor_tau: float = 0.0,
        seed: int = 0, plant_min_hz: float = 1000.0, gyro_bias=(0.0, 0.0, 0.0),
        estimator=None, imu_params=None) -> Result:
    """Simulate one closed loop.  ``params``: the controller's model; ``plant_params``: the
    plant's (default the same); noise: gyro std (rad/s) and attitude std (rad, a random
    small rotation); ``gyro_bias``: constant gyro offsets (rad/s); ``motor_tau``: first-order
    motor lag time constant (s), 0 = none.  ``law``: a name or its registry entry
    (:class:`symquad.laws.Law`), looked up once here and passed on.

    ``estimator``: close the loop through the sensors instead — a name of
    symquad.estimators (its double-precision update, ``NumericEstimator``) or an object with
    ``state`` and ``step(gyro, accel, dt)`` (or the compiled ``update``); at every control
    instant the IMU model (:class:`symquad.imu.Model`, parameters ``imu_params``, default the
    parameter file's [imu] at this rate, noise seeded as the sweep loop seeds it from
    ``seed``) samples the plant's body rate and specific force under the rotor speeds acting,
    and the law gets the estimate.  Before t = 0 the loop starts as the firmware does
    (:class:`symquad.compiled.Board`): the gyro offsets calibrated over the board's samples
    while the vehicle stands still at ``eta0``, the estimator started at the calibration's
    accelerometer tilt with yaw 0; the law's reference is then the scenario's relative to the
    heading at the start (:func:`relative_to_heading`), the errors stay inertial.  The noise
    and bias options of the attitude-noise model do not apply then."""
    from . import params as params_mod
    spec = laws_mod.resolve(law)
    law = spec.name
    P = params if params is not None else params_mod.load()
    Pp = plant_params if plant_params is not None else P
    gains = gains if gains is not None else laws_mod.load_gains()
    rate = float(rate_hz if rate_hz is not None else gains.rate_hz)
    if not rate > 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    from . import options
    options.duration("duration", duration, rate)   # (0, 600] s, >= one control period
    seed = options.seed("seed", seed)                # [0, 2^63 - 1], as every command's --seed
    reference(scenario, 0.0)
    ctrl = controller if controller is not None else CasadiController(spec, P, gains)
    ctrl.reset()
    T = 1.0 / rate
    n_sub = plant_substeps(rate, plant_min_hz)
    h = T / n_sub
    step = sim.rk4_step_function(Pp, h)
    n_ctrl = int(round(duration * rate))
    rng = np.random.default_rng(seed)
    x = sim.initial_state(eta0)
    omega_act = np.full(4, Pp.omega_hover)
    lag = math.exp(-h / motor_tau) if motor_tau > 0 else 0.0
    xs = [x.copy()]
    ts = [0.0]
    ws, ns, tc = [], [], []
    est = sensor = None
    psi_h = 0.0
    if estimator is not None:
        from . import compiled
        from . import estimators
        from . import imu
        est = (estimators.NumericEstimator(estimator, P, gains)
               if isinstance(estimator, (str, estimators.Estimator)) else estimator)
        update = getattr(est, "update", None) or est.step
        imu_p = imu_params if imu_params is not None else imu.param_array(P, rate)
        sensor = imu.Model(imu_p, imu.sweep_seed(seed))
        still = imu.Model(imu.at_rest(imu_p, P), imu.sweep_seed(seed))   # motors stopped
        # the firmware's start-up (symquad_apm26.c), by the board's own C: the gyro offsets
        # calibrated while the vehicle stands still at its initial attitude, the estimator
        # started at the calibration's accelerometer tilt with yaw 0 and bias 0
        board = compiled.Board(P, gains)
        w_rest, f_rest = imu.rest(x[6:10], Pp.g)
        q_start, _ = board.calibrate(lambda: still.sample(w_rest, f_rest)[0],
                                     compiled.CAL_MAX_ATTEMPTS * board.cal_samples())
        sensor.rng = still.rng     # the noise stream goes on into the flight
        if q_start is None:
            raise RuntimeError("the start-up gyro calibration did not finish at rest")
        if hasattr(est, "reset"):
            est.reset()
        st = np.array(est.state, float)
        st[:4] = q_start
        est.state = st
        psi_h = float(att.heading(x[6:10]))
    for k in range(n_ctrl):
        t = k * T
        q = x[6:10]
        w = x[10:13]
        if sensor is not None:
            raw, _ = sensor.sample(*imu.truth(x, omega_act, Pp))
            gyro, accel = board.convert(raw)
            q, w = update(gyro, accel, T)[:2]
            q, w = np.asarray(q, float), np.asarray(w, float)
        elif noise_attitude > 0:
            dq = np.r_[1.0, 0.5 * rng.normal(scale=noise_attitude, size=3)]
            q = att.quaternion_multiply(q, dq / np.linalg.norm(dq))
        if noise_gyro > 0 and sensor is None:
            w = w + rng.normal(scale=noise_gyro, size=3)
        if any(gyro_bias) and sensor is None:
            w = w + np.asarray(gyro_bias, float)
        eta_d, eta_d_dot, eta_d_ddot = reference(scenario, t)
        ref = laws_mod.reference(spec, relative_to_heading(eta_d, psi_h), eta_d_dot, eta_d_ddot)
        omega_cmd, nsat = ctrl.step(np.r_[q, w], ref, thrust_command(q, P), T)
        omega_cmd = np.asarray(omega_cmd, float)
        ws.append(omega_cmd)
        ns.append(nsat)
        tc.append(t)
        for j in range(n_sub):
            omega_act = omega_cmd if lag == 0.0 else omega_cmd + (omega_act - omega_cmd) * lag
            x = np.asarray(step(x, omega_act)).ravel()
            xs.append(x)
            ts.append(t + (j + 1) * h)
    xs = np.array(xs)
    ts = np.array(ts)
    euler = np.array([att.quaternion_to_euler(qq) for qq in xs[:, 6:10]])
    eref = np.array([reference(scenario, tt)[0] for tt in ts])
    return Result(law, scenario, rate, duration, ts, xs, euler, eref, np.array(tc), np.array(ws),
                  np.array(ns))


def meets_regulate_claim(law: str, rate_hz: float, settle_limit: float = 3.0, **kw) -> bool:
    m = run(law, "regulate", duration=max(5.0, settle_limit + 2.0), rate_hz=rate_hz, **kw).metrics()
    return all(a["settle_s"] <= settle_limit for a in m["axes"].values())


def buildable(params=None, gains=None):
    """``accepted(rate)``: whether ``symquad generate`` builds these parameters and gains at a
    control rate (codegen.generate.validate: a whole number of Hz the tick timer hits, the gains'
    discrete-time conditions at that rate)."""
    from . import params as params_mod
    from .codegen import generate as gen
    P = params if params is not None else params_mod.load()
    G = gains if gains is not None else laws_mod.load_gains()

    def accepted(rate: float) -> bool:
        try:
            gen.validate(P, G.replace("control", rate_hz=float(rate)))
        except (params_mod.ParamError, gen.GenerateError):
            return False
        return True
    return accepted


def find_min_rate(law: str, lo: int = 10, hi: int = 1000, accepted="build", **kw) -> float:
    """Lowest whole controller rate (Hz) in [lo, hi] meeting the regulate claim, by bisection
    (inf when ``hi`` does not).  ``accepted(rate)``: a rate the build accepts (default
    :func:`buildable` for ``kw``'s params and gains; None: every rate); the search starts at the
    lowest accepted one, so the answer is a rate ``symquad generate`` builds."""
    lo, hi = int(math.ceil(lo)), int(math.floor(hi))
    if accepted == "build":
        accepted = buildable(kw.get("params"), kw.get("gains"))
    if accepted is not None:
        while lo <= hi and not accepted(lo):
            lo += 1
        if lo > hi:
            return math.inf
    if not meets_regulate_claim(law, hi, **kw):
        return math.inf
    if meets_regulate_claim(law, lo, **kw):
        return float(lo)
    while hi - lo > 1:            # lo fails, hi meets the claim
        mid = (lo + hi) // 2
        if meets_regulate_claim(law, mid, **kw):
            hi = mid
        else:
            lo = mid
    return float(hi)


def saturated_intervals(result: Result) -> list[tuple[float, float]]:
    """[start, end) of each run of control steps with a clipped rotor (s)."""
    T = 1.0 / result.rate_hz
    out: list[tuple[float, float]] = []
    for t, n in zip(result.t_ctrl, result.n_sat):
        if n <= 0:
            continue
        if out and abs(out[-1][1] - t) < 0.5 * T:
            out[-1] = (out[-1][0], t + T)
        else:
            out.append((t, t + T))
    return out


def settle_bands(result: Result) -> np.ndarray:
    """The settle band of each axis (rad): the one :func:`axis_metrics` uses."""
    e0 = np.abs(result.errors()[0])
    if result.scenario == "regulate":
        return REGULATE_SETTLE_FRACTION * e0
    return np.full(3, SINE_SETTLE_BAND)


PLOT_DPI = 150


def plot(result: Result, path: str, omega_max: float | None = None,
         implementation: str | None = None) -> None:
    """A PNG in the manner of the thesis' Figs 5.2–5.4 / 5.9–5.15: attitude angles with their
    references, tracking errors (|e| on a log scale with each axis's settle band and settle
    time), body rates, rotor speeds (with Ω_max when given); the control steps with a clipped
    rotor shaded on every panel; 150 dpi."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    m = result.metrics()
    fig, ax = plt.subplots(4, 1, figsize=(8, 10.5), sharex=True)
    labels = ("φ", "θ", "ψ")
    e = result.errors()
    bands = settle_bands(result)
    for i in range(3):
        c = f"C{i}"
        ax[0].plot(result.t, result.euler[:, i], color=c, label=labels[i])
        ax[0].plot(result.t, result.euler_ref[:, i], "--", color=c, lw=0.9,
                   label=f"{labels[i]}d" if result.scenario != "regulate" or i == 0 else None)
        ax[1].semilogy(result.t, np.maximum(np.abs(e[:, i]), 1e-6), color=c, label=f"|e{labels[i]}|")
        ax[1].axhline(bands[i], color=c, ls=":", lw=0.9)
        st = m["axes"][AXES[i]]["settle_s"]
        if math.isfinite(st):
            ax[1].axvline(st, color=c, ls="--", lw=0.8)
        ax[2].plot(result.t, result.x[:, 10 + i], color=c, label=f"ω{'xyz'[i]}")
    if result.scenario == "regulate":
        ax[0].lines[1].set_label("reference (0)")
    for i in range(4):
        ax[3].step(result.t_ctrl, result.omega_cmd[:, i], where="post", lw=0.9, label=f"Ω{i + 1}")
    if omega_max is not None:
        ax[3].axhline(omega_max, color="k", ls=":", lw=0.9, label="Ω_max")
    sat = saturated_intervals(result)
    for a in ax:
        for t0, t1 in sat:
            a.axvspan(t0, t1, color="0.5", alpha=0.25, lw=0)
        a.grid(True, alpha=0.3)
    if sat:   # one legend entry for the shading
        ax[3].axvspan(np.nan, np.nan, color="0.5", alpha=0.25, lw=0, label="rotor clipped")
    band_text = (f"{100 * REGULATE_SETTLE_FRACTION:g} % of the initial error"
                 if result.scenario == "regulate" else f"{SINE_SETTLE_BAND:g} rad")
    settle = " / ".join(NEVER if not math.isfinite(a["settle_s"]) else f"{a['settle_s']:.2f}"
                        for a in m["axes"].values())
    ax[0].set_ylabel("attitude (rad)")
    ax[1].set_ylabel("|tracking error| (rad)")
    ax[1].set_title(f"settle band (dotted): {band_text}; settle (dashed) φ/θ/ψ: {settle} s",
                    fontsize=9)
    ax[2].set_ylabel("body rate (rad/s)")
    ax[3].set_ylabel("rotor speed (rad/s)")
    ax[3].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="best", fontsize=8, ncol=2)
    ax[3].set_xlim(0, result.duration_s)
    what = f" ({implementation})" if implementation else ""
    fig.suptitle(f"{result.law}{what}, {result.scenario}, {result.rate_hz:g} Hz "
                 f"(saturated {100 * m['saturated_fraction']:.1f} % of the steps)")
    fig.tight_layout()
    fig.savefig(path, dpi=PLOT_DPI)
    plt.close(fig)
