"""The attitude laws of thesis chapter 5 as discrete-time CasADi steps.

Each law module registers a :class:`registry.Law` (name, title, equations, state layout,
reference kind, gains schema and defaults); everything below reads the registry, so a law
registered at run time is built like the four of the thesis.

``build_step(law, params, gains)`` returns the CasADi function

    step(state, meas, ref, U1, omega_last, dt) -> (omega_cmd, state_next, tau, n_sat)

* ``state``: the law's controller state (``MODULES[law].STATE``; empty for bs_*);
* ``meas`` = [q0..q3, ω1..ω3] (attitude estimate, body rates);
* ``ref``: the fields of the law's reference kind (``symquad.abi.REF_KINDS``): Euler laws
  [ηd, η̇d, η̈d]; quaternion laws [Qd, ωd];
* ``U1``: collective thrust (N); ``omega_last``: the previous rotor-speed command (rad/s),
  from which the gyroscopic residual speed Ωr is taken; ``dt``: step (s);
* ``omega_cmd``: Ω1..Ω4 after the closed-form allocation and saturation;
  ``state_next`` = state + dt · state_dot (explicit Euler discretisation of the adaptive
  ODEs and integrators, evaluated at the measurement of this step); ``tau``: the torque the
  law asked for; ``n_sat``: how many rotors were clipped.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Mapping

import casadi as ca

from .. import models
from ..ops import CASADI
from . import allocation, bounded, common, registry
from .gains import Gains
from .gains import load as load_gains
from .registry import Gain, Law, register, resolve, unregister


def _discover() -> None:
    """Register every module of this package that declares a ``LAW`` (a new law is one new
    file), in the thesis order of their equations."""
    import importlib
    import pkgutil
    found = []
    for info in pkgutil.iter_modules(__path__):
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if isinstance(getattr(mod, "LAW", None), Law):
            found.append(mod.LAW)

    def first_equation(law):
        chap, num = law.equations.strip("()").split(")")[0].split(".")[:2]
        return int(chap), int(num.split("-")[0].split("–")[0])
    for law in sorted(found, key=first_equation):
        registry.register(law, replace=True)


_discover()


class _LiveNames(Sequence):
    """The registered law names, read at each use (a law registered later appears)."""

    def __getitem__(self, i):
        return registry.names()[i]

    def __len__(self):
        return len(registry.REGISTRY)

    def __repr__(self):
        return repr(registry.names())


LAWS = _LiveNames()
MODULES = registry.REGISTRY          # name -> Law (N_STATE, STATE, REF, control, initial_state)
STEP_INPUTS = ("state", "meas", "ref", "U1", "omega_last", "dt")
STEP_OUTPUTS = ("omega_cmd", "state_next", "tau", "n_sat")


def law_gains(law: str | Law, gains: Gains | Mapping) -> dict:
    """The gains one law needs, fuzzy breakpoints included."""
    law = resolve(law).name
    if isinstance(gains, Gains):
        g = dict(gains[law])
        g["fuzzy"] = gains.fuzzy
        return g
    return dict(gains)


def step_expressions(law: str | Law, P: Mapping, G: Mapping, state, meas, ref, U1, omega_last, dt,
                     ops=CASADI, **options):
    """The step as expressions of its inputs (one source for CasADi, numpy and sympy).

    ``naive=True`` builds the same law in the forms as printed (fuzzy basis normalised by D,
    Euler rates through sin/cos/tan, s + dt·ṡ): the benchmark's baseline."""
    mod = resolve(law)
    omega_r = models.residual_rotor_speed(omega_last, ops)
    tau, rate = mod.control(state, meas, ref, omega_r, P, G, ops, **options)
    omega_cmd, n_sat = allocation.allocate(U1, tau, P, ops, bool(options.get("naive")))
    if not mod.N_STATE:
        state_next = state
    else:
        h = update_step(mod, G, dt, n_sat, ops)
        state_next = state + h * rate.rate(state, ops) if options.get("naive") else rate.euler_step(state, h, ops)
        if mod.bounded is not None:                     # bounded adaptation (README)
            state_next = mod.bounded.project(state_next, P, G, ops)
    return omega_cmd, state_next, tau, n_sat


