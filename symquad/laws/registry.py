"""The law registry: one entry per control law, from which everything else is derived.

A law is a :class:`Law`: its name, title, thesis equations, state layout, reference kind
(``symquad.abi.REF_KINDS``), gains schema (:class:`Gain`: name, length, valid range, default)
and the two functions of the law module (``control`` and ``initial_state``).  The gains
validation, the step builder, the generator (C header, law files, Makefile), the host
binding, the bench/verification harness and the README's law table read the registry; a law
registered at run time (``register``) is generated, built, bound and simulated like the four
of the thesis, with no other file edited.
"""
from __future__ import annotations

import dataclasses
import inspect
import math
import sys
from typing import Any, Callable

from .. import abi


# The discrete-time conditions a gain can declare (Gain.per_step): the explicit Euler step of
# README "Discretisation" at dt = 1 / control.rate_hz, as (bound on dt * gain, reason).
PER_STEP: dict[str, tuple[float, str]] = {
    # a leakage rate: the step multiplies the estimate by keep = 1 - dt * gain, which must stay
    # in (0, 1] (the estimate decays without changing sign: sigma- and rho-modification)
    "leak": (1.0, "the leakage step multiplies the estimate by 1 - dt * gain = {keep:.4g}, "
                  "which must stay in (0, 1]"),
    # the rate of a first-order error dynamics e' = -gain e of the backstepping design: its
    # explicit Euler (zero-order hold) step multiplies e by 1 - dt * gain, stable only while
    # |1 - dt * gain| < 1
    "pole": (2.0, "the error dynamics e' = -gain e sampled at dt multiplies e by 1 - dt * gain "
                  "= {keep:.4g}, which must stay above -1"),
}


@dataclasses.dataclass(frozen=True)
class Gain:
    """One entry of a law's section of the gains file.

    ``length`` 0 = a scalar, else a list of that many numbers; each number must lie in
    [lo, hi] (``lo_open``: lo excluded)."""
    name: str
    length: int
    default: Any
    doc: str = ""
    lo: float = 0.0
    lo_open: bool = True
    hi: float = math.inf
    kind: str = "number"                                   # "number" or "bool" (a switch)
    check_all: Callable[[tuple], str | None] | None = None  # a check of the whole entry
    per_step: str | None = None    # its discrete-time condition at the control rate (PER_STEP)

    def check(self, x: float) -> str | None:
        """None when ``x`` is valid, else what is wrong (for the error message)."""
        if self.lo_open and not x > self.lo:
            return f"must be > {self.lo:g}"
        if not self.lo_open and not x >= self.lo:
            return f"must be >= {self.lo:g}"
        if not x <= self.hi:
            return f"must be <= {self.hi:g}"
        return None

    def check_rate(self, x: float, dt: float) -> str | None:
        """None when ``x`` meets its discrete-time condition at step ``dt`` (PER_STEP), else
        what is wrong."""
        if self.per_step is None:
            return None
        limit, why = PER_STEP[self.per_step]
        if not x * dt < limit:
            return (f"dt * {self.name} = {x * dt:.4g} at dt = {dt:g} s is not below {limit:g}: "
                    + why.format(keep=1.0 - x * dt))
        return None

    def describe(self) -> str:
        lo = f"{'(' if self.lo_open else '['}{self.lo:g}"
        return f"{lo}, {self.hi:g}]" if math.isfinite(self.hi) else f"{lo}, inf)"


@dataclasses.dataclass(frozen=True)
class Law:
    name: str
    title: str
    equations: str
    state: tuple[str, ...]
    ref_kind: str
    gains: tuple[Gain, ...]
    control: Callable
    initial_state: Callable
    uses_fuzzy: bool = False
    notes: str = ""
    bounded: Any = None          # a bounded.Layout: the law has symquad's bounded adaptation

    def __post_init__(self):
        abi.ref_elements(self.ref_kind)   # a known reference kind
        if not self.name.isidentifier() or self.name != self.name.lower():
            raise ValueError(f"law name {self.name!r}: must be a lower-case C identifier")

    def __getattr__(self, name: str):
        """Anything else a law module defines (e.g. the PAIRS of the fuzzy laws)."""
        if name.startswith("__"):
            raise AttributeError(name)
        mod = sys.modules.get(getattr(self.control, "__module__", ""))
        if mod is not None and hasattr(mod, name):
            return getattr(mod, name)
        raise AttributeError(f"law {self.name!r} has no attribute {name!r}")

    # the attributes the law modules had, for the code that reads them
    @property
    def N_STATE(self) -> int:
        return len(self.state)

    @property
    def n_state(self) -> int:
        return len(self.state)

    @property
    def scaled(self) -> bool:
        """The law declares rule bases (its control takes ``rules=``): the generated step keeps
        their centres scaled by one common factor, stored after the state (x[n_state]), so that
        they decay by one multiplication (codegen/fuzzy_rules.py decays_lazily)."""
        return "rules" in inspect.signature(self.control).parameters

    @property
    def x_len(self) -> int:
        """Length of the generated state's x: the law's state, plus the centres' scale."""
        return self.n_state + (1 if self.scaled else 0)

    @property
    def STATE(self) -> tuple[str, ...]:
        return self.state

    @property
    def REF(self) -> tuple[str, ...]:
        return abi.ref_elements(self.ref_kind)

    def gain(self, name: str) -> Gain:
        for g in self.gains:
            if g.name == name:
                return g
        raise KeyError(f"{self.name}.{name}")

    def defaults(self) -> dict[str, Any]:
        def one(g):
            if g.kind == "bool":
                return bool(g.default)
            return tuple(float(x) for x in g.default) if g.length else float(g.default)
        return {g.name: one(g) for g in self.gains}


