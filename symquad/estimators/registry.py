"""The estimator registry: one entry per attitude estimator, shaped like the law registry.

An estimator is an :class:`Estimator`: its name, title, references (the papers whose equations
it implements), state layout, gains schema (:class:`symquad.laws.registry.Gain`: name, length,
valid range, default with its provenance) and one update function written once on the
primitives of :mod:`symquad.ops`:

    update(state, gyro, accel, dt, G, ops) -> (q_next, omega, state_next, accel_used)

* ``state`` = [q0..q3, b1..b3]: the attitude quaternion (scalar first, body to inertial, the
  frames of docs/guides/models.md "Frames") and the gyro-bias estimate (rad/s);
* ``gyro`` (rad/s) and ``accel`` (specific force, m/s², level at rest = (0, 0, +g)) in the
  body frame (x forward, y left, z up);
* ``omega`` = gyro − b̂ (the bias-corrected rate the law takes), ``accel_used`` 1 when the
  accelerometer correction was applied (its norm within ``[estimation] accel_gate`` × g), 0
  when it was skipped (free fall, 0, or beyond the range: gyro integration only).

The same function builds the CasADi graph of the generated C (``symquad_<est>_update``), the
host binding compares with, and evaluates on numpy floats for the closed-loop simulation
(:class:`symquad.estimators.NumericEstimator`).
"""
from __future__ import annotations

import dataclasses
import sys
from typing import Any, Callable

from ..laws.registry import Gain

STATE = ("q0", "q1", "q2", "q3", "b1", "b2", "b3")
"""The state layout every registered estimator shares (quaternion, then the gyro bias)."""


@dataclasses.dataclass(frozen=True)
class Estimator:
    name: str
    title: str
    references: str
    state: tuple[str, ...]
    gains: tuple[Gain, ...]
    update: Callable
    notes: str = ""
    bias_gain: str = ""        # the gain of the bias integral (the stability check of generate)
    attitude_gain: str = ""    # the gain of the attitude correction

    def __post_init__(self):
        if not self.name.isidentifier() or self.name != self.name.lower():
            raise ValueError(f"estimator name {self.name!r}: must be a lower-case C identifier")
        if self.state[:4] != STATE[:4]:
            raise ValueError(f"estimator {self.name!r}: the state must begin with q0..q3")

    @property
    def n_state(self) -> int:
        return len(self.state)

    def gain(self, name: str) -> Gain:
        for g in self.gains:
            if g.name == name:
                return g
        raise KeyError(f"{self.name}.{name}")

    def defaults(self) -> dict[str, Any]:
        return {g.name: (tuple(float(x) for x in g.default) if g.length else float(g.default))
                for g in self.gains}

    def initial_state(self) -> list[float]:
        """q = identity, bias 0 (``symquad_<est>_init``)."""
        return [1.0] + [0.0] * (self.n_state - 1)

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        mod = sys.modules.get(getattr(self.update, "__module__", ""))
        if mod is not None and hasattr(mod, name):
            return getattr(mod, name)
        raise AttributeError(f"estimator {self.name!r} has no attribute {name!r}")


REGISTRY: dict[str, Estimator] = {}


def register(est: Estimator, replace: bool = False) -> Estimator:
    if est.name in REGISTRY and not replace:
        raise ValueError(f"estimator {est.name!r} is already registered")
    REGISTRY[est.name] = est
    return est


def unregister(name: str) -> None:
    REGISTRY.pop(name, None)


def names() -> tuple[str, ...]:
    return tuple(REGISTRY)


def get(name: str) -> Estimator:
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown estimator {name!r}; expected one of {', '.join(REGISTRY)}") from None


def resolve(estimator: "str | Estimator") -> Estimator:
    """The estimator given by name (looked up, as :func:`get`) or as its :class:`Estimator`
    (itself): the public functions take either, and pass the entry on rather than the name."""
    return estimator if isinstance(estimator, Estimator) else get(estimator)


def markdown_table() -> str:
    rows = ["| estimator | title | references | state | gains |", "|---|---|---|---|---|"]
    for e in REGISTRY.values():
        gains = ", ".join(f"{g.name}[{g.length}]" if g.length else g.name for g in e.gains)
        rows.append(f"| `{e.name}` | {e.title} | {e.references} | {e.n_state}: "
                    f"{', '.join(e.state)} | {gains} |")
    return "\n".join(rows)