def update_step(law: str | Law, G: Mapping, dt, n_sat, ops=CASADI):
    """The step the law's state advances by: dt, or with the bounded form's
    ``freeze_on_saturation`` 0 while a rotor clips (no integration or adaptation; README)."""
    frozen = resolve(law).bounded is not None and bounded.freezes(G)
    return dt * (1 - ops.fmin(n_sat, 1)) if frozen else dt


def _pdict(params) -> dict:
    return params.model_dict() if hasattr(params, "model_dict") else dict(params)


def _symbols(law: str | Law, params, gains):
    """Parameters, gains and the law's state, measurement and reference symbols."""
    mod = resolve(law)
    gains = gains if gains is not None else load_gains()
    G = law_gains(mod, gains)
    return (_pdict(params), G, ca.SX.sym("state", mod.N_STATE),
            ca.SX.sym("meas", len(common.MEAS)), ca.SX.sym("ref", len(mod.REF)))


def build_step(law: str | Law, params, gains: Gains | Mapping | None = None, **options) -> ca.Function:
    """The CasADi step function of ``law`` (a name or its registry entry; see the module docstring)."""
    law = resolve(law)
    P, G, state, meas, ref = _symbols(law, params, gains)
    U1 = ca.SX.sym("U1")
    omega_last = ca.SX.sym("omega_last", 4)
    dt = ca.SX.sym("dt")
    outs = step_expressions(law, P, G, state, meas, ref, U1, omega_last, dt, **options)
    return ca.Function(f"{law.name}_step", [state, meas, ref, U1, omega_last, dt], list(outs),
                       list(STEP_INPUTS), list(STEP_OUTPUTS))


def build_control(law: str | Law, params, gains: Gains | Mapping | None = None, **options) -> ca.Function:
    """The continuous-time law ``control(state, meas, ref, omega_r) -> (tau, state_dot)``
    without allocation or discretisation (for analysis, the audit and the tests)."""
    law = resolve(law)
    P, G, state, meas, ref = _symbols(law, params, gains)
    omega_r = ca.SX.sym("omega_r")
    tau, rate = law.control(state, meas, ref, omega_r, P, G, CASADI, **options)
    sdot = rate.rate(state, CASADI)
    return ca.Function(f"{law.name}_control", [state, meas, ref, omega_r], [tau, sdot],
                       ["state", "meas", "ref", "omega_r"], ["tau", "state_dot"])


def state_bounds(law: str | Law, params, gains: Gains | Mapping | None = None) -> list:
    """The projection box of the law's state, (offset, n, lo, hi) per group ([]: none)."""
    mod = resolve(law)
    if not mod.N_STATE:
        return []
    gains = gains if gains is not None else load_gains()
    if mod.bounded is None:
        return []
    return mod.bounded.state_bounds(_pdict(params), law_gains(mod, gains))


def initial_state(law: str | Law, params, gains: Gains | Mapping | None = None) -> list[float]:
    law = resolve(law)
    gains = gains if gains is not None else load_gains()
    return list(law.initial_state(_pdict(params), law_gains(law, gains)))


def reference(law: str | Law, eta_d, eta_d_dot=(0.0, 0.0, 0.0), eta_d_ddot=(0.0, 0.0, 0.0)) -> list[float]:
    """The law's reference vector from Euler-angle references and their derivatives."""
    law = resolve(law)
    kind = law.ref_kind
    if kind == "euler":
        return common.euler_reference(eta_d, eta_d_dot, eta_d_ddot)
    if kind == "quat":
        return common.quaternion_reference(eta_d, eta_d_dot)
    raise ValueError(f"{law.name}: no reference from Euler angles for reference kind {kind!r}")


__all__ = ["LAWS", "MODULES", "build_step", "build_control", "initial_state", "reference", "law_gains",
           "step_expressions", "load_gains", "Gains", "Gain", "Law", "register", "resolve", "unregister",
           "state_bounds"]