REGISTRY: dict[str, Law] = {}


def register(law: Law, replace: bool = False) -> Law:
    if law.name in REGISTRY and not replace:
        raise ValueError(f"law {law.name!r} is already registered")
    REGISTRY[law.name] = law
    return law


def unregister(name: str) -> None:
    REGISTRY.pop(name, None)


def names() -> tuple[str, ...]:
    return tuple(REGISTRY)


def get(name: str) -> Law:
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown law {name!r}; expected one of {', '.join(REGISTRY)}") from None


def resolve(law: "str | Law") -> Law:
    """The law given by name (looked up, as :func:`get`) or as its :class:`Law` (itself): the
    public functions take either, and pass the entry on rather than the name."""
    return law if isinstance(law, Law) else get(law)


def late(module: str, attr: str) -> Callable:
    """``module.attr`` looked up at each call (so that a test's monkeypatch of a law module's
    function reaches the registry entry too)."""
    def call(*args, **kwargs):
        return getattr(sys.modules[module], attr)(*args, **kwargs)
    call.__module__ = module
    call.__name__ = call.__qualname__ = attr
    target = getattr(sys.modules.get(module), attr, None)
    if target is not None:            # the law module defines it above its LAW
        call.__signature__ = inspect.signature(target)
        call.__doc__ = target.__doc__
    return call


def positive(name: str, length: int, default, doc: str = "", per_step: str | None = None) -> Gain:
    return Gain(name, length, default, doc, per_step=per_step)


def nonnegative(name: str, length: int, default, doc: str = "", per_step: str | None = None) -> Gain:
    return Gain(name, length, default, doc, lo=0.0, lo_open=False, per_step=per_step)


def pole(name: str, length: int, default, doc: str = "") -> Gain:
    """A positive gain that is the rate (1/s) of a first-order error dynamics."""
    return positive(name, length, default, doc, per_step="pole")


def leak(name: str, length: int, default, doc: str = "") -> Gain:
    """A non-negative leakage rate (1/s) of an adaptive estimate."""
    return nonnegative(name, length, default, doc, per_step="leak")


def switch(name: str, default: bool, doc: str = "") -> Gain:
    return Gain(name, 0, default, doc, kind="bool")


def _xi_bounds(vals) -> str | None:
    lo, hi = vals
    if not (0 < lo <= 1.0 <= hi):
        return ("needs 0 < lo <= 1 <= hi (factors of the nominal inertia, which is the initial "
                "estimate)")
    return None


def bounded_adaptation(integrals: bool) -> tuple[Gain, ...]:
    """The gains of symquad's bounded adaptation (docs/guides/simulation.md "Bounded adaptation"): after each
    explicit Euler step the estimates are projected onto a box — ξ̂ᵢ into xi_bounds × the nominal
    inertia, every rule centre |η̂ᵢₖ| <= eta_max[i] (rad/s²: |f̂| <= eta_max since the basis sums
    to 1), and (``integrals``) |ea|, |eb|, |ec| <= integral_max (rad s, anti-windup) — and,
    with ``freeze_on_saturation``, nothing adapts or integrates while a rotor clips.
    ``projection = false`` gives the thesis-exact law."""
    out = (switch("projection", True, "box projection of the adaptive states (false: thesis-exact)"),
           switch("freeze_on_saturation", True, "with projection: no adaptation while a rotor clips"),
           Gain("xi_bounds", 2, (0.5, 5.0), "xi_i within [lo, hi] x the nominal inertia",
                check_all=_xi_bounds),
           positive("eta_max", 3, (50.0, 50.0, 50.0), "|rule centre| bound (rad/s^2)"))
    if integrals:
        out += (positive("integral_max", 3, (1.0, 1.0, 1.0), "|integral error| bound (rad s)"),)
    return out


def markdown_table() -> str:
    """The README's law table, from the registry (tests/test_registry.py keeps it current)."""
    rows = ["| law | title | equations | reference | state | gains | notes |",
            "|---|---|---|---|---|---|---|"]
    for law in REGISTRY.values():
        st = (f"{law.n_state}: " + ", ".join(law.state[:3]) + (", …" if law.n_state > 3 else "")
              if law.n_state else "—")
        gains = ", ".join(f"{g.name}[{g.length}]" if g.length else g.name for g in law.gains)
        rows.append(f"| `{law.name}` | {law.title} | {law.equations.replace('-', '–')} | "
                    f"{law.ref_kind} | {st} | {gains} | {law.notes} |")
    return "\n".join(rows)
