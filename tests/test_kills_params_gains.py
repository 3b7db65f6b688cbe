"""Parameter and gains validation by behaviour (issue 29): every key's domain, each edge of it
refused or accepted as documented, and the derived quantities against independent formulas
(written here from their physical definitions, not by calling symquad's)."""
from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from symquad import params
from symquad.laws import gains as gains_mod
from symquad.laws import registry

DEFAULT = tomllib.loads(params.DEFAULT_PATH.read_text())


def write_params(tmp_path, **changes):
    """The default parameter file with ``section.key`` values replaced (SI units kept)."""
    data = json.loads(json.dumps(DEFAULT))
    for dotted, value in changes.items():
        sec, key = dotted.split(".")
        data[sec][key]["value"] = value
    lines = []
    for sec, table in data.items():
        lines.append(f"[{sec}]")
        for key, e in table.items():
            lines.append(f"{key} = {{ value = {e['value']!r}, unit = {json.dumps(e['unit'])}, "
                         f"source = {json.dumps(e['source'])} }}")
    f = tmp_path / "p.toml"
    f.write_text("\n".join(lines) + "\n")
    return f


# ------------------------------------------------------------------ parameters: every key
POSITIVE_KEYS = [f"{s}.{k}" for s, keys in params.SCHEMA.items() for k, (_, pos) in keys.items() if pos]


@pytest.mark.parametrize("key", POSITIVE_KEYS)
@pytest.mark.parametrize("value", [0, -1.0])
def test_zero_or_negative_is_refused_for_every_positive_key(tmp_path, key, value):
    f = write_params(tmp_path, **{key: value})
    with pytest.raises(params.ParamError, match=rf"{key}: must be > 0, got {value!r}"):
        params.load(f)


def test_the_keys_not_declared_positive_accept_zero(tmp_path):
    """The schema decides: a key declared signed (an offset, say) takes zero."""
    signed = [f"{s}.{k}" for s, keys in params.SCHEMA.items() for k, (_, pos) in keys.items() if not pos]
    for key in signed[:3]:
        sec, k = key.split(".")
        if not isinstance(DEFAULT.get(sec, {}).get(k), dict):
            continue
        assert params.load(write_params(tmp_path, **{key: 0.0})).raw[sec][k].value == 0.0


def test_the_written_file_round_trips(tmp_path):
    assert params.load(write_params(tmp_path)).as_json()["b"] == params.load().as_json()["b"]


@pytest.mark.parametrize("key,lo_key", [("rc.ppm_max", "rc.ppm_min"), ("esc.pulse_max", "esc.pulse_min")])
def test_a_range_must_not_be_empty(tmp_path, key, lo_key):
    sec, k = lo_key.split(".")
    lo = DEFAULT[sec][k]["value"]
    with pytest.raises(params.ParamError, match=f"{key} must be greater than {lo_key}"):
        params.load(write_params(tmp_path, **{key: lo}))
    params.load(write_params(tmp_path, **{key: lo + 1}))


# ------------------------------------------------------------------ derived, independently
def test_derived_quantities_against_their_physical_definitions(P):
    raw = {s: {k: q.value for k, q in t.items()} for s, t in P.raw.items()}
    c_t, c_p = raw["propeller"]["thrust_coefficient"], raw["propeller"]["power_coefficient"]
    rho, r = raw["propeller"]["air_density"], raw["propeller"]["radius"]
    omega = 300.0                              # any speed: T and Q scale with its square
    n, D = omega / (2 * math.pi), 2 * r
    T = c_t * rho * n**2 * D**4
    Q = c_p * rho * n**3 * D**5 / omega        # torque = power / speed
    assert P.b == pytest.approx(T / omega**2, rel=1e-12)
    assert P.k == pytest.approx(Q / omega**2, rel=1e-12)
    wmax = raw["battery"]["voltage"] * raw["motor"]["kv"] / 60 * 2 * math.pi   # rpm -> rad/s
    assert P.omega_max == pytest.approx(wmax, rel=1e-12)
    assert P.thrust_total == pytest.approx(4 * P.b * wmax**2, rel=1e-12)
    assert P.battery_max_current == pytest.approx(raw["battery"]["discharge_rate"] * raw["battery"]["capacity"])
    assert 4 * P.b * P.omega_hover**2 == pytest.approx(P.mass * P.g, rel=1e-12)
    # J_r: the propeller's rod about its centre + the bell's ring
    jr = raw["propeller"]["mass"] * (2 * r) ** 2 / 12 + raw["motor"]["rotor_mass"] * raw["motor"]["rotor_radius"] ** 2
    assert P.Jr == pytest.approx(jr, rel=1e-12)


