"""Chapter 4 (platform): symquad's parameter derivations (symquad/params.py) as the reference,
at the values of the thesis' tables (symquad/data/default_params.toml)."""
from __future__ import annotations


from .. import params as params_mod
from .engine import Name, Scope

_p = params_mod.load()


def _get(section, key):
    return float(_p.get(section, key))


NAMES = {
    "b": Name(lambda s: params_mod.thrust_factor(s.C_T, s.rho, s.r), "params.thrust_factor", ("propeller-factors",)),
    "k": Name(lambda s: params_mod.drag_factor(s.C_P, s.rho, s.r), "params.drag_factor", ("propeller-factors",)),
    "T": Name(lambda s: s.b * s.Omega**2, "params.thrust_factor (T = b Ω²)", ("propeller-factors",)),
    "Q": Name(lambda s: s.k * s.Omega**2, "params.drag_factor (Q = k Ω²)", ("propeller-factors",)),
    "MaxSource": Name(lambda s: params_mod.battery_max_current(s.DischargeRate, s.Capacity),
                      "params.battery_max_current"),
    "Omega_max": Name(lambda s: params_mod.max_rotor_speed(s.V, s.KV), "params.max_rotor_speed"),
    "T_total": Name(lambda s: params_mod.max_total_thrust(s.b, s.Omega_max), "params.max_total_thrust",
                    ("propeller-factors",)),
}

SCOPES = (Scope(
    id="4", title="chapter 4, platform parameters (Table 4.3, 4.4, motor data)", equations=(4, 1, 8),
    base={"C_T": _get("propeller", "thrust_coefficient"), "C_P": _get("propeller", "power_coefficient"),
          "rho": _get("propeller", "air_density"), "r": _get("propeller", "radius"),
          "Omega": (0.0, 1000.0), "V": _get("battery", "voltage"), "KV": _get("motor", "kv"), "DischargeRate": _get("battery", "discharge_rate"),
          "Capacity": _get("battery", "capacity"), "g": float(_p.model_dict()["g"])},
    names=NAMES),)
