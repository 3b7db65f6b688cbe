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

    def check(self, x: float) -> str | None:
        """None when ``x`` is valid, else what is wrong (for the error message)."""
        if self.lo_open and not x > self.lo:
            return f"must be > {self.lo:g}"
        if not self.lo_open and not x >= self.lo:
            return f"must be >= {self.lo:g}"
        if not x <= self.hi:
            return f"must be <= {self.hi:g}"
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
        return {g.name: (tuple(float(x) for x in g.default) if g.length else float(g.default))
                for g in self.gains}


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


def positive(name: str, length: int, default, doc: str = "") -> Gain:
    return Gain(name, length, default, doc)


def nonnegative(name: str, length: int, default, doc: str = "") -> Gain:
    return Gain(name, length, default, doc, lo=0.0, lo_open=False)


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