def _authority_lp(thrust, b, omega_max, row):
    """max row . Ω² with b ΣΩ² = thrust, Ω² in [0, Ω_max²]: a linear programme (scipy)."""
    from scipy.optimize import linprog
    res = linprog(-np.asarray(row, float), A_eq=[[b] * 4], b_eq=[thrust],
                  bounds=[(0.0, omega_max**2)] * 4, method="highs")
    assert res.status == 0
    return -res.fun


def test_hover_yaw_torque_authority_is_the_allocation_optimum(P):
    """Was: computed as k U1 / b and never checked (b U1 / k survived).  τψ = k(−Ω1² + Ω2²
    − Ω3² + Ω4²) (3.8): the largest |τψ| at U1 = m g over every admissible rotor command."""
    lp = _authority_lp(P.mass * P.g, P.b, P.omega_max, [-P.k, P.k, -P.k, P.k])
    assert P.tau_psi_max_hover == pytest.approx(lp, rel=1e-9)
    assert P.tau_psi_max_hover == pytest.approx(0.24744762, rel=1e-6)


@pytest.mark.parametrize("frac", [0.02, 0.3, 0.5, 0.6, 0.75, 0.9, 0.999])
def test_torque_authorities_over_the_whole_thrust_range(P, frac):
    """Both closed forms against the linear programme from near zero to full thrust (the
    branches where the thrust no longer fits one rotor pair)."""
    U1 = frac * 4 * P.b * P.omega_max**2
    yaw = _authority_lp(U1, P.b, P.omega_max, [-P.k, P.k, -P.k, P.k])
    assert params.yaw_torque_authority(U1, P.b, P.k, P.omega_max) == pytest.approx(yaw, rel=1e-9, abs=1e-12)
    roll = _authority_lp(U1, P.b, P.omega_max, [0.0, -P.b * P.l, 0.0, P.b * P.l])
    assert params.tilt_torque_authority(U1, P.b, P.l, P.omega_max) == pytest.approx(roll, rel=1e-9, abs=1e-12)


def test_the_manoeuvre_time_is_bang_bang(P):
    """Half the angle accelerating at τ/I, half braking: θ/2 = ½ (τ/I) (t/2)²."""
    t = params.manoeuvre_time(0.5, 2.0, 0.02)
    assert 0.5 / 2 == pytest.approx(0.5 * (2.0 / 0.02) * (t / 2) ** 2)
    assert params.manoeuvre_time(0.5, 0.0, 0.02) == math.inf


# ------------------------------------------------------------------ physical sense
def test_an_arm_too_short_to_steer_is_refused(tmp_path):
    """Was: arm_length = 1e-30 was accepted (the vehicle saturated 100 % of the time)."""
    with pytest.raises(params.ParamError, match=r"vehicle.arm_length = 1e-30 m: the roll torque authority"):
        params.load(write_params(tmp_path, **{"vehicle.arm_length": 1e-30}))


def test_the_arm_limit_is_where_the_bang_bang_time_reaches_the_claim(tmp_path, P):
    """The shortest arm accepted: 2 √(θ I / (l · τ₁)) = 3 s, with τ₁ the authority per metre.
    Slightly longer is accepted, slightly shorter refused (the inertia moves with l too, so
    the limit is found by bisection on the file itself)."""
    def ok(l):
        try:
            params.load(write_params(tmp_path, **{"vehicle.arm_length": l}))
            return True
        except params.ParamError as exc:
            assert "torque authority" in str(exc) or "hub" in str(exc)
            return False
    lo, hi = 1e-6, 0.3
    assert ok(hi) and not ok(lo)
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    Q = params.load(write_params(tmp_path, **{"vehicle.arm_length": hi}))
    tau = params.tilt_torque_authority(Q.mass * Q.g, Q.b, Q.l, Q.omega_max)
    t = 2 * math.sqrt(Q.get("rc", "max_angle") * max(Q.Ixx, Q.Iyy) / tau)
    assert t == pytest.approx(3.0, rel=1e-6)


