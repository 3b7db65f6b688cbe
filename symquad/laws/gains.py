"""Gains and fuzzy parameters (thesis 5.1.2, 5.2.2; quaternion laws: symquad's choice)."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from ..params import ParamError, read_toml

DEFAULT_PATH = Path(__file__).resolve().parent.parent / "data" / "default_gains.toml"

LAWS = ("bs_euler", "afibs_euler", "bs_quat", "afbs_quat")

SCHEMA: dict[str, dict[str, int | str]] = {
    "control": {"rate_hz": 0},
    "bs_euler": {"k": 6},
    "afibs_euler": {"ka": 3, "k": 6, "gamma": 3, "sigma": 3, "lambda": 3, "rho": 3,
                    "projection": "bool", "freeze_on_saturation": "bool", "xi_bounds": 2,
                    "eta_max": 3, "integral_max": 3},
    "bs_quat": {"k": 6},
    "afbs_quat": {"k": 6, "gamma": 3, "sigma": 3, "lambda": 3, "rho": 3,
                  "projection": "bool", "freeze_on_saturation": "bool", "xi_bounds": 2,
                  "eta_max": 3},
    "fuzzy": {"N": 4, "Z": 4, "P": 4},
}
"""Entry -> number of values (0: one number, "bool": true/false)."""
NONNEGATIVE = {"sigma", "rho"}
BOOL_WORDS = {"on": True, "off": False, "true": True, "false": False, "1": True, "0": False}
@dataclasses.dataclass(frozen=True)
class Gains:
    path: str
    data: dict[str, dict[str, Any]]

    def __getitem__(self, law: str) -> dict[str, Any]:
        return self.data[law]

    @property
    def rate_hz(self) -> float:
        return self.data["control"]["rate_hz"]

    @property
    def fuzzy(self) -> dict[str, tuple[float, float, float, float]]:
        return self.data["fuzzy"]

    def replace(self, law: str, **values) -> "Gains":
        """A copy with some entries of one section replaced (for tests and tuning)."""
        data = {s: dict(v) for s, v in self.data.items()}
        for key, val in values.items():
            if key not in data[law]:
                raise KeyError(f"{law}.{key}")
            if hasattr(val, "tolist"):
                val = val.tolist()
            data[law][key] = check_entry(f"{law}.{key}", law, key, val)
        if law == "fuzzy":
            check_fuzzy("fuzzy", data["fuzzy"])
        return Gains(self.path, data)

    def as_json(self) -> dict[str, Any]:
        return {s: {k: (list(v) if isinstance(v, tuple) else v) for k, v in sec.items()}
                for s, sec in self.data.items()}


def _num(where: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise ParamError(f"{where}: expected a finite number, got {x!r}")
    return float(x)


def check_entry(where: str, section: str, key: str, val: Any):
    """One validated entry of the gains file (``where`` names file and key in errors): the
    value as stored (float, bool or tuple of floats).  Used by :func:`load` and by the
    command line's ``--gain``."""
    n = SCHEMA[section][key]
    if n == "bool":
        if isinstance(val, str) and val.lower() in BOOL_WORDS:
            return BOOL_WORDS[val.lower()]
        if not isinstance(val, bool):
            raise ParamError(f"{where}: expected true or false (on/off), got {val!r}")
        return val
    if n == 0:
        v = _num(where, val)
        if v <= 0:
            raise ParamError(f"{where}: must be > 0, got {val!r}")
        return v
    if not isinstance(val, (list, tuple)) or len(val) != n:
        raise ParamError(f"{where}: expected a list of {n} numbers, got {val!r}")
    vals = tuple(_num(where, x) for x in val)
    if section == "fuzzy":
        a, b, c, d = vals
        if not (a < b <= c < d):
            raise ParamError(f"{where}: trapezoid needs a < b <= c < d, got {list(vals)}")
    elif key in NONNEGATIVE:
        if any(x < 0 for x in vals):
            raise ParamError(f"{where}: must be >= 0, got {list(vals)}")
    elif key == "xi_bounds":
        if not (0 < vals[0] <= 1.0 <= vals[1]):
            raise ParamError(f"{where}: needs 0 < lo <= 1 <= hi (factors of the nominal inertia, "
                             f"which is the initial estimate), got {list(vals)}")
    elif any(x <= 0 for x in vals):
        raise ParamError(f"{where}: gains must be > 0, got {list(vals)}")
    return vals


def check_fuzzy(where: str, fuzzy: dict) -> None:
    """The three sets together: N, Z, P must appear in this order (their cores)."""
    n, z, p = fuzzy["N"], fuzzy["Z"], fuzzy["P"]
    if not (n[1] <= z[1] and z[2] <= p[2]):
        raise ParamError(f"{where}: fuzzy sets out of order (need N.b <= Z.b and Z.c <= P.c), "
                         f"got N={list(n)}, Z={list(z)}, P={list(p)}")


def load(path: str | Path | None = None) -> Gains:
    path = Path(path) if path is not None else DEFAULT_PATH
    raw = read_toml(path, "gains file")
    unknown = set(raw) - set(SCHEMA)
    if unknown:
        raise ParamError(f"{path}: unknown section(s) {sorted(unknown)}")
    data: dict[str, dict[str, Any]] = {}
    for section, keys in SCHEMA.items():
        table = raw.get(section)
        if not isinstance(table, dict):
            raise ParamError(f"{path}: missing section [{section}]")
        extra = set(table) - set(keys)
        if extra:
            raise ParamError(f"{path}: unknown key(s) {', '.join(f'{section}.{k}' for k in sorted(extra))}")
        data[section] = {}
        for key in keys:
            if key not in table:
                raise ParamError(f"{path}: missing key {section}.{key}")
            data[section][key] = check_entry(f"{path}: {section}.{key}", section, key, table[key])
    check_fuzzy(f"{path}: fuzzy", data["fuzzy"])
    return Gains(str(path), data)
