"""The four attitude laws of thesis chapter 5 as discrete-time CasADi steps.

``build_step(law, params, gains)`` returns the CasADi function

    step(state, meas, ref, U1, omega_last, dt) -> (omega_cmd, state_next, tau, n_sat)

* ``state``: the law's controller state (``LAWS[law].STATE``; empty for bs_*);
* ``meas`` = [q0..q3, ω1..ω3] (attitude estimate, body rates);
* ``ref``: Euler laws ``EULER_REF`` = [ηd, η̇d, η̈d]; quaternion laws ``QUAT_REF`` = [Qd, ωd];
* ``U1``: collective thrust (N); ``omega_last``: the previous rotor-speed command (rad/s),
  from which the gyroscopic residual speed Ωr is taken; ``dt``: step (s);
* ``omega_cmd``: Ω1..Ω4 after the closed-form allocation and saturation;
  ``state_next`` = state + dt · state_dot (explicit Euler discretisation of the adaptive
  ODEs and integrators, evaluated at the measurement of this step); ``tau``: the torque the
  law asked for; ``n_sat``: how many rotors were clipped.
"""
from __future__ import annotations

from types import ModuleType
from typing import Mapping

import casadi as ca

from .. import models
from ..ops import CASADI
from . import afbs_quat, afibs_euler, allocation, bs_euler, bs_quat, common
from .gains import LAWS, Gains
from .gains import load as load_gains

MODULES: dict[str, ModuleType] = {"bs_euler": bs_euler, "afibs_euler": afibs_euler,
                                  "bs_quat": bs_quat, "afbs_quat": afbs_quat}
STEP_INPUTS = ("state", "meas", "ref", "U1", "omega_last", "dt")
STEP_OUTPUTS = ("omega_cmd", "state_next", "tau", "n_sat")


def law_gains(law: str, gains: Gains | Mapping) -> dict:
    """The gains one law needs, fuzzy breakpoints included."""
    if law not in MODULES:
        raise ValueError(f"unknown law {law!r}; expected one of {', '.join(LAWS)}")
    if isinstance(gains, Gains):
        g = dict(gains[law])
        g["fuzzy"] = gains.fuzzy
        return g
    return dict(gains)


def step_expressions(law: str, P: Mapping, G: Mapping, state, meas, ref, U1, omega_last, dt,
                     ops=CASADI, **options):
    """The step as expressions of its inputs (one source for CasADi, numpy and sympy).

    ``naive=True`` builds the same law in the forms as printed (fuzzy basis normalised by D,
    Euler rates through sin/cos/tan, s + dt·ṡ): the benchmark's baseline."""
    mod = MODULES[law]
    omega_r = models.residual_rotor_speed(omega_last, ops)
    tau, rate = mod.control(state, meas, ref, omega_r, P, G, ops, **options)
    omega_cmd, n_sat = allocation.allocate(U1, tau, P, ops)
    if not mod.N_STATE:
        state_next = state
    else:
        # bounded adaptation (README): no integration or adaptation while a rotor clips
        h = dt * (1 - ops.fmin(n_sat, 1)) if mod.freezes(G) else dt
        state_next = state + h * rate.rate(state, ops) if options.get("naive") else rate.euler_step(state, h, ops)
        state_next = mod.project(state_next, P, G, ops)     # bounded adaptation (README)
    return omega_cmd, state_next, tau, n_sat


def _pdict(params) -> dict:
    return params.model_dict() if hasattr(params, "model_dict") else dict(params)


def _symbols(law: str, params, gains):
    """Parameters, gains and the law's state, measurement and reference symbols."""
    gains = gains if gains is not None else load_gains()
    G = law_gains(law, gains)
    mod = MODULES[law]
    return (_pdict(params), G, ca.SX.sym("state", mod.N_STATE),
            ca.SX.sym("meas", len(common.MEAS)), ca.SX.sym("ref", len(mod.REF)))


def build_step(law: str, params, gains: Gains | Mapping | None = None, **options) -> ca.Function:
    """The CasADi step function of ``law`` (see the module docstring)."""
    P, G, state, meas, ref = _symbols(law, params, gains)
    U1 = ca.SX.sym("U1")
    omega_last = ca.SX.sym("omega_last", 4)
    dt = ca.SX.sym("dt")
    outs = step_expressions(law, P, G, state, meas, ref, U1, omega_last, dt, **options)
    return ca.Function(f"{law}_step", [state, meas, ref, U1, omega_last, dt], list(outs),
                       list(STEP_INPUTS), list(STEP_OUTPUTS))


def build_control(law: str, params, gains: Gains | Mapping | None = None, **options) -> ca.Function:
    """The continuous-time law ``control(state, meas, ref, omega_r) -> (tau, state_dot)``
    without allocation or discretisation (for analysis, the audit and the tests)."""
    P, G, state, meas, ref = _symbols(law, params, gains)
    omega_r = ca.SX.sym("omega_r")
    tau, rate = MODULES[law].control(state, meas, ref, omega_r, P, G, CASADI, **options)
    sdot = rate.rate(state, CASADI)
    return ca.Function(f"{law}_control", [state, meas, ref, omega_r], [tau, sdot],
                       ["state", "meas", "ref", "omega_r"], ["tau", "state_dot"])


def state_bounds(law: str, params, gains: Gains | Mapping | None = None) -> list:
    """The projection box of the law's state, (offset, n, lo, hi) per group ([]: none)."""
    mod = MODULES[law]
    if not mod.N_STATE:
        return []
    gains = gains if gains is not None else load_gains()
    return mod.state_bounds(_pdict(params), law_gains(law, gains))


def initial_state(law: str, params, gains: Gains | Mapping | None = None) -> list[float]:
    gains = gains if gains is not None else load_gains()
    return MODULES[law].initial_state(_pdict(params), law_gains(law, gains))


def reference(law: str, eta_d, eta_d_dot=(0.0, 0.0, 0.0), eta_d_ddot=(0.0, 0.0, 0.0)) -> list[float]:
    """The law's reference vector from Euler-angle references and their derivatives."""
    if MODULES[law].REF == common.EULER_REF:
        return common.euler_reference(eta_d, eta_d_dot, eta_d_ddot)
    return common.quaternion_reference(eta_d, eta_d_dot)


__all__ = ["LAWS", "MODULES", "build_step", "build_control", "initial_state", "reference", "law_gains",
           "step_expressions", "load_gains", "Gains", "state_bounds"]