def test_a_vehicle_that_cannot_hover_is_refused(tmp_path, P):
    """m g = 4 b Ω_max² exactly: the hover speed reaches Ω_max (refused); just below: accepted."""
    m_lim = 4 * P.b * P.omega_max**2 / P.g
    with pytest.raises(params.ParamError, match="the vehicle cannot hover"):
        params.load(write_params(tmp_path, **{"vehicle.mass": m_lim * 1.0000001}))
    with pytest.raises(params.ParamError, match="cannot hover|torque authority"):
        params.load(write_params(tmp_path, **{"vehicle.mass": m_lim}))


def test_an_unphysical_inertia_is_refused(monkeypatch, tmp_path):
    real = params.lumped_inertia

    def bad(p):
        (ixx, iyy, izz), parts = real(p)
        return (ixx, iyy, ixx + iyy + 1e-3), parts        # Izz above Ixx + Iyy: no such body
    monkeypatch.setattr(params, "lumped_inertia", bad)
    with pytest.raises(params.ParamError, match=r"derived Izz = .* not the inertia of a real body"):
        params.load()
    monkeypatch.setattr(params, "lumped_inertia", lambda p: ((0.0, 0.01, 0.01), real(p)[1]))
    with pytest.raises(params.ParamError, match="derived Ixx = 0.0"):
        params.load()


def test_a_yaw_authority_too_small_names_the_drag_coefficient(tmp_path):
    with pytest.raises(params.ParamError, match=r"propeller.power_coefficient = 1e-06: the yaw torque"):
        params.load(write_params(tmp_path, **{"propeller.power_coefficient": 1e-6}))


# ------------------------------------------------------------------ gains: every key's domain
def _law_gains():
    return [(law.name, g) for law in registry.REGISTRY.values() for g in law.gains if g.kind != "bool"]


@pytest.mark.parametrize("law,gain", _law_gains(), ids=lambda v: getattr(v, "name", v))
def test_every_gain_refuses_its_lower_end_as_declared(law, gain):
    G = gains_mod.load()
    cur = G[law][gain.name]
    n = len(cur) if isinstance(cur, tuple) else 0

    def value(x):
        return tuple([x] + list(cur[1:])) if n else x
    if gain.check_all is not None:
        return              # xi_bounds: its own test below
    if gain.lo_open:
        with pytest.raises(params.ParamError, match=rf"{law}.{gain.name}: must be > {gain.lo:g}"):
            G.replace(law, **{gain.name: value(gain.lo)})
    else:
        G.replace(law, **{gain.name: value(gain.lo)})          # zero allowed (a leak of 0)
    with pytest.raises(params.ParamError, match=rf"{law}.{gain.name}: must be"):
        G.replace(law, **{gain.name: value(gain.lo - 1e-9)})
    for bad in (math.nan, math.inf):
        with pytest.raises(params.ParamError, match="expected a finite number"):
            G.replace(law, **{gain.name: value(bad)})


@pytest.mark.parametrize("law", [n for n, lw in registry.REGISTRY.items() if any(g.name == "xi_bounds" for g in lw.gains)])
@pytest.mark.parametrize("bounds,ok", [((0.5, 5.0), True), ((1.0, 1.0), True), ((0.0, 5.0), False),
                                       ((1.01, 5.0), False), ((0.5, 0.99), False), ((-0.5, 5.0), False)])
def test_xi_bounds_contain_the_initial_estimate(law, bounds, ok):
    G = gains_mod.load()
    if ok:
        assert G.replace(law, xi_bounds=bounds)[law]["xi_bounds"] == bounds
    else:
        with pytest.raises(params.ParamError, match=rf"{law}.xi_bounds"):
            G.replace(law, xi_bounds=bounds)


