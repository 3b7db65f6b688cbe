"""Attitude estimators from the board's IMU (gyro + accelerometer), written once symbolically.

Each module of this package registers one :class:`registry.Estimator` (name, title, papers,
state layout, gains schema, update); everything else reads the registry: the gains file's
sections (``[mahony]``, ``[madgwick]``, ``[estimation]``), the generated C
(``symquad_<est>_init/update``), the host binding (``symquad.compiled.CompiledEstimator``),
the audit (``symquad check``, section "estimators"), the fuzzer and the bench.

``build_update(name, params, gains)`` returns the CasADi function

    update(state[7], gyro[3], accel[3], dt) -> (x_next[7], omega[3], n, gate)

``x_next`` = [q⁺, b⁺] (q⁺ = x_next[0:4], the estimate), ``omega`` = gyro − b⁺, ``n`` = |q̃|²
before the renormalisation (the generated step's state check), ``gate`` = 1 when the
accelerometer correction was applied.  :class:`NumericEstimator` runs the same update on
numpy floats (double) for the closed-loop simulation.  Frames: docs/guides/models.md "Frames" (body x
forward, y left, z up; accel = specific force, (0, 0, +g) level at rest).
"""
from __future__ import annotations

import importlib
import pkgutil
from typing import Mapping

import numpy as np

from . import common, registry
from .registry import STATE, Estimator, get, names, register, resolve, unregister

UPDATE_INPUTS = ("state", "gyro", "accel", "dt")
UPDATE_OUTPUTS = ("x_next", "omega", "n", "gate")


def _discover() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name != "mahony"):
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if isinstance(getattr(mod, "ESTIMATOR", None), Estimator):
            registry.register(mod.ESTIMATOR, replace=True)


_discover()
ESTIMATORS = registry.REGISTRY        # name -> Estimator


def estimator_gains(name: "str | Estimator", params=None, gains=None) -> dict:
    """The numbers one estimator's update needs: its gains section, the accelerometer gate and
    the bias bound of ``[estimation]`` and g of the parameter file."""
    from .. import params as params_mod
    from ..laws import gains as gains_mod
    name = resolve(name).name
    P = params if isinstance(params, params_mod.Params) else params_mod.load(params)
    if gains is None or isinstance(gains, (str, bytes)) or hasattr(gains, "__fspath__"):
        gains = gains_mod.load(gains)
    if isinstance(gains, gains_mod.Gains):
        G = dict(gains[name])
        G.update(gains.estimation)
    else:
        G = dict(gains)
    G.pop("default", None)
    G["g"] = float(P.g)
    return G


def update_expressions(name: "str | Estimator", G: Mapping, state, gyro, accel, dt, ops):
    """(x_next, omega, n, gate) as expressions of the inputs (any ops backend)."""
    qn, omega, x_next, n, gate = resolve(name).update(state, gyro, accel, dt, G, ops)
    return list(x_next), list(omega), n, gate


def build_update(name: "str | Estimator", params=None, gains=None) -> "ca.Function":
    import casadi as ca
    from ..ops import CASADI
    spec = resolve(name)
    name = spec.name
    G = estimator_gains(spec, params, gains)
    st, gy, ac, dt = (ca.SX.sym("state", len(STATE)), ca.SX.sym("gyro", 3), ca.SX.sym("accel", 3),
                      ca.SX.sym("dt"))
    x, w, n, gate = update_expressions(spec, G, st, gy, ac, dt, CASADI)
    return ca.Function(f"{name}_update", [st, gy, ac, dt],
                       [ca.vertcat(*x), ca.vertcat(*w), n, gate], list(UPDATE_INPUTS),
                       list(UPDATE_OUTPUTS))


class NumericEstimator:
    """The update on numpy floats (double), for the closed-loop simulation.

    ``step(gyro, accel, dt) -> (q, omega, gate)``; ``state`` = [q0..q3, b1..b3]."""

    def __init__(self, name: "str | Estimator", params=None, gains=None):
        from ..ops import NUMPY
        self.spec = resolve(name)
        self.name = self.spec.name
        self.G = estimator_gains(self.spec, params, gains)
        self._ops = NUMPY
        self.reset()

    def reset(self) -> None:
        self.state = np.array(self.spec.initial_state(), dtype=float)

    def step(self, gyro, accel, dt: float):
        x, w, n, gate = update_expressions(self.spec, self.G, self.state, np.asarray(gyro, float),
                                           np.asarray(accel, float), float(dt), self._ops)
        self.state = np.array([float(v) for v in x])
        return self.state[:4].copy(), np.array([float(v) for v in w]), float(gate)


def common_ops():
    """The numpy backend (the ops of NumericEstimator)."""
    from ..ops import NUMPY
    return NUMPY


def default_name(gains=None) -> str:
    """The estimator the firmware example and the simulation use by default
    (``[estimation] default`` of the gains file)."""
    from ..laws import gains as gains_mod
    G = gains if isinstance(gains, gains_mod.Gains) else gains_mod.load(gains)
    return G.estimation["default"]


__all__ = ["ESTIMATORS", "STATE", "Estimator", "NumericEstimator", "build_update", "common",
           "default_name", "estimator_gains", "get", "names", "register", "resolve", "unregister",
           "update_expressions", "UPDATE_INPUTS", "UPDATE_OUTPUTS"]
