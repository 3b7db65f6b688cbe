"""Gains and fuzzy parameters: the gains file, validated against the law registry.

A gains file has a ``[control]`` section (the control rate), a ``[fuzzy]`` section (the N, Z,
P trapezoids shared by the fuzzy laws) and optionally one section per registered law; a
law's section, or any of its keys, may be left out, and then the registry's default (the
thesis' gain with its provenance, ``symquad/laws/<law>.py``) is used."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from ..params import FLOAT32_MAX, FLOAT32_MIN_NORMAL, ParamError, read_toml
from . import registry

DEFAULT_PATH = Path(__file__).resolve().parent.parent / "data" / "default_gains.toml"

# sections that belong to no law: name -> {key: length (0 = scalar)}
COMMON: dict[str, dict[str, int]] = {
    "control": {"rate_hz": 0, "failsafe_error_steps": 0, "backend": "name"},
    "fuzzy": {"N": 4, "Z": 4, "P": 4},
}
# keys of those sections a file may leave out, and their defaults
COMMON_DEFAULTS: dict[str, dict[str, Any]] = {
    # the firmware fails safe when the estimator or the law reports an error on this many
    # consecutive steps (25 ms at 400 Hz: one bad sample is ridden out, a persistent fault is not)
    "control": {"failsafe_error_steps": 10.0, "backend": "float"},
}
BACKENDS = ("float", "fixed")
"""[control] backend: the arithmetic of the generated laws' and estimators' kernels (float32, or
the fixed-point backend of codegen/fixedpoint.py and codegen/fixed_estimator.py with its computed
error bound; one key for the whole firmware)."""
INTEGER_KEYS = {("control", "failsafe_error_steps"): (1, 65535)}
# [estimation]: what every estimator shares (symquad/estimators/): key -> (kind, default, doc)
ESTIMATION: dict[str, tuple] = {
    "default": ("name", "mahony", "the estimator of the example firmware and of the simulation"),
    "accel_gate": (2, (0.5, 1.5), "the accelerometer correction applies only while |a| is within "
                   "[lo, hi] x g (free fall, 0 or beyond the range: gyro integration only); "
                   "assumption: a gate wider than the hover's thrust variations, narrower than the "
                   "MPU-6000's +-8 g range"),
    "bias_max": (0, 0.5, "|gyro bias estimate| bound (rad/s); MPU-6000 datasheet: zero-rate "
                 "offset +-20 deg/s = 0.35 rad/s"),
}
BOOL_WORDS = {"on": True, "off": False, "true": True, "false": False, "1": True, "0": False}


@dataclasses.dataclass(frozen=True)
class Gains:
    path: str
    data: dict[str, dict[str, Any]]

    def __getitem__(self, law: str) -> dict[str, Any]:
        if law not in self.data and law in registry.REGISTRY:
            return registry.get(law).defaults()      # a law registered after loading
        return self.data[law]

    @property
    def rate_hz(self) -> float:
        return self.data["control"]["rate_hz"]

    @property
    def backend(self) -> str:
        """[control] backend: "float" (the default) or "fixed"."""
        return self.data["control"].get("backend", "float")

    def with_backend(self, backend: str) -> "Gains":
        """A copy with [control] backend set (validated like the file)."""
        return self.replace("control", backend=backend)

    @property
    def estimation(self) -> dict[str, Any]:
        """The ``[estimation]`` section (default estimator, accelerometer gate, bias bound)."""
        return self.data["estimation"]

    @property
    def fuzzy(self) -> dict[str, tuple[float, float, float, float]]:
        return self.data["fuzzy"]

    def replace(self, law: str, **values) -> "Gains":
        """A copy with some entries of one section replaced, validated like the file."""
        data = {s: dict(v) for s, v in self.data.items()}
        if law not in data and law in registry.REGISTRY:
            data[law] = registry.get(law).defaults()
        if law not in data and law in _estimators():
            data[law] = _estimators()[law].defaults()
        for key, val in values.items():
            if law not in data or key not in data[law]:
                raise KeyError(f"{law}.{key}")
            if hasattr(val, "tolist"):
                val = val.tolist()
            data[law][key] = check_entry(f"{self.path}: {law}.{key}", law, key, val)
        if law == "fuzzy":
            check_fuzzy("fuzzy", data["fuzzy"])
        check_rate(self.path, data)
        return Gains(self.path, data)

    def as_json(self) -> dict[str, Any]:
        return {s: {k: (list(v) if isinstance(v, tuple) else v) for k, v in sec.items()}
                for s, sec in self.data.items()}


def _f32(x: float) -> float:
    """x rounded to float32 (the firmware's type)."""
    import struct
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


def _num(where: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise ParamError(f"{where}: expected a finite number, got {x!r}")
    return float(x)


def schema() -> dict[str, dict[str, int | str]]:
    """Every section and key a gains file may have: its length (0 = scalar), or "bool"."""
    out = dict(COMMON)
    for law in registry.REGISTRY.values():
        out[law.name] = {g.name: ("bool" if g.kind == "bool" else g.length) for g in law.gains}
    out["estimation"] = {k: v[0] for k, v in ESTIMATION.items()}
    for est in _estimators().values():
        out[est.name] = {g.name: g.length for g in est.gains}
    return out


def _estimators() -> dict:
    from ..estimators import registry as est_registry
    from .. import estimators  # noqa: F401  (registers the estimator modules)
    return est_registry.REGISTRY


def _spec(section: str, key: str):
    """The Gain of a law's or an estimator's key."""
    ests = _estimators()
    if section in ests:
        return ests[section].gain(key)
    return registry.get(section).gain(key)


def _section_defaults(section: str) -> dict[str, Any]:
    if section == "estimation":
        return {k: v[1] for k, v in ESTIMATION.items()}
    ests = _estimators()
    if section in ests:
        return ests[section].defaults()
    return registry.get(section).defaults()


def _check_estimation(where: str, key: str, val: Any):
    if key == "default":
        names = tuple(_estimators())
        if not isinstance(val, str) or val not in names:
            raise ParamError(f"{where}: expected one of {', '.join(repr(n) for n in names)}, got {val!r}")
        return val
    if key == "accel_gate":
        if not isinstance(val, (list, tuple)) or len(val) != 2:
            raise ParamError(f"{where}: expected a list of 2 numbers, got {val!r}")
        lo, hi = (_num(where, x) for x in val)
        if not 0.0 < lo < 1.0 < hi:
            raise ParamError(f"{where}: needs 0 < lo < 1 < hi (factors of g), got {[lo, hi]}")
        return (lo, hi)
    v = _num(where, val[0] if isinstance(val, (list, tuple)) and len(val) == 1 else val)
    if not v > 0:
        raise ParamError(f"{where}: must be > 0, got {val!r}")
    return v


def check_entry(where: str, section: str, key: str, val: Any):
    """One validated entry of the gains file (``where`` names file and key in errors): the
    value as stored (float, bool or tuple of floats).  Used by :func:`load`,
    :meth:`Gains.replace` and the command line's ``--gain``; the ranges are the law registry's."""
    n = schema()[section][key]
    if (section, key) == ("control", "backend"):
        if isinstance(val, (list, tuple)) and len(val) == 1:
            val = val[0]
        if not isinstance(val, str) or val not in BACKENDS:
            raise ParamError(f"{where}: expected one of {', '.join(repr(b) for b in BACKENDS)}, got {val!r}")
        return val
    if section == "estimation":
        return _check_estimation(where, key, val)
    if n == "bool":
        if isinstance(val, (list, tuple)) and len(val) == 1:
            val = val[0]
        if isinstance(val, str) and val.lower() in BOOL_WORDS:
            return BOOL_WORDS[val.lower()]
        if not isinstance(val, bool):
            raise ParamError(f"{where}: expected true or false (on/off), got {val!r}")
        return val
    if n == 0:
        if isinstance(val, (list, tuple)) and len(val) == 1:
            val = val[0]
        v = _num(where, val)
        if section in COMMON:
            if v <= 0:
                raise ParamError(f"{where}: must be > 0, got {val!r}")
            lim = INTEGER_KEYS.get((section, key))
            if lim and not (v.is_integer() and lim[0] <= v <= lim[1]):
                raise ParamError(f"{where}: must be a whole number in {lim[0]}..{lim[1]}, got {val!r}")
        else:
            bad = _spec(section, key).check(v)
            if bad:
                raise ParamError(f"{where}: {bad}, got {val!r}")
        return v
    if not isinstance(val, (list, tuple)) or len(val) != n:
        raise ParamError(f"{where}: expected a list of {n} numbers, got {val!r}")
    vals = tuple(_num(where, x) for x in val)
    if section == "fuzzy":
        a, b, c, d = vals
        if not (a < b <= c < d):
            raise ParamError(f"{where}: trapezoid needs a < b <= c < d, got {list(vals)}")
        # the firmware computes the slopes 1/(b - a), 1/(d - c) in float32 (5.18): both edges
        # must stay edges there, normal float32 numbers (no division by zero; a normal w has
        # 1/w <= 2^126, a finite float32)
        fa, fb, fc, fd = (_f32(x) for x in vals)
        for edge, lo, hi in (("rising edge b - a", fa, fb), ("falling edge d - c", fc, fd)):
            w = _f32(hi - lo)
            if not FLOAT32_MIN_NORMAL <= w <= FLOAT32_MAX:
                raise ParamError(f"{where}: trapezoid {list(vals)}: its {edge} = {w!r} in float32, "
                                 "so the edge or its slope 1/(edge) is not a finite normal float32")
        return vals
    gain = _spec(section, key)
    for x in vals:
        bad = gain.check(x)
        if bad:
            raise ParamError(f"{where}: {bad}, got {list(vals)}")
    if gain.check_all is not None:
        bad = gain.check_all(vals)
        if bad:
            raise ParamError(f"{where}: {bad}, got {list(vals)}")
    return vals


def check_fuzzy(where: str, fuzzy: dict) -> None:
    """The three sets together: N, Z, P must appear in this order (their cores)."""
    n, z, p = fuzzy["N"], fuzzy["Z"], fuzzy["P"]
    if not (n[1] <= z[1] and z[2] <= p[2]):
        raise ParamError(f"{where}: fuzzy sets out of order (need N.b <= Z.b and Z.c <= P.c), "
                         f"got N={list(n)}, Z={list(z)}, P={list(p)}")


def check_rate(where: str, data: dict[str, dict[str, Any]], rate_hz: float | None = None) -> None:
    """Every gain that declares a discrete-time condition (registry.Gain.per_step) meets it at
    the control rate (``control.rate_hz`` unless ``rate_hz`` is given): ParamError naming the
    gain, its value, the rate and the condition."""
    rate = data["control"]["rate_hz"] if rate_hz is None else rate_hz
    dt = 1.0 / rate
    for law in registry.REGISTRY.values():
        for g in law.gains:
            if g.per_step is None or law.name not in data:
                continue
            val = data[law.name][g.name]
            for x in (val if isinstance(val, tuple) else (val,)):
                bad = g.check_rate(x, dt)
                if bad:
                    raise ParamError(f"{where}: {law.name}.{g.name} = {x:g} at control.rate_hz = "
                                     f"{rate:g}: {bad}")


def rate_problem(G: "Gains", rate_hz: float) -> str | None:
    """Why these gains cannot run at ``rate_hz`` (None when they can)."""
    try:
        check_rate(G.path, G.data, rate_hz)
    except ParamError as exc:
        return str(exc)
    return None


def load(path: str | Path | None = None) -> Gains:
    path = Path(path) if path is not None else DEFAULT_PATH
    raw = read_toml(path, "gains file")
    sch = schema()
    unknown = set(raw) - set(sch)
    if unknown:
        raise ParamError(f"{path}: unknown section(s) {sorted(unknown)}; expected "
                         f"{', '.join(sch)}")
    data: dict[str, dict[str, Any]] = {}
    for section, keys in sch.items():
        table = raw.get(section)
        if table is None and section not in COMMON:
            table = {}
        if not isinstance(table, dict):
            raise ParamError(f"{path}: missing section [{section}]")
        extra = set(table) - set(keys)
        if extra:
            raise ParamError(f"{path}: unknown key(s) {', '.join(f'{section}.{k}' for k in sorted(extra))}")
        defaults = _section_defaults(section) if section not in COMMON else COMMON_DEFAULTS.get(section, {})
        data[section] = {}
        for key in keys:
            if key not in table:
                if key not in defaults:
                    raise ParamError(f"{path}: missing key {section}.{key}")
                data[section][key] = defaults[key]
                continue
            data[section][key] = check_entry(f"{path}: {section}.{key}", section, key, table[key])
    check_fuzzy(f"{path}: fuzzy", data["fuzzy"])
    check_rate(str(path), data)
    return Gains(str(path), data)