@pytest.mark.parametrize("law,gain", [(n, g) for n, g in _law_gains() if g.per_step],
                         ids=lambda v: getattr(v, "name", v))
@pytest.mark.parametrize("rate", [400.0, 100.0])
def test_every_discrete_time_condition_at_its_edge(law, gain, rate):
    """The registry's declaration (Gain.per_step) decides: dt·x just below the bound is
    accepted, at the bound refused, the message naming the gain, the rate and 1 − dt·x."""
    limit = registry.PER_STEP[gain.per_step][0]
    G = gains_mod.load().replace("control", rate_hz=rate)
    cur = G[law][gain.name]
    dt = 1.0 / rate
    below, at = limit / dt * (1 - 1e-9), limit / dt
    G.replace(law, **{gain.name: tuple([below] + list(cur[1:]))})
    with pytest.raises(params.ParamError) as e:
        G.replace(law, **{gain.name: tuple(list(cur[:-1]) + [at])})
    msg = str(e.value)
    assert f"{law}.{gain.name} = {at:g} at control.rate_hz = {rate:g}" in msg
    assert f"1 - dt * gain = {1 - limit:.4g}" in msg


def test_which_gains_declare_which_condition():
    """The leakage rates decay an estimate each step; the backstepping rates are poles."""
    kinds = {(law, g.name): g.per_step for law, g in _law_gains() if g.per_step}
    for law in ("afibs_euler", "afbs_quat"):
        assert kinds[(law, "sigma")] == kinds[(law, "rho")] == "leak"
    for law in registry.REGISTRY:
        if law in ("bs_euler", "bs_quat", "afibs_euler", "afbs_quat"):
            assert kinds[(law, "k")] == "pole"
    assert registry.PER_STEP["leak"][0] == 1.0 and registry.PER_STEP["pole"][0] == 2.0


def test_sigma_1000_at_400_hz_is_refused_from_a_file(tmp_path):
    """Was: [afbs_quat] sigma = 1000 at 400 Hz was generated (1 − dt·σ = −1.5)."""
    import re
    text = re.sub(r"(?m)^rate_hz = \d+", "rate_hz = 400", gains_mod.DEFAULT_PATH.read_text())
    assert "\n[afbs_quat]" not in text
    f = tmp_path / "g.toml"
    f.write_text(text + "\n[afbs_quat]\nsigma = [1000, 1000, 1000]\n")
    with pytest.raises(params.ParamError, match=r"afbs_quat.sigma = 1000 at control.rate_hz = 400: .* = -1.5"):
        gains_mod.load(f)
    f.write_text(text.replace("rate_hz = 400", "rate_hz = 2000") + "\n[afbs_quat]\nsigma = [1999, 1, 1]\n")
    assert gains_mod.load(f)["afbs_quat"]["sigma"] == (1999.0, 1.0, 1.0)
    # lowering the rate below what the file's gains allow is refused the same way
    with pytest.raises(params.ParamError, match="afbs_quat.sigma = 1999 at control.rate_hz = 1000"):
        gains_mod.load(f).replace("control", rate_hz=1000.0)


@pytest.mark.parametrize("rate", [0, -400])
def test_the_control_rate_must_be_positive(rate):
    with pytest.raises(params.ParamError, match=r"control.rate_hz: must be > 0"):
        gains_mod.load().replace("control", rate_hz=rate)


# ------------------------------------------------------------------ fuzzy trapezoids
ORDER = "trapezoid needs a < b <= c < d"
F32 = "in float32, so the edge or its slope"


@pytest.mark.parametrize("trap,why", [
    ((-1.5, 0.0, 0.0, 1.5), None),                 # a triangle: b = c
    ((-1.5, -1.5, 0.0, 1.5), ORDER),               # a = b: the rising slope divides by zero
    ((-1.5, 0.0, 1.5, 1.5), ORDER),                # c = d
    ((0.0, -1.0, 0.5, 1.5), ORDER),                # b < a
    ((-1.5, 0.5, 0.0, 1.5), ORDER),                # c < b
    ((1.0, 1.0 + 1e-12, 2.0, 3.0), F32),           # a < b in double, a = b in float32
    ((-1.5, 0.0, 0.0, 1e-39), F32),                # d - c subnormal in float32
    ((-3e38, 3e38, 3.1e38, 3.2e38), F32),          # b - a overflows float32
    ((0.0, 2.0**-126, 1.0, 2.0), None),            # b - a the smallest normal float32: kept
    ((-2.0, -1.0, 0.0, params.FLOAT32_MAX), None),   # d - c the largest float32: kept
    ((0.0, 2.0**-127, 1.0, 2.0), F32),             # half of it: subnormal
])
def test_a_trapezoid_must_keep_both_edges_in_float32(trap, why):
    G = gains_mod.load()
    fz = dict(G.fuzzy)
    if why is None:
        assert G.replace("fuzzy", Z=trap).fuzzy["Z"] == trap
    else:
        with pytest.raises(params.ParamError, match=rf"fuzzy.Z: .*{why}" if why == F32 else rf"fuzzy.Z: {why}"):
            G.replace("fuzzy", Z=trap)
    assert G.fuzzy == fz


@pytest.mark.parametrize("trap,edge,width", [
    ((1.0, 1.0 + 1e-12, 2.0, 3.0), "rising edge b - a", 0.0),
    ((-1.5, 0.0, 0.0, 1e-39), "falling edge d - c", float(np.float32(1e-39))),
    ((-3e38, 3e38, 3.1e38, 3.2e38), "rising edge b - a", math.inf),
    # both edges collapse in float32: the first in reading order (a, b before c, d) is named
    ((1.0, 1.0 + 1e-12, 2.0, 2.0 + 1e-12), "rising edge b - a", 0.0),
    ((0.0, 2.0**-127, 1.0, 1.0 + 1e-12), "rising edge b - a", 2.0**-127),
])
def test_a_collapsed_trapezoid_edge_is_named_with_its_float32_width(trap, edge, width):
    with pytest.raises(params.ParamError) as exc:
        gains_mod.load().replace("fuzzy", Z=trap)
    assert f": fuzzy.Z: trapezoid {list(trap)}: its {edge} = {width!r} in float32, " in str(exc.value)
    assert ("rising" in str(exc.value)) != ("falling" in str(exc.value))


def test_the_fuzzy_sets_must_be_in_order():
    G = gains_mod.load()
    with pytest.raises(params.ParamError, match="fuzzy sets out of order"):
        G.replace("fuzzy", N=(-1000.0, 0.5, 0.6, 1000.0))


# ------------------------------------------------------------------ one entry, every spelling
@pytest.mark.parametrize("val,want", [(True, True), (False, False), ([True], True), ([False], False),
                                      ("on", True), ("OFF", False), ("1", True), ("0", False)])
def test_a_switch_is_a_bool_or_one_of_its_words(val, want):
    assert gains_mod.check_entry("w", "afbs_quat", "projection", val) is want


@pytest.mark.parametrize("val", [1, 0, "yes", [True, False], [], None, 1.0])
def test_a_switch_refuses_anything_else(val):
    with pytest.raises(params.ParamError, match="w: expected true or false"):
        gains_mod.check_entry("w", "afbs_quat", "projection", val)


@pytest.mark.parametrize("val,want", [(400, 400.0), ([400], 400.0), (400.0, 400.0), (1, 1.0), (0.5, 0.5)])
def test_a_scalar_may_be_written_as_a_list_of_one(val, want):
    assert gains_mod.check_entry("w", "control", "rate_hz", val) == want


@pytest.mark.parametrize("val", [[400, 400], [], "400", True])
def test_a_scalar_refuses_other_lists_and_types(val):
    with pytest.raises(params.ParamError, match="w: expected a finite number"):
        gains_mod.check_entry("w", "control", "rate_hz", val)


@pytest.mark.parametrize("val", [[1.0, 2.0], (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0), 4.0, "4"])
def test_a_vector_needs_its_length(val):
    with pytest.raises(params.ParamError, match="w: expected a list of 6 numbers"):
        gains_mod.check_entry("w", "bs_quat", "k", val)
    assert gains_mod.check_entry("w", "bs_quat", "k", [1, 2, 3, 4, 5, 6]) == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
